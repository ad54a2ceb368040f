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

from stepcast.geometry import rotate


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
