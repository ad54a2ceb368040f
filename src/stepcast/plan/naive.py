"""The naive controller: walk the stance toward the goal with a proportional command (a baseline)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.geometry import compose, midpose, relative
from stepcast.plan.footstep_model import COMMAND_LIMIT

#: Stance error [m, m, rad] that asks for a full command on each axis.
FULL_COMMAND_ERROR = np.array([0.3, 0.1, 0.5])
STOP_POSITION = 0.02  # [m]: the naive controller stops within this of the goal stance
STOP_YAW = math.radians(3.0)  # [rad]: and within this heading


def limit_command(g: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    """Scale ``g`` down into the L1 ball |g|_1 <= limit (direction kept)."""
    norm = float(np.abs(g).sum())
    return g * (limit / norm) if norm > limit else g


def naive_command(
    feet: NDArray[np.float64],
    target: NDArray[np.float64],
    target_leg: int,
    partner: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Command proportional to the remaining stance error, zero when close; limited to the same
    ``COMMAND_LIMIT`` as the planner, so that both walk equally safely."""
    goals = (target, partner) if target_leg == 0 else (partner, target)
    e = relative(midpose(feet[0], feet[1]), midpose(*goals))
    if np.hypot(e[0], e[1]) < STOP_POSITION and abs(e[2]) < STOP_YAW:
        return np.zeros(3)
    return limit_command(np.clip(e / FULL_COMMAND_ERROR, -1.0, 1.0), COMMAND_LIMIT)


def naive_toward(feet: NDArray[np.float64], point: ArrayLike) -> NDArray[np.float64]:
    """Command proportional to the stance's distance to ``point`` (x, y), turning to face it: how
    the naive controller walks to a corner of a path around obstacles (``route``)."""
    stance = midpose(feet[0], feet[1])
    p = np.asarray(point, dtype=np.float64)
    ex, ey, _ = relative(stance, (float(p[0]), float(p[1]), 0.0))
    e = np.array([ex, ey, math.atan2(ey, ex)])
    return limit_command(np.clip(e / FULL_COMMAND_ERROR, -1.0, 1.0), COMMAND_LIMIT)


def naive_partner(
    target: NDArray[np.float64], target_leg: int, feet: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Where the naive controller wants the other foot: beside the target at the current width."""
    width = float(np.hypot(*(feet[0, :2] - feet[1, :2])))
    side = -1.0 if target_leg == 0 else 1.0  # the right foot stands to the left foot's right
    x, y, _ = compose(target, (0.0, side * width, 0.0))
    return np.array([x, y, target[2]])  # the target's heading as it is, not wrapped again
