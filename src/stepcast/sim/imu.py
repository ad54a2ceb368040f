"""The simulated IMU of a robot whose gait closes the loop on its trunk's attitude.

It reads the trunk's true roll, pitch and angular rates every gait tick and reports them as a real
KidSize IMU and its attitude filter do (``SimulationConfig``'s ``imu_*`` fields): late by the
latency of the bus and the filter, with a bias (the board's mounting and the filter's drift, drawn
once per robot start) and with white noise on every reading.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

#: Readings drawn at once from the generator: a block of noise per this many ticks.
_BLOCK = 1024


def trunk_roll_pitch(R: NDArray[np.float64]) -> tuple[float, float]:
    """Roll and pitch [rad] of a body-to-world rotation ``R`` (9,), row-major: its Z-Y-X Euler
    angles, which do not depend on the heading."""
    r6, r7, r8 = R.item(6), R.item(7), R.item(8)
    return math.atan2(r7, r8), math.asin(max(-1.0, min(1.0, -r6)))


class Imu:
    """One robot's IMU.

    Args:
        latency_ticks: gait ticks between the trunk's motion and its reading.
        noise: standard deviation of the attitude's noise [rad].
        rate_noise: standard deviation of the rates' noise [rad/s].
        bias: standard deviation of the attitude's bias, drawn per axis at each ``reset`` [rad].
        rng: the generator of bias and noise.
    """

    def __init__(
        self,
        latency_ticks: int,
        noise: float,
        rate_noise: float,
        bias: float,
        rng: np.random.Generator,
    ) -> None:
        self.latency = latency_ticks
        self.scale = np.array([noise, noise, rate_noise, rate_noise])
        self.bias_sd = bias
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        """A new start: a new bias, and nothing measured yet."""
        b_roll, b_pitch = (self.rng.normal(0.0, 1.0, 2) * self.bias_sd).tolist()
        self.bias = (b_roll, b_pitch)
        self.past: deque[tuple[float, float, float, float]] = deque(maxlen=self.latency + 1)
        self._noise: list[list[float]] = []
        self._next = 0

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the noise from now on from ``rng`` (the bias stays: it is the same board)."""
        self.rng = rng
        self._noise = []
        self._next = 0

    def read(
        self, R: NDArray[np.float64], omega: NDArray[np.float64]
    ) -> tuple[float, float, float, float]:
        """Take the trunk's state now and return the reading it gives: roll, pitch [rad], roll
        rate, pitch rate [rad/s].

        Args:
            R: the trunk's body-to-world rotation (9,), row-major.
            omega: the trunk's angular velocity in its own frame (3,) [rad/s].
        """
        roll, pitch = trunk_roll_pitch(R)
        wx, wy = omega.item(0), omega.item(1)
        self.past.append((roll, pitch, wx, wy))
        roll, pitch, wx, wy = self.past[0]  # the oldest kept: latency ticks ago
        if self._next == len(self._noise):
            self._noise = (self.rng.normal(0.0, 1.0, (_BLOCK, 4)) * self.scale).tolist()
            self._next = 0
        n0, n1, n2, n3 = self._noise[self._next]
        self._next += 1
        b_roll, b_pitch = self.bias
        return roll + b_roll + n0, pitch + b_pitch + n1, wx + n2, wy + n3
