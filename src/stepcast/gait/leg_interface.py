"""Leg interface: abstract leg pose <-> the six joint angles of one leg (DESIGN 3.1, paper eq. 1).

A leg pose is an array whose last axis holds, in this order (see ``LEG_POSE_FIELDS``):

======================  ========================================================  ======
field                   meaning                                                   unit
======================  ========================================================  ======
``roll``                leg angle: roll of the hip-to-ankle axis, trunk frame     [rad]
``pitch``               leg angle: pitch of the hip-to-ankle axis, trunk frame    [rad]
``yaw``                 leg angle: yaw of the leg about the trunk's z axis        [rad]
``foot_roll``           sole roll relative to the trunk's ground plane            [rad]
``foot_pitch``          sole pitch relative to the trunk's ground plane           [rad]
``extension``           eta, relative shortening: hip-ankle distance 2L(1 - eta)  [1]
======================  ========================================================  ======

Joint arrays hold ``JOINT_NAMES`` in chain order: hip yaw, hip roll, hip pitch, knee, ankle pitch,
ankle roll. Sign convention (REP-103, right-handed): positive roll moves the foot to +y (left),
positive pitch swings the foot backward, positive knee is flexion, positive yaw turns the foot
counter-clockwise. Yaw comes first in the chain, so roll and pitch act about yawed axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

LEG_POSE_FIELDS: tuple[str, ...] = ("roll", "pitch", "yaw", "foot_roll", "foot_pitch", "extension")
JOINT_NAMES: tuple[str, ...] = (
    "hip_yaw",
    "hip_roll",
    "hip_pitch",
    "knee",
    "ankle_pitch",
    "ankle_roll",
)

ROLL, PITCH, YAW, FOOT_ROLL, FOOT_PITCH, EXTENSION = range(6)
HIP_YAW, HIP_ROLL, HIP_PITCH, KNEE, ANKLE_PITCH, ANKLE_ROLL = range(6)


def leg_to_joints(leg_pose: ArrayLike) -> NDArray[np.float64]:
    """Joint angles of a leg from its abstract pose (DESIGN 3.1 table).

    Args:
        leg_pose: shape (..., 6), fields ``LEG_POSE_FIELDS``; angles in [rad], extension in [0, 1).

    Returns:
        Joint angles, shape (..., 6), ``JOINT_NAMES`` order, in [rad].
    """
    pose = np.asarray(leg_pose, dtype=np.float64)
    eta = pose[..., EXTENSION]
    a = np.arccos(1.0 - eta)  # half the knee angle
    joints = np.empty_like(pose)
    joints[..., HIP_YAW] = pose[..., YAW]
    joints[..., HIP_ROLL] = pose[..., ROLL]
    joints[..., HIP_PITCH] = pose[..., PITCH] - a
    joints[..., KNEE] = 2.0 * a
    joints[..., ANKLE_PITCH] = pose[..., FOOT_PITCH] - pose[..., PITCH] - a
    joints[..., ANKLE_ROLL] = pose[..., FOOT_ROLL] - pose[..., ROLL]
    return joints


def joints_to_leg(joints: ArrayLike) -> NDArray[np.float64]:
    """Abstract leg pose from joint angles; the exact inverse of :func:`leg_to_joints`.

    Args:
        joints: shape (..., 6), ``JOINT_NAMES`` order, in [rad]; knee in [0, pi).

    Returns:
        Leg pose, shape (..., 6), ``LEG_POSE_FIELDS`` order.
    """
    q = np.asarray(joints, dtype=np.float64)
    a = 0.5 * q[..., KNEE]
    pose = np.empty_like(q)
    pose[..., ROLL] = q[..., HIP_ROLL]
    pose[..., PITCH] = q[..., HIP_PITCH] + a
    pose[..., YAW] = q[..., HIP_YAW]
    pose[..., FOOT_ROLL] = q[..., HIP_ROLL] + q[..., ANKLE_ROLL]
    pose[..., FOOT_PITCH] = q[..., HIP_PITCH] + q[..., KNEE] + q[..., ANKLE_PITCH]
    pose[..., EXTENSION] = 1.0 - np.cos(a)
    return pose
