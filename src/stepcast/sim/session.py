"""Walking sessions: random commands walked by a simulated individual, written as files (DESIGN 9).

A session directory holds (columns in ``docs/files.md``):

- ``session.gait.parquet``: the gait log at the gait rate: time, target and used command, phase,
  support leg, commanded and measured joint angles, validity.
- ``session.truth.parquet``: ground truth, one row per foot touch-down with the sole's world pose.
- ``session.trunk.parquet``: ground truth trunk pose at the gait rate.
- ``session.json``: robot, seed, configurations, package versions, falls and stumbles.
- ``session.c3d``: the virtual motion capture of the markers (``capture``), unless disabled.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from stepcast.atomic import atomic_directory, signed_table, write_json, write_table
from stepcast.errors import InvalidConfigError, RecordingError
from stepcast.gait.control import COMMAND_FIELDS, GaitConfig
from stepcast.gait.cpg import LEGS
from stepcast.gait.feedback import TERMS as FEEDBACK_TERMS
from stepcast.gait.leg_interface import JOINT_NAMES
from stepcast.geometry import quat_yaw, wrap_angle
from stepcast.mocap.c3d import C3dStream, open_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.robot_log import BagWriter
from stepcast.mocap.steps import (
    PAIRED_COLUMNS,
    StepDetector,
    extract_steps,
    pair_with_gait_log,
    read_table,
    scan,
)
from stepcast.robot.individuals import Individual
from stepcast.robot.markers import marker_labels
from stepcast.sim.capture import CaptureConfig, CaptureStream
from stepcast.sim.commands import CommandSchedule, random_commands
from stepcast.sim.simulator import SessionRecord, SimulationConfig, session_chunks
from stepcast.sim.truth import (
    MIN_AIRBORNE,
    match_steps,
    min_airborne_ticks,
    touchdowns,
    true_footsteps,
)

GAIT_LOG = "session.gait.parquet"
TRUTH = "session.truth.parquet"
TRUNK = "session.trunk.parquet"
METADATA = "session.json"
C3D = "session.c3d"
BAG = "session.gait.bag"  # with --bag: the gait log as a ROS 2 bag (mocap.robot_log.BagWriter)
MAX_MINUTES = 600.0
MIN_MINUTES = 1 / 60  # a session shorter than a second has no step to detect
IMU_STREAM = 1  # the IMU's generator is np.random.default_rng([seed, IMU_STREAM])
DEFAULT_CAPTURE = CaptureConfig()
JOINT_COLUMNS = [f"{leg}_{joint}" for leg in LEGS for joint in JOINT_NAMES]


@dataclass(frozen=True)
class SessionSummary:
    """What a user wants to know after a session."""

    robot: str
    seed: int
    simulated_seconds: float
    steps: int
    falls: int
    stumbles: int
    distance: float  # path length of the trunk on the ground, valid ticks only [m]
    #: gait ticks whose leg pose was out of the chain's reach (an imported robot solved by
    #: inverse kinematics; its joints then reach the nearest pose); 0 on a closed-form leg
    unreachable_ticks: int = 0


def gait_log_table(rec: SessionRecord) -> pd.DataFrame:
    """The gait log as a table (one row per gait tick)."""
    columns: dict[str, np.ndarray] = {"time": rec.time}
    for i, name in enumerate(COMMAND_FIELDS):
        columns[f"target_{name}"] = rec.command_target[:, i]
    for i, name in enumerate(COMMAND_FIELDS):
        columns[name] = rec.command[:, i]
    columns["phase"] = rec.phase
    columns["support"] = np.asarray(LEGS, dtype=object)[rec.support]
    for i, name in enumerate(JOINT_COLUMNS):
        columns[f"cmd_{name}"] = rec.joints_commanded[:, i]
    for i, name in enumerate(JOINT_COLUMNS):
        columns[f"meas_{name}"] = rec.joints_measured[:, i]
    columns["valid"] = rec.valid
    columns["fallen"] = rec.fallen
    if rec.feedback.shape[1]:  # a gait with trunk-attitude feedback: every term, every tick
        for i, name in enumerate(FEEDBACK_TERMS):
            columns[name] = rec.feedback[:, i]
    return pd.DataFrame(columns)


def trunk_table(rec: SessionRecord) -> pd.DataFrame:
    p, q = rec.trunk_position, rec.trunk_quaternion
    return pd.DataFrame(
        {
            "time": rec.time,
            "x": p[:, 0],
            "y": p[:, 1],
            "z": p[:, 2],
            "yaw": quat_yaw(q),
            "qw": q[:, 0],
            "qx": q[:, 1],
            "qy": q[:, 2],
            "qz": q[:, 3],
            "valid": rec.valid,
        }
    )


def truth_table(
    rec: SessionRecord,
    sim: SimulationConfig,
    start: int = 0,
    last_contact: list[int] | None = None,
    gait: GaitConfig | None = None,
) -> pd.DataFrame:
    """The true touch-downs of a record, or of one piece of it (``truth.touchdowns``: ``start`` is
    the piece's first tick, ``last_contact`` carries each foot's last contact between pieces);
    ``gait`` (the walking one) sets how long a swing lasts at least (``min_airborne_ticks``)."""
    return touchdowns(
        rec.time,
        rec.contact_force,
        rec.sole_position,
        rec.sole_matrix,
        rec.valid,
        threshold=sim.contact_threshold * rec.body_weight,
        min_airborne=MIN_AIRBORNE if gait is None else min_airborne_ticks(gait, sim.gait_dt),
        trunk_position=rec.trunk_position,
        trunk_quaternion=rec.trunk_quaternion,
        start=start,
        last_contact=last_contact,
    )


def _versions() -> dict[str, str]:
    names = ["stepcast", "mujoco", "numpy", "pandas", "pyarrow"]
    out = {}
    for name in names:
        try:
            out[name] = version(name)
        except Exception:  # a source checkout without metadata
            out[name] = "unknown"
    return out


def _record_metadata(
    falls: list[float], stumbles: list[float], body_weight: float, summary: SessionSummary
) -> dict[str, object]:
    return {
        "falls": falls,
        "stumbles": stumbles,
        "body_weight": body_weight,
        "summary": dataclasses.asdict(summary),
        "versions": _versions(),
        "clock": "row k of the gait log and trunk tables is time (k + 1) * gait_dt after the start",
    }


class _TableStream:
    """A Parquet file written one row group per piece, signed as stepcast's (``atomic``)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.writer: pq.ParquetWriter | None = None

    def add(self, frame: pd.DataFrame) -> None:
        table = pa.Table.from_pandas(frame, preserve_index=False)
        if self.writer is None:
            table = signed_table(table)
            self.writer = pq.ParquetWriter(self.path, table.schema)
        self.writer.write_table(table.cast(self.writer.schema))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def walk_session(
    individual: Individual,
    minutes: float,
    seed: int,
    out: Path,
    sim: SimulationConfig | None = None,
    schedule: CommandSchedule | None = None,
    progress: Callable[[int, int], None] | None = None,
    capture: CaptureConfig | None = DEFAULT_CAPTURE,
    bag: bool = False,
    bag_clock_offset: float = 0.0,
) -> SessionSummary:
    """Simulate a session of random commands and write it to the directory ``out``, atomically.

    With ``bag`` the gait log is also written as a ROS 2 bag (``BAG``), its stamps on a robot
    clock ``bag_clock_offset`` [s] ahead of the capture's.

    The files are written as the session is simulated (``simulator.session_chunks``), so memory
    stays flat in its length. The seed's generator draws the commands first, then the capture's
    noise and occlusions. ``capture=None`` writes no C3D file. A gait with trunk-attitude feedback
    draws its IMU's bias and noise from a generator of its own (``IMU_STREAM``), so that its
    commands and capture are those of the open-loop session of the same seed.

    Long on purpose: one simulation loop streams every file of the session (gait log, truth,
    trunk, C3D, bag) as its chunks come, which keeps memory flat.
    """
    if not (
        isinstance(minutes, int | float)
        and math.isfinite(minutes)
        and MIN_MINUTES <= minutes <= MAX_MINUTES
    ):
        raise InvalidConfigError(
            f"minutes={minutes!r}; valid: at least {MIN_MINUTES:g} (one second), at most "
            f"{MAX_MINUTES:g}"
        )
    if not (isinstance(seed, int) and seed >= 0):
        raise InvalidConfigError(f"seed={seed!r}; valid: a non-negative integer")
    sim = sim or SimulationConfig()
    rng = np.random.default_rng(seed)
    commands, segments = random_commands(minutes * 60.0, sim.gait_dt, rng, schedule)
    chunks, ticks_per_frame = sim.capture_schedule
    n_frames = len(commands) * chunks // ticks_per_frame
    n_markers = len(marker_labels())
    stream = CaptureStream(n_frames, n_markers, sim.capture_rate, rng, capture) if capture else None
    last_contact = [-1, -1]
    truth_parts = []
    distance = 0.0
    last_trunk: tuple[np.ndarray, bool] | None = None
    unreachable = 0
    if not (isinstance(bag_clock_offset, int | float) and math.isfinite(bag_clock_offset)):
        raise InvalidConfigError(f"bag_clock_offset={bag_clock_offset!r}; valid: a finite number")
    with atomic_directory(out) as tmp:
        gait_log, trunk = _TableStream(tmp / GAIT_LOG), _TableStream(tmp / TRUNK)
        bag_writer = BagWriter(tmp / BAG, list(JOINT_COLUMNS), bag_clock_offset) if bag else None
        c3d = C3dStream(tmp / C3D, n_frames, sim.capture_rate) if stream is not None else None
        try:
            imu_rng = np.random.default_rng([seed, IMU_STREAM])
            for piece in session_chunks(
                individual, commands, sim, progress=progress, imu_rng=imu_rng
            ):
                start = round(piece.time[0] / sim.gait_dt) - 1
                body_weight = piece.body_weight
                gait_log.add(gait_log_table(piece))
                if bag_writer is not None:
                    bag_writer.add(
                        piece.time, piece.command, piece.phase, piece.joints_measured, piece.valid
                    )
                trunk.add(trunk_table(piece))
                truth_parts.append(truth_table(piece, sim, start, last_contact, individual.gait))
                xy, valid = piece.trunk_position[:, :2], piece.valid
                if last_trunk is not None:  # the pair across the pieces' boundary
                    xy = np.concatenate([last_trunk[0][None], xy])
                    valid = np.concatenate([[last_trunk[1]], valid])
                step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
                distance += float(step[valid[1:] & valid[:-1]].sum())
                last_trunk = (piece.trunk_position[-1, :2].copy(), bool(piece.valid[-1]))
                unreachable += int(piece.unreachable.sum())
                if c3d is not None and stream is not None:
                    c3d.add(stream.capture(piece.markers))
                end, falls, stumbles = float(piece.time[-1]), piece.falls, piece.stumbles
                del piece  # so that the simulator can free it before it makes the next
        finally:
            gait_log.close()
            trunk.close()
            if bag_writer is not None:
                bag_writer.close()
        if c3d is not None:
            c3d.close()
        truth = pd.concat(truth_parts, ignore_index=True)
        write_table(truth, tmp / TRUTH)
        summary = SessionSummary(
            robot=individual.name,
            seed=seed,
            simulated_seconds=end,
            steps=len(truth),
            falls=len(falls),
            stumbles=len(stumbles),
            distance=distance,
            unreachable_ticks=unreachable,
        )
        metadata = {
            "format": "stepcast-session/1",
            "robot": individual.to_dict(),
            "seed": seed,
            "minutes": minutes,
            "simulation": dataclasses.asdict(sim),
            "capture": dataclasses.asdict(capture) if capture is not None else None,
            "schedule": dataclasses.asdict(schedule or CommandSchedule()),
            "segments": [{"time": t, "kind": kind} for t, kind in segments],
            **_record_metadata(falls, stumbles, body_weight, summary),
        }
        write_json(tmp / METADATA, metadata)
    return summary


