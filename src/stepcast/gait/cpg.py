"""Central pattern generator: gait phase and the leg waveforms Pw and Ps (DESIGN 3.2, paper eqs. 2-4).

The gait phase ``phi`` lives in [-pi, pi) and advances by ``pi * f * dt`` (one step is pi of phase).
The right leg's own phase is ``phi`` and the left leg's ``phi + pi``. A leg swings while its own phase
is in [0, pi) and supports while it is in [-pi, 0); support passes from the right foot to the left at
``phi = 0`` (the left foot lands) and from the left to the right at ``phi = -pi`` (the right lands).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.geometry import wrap_angle

LEGS: tuple[str, ...] = ("left", "right")
LEFT, RIGHT = 0, 1
#: Outward sign per leg, ``LEGS`` order: +1 for the left leg, -1 for the right (DESIGN 3.3).
OUTWARD_SIGN = np.array([1.0, -1.0])
#: Phase offset of each leg's own phase from the gait phase, ``LEGS`` order.
LEG_PHASE_OFFSET = np.array([np.pi, 0.0])


def advance_phase(phi: ArrayLike, step_frequency: float, dt: float) -> NDArray[np.float64]:
    """Paper eq. 2: the phase after ``dt`` [s] at ``step_frequency`` [steps/s]."""
    return wrap_angle(np.asarray(phi, dtype=np.float64) + np.pi * step_frequency * dt)


def leg_phases(phi: ArrayLike) -> NDArray[np.float64]:
    """Each leg's own phase, shape (..., 2) in ``LEGS`` order, from the gait phase shape (...)."""
    return wrap_angle(np.asarray(phi, dtype=np.float64)[..., None] + LEG_PHASE_OFFSET)


def shortening_wave(phi_leg: ArrayLike) -> NDArray[np.float64]:
    """Pw = sin(phi_leg): positive lifts the swing leg, negative may push the support leg."""
    return np.sin(np.asarray(phi_leg, dtype=np.float64))


def swing_wave(phi_leg: ArrayLike) -> NDArray[np.float64]:
    """Ps in [-1, 1] (paper eqs. 3-4 in their continuous form).

    Forward during swing, Ps = -cos(phi_leg) on [0, pi) (from -1 to +1); linear back during support,
    Ps = -1 - 2 phi_leg / pi on [-pi, 0) (from +1 to -1).
    """
    p = wrap_angle(phi_leg)
    return np.where(p >= 0.0, -np.cos(p), -1.0 - 2.0 * p / np.pi)


def support_leg(phi: ArrayLike) -> NDArray[np.int64]:
    """Index of the support leg (``LEFT`` or ``RIGHT``) at gait phase ``phi``.

    The right leg supports while its phase, ``phi``, is in [-pi, 0); otherwise the left does.
    """
    return np.where(wrap_angle(phi) < 0.0, RIGHT, LEFT).astype(np.int64)
