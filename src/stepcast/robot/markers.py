"""The motion-capture marker layout of stepcast's robots: groups on the head, hip and feet (DESIGN 5.1)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.cpg import LEGS
from stepcast.robot.dimensions import NOMINAL, RobotDimensions
from stepcast.robot.skeleton import Skeleton

#: Marker groups: label prefix and marker positions in the named body's frame [m]. Each group is
#: rigid, non-collinear and asymmetric, so that its orientation is observable from its markers.
#: ``{side}`` is ``l`` or ``r``; the right foot's layout is the left's mirrored in y.
MARKER_GROUPS: dict[str, tuple[str, str, tuple[tuple[float, float, float], ...]]] = {
    # group: (label prefix, body, positions)
    "head": (
        "HEAD",
        "head",
        ((0.035, 0.03, 0.03), (0.035, -0.03, 0.03), (-0.04, 0.025, 0.025), (-0.03, -0.02, 0.045)),
    ),
    "hip": ("HIP", "trunk", ((-0.05, 0.045, 0.03), (-0.05, -0.045, 0.03), (0.05, 0.03, 0.03))),
    "left_foot": (
        "LFOOT",
        "left_foot",
        ((-0.045, 0.025, 0.0), (0.065, 0.0, 0.0), (0.0, 0.04, 0.0)),
    ),
    "right_foot": (
        "RFOOT",
        "right_foot",
        ((-0.045, -0.025, 0.0), (0.065, 0.0, 0.0), (0.0, -0.04, 0.0)),
    ),
}


#: The foot groups, in ``cpg.LEGS`` order.
FOOT_GROUPS = tuple(f"{leg}_foot" for leg in LEGS)


def marker_labels() -> list[str]:
    """All marker labels in a fixed order: HEAD1-4, HIP1-3, LFOOT1-3, RFOOT1-3."""
    return [
        f"{prefix}{i + 1}"
        for prefix, _, positions in MARKER_GROUPS.values()
        for i in range(len(positions))
    ]


def marker_positions(group: str, dims: RobotDimensions | Skeleton = NOMINAL) -> NDArray[np.float64]:
    """Positions (n, 3) [m] of a group's markers in its body's frame.

    On an imported robot (a ``Skeleton``) the feet's markers sit where they sit on stepcast's
    robots relative to the sole centre, and the head's relative to the head's centre.
    """
    if not isinstance(dims, Skeleton):
        return np.asarray(MARKER_GROUPS[group][2], dtype=np.float64)
    soles = (dims.sole_offset(0), dims.sole_offset(1))
    return placed_marker_positions(group, soles, dims.head_center)


def placed_marker_positions(
    group: str, soles: Sequence[ArrayLike], head_center: ArrayLike
) -> NDArray[np.float64]:
    """``marker_positions`` on a robot whose soles (per leg, in the foot bodies' frames) and head
    centre (in the head body's frame) are these [m]."""
    positions = np.asarray(MARKER_GROUPS[group][2], dtype=np.float64)
    if group in FOOT_GROUPS:
        leg = FOOT_GROUPS.index(group)
        return positions + np.asarray(soles[leg]) - np.asarray(NOMINAL.sole_offset(leg))
    if group == "head":
        return positions + np.asarray(head_center)
    return positions


def foot_centroid_offset(
    leg: int, dims: RobotDimensions | Skeleton = NOMINAL
) -> NDArray[np.float64]:
    """Foot marker group's centroid relative to the sole centre, in the foot's frame [m]."""
    markers = marker_positions(FOOT_GROUPS[leg], dims).mean(axis=0)
    return markers - np.asarray(dims.sole_offset(leg))
