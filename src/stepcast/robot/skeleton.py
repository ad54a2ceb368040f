"""The kinematic tree of a robot nobody here designed: its legs as MuJoCo's own chain of frames.

A robot loaded from its MJCF file (``stepcast.sim.imported``) has no ``RobotDimensions``; its
nominal skeleton is read from the compiled model instead, as plain numbers: for each leg the six
joint bodies in the model's chain order (the three hip joints in any order, then knee, ankle
pitch, ankle roll), each body's frame in the previous one's (the first in the trunk's), each
joint's anchor and axis in its body, and the sole centre in the last body. The axes are signed so
that a positive angle follows ``gait.leg_interface``'s convention (REP-103).
``chain_forward_kinematics`` composes the chain exactly as ``mj_kinematics`` does, so the
kinematic predictor knows the model's own tree (tests/test_imported.py checks it against MuJoCo to
1e-9 m).

Joint angles are always in ``leg_interface.JOINT_NAMES`` order, whatever the chain's order
(``LegChain.order``). On a chain whose hip goes yaw -> roll -> pitch about the trunk's axes, with
parallel pitch axes, ``leg_interface.leg_to_joints`` is exact; on any other chain (the Booster
T1's hips go pitch -> roll -> yaw) the leg pose means the sole pose ``sole_targets`` gives, and
``solve_chain`` finds the joints that reach it (damped least squares on the chain's Jacobian).

``Skeleton`` stands where ``RobotDimensions`` stands for stepcast's own robots: it offers what the
stages ask of a body plan (``leg_length``, ``servo_speed``, ``sole_offset``, ``to_dict``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import InvalidConfigError
from stepcast.geometry import rot_x, rot_y, rot_z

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
    """One leg's six joint frames, in the model's chain order; lengths [m]."""

    body_pos: tuple[Vec3, ...]  # (6, 3) each joint body's origin in the previous frame [m]
    body_quat: tuple[Quat, ...]  # (6, 4) each joint body's orientation in the previous (w x y z)
    joint_pos: tuple[Vec3, ...]  # (6, 3) the joint's anchor in its body [m]
    joint_axis: tuple[Vec3, ...]  # (6, 3) unit axis in its body, positive as in leg_interface
    sole_pos: Vec3  # sole centre in the last (ankle roll) body [m]
    sole_quat: Quat = (1.0, 0.0, 0.0, 0.0)  # the sole frame in the last body
    #: the ``leg_interface.JOINT_NAMES`` index of each joint down the chain: (0, 1, 2, 3, 4, 5)
    #: for a yaw -> roll -> pitch hip, (2, 1, 0, 3, 4, 5) for a pitch -> roll -> yaw one
    order: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def __post_init__(self) -> None:
        order = tuple(int(k) for k in self.order)
        if sorted(order) != list(range(6)) or order[3:] != (3, 4, 5):
            raise InvalidConfigError(
                f"skeleton order: need the three hip joints (0, 1, 2) in any order, then 3, 4, 5; "
                f"got {list(self.order)}"
            )
        object.__setattr__(self, "order", order)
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


_CHAIN_FIELDS = (
    "body_pos",
    "body_quat",
    "joint_pos",
    "joint_axis",
    "sole_pos",
    "sole_quat",
    "order",
)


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
    p, R, _, _ = _compose(joints, chain, frames=False)
    return p, R


def chain_jacobian(
    joints: ArrayLike, chain: LegChain
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``chain_forward_kinematics`` and the sole's Jacobian in the trunk frame.

    Returns:
        ``(p_trunk_sole, R_trunk_sole, J)``: J has shape (..., 6, 6): rows the sole's linear
        [m/rad] and angular [rad/rad] velocity, columns the joints in ``JOINT_NAMES`` order.
    """
    p, R, anchors, axes = _compose(joints, chain, frames=True)
    linear = np.cross(axes, p[..., None, :] - anchors)  # (..., 6, 3)
    return p, R, np.swapaxes(np.concatenate([linear, axes], axis=-1), -1, -2)