def session_steps(directory: Path, detector: StepDetector | None = None) -> pd.DataFrame:
    """Steps of a stepcast session directory, from its C3D and gait log, with ground truth.

    Each detected step is matched to the true touch-down of the same foot within 0.1 s; its true
    footstep fills the ``true_*`` columns (NaN where none matches).
    """
    directory = Path(directory)
    for name in (C3D, GAIT_LOG, METADATA):
        if not (directory / name).is_file():
            raise RecordingError(f"{directory} is not a stepcast session: {name} is missing")
    meta = read_metadata(directory)
    recording = open_c3d(directory / C3D)
    groups = GroupMap.stepcast().resolve(recording)
    steps = extract_steps(recording, groups, detector)  # before the gait log is in memory
    gait_log = read_table(directory / GAIT_LOG, "the session's gait log", PAIRED_COLUMNS)
    steps = pair_with_gait_log(steps, gait_log, meta_gait(meta, directory))
    steps.insert(0, "session", directory.name)
    steps.insert(0, "robot", str(meta["robot"]["name"]))
    if (directory / TRUTH).is_file():
        steps = attach_truth(steps, read_table(directory / TRUTH, "the session's ground truth"))
    return steps


def read_metadata(directory: Path) -> dict:
    """A session's ``session.json``, with a one-line error when it is not one."""
    path = Path(directory) / METADATA
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise RecordingError(
            f"{str(path)!r} is not a readable session metadata file ({exc})"
        ) from None
    if not (
        isinstance(meta, dict)
        and meta.get("format") == "stepcast-session/1"
        and isinstance(meta.get("robot"), dict)
        and isinstance(meta["robot"].get("gait"), dict)
        and isinstance(meta["robot"].get("name"), str)
    ):
        raise RecordingError(
            f"{str(path)!r} is not a stepcast session's metadata (format stepcast-session/1, "
            "with the robot and its gait)"
        )
    return meta


