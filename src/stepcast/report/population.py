"""A population of simulated robots on Dask: how each predictor fares across builds (issue 16).

One task per individual: simulate a session of random commands, capture it, extract its steps,
and evaluate every model of the family (``predict.models.MODELS``) on both footstep targets with
time-block cross-validation (per-step error and 5-s drift). Tasks run on ``dask.distributed``: a
``LocalCluster`` of this machine's cores by default, any running scheduler when given its address.
A task depends only on its individual, the session length and the seed, so its numbers are the
same on any worker, in any order, and in-process (``study_individual``).

The study folder (``StudyFolder``) holds one result file per finished individual; a re-run skips
those, so an interrupted study resumes, and the gathered table is the same as an uninterrupted
run's. A failed individual is recorded with its error and does not stop the study.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from stepcast.atomic import write_json, write_table
from stepcast.engine import Engine
from stepcast.errors import InvalidConfigError, OutputError, UnknownRobotError
from stepcast.predict.models import MODELS, TARGETS, target_values
from stepcast.predict.validation import step_arrays, usable_steps
from stepcast.robot.individuals import BUILT_IN, Imperfections, Individual
from stepcast.sim.robots import load_robot

STUDY_FORMAT = "stepcast-population/1"
STUDY = "study.json"
TABLE = "population.parquet"
INDIVIDUALS = "individuals"  # one result table per individual
STEPS = "steps"  # one steps table per individual (the analyses after the tasks read them)
MODELS_DIR = "models"  # each individual's fitted hybrid footprint model
#: Every model of the family on both targets: what the study evaluates on each individual.
COMBINATIONS = tuple((model, target) for target in TARGETS for model in MODELS)
LEARNED = ("lines", "linear", "hybrid")  # the models that learn leg-angle terms
DRIFT_HORIZON = 5.0  # [s]
MODEL_FILE = ("hybrid", "footprint")  # the fitted model each individual's task writes
#: A study's individuals: ``random:A-B`` (inclusive) or comma-separated ``random:N``.
_RANGE = re.compile(r"^random:(\d+)-(\d+)$")
_ONE = re.compile(r"^random:(\d+)$")


MAX_INDIVIDUALS = 100_000  # a study's table and folder stay small enough to read whole


def parse_robots(text: str) -> tuple[str, ...]:
    """``random:1-200`` or ``random:3,random:8`` -> the individuals' specs, in order.

    Raises:
        InvalidConfigError: an empty, descending or malformed range, or a repeated individual.
    """
    specs: list[str] = []
    for part in (p.strip() for p in text.split(",")):
        ranged, one = _RANGE.match(part), _ONE.match(part)
        if ranged:
            first, last = int(ranged[1]), int(ranged[2])
            if last < first:
                raise InvalidConfigError(
                    f"--robots {part!r}: the range runs backwards; valid: random:A-B with A <= B, "
                    "e.g. random:1-200"
                )
            if len(specs) + last - first + 1 > MAX_INDIVIDUALS:
                raise InvalidConfigError(
                    f"--robots {text!r} names {len(specs) + last - first + 1:,} individuals; a "
                    f"study takes at most {MAX_INDIVIDUALS:,} (each a session and its fits)"
                )
            specs += [f"random:{n}" for n in range(first, last + 1)]
        elif one:
            specs.append(f"random:{int(one[1])}")
        else:
            raise InvalidConfigError(
                f"--robots {part!r}; valid: random:A-B (e.g. random:1-200) or comma-separated "
                "random:N"
            )
    if len(set(specs)) != len(specs):
        raise InvalidConfigError(f"--robots {text!r} names an individual twice")
    return tuple(specs)


def base_robot(spec: str) -> Individual:
    """The design the individuals share: a built-in robot (ariane and conny are both the project's
    KidSize design), ``op3`` (the ROBOTIS OP3's published model), an MJCF file or a robot TOML
    file; its dimensions (or skeleton and model file) and gait, not its imperfections.

    Raises:
        UnknownRobotError: anything else, with what is valid.
    """
    if spec in BUILT_IN or spec.endswith((".toml", ".xml")) or spec == "op3":
        return load_robot(spec)
    raise UnknownRobotError(
        f"unknown base robot {spec!r}; valid: {', '.join(BUILT_IN)} (the project's KidSize "
        "design), op3, an MJCF .xml or a robot .toml file"
    )


def population_individual(spec: str, base: str) -> Individual:
    """Individual ``random:N`` of the base design: its imperfections are ``random:N``'s draw."""
    drawn = load_robot(spec)
    design = base_robot(base)
    name = spec if base in BUILT_IN else f"{design.name}/{spec}"
    return dataclasses.replace(
        drawn,
        name=name,
        dimensions=design.dimensions,
        gait=design.gait,
        source=design.source,  # an imported robot's model file
    )


def imperfection_sizes(imperfections: Imperfections) -> dict[str, float]:
    """How far one build is from its CAD model, in a few numbers a team would measure."""
    lengths = np.array(
        [
            *imperfections.thigh_length_delta,
            *imperfections.shank_length_delta,
            *imperfections.hip_offset_delta,
        ]
    )
    return {
        "joint_offset_rms_deg": float(
            np.degrees(np.sqrt(np.mean(np.square(imperfections.joint_offset))))
        ),
        "backlash_mean_deg": float(np.degrees(np.mean(imperfections.backlash))),
        "length_error_rms_mm": float(1000 * np.sqrt(np.mean(np.square(lengths)))),
        "servo_gain_error": float(np.mean(np.abs(np.array(imperfections.servo_gain_scale) - 1.0))),
    }


@dataclass(frozen=True)
class StudyConfig:
    robots: tuple[str, ...]
    minutes: float = 2.0  # simulated walking per individual [min]
    seed: int = 1  # the sessions' command seed (the same commands for every individual)
    base: str = "ariane"

    def __post_init__(self) -> None:
        if not self.robots:
            raise InvalidConfigError("the study has no individuals; give --robots random:A-B")
        if not (isinstance(self.minutes, int | float) and 0 < self.minutes <= 60):
            raise InvalidConfigError(f"--minutes {self.minutes!r}; valid: more than 0, at most 60")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InvalidConfigError(f"--seed {self.seed!r}; valid: a non-negative integer")
        base_robot(self.base)

    def to_dict(self) -> dict[str, object]:
        return {
            "robots": list(self.robots),
            "minutes": self.minutes,
            "seed": self.seed,
            "base": self.base,
        }


@dataclass
class IndividualResult:
    """What one task returns: its result rows, its usable steps, and its fitted model document."""

    rows: list[dict[str, object]]
    steps: pd.DataFrame | None
    model: dict[str, object] | None


def file_name(spec: str) -> str:
    """A file name for an individual: ``random:17`` -> ``random-17``."""
    return re.sub(r"[^A-Za-z0-9_.-]", "-", spec)


def study_individual(spec: str, minutes: float, seed: int, base: str) -> IndividualResult:
    """Simulate, capture and evaluate one individual (a study's task; pure in its arguments).

    Never raises for the individual's failure (it falls too often to leave steps, a fit fails, the
    worker's machine runs out of disk): that is returned as one row with its error, so the study
    goes on; a re-run tries it again.
    """
    from threadpoolctl import threadpool_limits

    individual = population_individual(spec, base)
    sizes = imperfection_sizes(individual.imperfections)
    head = {"individual": spec, **sizes}
    try:
        with threadpool_limits(1), tempfile.TemporaryDirectory(prefix="stepcast-pop-") as scratch:
            rows, steps, model = _evaluate(individual, minutes, seed, Path(scratch) / "session")
    except Exception as exc:  # recorded, and tried again by a re-run (it may be the machine's)
        return IndividualResult([{**head, "error": f"{type(exc).__name__}: {exc}"}], None, None)
    return IndividualResult([{**head, **row, "error": None} for row in rows], steps, model)


def _evaluate(
    individual: Individual, minutes: float, seed: int, folder: Path
) -> tuple[list[dict[str, object]], pd.DataFrame, dict[str, object]]:
    from stepcast.predict.model_file import term_model_document
    from stepcast.predict.models import TermPredictor
    from stepcast.predict.odometry import cross_validated_footsteps, drift
    from stepcast.sim.session import session_steps, walk_session

    summary = walk_session(individual, minutes, seed, folder)
    steps = usable_steps(session_steps(folder)).reset_index(drop=True)
    steps["robot"] = individual.name
    predicted, fold = cross_validated_footsteps(
        steps, individual.gait, COMBINATIONS, dims=individual.dimensions
    )
    drifts = drift(steps, predicted, (DRIFT_HORIZON,), allowed=fold)
    _, _, _, p = step_arrays(steps)
    measured = {"paper": p, "footprint": target_values(steps, "footprint")}
    rows = []
    for model, target in COMBINATIONS:
        name = f"{model}/{target}"
        position, yaw = _step_errors(predicted[name][0], measured[target])
        d = drifts[name][f"{DRIFT_HORIZON:g}"]
        rows.append(
            {
                "model": model,
                "target": target,
                "steps": len(steps),
                "falls": int(summary.falls),
                "per_step_cm": 100 * position,
                "per_step_deg": math.degrees(yaw),
                "drift_5s_cm": d["position_mean_cm"],
                "drift_5s_deg": d["yaw_mean_deg"],
                "windows": int(d["windows"]),
            }
        )
    g, leg, _, _ = step_arrays(steps)
    fitted = TermPredictor(*MODEL_FILE, individual.gait, individual.dimensions).fit(
        g, leg, target_values(steps, MODEL_FILE[1])
    )
    doc = term_model_document(
        fitted,
        {"robot": individual.name, "steps": len(steps), "minutes": minutes, "seed": seed},
    )
    return rows, steps, doc


def _step_errors(predicted: np.ndarray, measured: np.ndarray) -> tuple[float, float]:
    """Mean position [m] and yaw [rad] error over the steps where both are defined."""
    from stepcast.predict.base import footstep_errors

    ok = np.isfinite(predicted).all(axis=1) & np.isfinite(measured).all(axis=1)
    position, yaw = footstep_errors(predicted[ok], measured[ok])
    return float(position.mean()), float(yaw.mean())


class StudyFolder:
    """A study's output folder, written as the study goes (each file atomically).

    A folder is a study's when its ``study.json`` says so; the same study resumes in it, another
    is refused, and a folder holding anything else is refused (nothing stepcast did not write is
    touched).
    """

    def __init__(self, path: Path, config: StudyConfig) -> None:
        self.path = Path(path)
        self.config = config

    def open(self) -> StudyFolder:
        """``check``, then make the folder a study's (its settings in ``study.json``)."""
        self.check()
        for sub in (INDIVIDUALS, STEPS, MODELS_DIR):
            (self.path / sub).mkdir(parents=True, exist_ok=True)
        write_json(self.path / STUDY, {"format": STUDY_FORMAT, "config": self.config.to_dict()})
        return self

    def check(self) -> None:
        """Raise ``OutputError`` unless the folder is new, empty, or this study's; writes nothing."""
        study = self.path / STUDY
        if self.path.exists() and not self.path.is_dir():
            raise OutputError(
                f"{str(self.path)!r} exists and is not a directory; choose another path"
            )
        if study.is_file():
            import json

            try:
                doc = json.loads(study.read_text(encoding="utf-8"))
            except ValueError:
                doc = {}
            if doc.get("format") != STUDY_FORMAT:
                raise OutputError(f"{str(study)!r} is not a stepcast population study file")
            if doc.get("config") != self.config.to_dict():
                raise OutputError(
                    f"{str(self.path)!r} holds a study with other settings ({_difference(doc.get('config'), self.config.to_dict())}); "
                    "give the same settings to resume it, or choose another folder"
                )
        elif self.path.is_dir() and any(self.path.iterdir()):
            raise OutputError(
                f"{str(self.path)!r} is not empty and holds no stepcast population study; stepcast "
                "never deletes what it did not write: choose a new or empty directory"
            )

    def done(self) -> set[str]:
        """The individuals whose results are on disk (a failed one is tried again)."""
        names = {file_name(s): s for s in self.config.robots}
        return {
            names[p.stem]
            for p in (self.path / INDIVIDUALS).glob("*.parquet")
            if p.stem in names and pd.read_parquet(p, columns=["error"])["error"].isna().all()
        }

    def record(self, spec: str, result: IndividualResult) -> None:
        """Write one individual's files; its result table last, so that it marks the rest done."""
        from stepcast.predict.model_file import write_term_model_document

        name = file_name(spec)
        if result.steps is not None:
            write_table(result.steps, self.path / STEPS / f"{name}.parquet")
        if result.model is not None:
            write_term_model_document(self.path / MODELS_DIR / f"{name}.json", result.model)
        write_table(pd.DataFrame(result.rows), self.path / INDIVIDUALS / f"{name}.parquet")

    def table(self) -> pd.DataFrame:
        """Every individual's rows, in the study's order of individuals."""
        parts = [
            pd.read_parquet(self.path / INDIVIDUALS / f"{file_name(s)}.parquet")
            for s in self.config.robots
        ]
        table = pd.concat(parts, ignore_index=True)
        table["error"] = table["error"].astype(object).where(table["error"].notna(), None)
        return table

    def steps(self, spec: str) -> pd.DataFrame:
        return pd.read_parquet(self.path / STEPS / f"{file_name(spec)}.parquet")


def _difference(old: object, new: dict[str, object]) -> str:
    if not isinstance(old, dict):
        return "unreadable settings"
    changed = [k for k in new if old.get(k) != new[k]]
    return ", ".join(f"{k} {_short(old.get(k))} there, {_short(new[k])} now" for k in changed)


def _short(value: object) -> str:
    if isinstance(value, list) and len(value) > 3:
        return f"[{value[0]} ... {value[-1]}] ({len(value)})"
    return repr(value)


def run_study(
    folder: StudyFolder,
    engine: Engine | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> pd.DataFrame:
    """Every individual not yet on disk, as tasks on ``engine`` (here when None); each result is
    written as it arrives, so that an interrupted study resumes. Returns the gathered table
    (``population.parquet``)."""
    todo = [s for s in folder.config.robots if s not in folder.done()]
    total, finished = len(folder.config.robots), len(folder.config.robots) - len(todo)
    report = progress or (lambda done, total: None)
    c = folder.config
    jobs = [(spec, c.minutes, c.seed, c.base) for spec in todo]
    report(finished, total)
    for i, result in (engine or Engine()).results_as_completed(study_individual, jobs):
        folder.record(todo[i], result)
        finished += 1
        report(finished, total)
    table = folder.table()
    write_table(table, folder.path / TABLE)
    return table
