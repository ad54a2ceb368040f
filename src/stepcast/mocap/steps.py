"""Steps and footsteps from marker trajectories (DESIGN 5.2 steps 4-5, paper eq. 9).

The same code serves stepcast's simulated recordings and real ones. A step happens where the two
feet have about the same height and velocity:

    score = |h_left - h_right| + tau * |v_left - v_right|   [m]

with h the height of each foot group's centroid [m], v its velocity [m/s] (Savitzky-Golay
derivative of consecutive frames), and tau [s] the weight of velocity against height. The paper's
form is tau = 1 s with a threshold of 0.01 of unstated units; on KidSize robots, whose gait has
almost no double support, velocities near touch-down stay around 0.25 m/s, so stepcast's default
weighs them with tau = 0.01 s (see ``docs/motion-capture.md``). Each interval with score below
``threshold`` is one step, at the interval's lowest score; the stepping foot is the one that was
higher during the ``lookback`` before it. (The lowest score within ``settle`` of the interval's
start, to be exact: a robot that then stands still scores about zero for as long as it stands.) Frames with a marker missing after short-gap filling are
invalid: an interval that touches them, or whose lookback does, is no step.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError, RecordingError
from stepcast.gait.control import COMMAND_FIELDS, GaitConfig, leg_poses
from stepcast.gait.cpg import LEFT, LEGS
from stepcast.gait.feedback import CORRECTIONS
from stepcast.geometry import relative_pose, rotate, wrap_angle
from stepcast.mocap.c3d import C3dFile, Recording, open_c3d
from stepcast.mocap.clock import estimate_offset, exchange_rows
from stepcast.mocap.groups import GroupIndex, GroupMap
from stepcast.mocap.markers import centroid, circular_mean, fill_gaps, group_yaw
from stepcast.mocap.plausibility import (
    CAPTURE_VOLUME,
    HALF_WINDOW,
    MAX_SPEED,
    REFUSE_SHARE,
    implausible_samples,
    leg_reach,
)
from stepcast.mocap.robot_log import GaitMap, read_gait_log
from stepcast.step_transform import step_transform


@dataclass(frozen=True)
class StepDetector:
    """Settings of step detection (paper eq. 9) and footstep extraction, in stated units."""

    threshold: float = 0.01  # on the score [m]
    velocity_weight: float = 0.01  # tau [s]
    smoothing: float = 0.05  # Savitzky-Golay window for positions and velocities [s]
    max_gap: float = 0.1  # occlusions up to this long are interpolated [s]
    lookback: float = 0.15  # the stepping foot is the higher one over this time [s]
    footstep_window: float = 0.03  # foot and trunk poses are averaged over this time [s]
    settle: float = 0.05  # the step is the lowest score this early in its interval [s]

    def __post_init__(self) -> None:
        for name in ("threshold", "velocity_weight", "smoothing", "lookback", "settle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidConfigError(f"step detector {name}={value!r} must be positive")
        for name in ("max_gap", "footstep_window"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidConfigError(f"step detector {name}={value!r} must not be negative")

    def window_frames(self, rate: float) -> int:
        """Odd Savitzky-Golay window of at least 5 frames."""
        n = max(5, round(self.smoothing * rate))
        return n if n % 2 else n + 1


@dataclass(frozen=True)
class Trajectories:
    """Per-frame signals of a recording after gap filling and smoothing, all shape (n_frames, ...)."""

    time: NDArray[np.float64]  # [s]
    feet: NDArray[np.float64]  # (n, 2, 3) foot group centroids, cpg.LEGS order [m]
    feet_velocity: NDArray[np.float64]  # (n, 2, 3) [m/s]
    feet_yaw: NDArray[np.float64]  # (n, 2) [rad]
    trunk: NDArray[np.float64]  # (n, 3) hip group centroid [m]
    trunk_yaw: NDArray[np.float64]  # (n,) [rad]
    score: NDArray[np.float64]  # (n,) eq. 9 [m], NaN where invalid
    #: per frame and group (the groups' order): markers seen, and samples dropped as physically
    #: impossible (``plausibility``); and per frame the dropped samples of all grouped markers
    visible: NDArray[np.int64]  # (n, n_groups)
    implausible: NDArray[np.int64]  # (n, n_groups)
    implausible_samples: NDArray[np.int64]  # (n,)


def trajectories(
    recording: Recording, groups: dict[str, GroupIndex], detector: StepDetector
) -> Trajectories:
    """Fill short gaps, smooth, and derive the signals step detection needs.

    Each frame depends on its neighbours up to ``edge_frames`` away only, so that a recording
    read in pieces (``scan``) gives the same bits as one read whole.
    """
    # here, not at the top: scipy.signal takes 2 s to import, and a process that imports this
    # module to simulate a session (``sim.session``) never filters
    from scipy.signal import savgol_filter

    rate = recording.rate
    window = detector.window_frames(rate)
    # Work on the grouped markers only: real files carry many other points.
    used = np.unique(np.concatenate([g.markers for g in groups.values()]))
    groups = {name: _reindex(g, used) for name, g in groups.items()}
    points = recording.points[:, used]
    implausible = implausible_samples(points, rate)
    visible = np.stack(
        [np.isfinite(points[:, g.markers]).all(axis=2).sum(axis=1) for g in groups.values()], axis=1
    )
    dropped = np.stack([implausible[:, g.markers].sum(axis=1) for g in groups.values()], axis=1)
    points = np.where(implausible[..., None], np.nan, points)
    filled = fill_gaps(points, round(detector.max_gap * rate))
    # mode="nearest" is a plain convolution: a missing sample spoils only its own window.
    smooth = savgol_filter(filled, window, 2, axis=0, mode="nearest")
    velocity = savgol_filter(filled, window, 2, deriv=1, delta=1.0 / rate, axis=0, mode="nearest")
    feet_groups = [groups["left_foot"], groups["right_foot"]]
    feet = np.stack([centroid(smooth, g) for g in feet_groups], axis=1)
    feet_velocity = np.stack([centroid(velocity, g) for g in feet_groups], axis=1)
    feet_yaw = np.stack([group_yaw(smooth, g) for g in feet_groups], axis=1)
    trunk = centroid(smooth, groups["hip"])
    trunk_yaw = group_yaw(smooth, groups["hip"])
    score = np.abs(feet[:, 0, 2] - feet[:, 1, 2]) + detector.velocity_weight * np.linalg.norm(
        feet_velocity[:, 0] - feet_velocity[:, 1], axis=1
    )
    score[np.isnan(trunk_yaw)] = np.nan  # no footstep without the trunk's heading
    return Trajectories(
        recording.time,
        feet,
        feet_velocity,
        feet_yaw,
        trunk,
        trunk_yaw,
        score,
        visible,
        dropped,
        implausible.sum(axis=1),
    )


def _frames(seconds: float, rate: float) -> int:
    """A span of the detector's [s] in whole frames, at least one."""
    return max(1, round(seconds * rate))