def meta_gait(meta: dict, directory: Path) -> GaitConfig:
    try:
        return GaitConfig.from_dict(meta["robot"]["gait"])
    except (TypeError, InvalidConfigError) as exc:
        raise RecordingError(
            f"{directory / METADATA}: the robot's gait is invalid: {exc}"
        ) from None


TRUE_COLUMNS = ("q_sagittal", "q_lateral", "q_yaw", "p_x", "p_y", "p_yaw")


def attach_truth(steps: pd.DataFrame, truth: pd.DataFrame, tolerance: float = 0.1) -> pd.DataFrame:
    """Add ``true_time`` and ``true_{q,p}_*`` of the matched true touch-down to each step."""
    needed = ("other_x", "other_qw", "trunk_yaw")
    if any(name not in truth.columns for name in needed):
        raise RecordingError(
            f"the session's {TRUTH} lacks {', '.join(n for n in needed if n not in truth.columns)}: "
            "it was written by an older stepcast; simulate the session again"
        )
    true = true_footsteps(truth)
    match = match_steps(
        steps["time"].to_numpy(),
        steps["leg"].to_numpy(),
        true["time"].to_numpy(),
        true["leg"].to_numpy(),
        tolerance,
    )
    out = steps.copy()
    found = match >= 0
    for name in ("time", *TRUE_COLUMNS):
        values = np.full(len(out), np.nan)
        values[found] = true[name].to_numpy()[match[found]]
        out[f"true_{name}"] = values
    return out


