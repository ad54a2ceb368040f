"""The step transform T between footsteps in the trunk frame and in the support foot's frame.

Paper eqs. 10-11 (DESIGN 6.1). A footstep in the trunk frame is q = (sagittal, lateral, theta):
the swing foot's position relative to the support foot, rotated into the trunk's heading, and theta
the swing foot's yaw relative to the trunk. Assuming swing and support foot symmetric about the
trunk (the support foot's yaw is -theta), the footstep in the support foot's frame is
p = (R(theta) (sagittal, lateral), 2 theta).

Arrays have shape (..., 3): (sagittal / x [m], lateral / y [m], yaw [rad]).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles into [-pi, pi)."""
    return np.mod(np.asarray(angle, dtype=np.float64) + np.pi, 2 * np.pi) - np.pi


def rotate(xy: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotate 2-D vectors shape (..., 2) counter-clockwise by ``angle`` [rad] (broadcast)."""
    v = np.asarray(xy, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def step_transform(q: ArrayLike) -> NDArray[np.float64]:
    """T: footstep in the trunk frame -> footstep in the support foot's frame (paper eq. 10-11)."""
    q = np.asarray(q, dtype=np.float64)
    theta = q[..., 2]
    p = np.empty_like(q)
    p[..., :2] = rotate(q[..., :2], theta)
    p[..., 2] = 2.0 * theta
    return p


def inverse_step_transform(p: ArrayLike) -> NDArray[np.float64]:
    """T^-1: footstep in the support foot's frame -> footstep in the trunk frame."""
    p = np.asarray(p, dtype=np.float64)
    theta = 0.5 * p[..., 2]
    q = np.empty_like(p)
    q[..., :2] = rotate(p[..., :2], -theta)
    q[..., 2] = theta
    return q


def relative_pose(
    xy_from: ArrayLike, yaw_from: ArrayLike, xy_to: ArrayLike, yaw_to: ArrayLike
) -> NDArray[np.float64]:
    """Pose of ``to`` in the frame of ``from``, shape (..., 3): (x [m], y [m], yaw [rad])."""
    d = np.asarray(xy_to, dtype=np.float64) - np.asarray(xy_from, dtype=np.float64)
    out = np.empty((*d.shape[:-1], 3))
    out[..., :2] = rotate(d, -np.asarray(yaw_from, dtype=np.float64))
    out[..., 2] = wrap_angle(np.asarray(yaw_to) - np.asarray(yaw_from))
    return out
