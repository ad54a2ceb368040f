"""The offset between a robot's clock and the motion capture's, from the data themselves (issue 15).

offset = robot time - capture time. A foot lands at the gait's support exchange (the simulator's
true touch-downs fall on it, median 0 ticks), so each detected step, shifted by the true offset,
lies on an exchange of its own leg. Timing alone cannot tell offsets a stride apart (the gait
keeps its rhythm); the footsteps can: at the true offset the command the log holds at each step
explains the measured footstep best (R^2 of a line per axis, steps mirrored to a left step).

``estimate_offset``: candidates are the offsets that put many steps on exchanges of their leg;
the one whose commands explain the footsteps best wins, and must beat the next by ``MARGIN``;
it is refined to the median of its steps' distances to their exchanges, and its residual is the
median absolute distance left, in capture frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import RecordingError
from stepcast.gait.control import COMMAND_FIELDS

MIN_STEPS = 30  # steps that must fall inside the log at an offset for it to count
#: R^2 by which the best offset must beat the next one a stride or more away, and the least R^2
#: it must reach. Measured on simulated sessions: at the true offset R^2 0.67-0.76, 0.047-0.058
#: above the runner-up; against another walk's log at most 0.32, 0.010-0.028 above.
MARGIN = 0.035
MIN_R2 = 0.45
MAX_RESIDUAL_FRAMES = 3.0  # steps this far from their exchanges (median) are not this walk's
VOTERS = 60  # steps whose distances to every exchange of their leg vote for candidates


@dataclass(frozen=True)
class ClockOffset:
    offset: float  # [s], robot minus capture
    residual_frames: float  # median |step - exchange| after alignment, in capture frames
    steps: int  # steps inside the log at that offset
    r2: float  # how well the log's commands explain the footsteps there
    runner_up: float  # the best R^2 of any other candidate a stride or more away

    def describe(self) -> str:
        return (
            f"clock offset {self.offset:+.3f} s (robot minus capture; {self.steps} steps, "
            f"residual {self.residual_frames:.1f} frames, R^2 {self.r2:.3f} against "
            f"{self.runner_up:.3f} a stride away)"
        )


def exchange_rows(log: pd.DataFrame) -> NDArray[np.int64]:
    """Rows of a gait log at which the support leg changes: the other leg has just landed."""
    support = log["support"].astype(str).to_numpy()
    return np.flatnonzero(support[1:] != support[:-1]) + 1


def exchanges(log: pd.DataFrame) -> tuple[NDArray[np.float64], NDArray[np.str_]]:
    """Times (robot clock) of the gait's support exchanges and the leg that lands at each."""
    at = exchange_rows(log)
    return log["time"].to_numpy(dtype=np.float64)[at], log["support"].astype(str).to_numpy()[at]


def _r2(steps: pd.DataFrame, log: pd.DataFrame, offset: float) -> tuple[float, int]:
    """How well the log's command at each step (shifted by ``offset``) explains its footstep."""
    t_log = log["time"].to_numpy(dtype=np.float64)
    t = steps["time"].to_numpy(dtype=np.float64) + offset
    inside = (t >= t_log[0]) & (t <= t_log[-1])
    if inside.sum() < MIN_STEPS:
        return -np.inf, int(inside.sum())
    row = np.clip(np.searchsorted(t_log, t[inside]), 0, len(t_log) - 1)
    g = log[list(COMMAND_FIELDS)].to_numpy(dtype=np.float64)[row]
    q = steps[["q_sagittal", "q_lateral", "q_yaw"]].to_numpy(dtype=np.float64)[inside]
    sign = np.where(steps["leg"].to_numpy()[inside] == "right", -1.0, 1.0)[:, None]
    g[:, 1:] *= sign  # mirrored to a left step
    q = q.copy()
    q[:, 1:] *= sign
    total = 0.0
    for axis in range(3):
        X = np.column_stack([g[:, axis], np.ones(len(g))])
        y = q[:, axis]
        if np.ptp(g[:, axis]) < 1e-9 or np.var(y) == 0:
            continue  # a command that does not vary explains nothing
        residual = y - X @ np.linalg.lstsq(X, y, rcond=None)[0]
        total += 1.0 - residual.var() / y.var()
    return total / 3.0, int(inside.sum())


