"""Planar and spatial geometry shared by every stage: angles, rotations, SE(2) poses, quaternions.

Poses are (x [m], y [m], yaw [rad]); quaternions are (w, x, y, z). Two forms are kept on purpose:
array functions that broadcast over any leading shape (``relative_pose``, ``rotate``), and scalar
functions for one pose (``compose``, ``relative``, ``midpose``: any three numbers in, a tuple of
floats out), which the planner calls every step and which are about ten times faster than numpy on
three numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

TAU = 2.0 * math.pi


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]: ...
def wrap_angle(angle):
    """Wrap angles [rad] into [-pi, pi): a Python float stays a float, anything else is an array."""
    if isinstance(angle, float) and not isinstance(angle, np.ndarray):
        return (angle + math.pi) % TAU - math.pi
    return np.mod(np.asarray(angle, dtype=np.float64) + np.pi, TAU) - np.pi


def rotate(xy: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotate 2-D vectors shape (..., 2) counter-clockwise by ``angle`` [rad] (broadcast)."""
    v = np.asarray(xy, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def relative_pose(
    xy_from: ArrayLike, yaw_from: ArrayLike, xy_to: ArrayLike, yaw_to: ArrayLike
) -> NDArray[np.float64]:
    """Pose of ``to`` in the frame of ``from``, shape (..., 3): (x [m], y [m], yaw [rad])."""
    d = np.asarray(xy_to, dtype=np.float64) - np.asarray(xy_from, dtype=np.float64)
    out = np.empty((*d.shape[:-1], 3))
    out[..., :2] = rotate(d, -np.asarray(yaw_from, dtype=np.float64))
    out[..., 2] = wrap_angle(np.asarray(yaw_to) - np.asarray(yaw_from))
    return out


Pose = tuple[float, float, float]


def relative(frame: Sequence[float], pose: Sequence[float]) -> Pose:
    """``pose`` in the frame ``frame``, both one (x, y, yaw) pose: T_frame^-1 T_pose."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    dx, dy = float(pose[0] - frame[0]), float(pose[1] - frame[1])
    yaw = (float(pose[2] - frame[2]) + math.pi) % TAU - math.pi  # ``wrap_angle``'s, inline
    return (c * dx + s * dy, -s * dx + c * dy, yaw)


def compose(frame: Sequence[float], pose: Sequence[float]) -> Pose:
    """``pose`` given in ``frame``, expressed in the frame's parent: T_frame T_pose."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    return (
        float(frame[0] + c * pose[0] - s * pose[1]),
        float(frame[1] + s * pose[0] + c * pose[1]),
        (float(frame[2] + pose[2]) + math.pi) % TAU - math.pi,  # ``wrap_angle``'s, inline
    )


def midpose(a: Sequence[float], b: Sequence[float]) -> Pose:
    """The pose halfway between two poses: mean position, circular mean heading."""
    return (
        float(0.5 * (a[0] + b[0])),
        float(0.5 * (a[1] + b[1])),
        math.atan2(math.sin(a[2]) + math.sin(b[2]), math.cos(a[2]) + math.cos(b[2])),
    )


def rot_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about x, shape (..., 3, 3), for angles shape (...) in [rad]."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([one, zero, zero, zero, c, -s, zero, s, c], axis=-1).reshape(*a.shape, 3, 3)


def rot_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about y, shape (..., 3, 3)."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, zero, s, zero, one, zero, -s, zero, c], axis=-1).reshape(*a.shape, 3, 3)


def rot_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about z, shape (..., 3, 3)."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, zero, s, c, zero, zero, zero, one], axis=-1).reshape(*a.shape, 3, 3)


def yaw_of(rotation: ArrayLike) -> NDArray[np.float64]:
    """Heading of rotation matrices (..., 3, 3): the yaw of their x axis, in [rad]."""
    R = np.asarray(rotation, dtype=np.float64)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def quat_yaw(quat: ArrayLike) -> NDArray[np.float64]:
    """Heading (yaw of the x axis) of (w, x, y, z) quaternions, shape (..., 4) -> (...) [rad]."""
    w, x, y, z = np.moveaxis(np.asarray(quat, dtype=np.float64), -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_rotate(quat: ArrayLike, vector: ArrayLike) -> NDArray[np.float64]:
    """Rotate vectors (..., 3) by (w, x, y, z) quaternions (..., 4), broadcast -> (..., 3)."""
    q = np.asarray(quat, dtype=np.float64)
    w, u = q[..., :1], q[..., 1:]
    v = np.broadcast_to(
        np.asarray(vector, dtype=np.float64), np.broadcast_shapes(u.shape, np.shape(vector))
    )
    u = np.broadcast_to(u, v.shape)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def dead_reckon(
    xy: NDArray[np.float64], yaw: float, footsteps: NDArray[np.float64]
) -> tuple[NDArray[np.float64], float]:
    """Chain footsteps (m, 3), each in the frame of the pose before, from the pose (``xy`` (2,),
    ``yaw``); returns the last pose. The heading is left unwrapped: it counts whole turns."""
    pos, heading = np.array(xy, dtype=np.float64), yaw
    for p in footsteps:
        c, s = np.cos(heading), np.sin(heading)
        pos = pos + np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
        heading = heading + p[2]
    return pos, heading