def _compose(joints: ArrayLike, chain: LegChain, frames: bool):
    """The sole's pose and, if ``frames``, each joint's anchor and axis (..., 6, 3) in
    ``JOINT_NAMES`` order, all in the trunk frame."""
    q = np.asarray(joints, dtype=np.float64)
    shape = q.shape[:-1]
    body_pos, body_R, joint_pos, joint_axis, K, KK, sole_pos, sole_R = _constants(chain)
    sin, cos = np.sin(q)[..., None, None], (1.0 - np.cos(q))[..., None, None]
    p = np.zeros((*shape, 3))
    R = np.broadcast_to(np.eye(3), (*shape, 3, 3))
    anchors = axes = None
    if frames:
        anchors, axes = np.empty((*shape, 6, 3)), np.empty((*shape, 6, 3))
    for k, j in enumerate(chain.order):
        # the body's frame in its parent's, then the hinge about its anchor (Rodrigues)
        p = p + np.einsum("...ij,j->...i", R, body_pos[k])
        R = R @ body_R[k]
        anchor = p + np.einsum("...ij,j->...i", R, joint_pos[k])
        if frames:
            anchors[..., j, :] = anchor
            axes[..., j, :] = np.einsum("...ij,j->...i", R, joint_axis[k])
        R = R @ (_EYE + sin[..., j, :, :] * K[k] + cos[..., j, :, :] * KK[k])
        p = anchor - np.einsum("...ij,j->...i", R, joint_pos[k])
    return p + np.einsum("...ij,j->...i", R, sole_pos), R @ sole_R, anchors, axes


_EYE = np.eye(3)


@functools.lru_cache(maxsize=16)
def _constants(chain: LegChain) -> tuple[NDArray[np.float64], ...]:
    """The chain's numbers as arrays, each body's rotation as a matrix, and each axis's cross
    product matrix K and K @ K (``axis_rotation``): made once per chain, as each tick asks."""
    axis = np.asarray(chain.joint_axis)
    K = np.zeros((6, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K -= np.swapaxes(K, 1, 2)
    return (
        np.asarray(chain.body_pos),
        np.stack([quat_matrix(quat) for quat in chain.body_quat]),
        np.asarray(chain.joint_pos),
        axis,
        K,
        K @ K,
        np.asarray(chain.sole_pos),
        quat_matrix(chain.sole_quat),
    )


#: REP-103 axis of each joint (``JOINT_NAMES`` order) in the trunk frame for a positive angle.
REP_AXES = np.array(
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1, 0, 0]]
)
#: How far [rad] a joint's axis may be from ``REP_AXES`` for ``leg_to_joints`` to be exact.
_ALIGNED = 1e-9


@functools.lru_cache(maxsize=16)
def _zero_pose(chain: LegChain):
    """``_compose`` with every joint at 0: sole position, rotation, anchors, axes (cached: each
    tick of a gait asks; nobody writes to them)."""
    return _compose(np.zeros(6), chain, frames=True)


@functools.lru_cache(maxsize=16)
def closed_form(chain: LegChain) -> bool:
    """Whether ``leg_interface.leg_to_joints`` gives this chain's joints: a yaw -> roll -> pitch
    hip about the trunk's z and x axes, and hip, knee and ankle pitch axes along its y axis."""
    _, _, _, axes = _zero_pose(chain)
    return chain.order == (0, 1, 2, 3, 4, 5) and bool(
        np.all(np.linalg.norm(np.cross(axes[:5], REP_AXES[:5]), axis=1) < _ALIGNED)
    )


