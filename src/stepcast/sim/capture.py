"""Virtual motion capture: noisy, occluded marker trajectories written as a real C3D file (DESIGN 5.1).

The simulator samples the true marker sites; this module adds what a real capture system adds
(Gaussian noise, short occlusions, rare long ones); ``mocap.c3d.write_c3d`` writes the file. Clock:
frame j (0-based) is sampled at t = (j + 1) / rate, so the file's 1-based frame number f is at
t = (f - 1) / rate, the convention of Vicon files; the first frame number is 2.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError

#: Noise values skipped per draw when a stream skips ahead (bounds its memory).
SKIP_VALUES = 100_000


@dataclass(frozen=True)
class CaptureConfig:
    """What the virtual capture system does to the true marker positions."""

    noise: float = 0.0005  # standard deviation of each coordinate [m]
    occlusion_rate: float = 0.1  # short occlusions per marker per second [1/s]
    occlusion_min: float = 0.02  # shortest short occlusion [s]
    occlusion_max: float = 0.08  # longest short occlusion [s]
    long_gap_rate: float = 0.0  # long occlusions per marker per second, off by default [1/s]
    long_gap_min: float = 0.3  # [s]
    long_gap_max: float = 1.0  # [s]

    def __post_init__(self) -> None:
        for name in ("noise", "occlusion_rate", "long_gap_rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidConfigError(f"capture {name}={value!r} must be a non-negative number")
        if self.noise > 0.01:
            raise InvalidConfigError(
                f"capture noise={self.noise} m is above 1 cm; is it in metres?"
            )
        for low, high in (("occlusion_min", "occlusion_max"), ("long_gap_min", "long_gap_max")):
            if not 0 < getattr(self, low) <= getattr(self, high):
                raise InvalidConfigError(f"capture needs 0 < {low} <= {high}")


class CaptureStream:
    """The virtual capture of a session that arrives in pieces of consecutive frames.

    The draws are those of ``capture_markers`` on the whole array, in the same order (all the
    noise, then the occlusions): the occlusions are drawn up front from ``rng`` after skipping the
    noise's draws, and a copy of ``rng`` draws the noise as the frames arrive. Drawing normals in
    pieces gives the same numbers as one draw (numpy fills arrays from one stream in order).
    """

    def __init__(
        self,
        n_frames: int,
        n_markers: int,
        rate: float,
        rng: np.random.Generator,
        config: CaptureConfig,
    ) -> None:
        self.config = config
        self.n_frames, self.n_markers = n_frames, n_markers
        self.noise_rng = copy.deepcopy(rng)
        self.frame = 0
        if config.noise > 0:  # skip the noise's draws, in bounded pieces
            step = max(1, SKIP_VALUES // (3 * n_markers))
            for lo in range(0, n_frames, step):
                rng.normal(0.0, config.noise, (min(step, n_frames - lo), n_markers, 3))
        starts, ends, which = [], [], []
        duration = n_frames / rate
        for rate_per_s, low, high in (
            (config.occlusion_rate, config.occlusion_min, config.occlusion_max),
            (config.long_gap_rate, config.long_gap_min, config.long_gap_max),
        ):
            counts = rng.poisson(rate_per_s * duration, n_markers)
            for marker, count in enumerate(counts):
                first = rng.integers(0, n_frames, count)
                lengths = np.maximum(1, np.round(rng.uniform(low, high, count) * rate)).astype(int)
                starts.append(first)
                ends.append(first + lengths)
                which.append(np.full(count, marker))
        # in the order capture_markers applies them (later ones may overlap earlier ones: all NaN)
        self.starts = np.concatenate(starts) if starts else np.zeros(0, int)
        self.ends = np.concatenate(ends) if ends else np.zeros(0, int)
        self.markers = np.concatenate(which) if which else np.zeros(0, int)

    def capture(self, markers: NDArray[np.float64]) -> NDArray[np.float64]:
        """The captured copy of the next frames: shape (n, n_markers, 3) [m], NaN when occluded."""
        n = len(markers)
        lo, hi = self.frame, self.frame + n
        if markers.shape[1:] != (self.n_markers, 3) or hi > self.n_frames:
            raise InvalidConfigError(
                f"frames of shape {markers.shape} after {lo} of {self.n_frames} frames"
            )
        out = (
            markers + self.noise_rng.normal(0.0, self.config.noise, markers.shape)
            if self.config.noise > 0
            else markers.copy()
        )
        hits = np.flatnonzero((self.starts < hi) & (self.ends > lo))
        for start, end, marker in zip(
            self.starts[hits], self.ends[hits], self.markers[hits], strict=True
        ):
            out[max(start, lo) - lo : min(end, hi) - lo, marker] = np.nan
        self.frame = hi
        return out


def capture_markers(
    markers: NDArray[np.float64], rate: float, rng: np.random.Generator, config: CaptureConfig
) -> NDArray[np.float64]:
    """Noisy, occluded copy of true marker trajectories.

    Args:
        markers: shape (n_frames, n_markers, 3), true positions [m].
        rate: frames per second [Hz].
        rng: the session's generator.
        config: noise and occlusions.

    Returns:
        Shape (n_frames, n_markers, 3) in [m]; occluded samples are NaN.
    """
    n_frames, n_markers, _ = markers.shape
    return CaptureStream(n_frames, n_markers, rate, rng, config).capture(markers)