def edge_frames(detector: StepDetector, rate: float) -> int:
    """How far a frame's signals reach in ``trajectories`` [frames]: the plausibility check's
    neighbours, a bridged gap and its two ends, half the smoothing window."""
    return HALF_WINDOW + round(detector.max_gap * rate) + 2 + detector.window_frames(rate) // 2


def _reindex(group: GroupIndex, used: NDArray[np.int64]) -> GroupIndex:
    position = {int(c): i for i, c in enumerate(used)}

    def remap(columns: NDArray[np.int64]) -> NDArray[np.int64]:
        return np.array([position[int(c)] for c in columns], dtype=np.int64)

    return GroupIndex(
        group.name,
        remap(group.markers),
        remap(group.forward_from),
        remap(group.forward_to),
        group.yaw_offset,
    )


def low_intervals(
    score: NDArray[np.float64], rate: float, detector: StepDetector
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
    """Every interval with the score below the threshold (paper eq. 9): ``(starts, ends, clean)``,
    ends exclusive; ``clean`` where neither the interval nor the ``lookback`` before it touches an
    invalid frame, and the recording does not start within the lookback."""
    valid = np.isfinite(score)
    low = valid & (score < detector.threshold)
    edges = np.diff(np.concatenate(([0], low.view(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    lookback = _frames(detector.lookback, rate)
    # invalid frames before each frame: cumulative count tests a window in O(1)
    invalid_before = np.concatenate(([0], np.cumsum(~valid)))
    first = np.maximum(0, starts - lookback)
    touches = invalid_before[np.minimum(ends + 1, len(score))] - invalid_before[first] > 0
    return starts, ends, (starts - first >= lookback) & ~touches


def step_frames(
    traj: Trajectories,
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    previous_ends: NDArray[np.int64],
    rate: float,
    detector: StepDetector,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The frame and the stepping leg (``cpg.LEFT`` / ``cpg.RIGHT``) of the step of each of the
    intervals ``starts``, ``ends`` (``low_intervals``), each with the end of the interval before
    it (0 for the first): the stepping foot is the one higher since then, within the lookback."""
    lookback, settle = _frames(detector.lookback, rate), _frames(detector.settle, rate)
    frames = np.empty(len(starts), dtype=np.int64)
    legs = np.empty(len(starts), dtype=np.int64)
    for i, (start, end, previous_end) in enumerate(zip(starts, ends, previous_ends, strict=True)):
        # the lowest score early in the interval: when the robot then stands still, the whole
        # rest of the interval scores about zero and says nothing about when the foot landed
        frames[i] = start + int(np.argmin(traj.score[start : min(end, start + settle)]))
        swing = slice(max(previous_end, start - lookback, 0), start)
        if swing.start == start:  # the recording starts here: no step (``low_intervals``)
            legs[i] = LEFT
            continue
        height = traj.feet[swing, :, 2].mean(axis=0)
        legs[i] = LEFT if height[LEFT] > height[1 - LEFT] else 1 - LEFT
    return frames, legs


#: Frames of a recording handled at once (``scan``): 100 s at 100 Hz.
CHUNK_FRAMES = 10_000


@dataclass(frozen=True)
class Scan:
    """The steps of a recording, found piece by piece (``scan``)."""

    steps: pd.DataFrame  # ``footsteps``' columns, and ``frame`` (the data index)
    score: NDArray[np.float64]  # (n_frames,) eq. 9 [m], NaN where invalid
    reach: float | None  # ``plausibility.leg_reach`` of the whole recording [m]
    implausible_samples: int


def scan(
    source: Recording | C3dFile,
    groups: dict[str, GroupIndex],
    detector: StepDetector,
    chunk: int | None = None,
) -> Scan:
    """Detect the steps of a recording and measure their footsteps, ``chunk`` frames at a time
    (default ``CHUNK_FRAMES``).

    Each piece is read with enough frames on both sides that its own frames get the bits the
    whole recording would give them (``edge_frames``), and the steps and footsteps that start
    in it. What needs the whole recording (which intervals are clean, the legs' reach, the share
    of implausible samples) is decided from per-frame numbers: 16 bytes a frame.

    Raises:
        RecordingError: too short, no frame with the hip and both feet, or a group mostly
            implausible.
    """
    rate, n, chunk = source.rate, source.n_frames, chunk or CHUNK_FRAMES
    window = detector.window_frames(rate)
    if n < window:
        raise RecordingError(
            f"{source.source}: {n} frames is too short; step detection needs at least {window}"
        )
    edge = edge_frames(detector, rate)
    reach_after = _frames(detector.settle, rate) + _frames(detector.footstep_window, rate)
    margin = edge + max(_frames(detector.lookback, rate), reach_after)
    score, height = np.empty(n), np.empty(n)
    visible = np.zeros(len(groups), dtype=np.int64)
    implausible = np.zeros(len(groups), dtype=np.int64)
    dropped, pieces = 0, []
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        lo, hi = max(0, a - margin), min(n, b + margin)
        traj = trajectories(source.frames(lo, hi), groups, detector)
        core = slice(a - lo, b - lo)
        score[a:b] = traj.score[core]
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # frames with neither foot seen
            height[a:b] = traj.trunk[core, 2] - np.nanmean(traj.feet[core, :, 2], axis=1)
        visible = visible + traj.visible[core].sum(axis=0)
        implausible = implausible + traj.implausible[core].sum(axis=0)
        dropped += int(traj.implausible_samples[core].sum())
        starts, ends, _ = low_intervals(traj.score, rate, detector)
        previous = np.concatenate(([0], ends[:-1]))
        mine = (starts >= core.start) & (starts < core.stop)
        frames, legs = step_frames(traj, starts[mine], ends[mine], previous[mine], rate, detector)
        piece = footsteps(traj, frames, legs, rate, detector)
        piece.insert(1, "frame", lo + frames)
        piece["start"] = lo + starts[mine]
        pieces.append(piece)
    for name, seen, bad in zip(groups, visible, implausible, strict=True):
        if seen and bad > REFUSE_SHARE * seen:
            raise RecordingError(
                f"{source.source}: most samples of the {name} group are implausible (beyond "
                f"{CAPTURE_VOLUME:g} m or jumping faster than {MAX_SPEED:g} m/s): the file is "
                "corrupt, or its units are not what POINT:UNITS says"
            )
    if not np.isfinite(score).any():
        raise RecordingError(
            f"{source.source}: no frame has the hip and both feet visible; nothing to detect"
        )
    starts, _, clean = low_intervals(score, rate, detector)
    # an empty piece's columns have no string dtype to keep
    steps = pd.concat([p for p in pieces if len(p)] or pieces[:1], ignore_index=True)
    steps = steps[np.isin(steps["start"].to_numpy(), starts[clean])]
    return Scan(
        steps.drop(columns="start").reset_index(drop=True), score, leg_reach(height), dropped
    )


def footsteps(
    traj: Trajectories,
    frames: NDArray[np.int64],
    legs: NDArray[np.int64],
    rate: float,
    detector: StepDetector,
) -> pd.DataFrame:
    """Footstep of every step: in the trunk frame (q) and in the support foot's frame (p).

    Poses are averaged over ``footstep_window`` from the step frame on (the feet are still then).
    """
    half = _frames(detector.footstep_window, rate)
    n = len(traj.time)
    window = np.clip(frames[:, None] + np.arange(half)[None, :], 0, n - 1)  # (k, w)
    feet = np.nanmean(traj.feet[window], axis=1)  # (k, 2, 3)
    feet_yaw = circular_mean(traj.feet_yaw[window], axis=1)  # (k, 2)
    trunk_yaw = circular_mean(traj.trunk_yaw[window], axis=1)  # (k,)
    rows = np.arange(len(frames))
    swing, support = legs, 1 - legs
    d = feet[rows, swing, :2] - feet[rows, support, :2]
    q = np.empty((len(frames), 3))
    q[:, :2] = rotate(d, -trunk_yaw)
    q[:, 2] = wrap_angle(feet_yaw[rows, swing] - trunk_yaw)
    p = step_transform(q)
    p_measured = relative_pose(
        feet[rows, support, :2],
        feet_yaw[rows, support],
        feet[rows, swing, :2],
        feet_yaw[rows, swing],
    )
    return pd.DataFrame(
        {
            "time": traj.time[frames],
            "leg": np.asarray(LEGS, dtype=object)[legs],
            "score": traj.score[frames],
            "q_sagittal": q[:, 0],
            "q_lateral": q[:, 1],
            "q_yaw": q[:, 2],
            "p_x": p[:, 0],
            "p_y": p[:, 1],
            "p_yaw": p[:, 2],
            "p_measured_x": p_measured[:, 0],
            "p_measured_y": p_measured[:, 1],
            "p_measured_yaw": p_measured[:, 2],
            "swing_foot_x": feet[rows, swing, 0],
            "swing_foot_y": feet[rows, swing, 1],
            "swing_foot_yaw": feet_yaw[rows, swing],
            "support_foot_x": feet[rows, support, 0],
            "support_foot_y": feet[rows, support, 1],
            "support_foot_yaw": feet_yaw[rows, support],
            "trunk_heading": trunk_yaw,
        }
    )


GAIT_LOG_COLUMNS = ("time", *COMMAND_FIELDS, "phase", "support")
#: A gait log with trunk-attitude feedback (``gait.feedback``) gives each step its feedback
#: corrections at the touch-down and their mean over the step before it [rad]: the landing
#: (swing) leg's and the support leg's leg angles, and the foot angles.
STEP_CORRECTIONS = (
    "fb_swing_leg_roll",
    "fb_support_leg_roll",
    "fb_foot_roll",
    "fb_swing_leg_pitch",
    "fb_support_leg_pitch",
    "fb_foot_pitch",
)
FEEDBACK_STEP_COLUMNS = (*STEP_CORRECTIONS, *(f"{name}_step" for name in STEP_CORRECTIONS))
LEG_ANGLE_COLUMNS = tuple(
    f"{role}_leg_{angle}" for role in ("swing", "support") for angle in ("roll", "pitch", "yaw")
)


#: The columns of a gait log that ``pair_with_gait_log`` reads.
PAIRED_COLUMNS = (*GAIT_LOG_COLUMNS, "valid", *CORRECTIONS)


def pair_with_gait_log(
    steps: pd.DataFrame, gait_log: pd.DataFrame, gait: GaitConfig | None, source: str = "gait log"
) -> pd.DataFrame:
    """Attach the gait log's command, phase and support leg at each step's time, and the leg
    angles of the gait chain at that moment (needs the robot's ``gait`` configuration).

    Steps outside the gait log's time span are dropped; a log that does not overlap the steps at
    all is an error.

    Long on purpose: one check per way a gait log can fail to pair, each with its own one-line
    error, then the join.
    """
    missing = [c for c in GAIT_LOG_COLUMNS if c not in gait_log.columns]
    if missing:
        raise RecordingError(
            f"{source} lacks column(s) {', '.join(missing)}; needs {', '.join(GAIT_LOG_COLUMNS)}"
        )
    try:
        log_time = gait_log["time"].to_numpy(dtype=np.float64)
        numbers = gait_log[[*COMMAND_FIELDS, "phase"]].to_numpy(dtype=np.float64)
    except (TypeError, ValueError):
        raise RecordingError(
            f"{source}: time, {', '.join(COMMAND_FIELDS)} and phase must be numbers"
        ) from None
    if len(log_time) < 2 or not np.all(np.diff(log_time) > 0):
        raise RecordingError(f"{source}: time must increase, with at least two rows")
    commands = numbers[:, :3]
    if not np.isfinite(numbers).all() or (np.abs(commands) > 1.0 + 1e-9).any():
        bad = int(
            (~np.isfinite(numbers).all(axis=1) | (np.abs(commands) > 1 + 1e-9).any(axis=1)).sum()
        )
        raise RecordingError(
            f"{source}: {bad} rows have a command outside [-1, 1] or a non-finite command or "
            "phase: the log is corrupt"
        )
    if not set(gait_log["support"].astype(str)) <= set(LEGS):
        raise RecordingError(f"{source}: support must be one of {', '.join(LEGS)}")
    dt = float(np.median(np.diff(log_time)))
    t = steps["time"].to_numpy()
    inside = (t >= log_time[0] - dt) & (t <= log_time[-1] + dt)
    if len(t) and not inside.any():
        raise RecordingError(
            f"{source} covers {log_time[0]:.2f}-{log_time[-1]:.2f} s, the capture's steps "
            f"{t.min():.2f}-{t.max():.2f} s: they do not overlap in time"
        )
    out = steps[inside].reset_index(drop=True)
    t = out["time"].to_numpy()
    row = np.clip(np.searchsorted(log_time, t), 1, len(log_time) - 1)
    row -= (t - log_time[row - 1]) < (log_time[row] - t)  # nearest row
    picked = gait_log.iloc[row].reset_index(drop=True)
    for name in (*COMMAND_FIELDS, "phase", "support"):
        out[name] = picked[name].to_numpy()
    if "valid" in gait_log.columns:
        out["gait_valid"] = picked["valid"].to_numpy(dtype=bool)
    if all(name in gait_log.columns for name in CORRECTIONS):
        _attach_feedback(out, gait_log, log_time, row, dt, gait)
    if gait is not None and len(out):
        g = np.clip(out[list(COMMAND_FIELDS)].to_numpy(dtype=np.float64), -1.0, 1.0)
        poses = leg_poses(g, out["phase"].to_numpy(dtype=np.float64), gait)  # (k, 2, 6)
        swing = np.where(out["leg"].to_numpy() == LEGS[LEFT], LEFT, 1 - LEFT)
        rows = np.arange(len(out))
        for role, leg in (("swing", swing), ("support", 1 - swing)):
            for i, angle in enumerate(("roll", "pitch", "yaw")):
                out[f"{role}_leg_{angle}"] = poses[rows, leg, i]
    else:
        for name in LEG_ANGLE_COLUMNS:
            out[name] = np.nan
    return out


def _attach_feedback(
    out: pd.DataFrame,
    gait_log: pd.DataFrame,
    log_time: NDArray[np.float64],
    row: NDArray[np.int64],
    dt: float,
    gait: GaitConfig | None,
) -> None:
    """The feedback corrections at each step's row of the log, and their mean over the step that
    ended there (1 / step_frequency, or 0.28 s without the gait; the rows up to and including it)."""
    values = gait_log[list(CORRECTIONS)].to_numpy(dtype=np.float64)
    values = np.where(np.isfinite(values), values, 0.0)
    period = 1.0 / gait.step_frequency if gait is not None else 0.28
    width = max(1, round(period / dt))
    total = np.vstack([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    first = np.maximum(row + 1 - width, 0)
    mean = (total[row + 1] - total[first]) / (row + 1 - first)[:, None]
    # CORRECTIONS: left, right leg roll, foot roll, left, right leg pitch, foot pitch
    right = (out["leg"].to_numpy() == LEGS[1 - LEFT]).astype(np.int64)
    rows = np.arange(len(out))
    for at, suffix in ((values[row], ""), (mean, "_step")):
        for k, axis in ((0, "roll"), (3, "pitch")):
            out[f"fb_swing_leg_{axis}{suffix}"] = at[rows, k + right]
            out[f"fb_support_leg_{axis}{suffix}"] = at[rows, k + 1 - right]
            out[f"fb_foot_{axis}{suffix}"] = at[:, k + 2]


def extract_steps(
    recording: Recording | C3dFile,
    groups: dict[str, GroupIndex],
    detector: StepDetector | None = None,
) -> pd.DataFrame:
    """Detect steps in a recording and measure their footsteps; see ``docs/files.md`` for columns
    (``pair_with_gait_log`` adds the commands). A ``C3dFile`` is read in pieces (``scan``), so
    that memory does not grow with its length."""
    found = scan(recording, groups, detector or StepDetector())
    steps, reach = found.steps, found.reach
    steps["frame"] += recording.first_frame
    too_long = (
        np.hypot(steps["q_sagittal"], steps["q_lateral"]).to_numpy() > reach
        if reach is not None
        else np.zeros(len(steps), dtype=bool)
    )
    if too_long.sum() > REFUSE_SHARE * max(1, len(steps)):
        raise RecordingError(
            f"{recording.source}: {too_long.sum()} of {len(steps)} footsteps are longer than the "
            f"legs can reach ({reach:.2f} m, twice the hip height): the recording is corrupt"
        )
    steps = steps[~too_long].reset_index(drop=True)
    steps.attrs["implausible_samples"] = found.implausible_samples
    steps.attrs["rejected_footsteps"] = int(too_long.sum())
    return steps


def gait_log_steps(
    gait_log: pd.DataFrame, gait: GaitConfig, source: str = "gait log"
) -> pd.DataFrame:
    """Steps from a gait log alone: one at every support exchange of the gait (the landing leg is
    the new support leg), with its command, phase and leg angles; no measured footsteps.

    Raises:
        RecordingError: the log lacks a column, or its values are not a gait's.
    """
    missing = [c for c in GAIT_LOG_COLUMNS if c not in gait_log.columns]
    if missing:
        raise RecordingError(
            f"{source} lacks column(s) {', '.join(missing)}; needs {', '.join(GAIT_LOG_COLUMNS)}"
        )
    support = gait_log["support"].astype(str).to_numpy()
    exchange = exchange_rows(gait_log)
    if "valid" in gait_log.columns:
        exchange = exchange[gait_log["valid"].to_numpy(dtype=bool)[exchange]]
    steps = pd.DataFrame(
        {
            "time": gait_log["time"].to_numpy(dtype=float)[exchange],
            "leg": support[exchange],
        }
    )
    return pair_with_gait_log(steps, gait_log, gait, source)


def read_table(path: Path, what: str, columns: tuple[str, ...] | None = None) -> pd.DataFrame:
    """A table from Parquet (or CSV for ``.csv``), with a one-line error naming ``what`` it is;
    only those of ``columns`` it has, where given (an hour's gait log is 35 columns)."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".csv":
            return pd.read_csv(path, usecols=None if columns is None else lambda c: c in columns)
        import pyarrow.parquet as pq

        with pq.ParquetFile(path) as table:
            names = table.schema_arrow.names
            wanted = names if columns is None else [c for c in names if c in columns]
            # a row group at a time, in one thread: pyarrow's own whole-file read of an hour's
            # gait log peaks at 4 times the table it returns; this one at 2.7 times
            pieces = [
                table.read_row_group(i, columns=wanted, use_threads=False).to_pandas()
                for i in range(table.num_row_groups)
            ]
            if not pieces:
                return table.schema_arrow.empty_table().select(wanted).to_pandas()
        return pd.concat(pieces, ignore_index=True) if len(pieces) > 1 else pieces[0]
    except FileNotFoundError:
        raise RecordingError(f"{what} {str(path)!r} does not exist") from None
    except Exception as exc:  # pandas and pyarrow raise many kinds for unreadable files
        raise RecordingError(f"{what} {str(path)!r} is not readable: {exc}") from None


def recording_steps(
    c3d: Path,
    groups: Path | None = None,
    gait_log: Path | None = None,
    gait: GaitConfig | None = None,
    detector: StepDetector | None = None,
    robot: str = "",
    gait_map: Path | None = None,
    clock_offset: float | str | None = None,
) -> pd.DataFrame:
    """The steps table of one C3D recording (any capture system), like a session's.

    Args:
        c3d: the recording.
        groups: group map TOML for its labels (``docs/motion-capture.md``); stepcast's own labels
            when None.
        gait_log: the robot's gait log: Parquet or CSV with the columns ``GAIT_LOG_COLUMNS``, or,
            with ``gait_map``, a ROS 2 bag or a CSV file of the robot's own topics or columns
            (``mocap.robot_log``); without it the table has no commands and cannot be fitted.
        gait: the robot's gait configuration, for the leg angles at each step.
        robot: the robot's name, for the ``robot`` column.
        gait_map: the TOML map of the log's topics or columns (``docs/your-robot.md``);
            ``"stepcast"`` for the shipped map of the bags ``stepcast walk --bag`` writes.
        clock_offset: the log's clock minus the capture's [s]; ``"auto"`` estimates it from the
            data (``mocap.clock``); None: ``"auto"`` with a ``gait_map``, else 0 (stepcast's own
            logs share the capture's clock). The table's ``attrs["clock"]`` says what was used.
    """
    recording = open_c3d(c3d)
    group_map = GroupMap.from_toml(groups) if groups else GroupMap.stepcast()
    if gait_log is None:
        log = None
    elif gait_map is not None:
        shipped = str(gait_map) == "stepcast" and not Path(gait_map).exists()
        log = read_gait_log(
            gait_log, GaitMap.stepcast() if shipped else GaitMap.from_toml(gait_map)
        )
    else:
        log = read_table(gait_log, "gait log", PAIRED_COLUMNS)
    table = extract_steps(recording, group_map.resolve(recording), detector)
    attrs = dict(table.attrs)
    if log is not None:
        if clock_offset is None:
            clock_offset = "auto" if gait_map is not None else 0.0
        if clock_offset == "auto":
            found = estimate_offset(table, log, recording.rate)
            offset, attrs["clock"] = found.offset, found.describe()
        else:
            offset = float(clock_offset)
            if gait_map is not None or offset != 0.0:
                attrs["clock"] = f"clock offset {offset:+.3f} s (given)"
        if offset != 0.0:
            log = log.assign(time=log["time"].to_numpy(dtype=np.float64) - offset)
        table = pair_with_gait_log(table, log, gait)
    table.attrs.update(attrs)
    table.insert(0, "session", Path(c3d).stem)
    table.insert(0, "robot", robot)
    return table
