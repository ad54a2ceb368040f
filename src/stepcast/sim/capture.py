"""Virtual motion capture: noisy, occluded marker trajectories written as a real C3D file (DESIGN 5.1).

The simulator samples the true marker sites; this module adds what a real capture system adds
(Gaussian noise, short occlusions, rare long ones); ``mocap.c3d.write_c3d`` writes the file. Clock:
frame j (0-based) is sampled at t = (j + 1) / rate, so the file's 1-based frame number f is at
t = (f - 1) / rate, the convention of Vicon files; the first frame number is 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError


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
    out = (
        markers + rng.normal(0.0, config.noise, markers.shape)
        if config.noise > 0
        else markers.copy()
    )
    duration = n_frames / rate
    for rate_per_s, low, high in (
        (config.occlusion_rate, config.occlusion_min, config.occlusion_max),
        (config.long_gap_rate, config.long_gap_min, config.long_gap_max),
    ):
        counts = rng.poisson(rate_per_s * duration, n_markers)
        for marker, count in enumerate(counts):
            starts = rng.integers(0, n_frames, count)
            lengths = np.maximum(1, np.round(rng.uniform(low, high, count) * rate)).astype(int)
            for start, length in zip(starts, lengths, strict=True):
                out[start : start + length, marker] = np.nan
    return out
