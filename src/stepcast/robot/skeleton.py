"""The kinematic tree of a robot nobody here designed: its legs as MuJoCo's own chain of frames.

A robot loaded from its MJCF file (``stepcast.sim.imported``) has no ``RobotDimensions``; its
nominal skeleton is read from the compiled model instead, as plain numbers: for each leg the six
joint bodies in chain order (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll), each
body's frame in the previous one's (the first in the trunk's), each joint's anchor and axis in its
body, and the sole centre in the last body. The axes are signed so that a positive angle follows
``gait.leg_interface``'s convention (REP-103). ``forward_kinematics`` composes the chain exactly as
``mj_kinematics`` does, so the kinematic predictor knows the model's own tree (tests/test_imported.py
checks it against MuJoCo to 1e-9 m).

``Skeleton`` stands where ``RobotDimensions`` stands for stepcast's own robots: it offers what the
stages ask of a body plan (``leg_length``, ``servo_speed``, ``sole_offset``, ``to_dict``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import InvalidConfigError

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def _tuple(values: ArrayLike, shape: tuple[int, ...], name: str) -> tuple:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != shape or not np.isfinite(arr).all():
        raise InvalidConfigError(
            f"skeleton {name}: need {' x '.join(map(str, shape))} finite numbers; got shape "
            f"{arr.shape}"
        )
    return tuple(map(tuple, arr)) if arr.ndim == 2 else tuple(arr.tolist())


@dataclass(frozen=True)
class LegChain:
    """One leg's six joint frames, in chain order (``leg_interface.JOINT_NAMES``); lengths [m]."""

    body_pos: tuple[Vec3, ...]  # (6, 3) each joint body's origin in the previous frame [m]
    body_quat: tuple[Quat, ...]  # (6, 4) each joint body's orientation in the previous (w x y z)
    joint_pos: tuple[Vec3, ...]  # (6, 3) the joint's anchor in its body [m]
    joint_axis: tuple[Vec3, ...]  # (6, 3) unit axis in its body, positive as in leg_interface
    sole_pos: Vec3  # sole centre in the last (ankle roll) body [m]
    sole_quat: Quat = (1.0, 0.0, 0.0, 0.0)  # the sole frame in the last body

    def __post_init__(self) -> None:
        for name, shape in (
            ("body_pos", (6, 3)),
            ("body_quat", (6, 4)),
            ("joint_pos", (6, 3)),
            ("joint_axis", (6, 3)),
            ("sole_pos", (3,)),
            ("sole_quat", (4,)),
        ):
            object.__setattr__(self, name, _tuple(getattr(self, name), shape, name))
        norms = np.linalg.norm(np.asarray(self.joint_axis), axis=1)
        if not np.allclose(norms, 1.0, atol=1e-9):
            raise InvalidConfigError(f"skeleton joint_axis: need unit vectors; norms {norms}")

    def to_dict(self) -> dict[str, object]:
        return {name: np.asarray(getattr(self, name)).tolist() for name in _CHAIN_FIELDS}


_CHAIN_FIELDS = ("body_pos", "body_quat", "joint_pos", "joint_axis", "sole_pos", "sole_quat")


@dataclass(frozen=True)
class Skeleton:
    """The nominal kinematic tree of an imported robot and the numbers the stages need of it."""

    legs: tuple[LegChain, LegChain]  # cpg.LEGS order
    thigh_length: float  # hip pitch axis to knee axis [m]
    shank_length: float  # knee axis to ankle pitch axis [m]
    leg_length: float  # hip pitch axis to sole with straight legs [m]
    foot_length: float  # the sole's extent along the foot [m]
    foot_width: float  # [m]
    servo_speed: float  # servo no-load speed limit [rad/s]
    head_center: Vec3 = (0.0, 0.0, 0.0)  # the head's centre in the head body [m]

    def __post_init__(self) -> None:
        legs = tuple(leg if isinstance(leg, LegChain) else LegChain(**leg) for leg in self.legs)
        if len(legs) != 2:
            raise InvalidConfigError(f"skeleton: need 2 legs (left, right); got {len(legs)}")
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "head_center", _tuple(self.head_center, (3,), "head_center"))
        for name in (
            "thigh_length",
            "shank_length",
            "leg_length",
            "foot_length",
            "foot_width",
            "servo_speed",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidConfigError(f"skeleton {name}={value!r}: need a positive number")

    def sole_offset(self, leg: int) -> NDArray[np.float64]:
        """The sole centre in the foot body's frame (the ankle roll link) [m]."""
        return np.asarray(self.legs[leg].sole_pos)

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": "skeleton",
            "legs": [leg.to_dict() for leg in self.legs],
            "thigh_length": self.thigh_length,
            "shank_length": self.shank_length,
            "leg_length": self.leg_length,
            "foot_length": self.foot_length,
            "foot_width": self.foot_width,
            "servo_speed": self.servo_speed,
            "head_center": list(self.head_center),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Skeleton:
        """The skeleton that ``to_dict`` wrote."""
        try:
            fields = {k: v for k, v in data.items() if k != "kind"}
            fields["legs"] = tuple(LegChain(**leg) for leg in fields["legs"])
            return cls(**fields)
        except (KeyError, TypeError) as exc:
            raise InvalidConfigError(f"not a skeleton ({type(exc).__name__}: {exc})") from None


def is_skeleton(data: object) -> bool:
    """Whether ``data`` (a ``to_dict`` of a body plan) describes a ``Skeleton``."""
    return isinstance(data, dict) and data.get("kind") == "skeleton"


def quat_matrix(quat: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = np.asarray(quat, dtype=np.float64) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def axis_rotation(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotations (..., 3, 3) by ``angle`` (...) [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = np.asarray(angle, dtype=np.float64)[..., None, None]
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


def chain_forward_kinematics(
    joints: ArrayLike, chain: LegChain
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sole pose of one leg in the trunk frame, composed as ``mj_kinematics`` composes bodies.

    Args:
        joints: shape (..., 6), ``leg_interface.JOINT_NAMES`` order, in [rad].
        chain: the leg.

    Returns:
        ``(p_trunk_sole, R_trunk_sole)``: shapes (..., 3) in [m] and (..., 3, 3).
    """
    q = np.asarray(joints, dtype=np.float64)
    shape = q.shape[:-1]
    p = np.zeros((*shape, 3))
    R = np.broadcast_to(np.eye(3), (*shape, 3, 3))
    for j in range(6):
        # the body's frame in its parent's, then the hinge about its anchor
        p = p + np.einsum("...ij,j->...i", R, chain.body_pos[j])
        R = R @ quat_matrix(chain.body_quat[j])
        anchor = p + np.einsum("...ij,j->...i", R, chain.joint_pos[j])
        R = R @ axis_rotation(chain.joint_axis[j], q[..., j])
        p = anchor - np.einsum("...ij,j->...i", R, chain.joint_pos[j])
    p_sole = p + np.einsum("...ij,j->...i", R, chain.sole_pos)
    return p_sole, R @ quat_matrix(chain.sole_quat)
