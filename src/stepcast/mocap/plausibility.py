"""Marker samples and footsteps that cannot be physical, found before they can poison a fit.

A corrupt file (flipped bits, a broken export) or wrong units give marker positions far outside
any capture volume, or jumps no body part makes between two frames. Such samples become gaps
(which step detection already handles), and are counted; when most of a group's samples are
implausible, the recording is refused. A footstep longer than the legs can reach is no footstep.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Largest distance of any marker from the capture's origin [m]: larger halls do not exist.
CAPTURE_VOLUME = 50.0
#: Fastest a head, hip or foot marker moves [m/s] (a sprinter's foot: about 10).
MAX_SPEED = 10.0
#: Jitter allowance of a sample against its neighbours, above what the speed allows [m].
NOISE_FLOOR = 0.01
#: Neighbours on each side a sample is compared with (their median).
HALF_WINDOW = 2
#: A group with more than this share of its visible samples implausible is refused.
REFUSE_SHARE = 0.5


def implausible_samples(points: NDArray[np.float64], rate: float) -> NDArray[np.bool_]:
    """Which samples cannot be physical, shape (n_frames, n_markers).

    A sample is implausible when a coordinate is infinite or beyond ``CAPTURE_VOLUME``, or when it
    lies farther from the median of its ``HALF_WINDOW`` neighbours on each side than a marker moving
    at ``MAX_SPEED`` could get (plus ``NOISE_FLOOR``). Missing samples (NaN) are not implausible.

    Args:
        points: shape (n_frames, n_markers, 3) [m], NaN where missing.
        rate: frames per second [Hz].
    """
    points = np.asarray(points, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        far = (np.abs(points) > CAPTURE_VOLUME).any(axis=2) | np.isinf(points).any(axis=2)
    clean = np.where(far[..., None], np.nan, points)
    n = len(clean)
    if n < 2 * HALF_WINDOW + 1:
        return far
    pad = np.full((HALF_WINDOW, *clean.shape[1:]), np.nan)
    padded = np.concatenate([pad, clean, pad])
    offsets = [k for k in range(-HALF_WINDOW, HALF_WINDOW + 1) if k]
    neighbours = np.stack([padded[HALF_WINDOW + k : HALF_WINDOW + k + n] for k in offsets])
    with np.errstate(invalid="ignore"), _quiet_all_nan():
        median = np.nanmedian(neighbours, axis=0)  # (n, m, 3); NaN where no neighbour is seen
    allowed = MAX_SPEED * HALF_WINDOW / rate + NOISE_FLOOR
    with np.errstate(invalid="ignore"):
        jump = np.linalg.norm(clean - median, axis=2) > allowed
    return far | jump


class _quiet_all_nan:
    """nanmedian warns on windows with no sample; such windows say nothing and are fine here."""

    def __enter__(self) -> None:
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc: object) -> None:
        self._catch.__exit__(*exc)


def leg_reach(height: NDArray[np.float64]) -> float | None:
    """How far apart the feet can be [m]: twice the median of the hip group's ``height`` above
    the feet's mean [m], one per frame (NaN where unseen); None where that median is not
    positive (no reach to check)."""
    height = height[np.isfinite(height)]
    if not len(height):
        return None
    median = float(np.median(height))
    return 2.0 * median if median > 0 else None
