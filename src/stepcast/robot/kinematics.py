"""Closed-form forward kinematics of the nominal skeleton (DESIGN 6.2), vectorized numpy.

The chain of one leg, from the trunk frame (pelvis origin): translate to the hip point, rotate
Rz(hip yaw) Rx(hip roll) Ry(hip pitch), go down the thigh, Ry(knee), down the shank to the ankle
point, Ry(ankle pitch) Rx(ankle roll), then to the sole centre ``(foot_forward, 0, -ankle_height)``.
An imported robot's ``Skeleton`` brings its own chain (``skeleton.chain_forward_kinematics``); both
functions take either body plan.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.cpg import OUTWARD_SIGN
from stepcast.geometry import rot_x, rot_y, rot_z
from stepcast.robot.dimensions import NOMINAL, RobotDimensions
from stepcast.robot.skeleton import (
    Skeleton,
    chain_forward_kinematics,
    is_skeleton,
)

#: What the stages know of a robot's body: stepcast's own dimensions or an imported skeleton.
BodyPlan = RobotDimensions | Skeleton


def body_plan_from_dict(data: dict) -> BodyPlan:
    """The ``RobotDimensions`` or ``Skeleton`` whose ``to_dict`` gave ``data``."""
    if is_skeleton(data):
        return Skeleton.from_dict(data)
    return RobotDimensions(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def _apply(rotation: NDArray[np.float64], vector: ArrayLike) -> NDArray[np.float64]:
    return np.einsum("...ij,j->...i", rotation, np.asarray(vector, dtype=np.float64))


def leg_forward_kinematics(
    joints: ArrayLike, leg: int, dims: BodyPlan = NOMINAL
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sole pose of one leg in the trunk frame.

    Args:
        joints: shape (..., 6), ``leg_interface.JOINT_NAMES`` order, in [rad].
        leg: ``cpg.LEFT`` or ``cpg.RIGHT``.
        dims: the skeleton; the nominal CAD robot by default.

    Returns:
        ``(p_trunk_sole, R_trunk_sole)``: shapes (..., 3) in [m] and (..., 3, 3).
    """
    if isinstance(dims, Skeleton):
        return chain_forward_kinematics(joints, dims.legs[leg])
    q = np.asarray(joints, dtype=np.float64)
    hip = np.array([0.0, OUTWARD_SIGN[leg] * dims.hip_offset_y, -dims.hip_drop])
    R = rot_z(q[..., 0]) @ rot_x(q[..., 1]) @ rot_y(q[..., 2])
    knee = hip + _apply(R, (0.0, 0.0, -dims.thigh_length))
    R = R @ rot_y(q[..., 3])
    ankle = knee + _apply(R, (0.0, 0.0, -dims.shank_length))
    R = R @ rot_y(q[..., 4]) @ rot_x(q[..., 5])
    sole = ankle + _apply(R, (dims.foot_forward, 0.0, -dims.ankle_height))
    return sole, R


def feet_forward_kinematics(
    joints: ArrayLike, dims: BodyPlan = NOMINAL
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sole poses of both legs in the trunk frame.

    Args:
        joints: shape (..., 2, 6), legs in ``cpg.LEGS`` order, in [rad].

    Returns:
        ``(p_trunk_sole, R_trunk_sole)``: shapes (..., 2, 3) and (..., 2, 3, 3).
    """
    q = np.asarray(joints, dtype=np.float64)
    poses = [leg_forward_kinematics(q[..., leg, :], leg, dims) for leg in range(2)]
    return np.stack([p for p, _ in poses], axis=-2), np.stack([r for _, r in poses], axis=-3)
