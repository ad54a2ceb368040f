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
``extension``           eta, relative shortening: hip-ankle distance (a + b)(1 - eta)  [1]
======================  ========================================================  ======

Joint arrays hold ``JOINT_NAMES`` in chain order: hip yaw, hip roll, hip pitch, knee, ankle pitch,
ankle roll. Sign convention (REP-103, right-handed): positive roll moves the foot to +y (left),
positive pitch swings the foot backward, positive knee is flexion, positive yaw turns the foot
counter-clockwise. Yaw comes first in the chain, so roll and pitch act about yawed axes.

The thigh (a) and the shank (b) may differ (the ROBOTIS OP3's are 0.11015 and 0.11 m): ``ratio``
is a / b. The leg angle is then the direction of the hip-to-ankle line, and the knee bends so that
the line keeps it (law of cosines). With ``ratio`` 1, the paper's leg, the thigh and the shank
each make half the knee angle with the line.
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


def leg_to_joints(leg_pose: ArrayLike, ratio: float = 1.0) -> NDArray[np.float64]:
    """Joint angles of a leg from its abstract pose (DESIGN 3.1 table).

    Args:
        leg_pose: shape (..., 6), fields ``LEG_POSE_FIELDS``; angles in [rad], extension in [0, 1).
        ratio: thigh length over shank length [1].

    Returns:
        Joint angles, shape (..., 6), ``JOINT_NAMES`` order, in [rad].
    """
    pose = np.asarray(leg_pose, dtype=np.float64)
    eta = pose[..., EXTENSION]
    if ratio == 1.0:
        a = b = np.arccos(1.0 - eta)  # half the knee angle
    else:
        a, b = segment_angles(1.0 - eta, ratio)
    joints = np.empty_like(pose)
    joints[..., HIP_YAW] = pose[..., YAW]
    joints[..., HIP_ROLL] = pose[..., ROLL]
    joints[..., HIP_PITCH] = pose[..., PITCH] - a
    joints[..., KNEE] = a + b
    joints[..., ANKLE_PITCH] = pose[..., FOOT_PITCH] - pose[..., PITCH] - b
    joints[..., ANKLE_ROLL] = pose[..., FOOT_ROLL] - pose[..., ROLL]
    return joints


def segment_angles(
    reach: ArrayLike, ratio: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Angles [rad] of the thigh and of the shank with the hip-to-ankle line, for a hip-ankle
    distance of ``reach`` (1 - eta) times the straight leg and a thigh ``ratio`` times the shank."""
    a, b = ratio / (1.0 + ratio), 1.0 / (1.0 + ratio)  # segment lengths of a unit leg
    d = np.asarray(reach, dtype=np.float64)
    thigh = np.arccos(np.clip((a * a + d * d - b * b) / (2.0 * a * d), -1.0, 1.0))
    shank = np.arccos(np.clip((b * b + d * d - a * a) / (2.0 * b * d), -1.0, 1.0))
    return thigh, shank


def joints_to_leg(joints: ArrayLike, ratio: float = 1.0) -> NDArray[np.float64]:
    """Abstract leg pose from joint angles; the exact inverse of :func:`leg_to_joints`.

    Args:
        joints: shape (..., 6), ``JOINT_NAMES`` order, in [rad]; knee in [0, pi).
        ratio: thigh length over shank length [1].

    Returns:
        Leg pose, shape (..., 6), ``LEG_POSE_FIELDS`` order.
    """
    q = np.asarray(joints, dtype=np.float64)
    if ratio == 1.0:
        a = 0.5 * q[..., KNEE]
        reach = np.cos(a)
    else:  # the triangle hip, knee, ankle of a unit leg
        t, s = ratio / (1.0 + ratio), 1.0 / (1.0 + ratio)
        knee = q[..., KNEE]
        reach = np.sqrt(t * t + s * s + 2.0 * t * s * np.cos(knee))
        a = np.arctan2(s * np.sin(knee), t + s * np.cos(knee))
    pose = np.empty_like(q)
    pose[..., ROLL] = q[..., HIP_ROLL]
    pose[..., PITCH] = q[..., HIP_PITCH] + a
    pose[..., YAW] = q[..., HIP_YAW]
    pose[..., FOOT_ROLL] = q[..., HIP_ROLL] + q[..., ANKLE_ROLL]
    pose[..., FOOT_PITCH] = q[..., HIP_PITCH] + q[..., KNEE] + q[..., ANKLE_PITCH]
    pose[..., EXTENSION] = 1.0 - reach
    return pose