def detection_report(
    directory: Path, detector: StepDetector | None = None, steps: pd.DataFrame | None = None
) -> dict[str, float]:
    """Step detection and footsteps of a session measured against its ground truth; ``steps``:
    its ``session_steps`` with ``detector``, where the caller has them already.

    Recall is given twice: over every valid true touch-down, and over those the capture could
    see (hip and both feet tracked from ``lookback`` before to 5 frames after the touch-down; long
    occlusions hide the others). Errors are over matched steps: timing in capture frames,
    footstep position (q, trunk frame) in [m], footstep yaw (q) in [rad].
    """
    detector = detector or StepDetector()
    directory = Path(directory)
    steps = session_steps(directory, detector) if steps is None else steps
    truth = read_table(directory / TRUTH, "the session's ground truth")
    recording = open_c3d(directory / C3D)
    score = scan(recording, GroupMap.stepcast().resolve(recording), detector).score
    lookback = round(detector.lookback * recording.rate)
    frames = np.array([recording.frame_of(t) for t in truth["time"]], dtype=np.int64)
    seen = np.array(
        [np.isfinite(score[max(0, f - lookback) : f + 6]).all() for f in frames], dtype=bool
    )
    matched = steps["true_time"].notna().to_numpy()
    timing = np.abs(steps["time"] - steps["true_time"]).to_numpy()[matched] * recording.rate
    position = np.hypot(
        steps["q_sagittal"] - steps["true_q_sagittal"], steps["q_lateral"] - steps["true_q_lateral"]
    ).to_numpy()[matched]
    yaw = np.abs(wrap_angle(steps["q_yaw"] - steps["true_q_yaw"]))[matched]
    return {
        "detected": len(steps),
        "true": len(truth),
        "observable": int(seen.sum()),
        "precision": float(matched.mean()) if len(steps) else float("nan"),
        "recall": float(matched.sum() / len(truth)) if len(truth) else float("nan"),
        "recall_observable": float(matched.sum() / seen.sum()) if seen.any() else float("nan"),
        **{  # over matched steps: none where the detector found none (the paper's weighting)
            key: float(stat(values)) if matched.any() else float("nan")
            for key, stat, values in (
                ("timing_median_frames", np.median, timing),
                ("position_median", np.median, position),
                ("position_p95", lambda v: np.percentile(v, 95), position),
                ("yaw_median", np.median, yaw),
                ("yaw_p95", lambda v: np.percentile(v, 95), yaw),
            )
        },
    }


