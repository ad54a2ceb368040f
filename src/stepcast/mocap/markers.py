"""Marker processing: gaps, centroids and group orientation (DESIGN 5.2 steps 2-3). Array code only."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stepcast.geometry import wrap_angle
from stepcast.mocap.groups import GroupIndex


def fill_gaps(points: NDArray[np.float64], max_gap: int) -> NDArray[np.float64]:
    """Linearly interpolate gaps of at most ``max_gap`` frames; longer gaps stay NaN.

    Args:
        points: shape (n_frames, n_markers, 3) [m], NaN where a marker is missing.
        max_gap: longest gap to bridge [frames]. Gaps touching the start or end are never filled:
            there is nothing to interpolate from.

    Returns:
        A filled copy, same shape.
    """
    out = np.array(points, dtype=np.float64, copy=True)
    n = out.shape[0]
    frames = np.arange(n)
    missing = np.isnan(out).any(axis=2)  # (n, m)
    for marker in np.flatnonzero(missing.any(axis=0)):
        gap = missing[:, marker]
        edges = np.diff(np.concatenate(([0], gap.view(np.int8), [0])))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        short = (ends - starts <= max_gap) & (starts > 0) & (ends < n)
        if not short.any():
            continue
        seen = ~gap
        fill = np.zeros(n, dtype=bool)
        for start, end in zip(starts[short], ends[short], strict=True):
            fill[start:end] = True
        for axis in range(3):
            out[fill, marker, axis] = np.interp(frames[fill], frames[seen], out[seen, marker, axis])
    return out


def centroid(points: NDArray[np.float64], group: GroupIndex) -> NDArray[np.float64]:
    """Centroid of a group, shape (n_frames, 3) [m]; NaN wherever any of its markers is missing."""
    return points[:, group.markers].mean(axis=1)


def group_yaw(points: NDArray[np.float64], group: GroupIndex) -> NDArray[np.float64]:
    """Yaw of a group's body [rad], shape (n_frames,): its forward axis projected on the floor,
    less the axis' yaw in the body frame. NaN where a marker of the axis is missing."""
    axis = points[:, group.forward_to].mean(axis=1) - points[:, group.forward_from].mean(axis=1)
    return wrap_angle(np.arctan2(axis[:, 1], axis[:, 0]) - group.yaw_offset)


def circular_mean(angles: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    """Mean of angles [rad] along ``axis``, ignoring NaN."""
    return np.arctan2(np.nanmean(np.sin(angles), axis=axis), np.nanmean(np.cos(angles), axis=axis))
