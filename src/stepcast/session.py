"""Walking sessions: random commands walked by a simulated individual, written as files (DESIGN 9).

A session directory holds (columns in ``docs/files.md``):

- ``session.gait.parquet``: the gait log at the gait rate: time, target and used command, phase,
  support leg, commanded and measured joint angles, validity.
- ``session.truth.parquet``: ground truth, one row per foot touch-down with the sole's world pose.
- ``session.trunk.parquet``: ground truth trunk pose at the gait rate.
- ``session.json``: robot, seed, configurations, package versions, falls and stumbles.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.atomic import atomic_directory, write_json
from stepcast.commands import CommandSchedule, random_commands
from stepcast.cpg import LEGS
from stepcast.errors import InvalidConfigError
from stepcast.gait import COMMAND_FIELDS
from stepcast.individuals import Individual
from stepcast.leg_interface import JOINT_NAMES
from stepcast.simulator import SessionRecord, SimulationConfig, simulate_session
from stepcast.truth import quat_yaw, touchdowns

GAIT_LOG = "session.gait.parquet"
TRUTH = "session.truth.parquet"
TRUNK = "session.trunk.parquet"
METADATA = "session.json"
MAX_MINUTES = 600.0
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


def truth_table(rec: SessionRecord, sim: SimulationConfig) -> pd.DataFrame:
    return touchdowns(
        rec.time,
        rec.contact_force,
        rec.sole_position,
        rec.sole_quaternion,
        rec.valid,
        threshold=sim.contact_threshold * rec.body_weight,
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


def walk_session(
    individual: Individual,
    minutes: float,
    seed: int,
    out: Path,
    sim: SimulationConfig | None = None,
    schedule: CommandSchedule | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SessionSummary:
    """Simulate a session of random commands and write it to the directory ``out``, atomically."""
    if not (
        isinstance(minutes, int | float) and math.isfinite(minutes) and 0 < minutes <= MAX_MINUTES
    ):
        raise InvalidConfigError(
            f"minutes={minutes!r}; valid: more than 0, at most {MAX_MINUTES:g}"
        )
    if not (isinstance(seed, int) and seed >= 0):
        raise InvalidConfigError(f"seed={seed!r}; valid: a non-negative integer")
    sim = sim or SimulationConfig()
    rng = np.random.default_rng(seed)
    commands, segments = random_commands(minutes * 60.0, sim.gait_dt, rng, schedule)
    rec = simulate_session(individual, commands, sim, progress=progress)
    truth = truth_table(rec, sim)
    step = np.linalg.norm(np.diff(rec.trunk_position[:, :2], axis=0), axis=1)
    distance = float(step[rec.valid[1:] & rec.valid[:-1]].sum())
    summary = SessionSummary(
        robot=individual.name,
        seed=seed,
        simulated_seconds=float(rec.time[-1]),
        steps=len(truth),
        falls=len(rec.falls),
        stumbles=len(rec.stumbles),
        distance=distance,
    )
    metadata = {
        "format": "stepcast-session/1",
        "robot": individual.to_dict(),
        "seed": seed,
        "minutes": minutes,
        "simulation": dataclasses.asdict(sim),
        "schedule": dataclasses.asdict(schedule or CommandSchedule()),
        "segments": [{"time": t, "kind": kind} for t, kind in segments],
        "falls": rec.falls,
        "stumbles": rec.stumbles,
        "body_weight": rec.body_weight,
        "summary": dataclasses.asdict(summary),
        "versions": _versions(),
        "clock": "row k of the gait log and trunk tables is time (k + 1) * gait_dt after the start",
    }
    with atomic_directory(out) as tmp:
        gait_log_table(rec).to_parquet(tmp / GAIT_LOG, index=False)
        truth.to_parquet(tmp / TRUTH, index=False)
        trunk_table(rec).to_parquet(tmp / TRUNK, index=False)
        write_json(tmp / METADATA, metadata)
    return summary