def estimate_offset(steps: pd.DataFrame, log: pd.DataFrame, capture_rate: float) -> ClockOffset:
    """The robot-minus-capture clock offset of ``log`` (gait-log table, robot clock) against the
    detected ``steps`` (capture clock, with footsteps ``q_*``).

    Raises:
        RecordingError: too few steps, no exchange in the log, or data that do not determine the
            offset (one line, with what was found).

    Long on purpose: the coarse search, its refinement and the checks that refuse an ambiguous
    alignment read best as one procedure.
    """
    frame = 1.0 / capture_rate
    steps = steps[np.isfinite(steps[["q_sagittal", "q_lateral", "q_yaw"]]).all(axis=1)]
    if len(steps) < MIN_STEPS:
        raise RecordingError(
            f"{len(steps)} detected steps are too few to align the clocks; need {MIN_STEPS}, or "
            "give --clock-offset"
        )
    e_time, e_leg = exchanges(log)
    if len(e_time) < MIN_STEPS:
        raise RecordingError(
            f"the gait log has {len(e_time)} support exchanges; aligning the clocks needs "
            f"{MIN_STEPS} (a log of walking), or give --clock-offset"
        )
    t, leg = steps["time"].to_numpy(dtype=np.float64), steps["leg"].to_numpy()
    # votes: offsets that put a voter on an exchange of its own leg, in bins of one frame
    voters = np.linspace(0, len(t) - 1, min(VOTERS, len(t))).astype(int)
    votes = np.concatenate([e_time[e_leg == leg[i]] - t[i] for i in voters])
    bins = np.round(votes / frame).astype(np.int64)
    values, counts = np.unique(bins, return_counts=True)
    count = dict(zip(values.tolist(), counts.tolist(), strict=True))
    # a candidate's support: its votes and those one frame either side
    support = np.array([count.get(v - 1, 0) + count[v] + count.get(v + 1, 0) for v in count])
    candidates = values[support >= 0.5 * support.max()] * frame
    scored = sorted(
        ((*_r2(steps, log, float(c)), float(c)) for c in candidates), key=lambda x: -x[0]
    )
    best_r2, inside, coarse = scored[0]
    if not np.isfinite(best_r2):
        raise RecordingError(
            f"the gait log ({log['time'].iloc[0]:.2f}-{log['time'].iloc[-1]:.2f} s, robot clock) "
            f"and the capture's steps ({t.min():.2f}-{t.max():.2f} s) do not overlap at any "
            "offset that lines steps up with the gait's exchanges: not the same walk?"
        )
    stride = 2.0 * float(np.median(np.diff(e_time)))
    others = [r for r, _, c in scored if abs(c - coarse) >= 0.5 * stride and np.isfinite(r)]
    runner_up = max(others) if others else -np.inf
    # refine: each step's distance to its leg's nearest exchange at the coarse offset
    distances = []
    for side in np.unique(leg):
        mine = e_time[e_leg == side]
        if not len(mine):
            continue
        shifted = t[leg == side] + coarse
        j = np.clip(np.searchsorted(mine, shifted), 1, len(mine) - 1)
        nearest = np.where(
            np.abs(mine[j] - shifted) < np.abs(mine[j - 1] - shifted), mine[j], mine[j - 1]
        )
        inside_log = (shifted >= e_time[0]) & (shifted <= e_time[-1])
        distances.append((nearest - shifted)[inside_log])
    d = np.concatenate(distances)
    offset = coarse + float(np.median(d))
    residual = float(np.median(np.abs(d - np.median(d)))) / frame
    found = ClockOffset(offset, residual, inside, best_r2, runner_up)
    if residual > MAX_RESIDUAL_FRAMES:
        raise RecordingError(
            f"no clock offset puts the capture's steps on the gait's exchanges: at the best, "
            f"{found.offset:+.3f} s, they are {residual:.1f} frames away (median; valid: at most "
            f"{MAX_RESIDUAL_FRAMES:g}); give --clock-offset if it is known"
        )
    if best_r2 < MIN_R2:
        raise RecordingError(
            f"the gait log's commands explain the capture's footsteps poorly at every offset "
            f"(R^2 at most {best_r2:.2f}, at {found.offset:+.3f} s; valid: {MIN_R2:g} or more): "
            "a command that hardly varies, or not this walk's log? Give --clock-offset if it is"
        )
    if best_r2 - runner_up < MARGIN:
        raise RecordingError(
            f"the data do not determine the clock offset: {found.offset:+.3f} s explains the "
            f"footsteps with R^2 {best_r2:.3f}, an offset a stride away with {runner_up:.3f} "
            "(the commands hardly vary?); give --clock-offset, from a shared event"
        )
    return found


__all__ = ["ClockOffset", "estimate_offset", "exchange_rows", "exchanges"]