def sole_targets(
    leg_pose: ArrayLike, chain: LegChain
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The sole pose a leg pose means on this chain (trunk frame), as ``leg_to_joints`` means it
    on a yaw -> roll -> pitch leg (DESIGN 3.1).

    The hip H is the hip pitch axis's anchor and the ankle A the ankle pitch axis's, both with
    every joint at 0 (the straight leg). The leg angles turn the line from H to A, shortened by the
    extension: ``A' = H + Rz(yaw) Rx(roll) Ry(pitch) (A - H)(1 - eta)``. The foot turns about A by
    what the closed form gives a yaw -> roll -> pitch leg, ``Rz(yaw) Rx(roll) Ry(foot_pitch)
    Rx(foot_roll - roll)``. On a closed-form chain whose hip axes meet at H above A, this is the
    sole pose of ``leg_to_joints``'s joints (tests/test_kinematics.py).

    Args:
        leg_pose: shape (..., 6), ``leg_interface.LEG_POSE_FIELDS``.

    Returns:
        ``(p_trunk_sole, R_trunk_sole)``: shapes (..., 3) in [m] and (..., 3, 3).
    """
    pose = np.asarray(leg_pose, dtype=np.float64)
    roll, pitch, yaw, foot_roll, foot_pitch, eta = np.moveaxis(pose, -1, 0)
    p0, R0, anchors, _ = _zero_pose(chain)
    hip, ankle = anchors[2], anchors[4]
    turn = rot_z(yaw) @ rot_x(roll)
    line = turn @ rot_y(pitch)
    ankle_t = hip + np.einsum("...ij,j->...i", line, ankle - hip) * (1.0 - eta)[..., None]
    R_foot = turn @ rot_y(foot_pitch) @ rot_x(foot_roll - roll)
    return ankle_t + np.einsum("...ij,j->...i", R_foot, p0 - ankle), R_foot @ R0


#: ``solve_chain``: at most this many damped Newton steps, and the residual below which a pose
#: counts as reached (position over the leg's length, and rotation [rad]).
_MAX_STEPS = 40
REACHED = 1e-9
_DAMPING = 1e-3
_MAX_STEP = 0.2  # [rad]


def solve_chain(
    p_target: ArrayLike, R_target: ArrayLike, chain: LegChain, q_start: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint angles that put the sole at a pose: damped least squares (Levenberg-Marquardt) on
    the chain's 6 x 6 Jacobian, from ``q_start``.

    The error is the sole's position over the straight leg's length (hip to ankle) and its
    rotation vector [rad]; where a pose is out of reach the steps end at the least-squares nearest
    reachable one. The knee stays at 0 or flexed; other joint ranges are the simulator's (its
    limits stop a joint).

    Args:
        p_target, R_target: shapes (..., 3) in [m] and (..., 3, 3), in the trunk frame.
        q_start: shape (..., 6), ``JOINT_NAMES`` order, in [rad]: where the steps start.

    Returns:
        ``(joints (..., 6) [rad], residual (...,))``: the residual is the largest error component
        left, in the units above; the pose was reached where it is below ``REACHED``.
    """
    p_t = np.asarray(p_target, dtype=np.float64)
    R_t = np.asarray(R_target, dtype=np.float64)
    q = np.array(np.broadcast_to(q_start, (*p_t.shape[:-1], 6)), dtype=np.float64)
    _, _, anchors, _ = _zero_pose(chain)
    weights = np.array([1.0 / float(np.linalg.norm(anchors[4] - anchors[2]))] * 3 + [1.0] * 3)
    for steps in range(_MAX_STEPS + 1):
        p, R, J = chain_jacobian(q, chain)
        E = R_t @ np.swapaxes(R, -1, -2)  # the rotation still to go, trunk frame
        turn = 0.5 * np.stack(
            [E[..., 2, 1] - E[..., 1, 2], E[..., 0, 2] - E[..., 2, 0], E[..., 1, 0] - E[..., 0, 1]],
            axis=-1,
        )
        e = np.concatenate([p_t - p, turn], axis=-1) * weights
        residual = np.abs(e).max(axis=-1)
        active = residual > REACHED
        if steps == _MAX_STEPS or not active.any():
            break
        Jw = J * weights[:, None]
        Jt = np.swapaxes(Jw, -1, -2)
        step = np.linalg.solve(Jt @ Jw + _DAMPING**2 * np.eye(6), Jt @ e[..., None])[..., 0]
        # near a straight knee a step can be large: no joint moves more than _MAX_STEP at once
        largest = np.abs(step).max(axis=-1, keepdims=True)
        step = step * np.minimum(1.0, _MAX_STEP / np.maximum(largest, 1e-300))
        q = q + np.where(active[..., None], step, 0.0)
        q[..., 3] = np.maximum(q[..., 3], 0.0)  # a knee never bends backward (REP: flexion > 0)
    return q, residual
