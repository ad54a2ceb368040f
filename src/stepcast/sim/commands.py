"""Random gait commands that explore the whole command space for a walking session (DESIGN 4).

A schedule is a sequence of segments, each holding one target command for a few seconds. Segment
kinds cover what a user's robot does on a field: standing, pure sagittal / lateral / turn walking,
diagonals (two components), free commands (all three), and reversals (the previous command negated).
The gait's rate limiter turns the steps between segments into ramps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError

SEGMENT_KINDS: tuple[str, ...] = (
    "stand",
    "sagittal",
    "lateral",
    "turn",
    "diagonal",
    "free",
    "reversal",
)


@dataclass(frozen=True)
class CommandSchedule:
    """How random commands are drawn."""

    hold_min: float = 2.0  # shortest segment [s]
    hold_max: float = 6.0  # longest segment [s]
    #: Relative frequency of each kind in ``SEGMENT_KINDS`` order.
    weights: tuple[float, ...] = (0.1, 0.2, 0.15, 0.15, 0.15, 0.15, 0.1)

    def __post_init__(self) -> None:
        if not 0 < self.hold_min <= self.hold_max:
            raise InvalidConfigError(
                f"command hold times must satisfy 0 < hold_min <= hold_max; got "
                f"{self.hold_min}, {self.hold_max}"
            )
        if (
            len(self.weights) != len(SEGMENT_KINDS)
            or min(self.weights) < 0
            or sum(self.weights) <= 0
        ):
            raise InvalidConfigError(
                f"command weights need {len(SEGMENT_KINDS)} non-negative values "
                f"({', '.join(SEGMENT_KINDS)}) with a positive sum"
            )


def random_commands(
    duration: float, dt: float, rng: np.random.Generator, schedule: CommandSchedule | None = None
) -> tuple[NDArray[np.float64], list[tuple[float, str]]]:
    """Draw a random target command for every gait tick.

    Args:
        duration: session length [s].
        dt: gait tick [s].
        rng: the session's random generator.
        schedule: segment lengths and kind frequencies.

    Returns:
        ``(commands, segments)``: commands shape (n_ticks, 3) in [-1, 1]; segments lists
        ``(start time [s], kind)``.
    """
    schedule = schedule or CommandSchedule()
    n = round(duration / dt)
    commands = np.zeros((n, 3))
    segments: list[tuple[float, str]] = []
    p = np.asarray(schedule.weights, dtype=np.float64)
    p /= p.sum()
    previous = np.zeros(3)
    k = 0
    while k < n:
        kind = SEGMENT_KINDS[rng.choice(len(SEGMENT_KINDS), p=p)]
        g = _draw(kind, previous, rng)
        length = max(1, round(rng.uniform(schedule.hold_min, schedule.hold_max) / dt))
        commands[k : k + length] = g
        segments.append((k * dt, kind))
        previous = g
        k += length
    return commands, segments


def _draw(
    kind: str, previous: NDArray[np.float64], rng: np.random.Generator
) -> NDArray[np.float64]:
    g = np.zeros(3)
    if kind == "stand":
        return g
    if kind in ("sagittal", "lateral", "turn"):
        g[("sagittal", "lateral", "turn").index(kind)] = _magnitude(rng)
    elif kind == "diagonal":
        pair = rng.choice(3, size=2, replace=False)
        g[pair] = [_magnitude(rng), _magnitude(rng)]
    elif kind == "free":
        g[:] = rng.uniform(-1.0, 1.0, 3)
    elif kind == "reversal":
        g = -previous if previous.any() else _draw("sagittal", previous, rng)
    return g


def _magnitude(rng: np.random.Generator) -> float:
    """A signed magnitude that reaches the full range often: |g| = 1 about a quarter of the time."""
    return float(np.sign(rng.uniform(-1, 1)) * min(1.0, rng.uniform(0.2, 1.3)))
