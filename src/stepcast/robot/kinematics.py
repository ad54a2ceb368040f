"""Closed-form forward kinematics of the nominal skeleton (DESIGN 6.2), vectorized numpy.

The chain of one leg, from the trunk frame (pelvis origin): translate to the hip point, rotate
Rz(hip yaw) Rx(hip roll) Ry(hip pitch), go down the thigh, Ry(knee), down the shank to the ankle
point, Ry(ankle pitch) Rx(ankle roll), then to the sole centre ``(foot_forward, 0, -ankle_height)``.
An imported robot's ``Skeleton`` brings its own chain (``skeleton.chain_forward_kinematics``); both
functions take either body plan. ``joint_angles`` is the other way: the joints of leg poses on
either body plan (the closed form, or inverse kinematics through an imported robot's chain).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.cpg import OUTWARD_SIGN
from stepcast.gait.leg_interface import leg_to_joints
from stepcast.geometry import rot_x, rot_y, rot_z
from stepcast.robot.dimensions import NOMINAL, RobotDimensions
from stepcast.robot.skeleton import (
    REACHED,
    Skeleton,
    chain_forward_kinematics,
    closed_form,
    is_skeleton,
    sole_targets,
    solve_chain,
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


def solved_legs(dims: BodyPlan) -> tuple[int, ...]:
    """The legs (``cpg.LEGS`` indices) whose joints need inverse kinematics: none on stepcast's
    own robots and on imported chains where ``leg_to_joints`` is exact (``skeleton.closed_form``)."""
    if not isinstance(dims, Skeleton):
        return ()
    return tuple(leg for leg, chain in enumerate(dims.legs) if not closed_form(chain))


def joint_angles(
    leg_poses: ArrayLike,
    ratio: float,
    dims: BodyPlan = NOMINAL,
    solved: tuple[int, ...] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The joints that put both feet where leg poses mean them (``leg_interface``, DESIGN 3.1).

    ``leg_to_joints`` on a closed-form leg; on any other, ``skeleton.solve_chain`` from
    ``leg_to_joints``'s angles toward the sole pose ``skeleton.sole_targets`` gives.

    Args:
        leg_poses: shape (..., 2, 6), legs in ``cpg.LEGS`` order (``LEG_POSE_FIELDS``).
        ratio: thigh length over shank length [1] (the gait's ``thigh_shank_ratio``).
        solved: ``solved_legs(dims)``, where the caller has it already.

    Returns:
        ``(joints (..., 2, 6) [rad], unreachable (..., 2))``: ``unreachable`` where a leg's pose
        is out of its reach, and its joints reach the nearest pose (least squares).
    """
    poses = np.asarray(leg_poses, dtype=np.float64)
    joints = leg_to_joints(poses, ratio)
    unreachable = np.zeros(joints.shape[:-1], dtype=bool)
    for leg in solved_legs(dims) if solved is None else solved:
        chain = dims.legs[leg]  # type: ignore[union-attr]
        pose = poses[..., leg, :]
        p, R = sole_targets(pose, chain)
        # the steps start from the closed form's joints, with the knee bent a little at least
        # (a leg asked to stretch past straight has no closed-form joints)
        start = leg_to_joints(
            np.concatenate([pose[..., :5], np.maximum(pose[..., 5:], 0.01)], -1), ratio
        )
        joints[..., leg, :], residual = solve_chain(p, R, chain, start)
        unreachable[..., leg] = residual > REACHED
    return joints, unreachable