def steps_of(
    inputs: list[Path],
    detector: StepDetector | None = None,
    groups: Path | None = None,
    gait_log: Path | None = None,
    gait_map: Path | None = None,
    clock_offset: float | str | None = None,
    robot: str | None = None,
) -> pd.DataFrame:
    """The steps table of session directories, or of one C3D recording (``recording_steps``,
    with ``robot``'s gait for the leg angles), checked: each input once, a C3D file alone, the
    options that belong to a C3D file only with one.

    Raises:
        StepcastError: the inputs break a rule above, or hold no step.
    """
    from stepcast.mocap.steps import recording_steps
    from stepcast.sim.robots import load_robot

    seen: dict[Path, Path] = {}
    for given in inputs:
        if given.resolve() in seen:
            raise InvalidConfigError(
                f"input {str(given)!r} is given twice (as {str(seen[given.resolve()])!r}); its "
                "steps would count twice"
            )
        seen[given.resolve()] = given
    files = [p for p in inputs if p.suffix.lower() == ".c3d"]
    if files and len(inputs) > 1:
        raise InvalidConfigError("give one C3D file, or any number of session directories")
    if not files and (groups or gait_log or gait_map):
        raise InvalidConfigError(
            "--groups, --gait-log and --gait-map go with a C3D file, not session directories"
        )
    if (gait_map or clock_offset is not None) and not gait_log:
        raise InvalidConfigError("--gait-map and --clock-offset need the --gait-log they are about")
    if files:
        gait = load_robot(robot).gait if robot else None
        parts = [
            recording_steps(
                files[0], groups, gait_log, gait, detector, robot or "", gait_map, clock_offset
            )
        ]
    else:
        parts = [session_steps(d, detector) for d in inputs]
    steps = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
    steps.attrs.update(
        {
            k: sum(p.attrs.get(k, 0) for p in parts)
            for k in ("implausible_samples", "rejected_footsteps")
        }
    )
    if not len(steps):
        raise RecordingError(
            f"no steps detected in {', '.join(str(p) for p in inputs)}: nothing to write "
            "(are the detector settings sensible? see 'stepcast steps --help')"
        )
    return steps
