"""``stepcast reproduce``: the paper's experiments on both robots, from simulation to report.

Stages: simulate (both robots in parallel processes), steps (capture -> footsteps), fit, experiments,
planning, figures, report. Everything lands in one output directory, written atomically.
``metrics.json`` holds no timings, so the same seed gives the same file on the same machine and
build; the report lists the time of each stage. Schema of ``metrics.json``: ``docs/metrics.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from stepcast.atomic import atomic_directory, write_json, write_table
from stepcast.errors import InvalidConfigError
from stepcast.gait.control import GaitConfig
from stepcast.plan.footstep_model import FEEDBACK_COMMAND_LIMIT
from stepcast.pool import results, worker_pool
from stepcast.predict.base import Predictor
from stepcast.predict.fit import FittedModel, fit_predictor
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.validation import (
    BASELINE_PREDICTORS,
    PREDICTORS,
    Errors,
    evaluate,
    make_predictors,
    usable_steps,
)
from stepcast.report.experiments import (
    dead_reckoning,
    drift,
    drift_limits,
    learning_curve,
    model_comparison,
    paper_step_sizes,
    paper_table,
    residual_correlations,
    step_sizes,
)
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import BodyPlan
from stepcast.sim.robots import load_robot

METRICS_FORMAT = "stepcast-metrics/1"
#: The learned model the planners use, for the target they need (the closed loop steps from where
#: each foot landed): the best shipped model for dead reckoning (docs/predictors.md).
PLANNING_MODEL = ("hybrid", "footprint")
#: Fields of ``ReproduceConfig`` that ``metrics["config"]`` leaves out (``metrics["feedback"]``).
_FEEDBACK_CONFIG = ("feedback", "feedback_command_limit")
FEEDBACK_SUFFIX = "feedback"  # sessions and models with feedback: ``<robot>-feedback-...``


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class ReproduceConfig:
    minutes: float = 5.0  # simulated walking per robot [min]
    seed: int = 1
    robots: tuple[str, ...] = ("ariane", "conny")
    transfer_steps: int = 500
    learning_sizes: tuple[int, ...] = (20, 50, 100, 200, 500, 1000)
    planning_targets: int = 100  # random targets per robot for the footstep planner
    workers: int = dataclasses.field(default_factory=available_cores)  # processes to use
    #: also walk every robot with trunk-attitude feedback (the shipped gains) and report it beside
    #: the open loop; its settings are in ``metrics["feedback"]``, not in ``metrics["config"]``
    feedback: bool = True
    #: the planners' largest |g|_1 with feedback on (open loop: ``COMMAND_LIMIT``)
    feedback_command_limit: float = FEEDBACK_COMMAND_LIMIT
    #: robots nobody here designed, a second group with its own gait: the paper's experiments on
    #: them (transfer between them included) and the planners on the first; skipped, with one
    #: line, where their model file is not found (``sim.robots.find_op3``)
    imported: tuple[str, ...] = ("op3", "op3:worn")

    def __post_init__(self) -> None:
        if not 0 < self.feedback_command_limit <= 3:
            raise InvalidConfigError(
                f"feedback_command_limit={self.feedback_command_limit}; valid: more than 0, at most 3"
            )
        if not 0 < self.minutes <= 60:
            raise InvalidConfigError(f"minutes={self.minutes}; valid: more than 0, at most 60")
        if len(self.robots) < 1:
            raise InvalidConfigError("reproduce needs at least one robot")
        if not isinstance(self.workers, int) or self.workers < 1:
            raise InvalidConfigError(f"workers={self.workers!r}; valid: a whole number from 1")

    @classmethod
    def quick(cls, seed: int = 1) -> ReproduceConfig:
        return cls(
            minutes=0.6,
            seed=seed,
            transfer_steps=100,
            learning_sizes=(20, 50, 100),
            planning_targets=6,
        )


@dataclass(frozen=True)
class Experiments:
    """The paper's experiments on the usable steps of every robot."""

    table: list[dict[str, object]]  # rows of the paper's table (``experiments.paper_table``)
    correlations: dict[str, dict[str, float]]  # paper Table 1
    models: dict[str, dict[str, float]]  # the lines against richer models
    learning_curve: dict[int, dict[str, float]]
    drift_5s: dict[str, dict[str, float]]
    step_size: dict[str, float]
    sizes: NDArray[np.float64]  # per step [m], for the figures
    errors: dict[str, Errors]  # per step, of predictors fitted on all the steps
    predictors: dict[str, Predictor]  # those predictors
    #: the paper table's rows with the calibrated kinematic baseline and the richer models
    baseline_table: list[dict[str, object]] = dataclasses.field(default_factory=list)
    #: paper Table 1 from residuals of models fitted on the other time blocks
    correlations_held_out: dict[str, dict[str, float]] = dataclasses.field(default_factory=dict)
    #: per robot, model/target, horizon: cross-validated drift (``experiments.dead_reckoning``)
    dead_reckoning: dict[str, dict] = dataclasses.field(default_factory=dict)
    #: per robot: what limits the drift of the footprint models (``experiments.drift_limits``)
    drift_limits: dict[str, dict] = dataclasses.field(default_factory=dict)

    def metrics(self) -> dict[str, object]:
        return {
            "table": self.table,
            "correlations": self.correlations,
            "models": self.models,
            "learning_curve": self.learning_curve,
            "drift_5s": self.drift_5s,
            "step_size": self.step_size,
            "correlations_held_out": self.correlations_held_out,
            "baseline_table": self.baseline_table,
            "dead_reckoning": self.dead_reckoning,
            "drift_limits": self.drift_limits,
        }


@dataclass(frozen=True)
class Planning:
    summary: dict[str, dict[str, dict[str, object]]]  # ``planning.summarise_planning``
    rows: list[dict[str, object]]  # one per walk


@dataclass(frozen=True)
class Feedback:
    """The robots walked with trunk-attitude feedback beside the open loop (``metrics["feedback"]``)."""

    metrics: dict[str, object]
    steps: pd.DataFrame  # the usable steps with feedback on
    planning: Planning  # the planners with feedback on


@dataclass(frozen=True)
class Results:
    """Everything one run of ``reproduce`` found; ``metrics`` is what ``metrics.json`` holds."""

    config: ReproduceConfig
    metrics: dict[str, object]
    steps: pd.DataFrame  # the usable steps
    gaits: dict[str, GaitConfig]
    experiments: Experiments
    planning: Planning
    times: dict[str, float]  # [s] per stage
    feedback: Feedback | None = None  # with ``config.feedback``
    imported: Imported | None = None  # with ``config.imported`` and their model found


@dataclass(frozen=True)
class Imported:
    """The robots nobody here designed, as their own group (``metrics["imported"]``)."""

    metrics: dict[str, object]
    steps: pd.DataFrame
    gaits: dict[str, GaitConfig]
    experiments: Experiments
    planning: Planning


class _Stages:
    """Times each stage and reports it to an optional progress callback."""

    def __init__(self, report: Callable[[str, str], None] | None) -> None:
        self.times: dict[str, float] = {}
        self.report = report or (lambda stage, state: None)

    def run(self, name: str, work: Callable[[], object]) -> object:
        self.report(name, "start")
        start = time.perf_counter()
        result = work()
        self.times[name] = time.perf_counter() - start
        self.report(name, "done")
        return result


def with_feedback(individual: Individual) -> Individual:
    """The individual walking with the shipped trunk-attitude feedback."""
    return dataclasses.replace(individual, gait=individual.gait.with_feedback())


def _simulate_one(robot: str, minutes: float, seed: int, out: str, feedback: bool) -> str:
    from stepcast.sim.session import walk_session

    individual = load_robot(robot)
    walk_session(with_feedback(individual) if feedback else individual, minutes, seed, Path(out))
    return out


def file_stem(robot: str) -> str:
    """A robot's name in file names (``op3:worn`` -> ``op3-worn``)."""
    return robot.replace(":", "-")


def simulate_sessions(
    config: ReproduceConfig, folder: Path, imported: tuple[str, ...] = ()
) -> tuple[list[Path], list[Path], list[Path]]:
    """One session per robot, one more with feedback (``config.feedback``), and one per
    ``imported`` robot, in parallel processes; returns the open-loop, the feedback and the
    imported robots' sessions."""
    jobs = [(robot, False, f"{robot}-{config.seed}") for robot in config.robots]
    if config.feedback:
        jobs += [(r, True, f"{r}-{FEEDBACK_SUFFIX}-{config.seed}") for r in config.robots]
    jobs += [(r, False, f"{file_stem(r)}-{config.seed}") for r in imported]
    # the longest first, so that no worker is left with one at the end
    order = sorted(range(len(jobs)), key=lambda i: (jobs[i][0] not in imported, i))
    with worker_pool(min(config.workers, len(jobs))) as pool:
        futures = {
            i: pool.submit(
                _simulate_one,
                jobs[i][0],
                config.minutes,
                config.seed,
                str(folder / jobs[i][2]),
                jobs[i][1],
            )
            for i in order
        }
        done = dict(zip(order, results([futures[i] for i in order]), strict=True))
    paths = [Path(done[i]) for i in range(len(jobs))]
    n = len(config.robots)
    m = 2 * n if config.feedback else n
    return paths[:n], paths[n:m], paths[m:]


Extracted = tuple[pd.DataFrame, dict[str, dict]]  # the steps, and detection per session


def _extract_one(directory: str) -> tuple[pd.DataFrame, dict[str, float]]:
    from stepcast.sim.session import detection_report, session_steps

    return session_steps(Path(directory)), detection_report(Path(directory))


def extract_sessions(directories: list[Path], workers: int = 1) -> Extracted:
    """The steps of every session, and its step detection against ground truth; the sessions in
    ``workers`` processes (the same tables for any number)."""
    return extract_groups([directories], workers)[0]


def extract_groups(groups: list[list[Path]], workers: int = 1) -> list[Extracted]:
    """``extract_sessions`` of each group of sessions, all of them in one pool of ``workers``
    processes; a table per group (their columns may differ: feedback steps have more)."""
    flat = [d for group in groups for d in group]
    if workers > 1 and len(flat) > 1:
        with worker_pool(min(workers, len(flat))) as pool:
            found = results([pool.submit(_extract_one, str(d)) for d in flat])
    else:
        found = [_extract_one(str(d)) for d in flat]
    out, at = [], 0
    for group in groups:
        mine, at = found[at : at + len(group)], at + len(group)
        if not group:
            out.append((pd.DataFrame(), {}))
            continue
        steps = pd.concat([f[0] for f in mine], ignore_index=True)
        out.append((steps, {d.name: f[1] for d, f in zip(group, mine, strict=True)}))
    return out


def run_experiments(
    steps: pd.DataFrame,
    gaits: dict[str, GaitConfig],
    config: ReproduceConfig,
    rng,
    dims: BodyPlan = NOMINAL,
) -> Experiments:
    """The paper's table, Table 1, richer models, learning curve, drift and step sizes, for
    robots of one nominal body ``dims``."""
    pooled_gait = gaits[config.robots[0]]
    same_config = len({gaits[r] for r in config.robots}) == 1
    sizes = step_sizes(steps, pooled_gait, dims)
    predictors = make_predictors(steps, pooled_gait, dims=dims)
    errs = evaluate(predictors, steps)
    same_folds = copy.deepcopy(rng)  # the baseline table's random folds are the paper table's
    table = paper_table(steps, gaits, rng, config.transfer_steps, dims=dims) if same_config else []
    baselines = (
        paper_table(
            steps,
            gaits,
            same_folds,
            config.transfer_steps,
            names=BASELINE_PREDICTORS,
            dims=dims,
        )
        if same_config
        else []
    )
    correlations = residual_correlations(steps, pooled_gait)
    models = model_comparison(steps, pooled_gait, rng)
    curve = learning_curve(steps, pooled_gait, list(config.learning_sizes), rng)
    return Experiments(
        table=table,
        correlations=correlations,
        models=models,
        learning_curve=curve,
        drift_5s=drift(steps, predictors),
        step_size={
            **paper_step_sizes(steps, pooled_gait, dims),
            "mean_cm": float(100 * sizes.mean()),
            **{
                f"{name}_error_share": float(errs[name][0].mean() / sizes.mean())
                for name in PREDICTORS
            },
        },
        sizes=sizes,
        errors=errs,
        predictors=predictors,
        baseline_table=baselines,
        correlations_held_out=residual_correlations(
            steps.sort_values(["robot", "session", "time"], kind="stable").reset_index(drop=True),
            pooled_gait,
            held_out=True,
        ),
        dead_reckoning=dead_reckoning(steps, gaits, dims),
        drift_limits={
            robot: drift_limits(steps[steps["robot"] == robot], gaits[robot], dims)
            for robot in config.robots
        },
    )


def run_planning(
    models: dict[str, FittedModel], gaits: dict[str, GaitConfig], config: ReproduceConfig
) -> Planning:
    """The planners with each robot's learned footprint model (``PLANNING_MODEL``) and the
    kinematic model, and the naive controller, on the same random targets."""
    from stepcast.report.planning import evaluate_planning, summarise_planning

    predictors = {
        robot: {"learned": model.predictor, "kinematic": KinematicPredictor(gaits[robot])}
        for robot, model in models.items()
    }
    rows = evaluate_planning(predictors, config.planning_targets, config.seed, config.workers)
    return Planning(summarise_planning(rows), rows)


PLANNERS = ("planner, learned model", "planner, kinematic model")  # walked with feedback on


def _walked(directory: Path) -> dict[str, object]:
    from stepcast.sim.session import read_metadata

    summary = read_metadata(directory)["summary"]
    return {k: summary[k] for k in ("steps", "falls", "stumbles")}


def run_feedback(
    open_steps: pd.DataFrame,
    feedback_steps: pd.DataFrame,
    sessions: tuple[list[Path], list[Path]],
    individuals: dict[str, Individual],
    config: ReproduceConfig,
    models_folder: Path,
) -> Feedback:
    """Open loop and feedback side by side, per robot: falls, every predictor's per-step error
    and 5-s drift, which feedback inputs matter, and the planners walked with feedback on (their
    learned model fitted on the feedback steps, saved as ``<robot>-feedback-footprint.json``)."""
    from stepcast.report.feedback import compare_predictors, feedback_inputs
    from stepcast.report.planning import evaluate_planning, summarise_planning

    walkers = {robot: with_feedback(ind) for robot, ind in individuals.items()}
    per_robot: dict[str, object] = {}
    for robot, open_dir, fb_dir in zip(config.robots, *sessions, strict=True):
        mine_open = open_steps[open_steps["robot"] == robot]
        mine_fb = feedback_steps[feedback_steps["robot"] == robot]
        per_robot[robot] = {
            "walked": {"open_loop": _walked(open_dir), "feedback": _walked(fb_dir)},
            "predictors": {
                "open_loop": compare_predictors(mine_open, individuals[robot].gait),
                "feedback": compare_predictors(mine_fb, walkers[robot].gait),
            },
            "inputs": {
                target: feedback_inputs(mine_fb, walkers[robot].gait, target)
                for target in ("paper", "footprint")
            },
        }
    model, target = PLANNING_MODEL
    predictors = {}
    for robot, walker in walkers.items():
        fitted = fit_predictor(feedback_steps, walker, model=model, target=target)
        fitted.save(models_folder / f"{robot}-{FEEDBACK_SUFFIX}-{target}.json")
        predictors[robot] = {
            "learned": fitted.predictor,
            "kinematic": KinematicPredictor(walker.gait),
        }
    rows = evaluate_planning(
        predictors,
        config.planning_targets,
        config.seed,
        config.workers,
        individuals=walkers,
        methods=PLANNERS,
        command_limit=config.feedback_command_limit,
    )
    planning = Planning(summarise_planning(rows), rows)
    metrics = {
        "gains": next(iter(walkers.values())).gait.feedback_gains,
        "command_limit": config.feedback_command_limit,
        "robots": per_robot,
        "planning": {"summary": planning.summary},
    }
    return Feedback(metrics, feedback_steps, planning)


def imported_robots(config: ReproduceConfig) -> tuple[str, ...]:
    """``config.imported``, or none with one line on stderr where the OP3's model is not found."""
    from stepcast.sim.robots import OP3_HINT, op3_available

    needs_op3 = any(r == "op3" or r.startswith("op3:") for r in config.imported)
    if needs_op3 and not op3_available():
        print(f"stepcast reproduce: the OP3 rows are skipped: {OP3_HINT}", file=sys.stderr)
        return ()
    return config.imported


def run_imported(
    robots: tuple[str, ...],
    directories: list[Path],
    config: ReproduceConfig,
    out: Path,
    extracted: Extracted | None = None,
) -> Imported:
    """The paper's experiments on the imported robots (one gait between them, so the transfer
    between them is measured as between ariane and conny), their models in ``out/models``
    (``<robot>.json`` and ``<robot>-footprint.json``, ``:`` written ``-``), their steps in
    ``out/steps-imported.parquet``, and the planners walked on the first of them; ``extracted``:
    the sessions' steps and detection, where the caller has them."""
    from stepcast.report.planning import evaluate_planning, summarise_planning

    individuals = {r: load_robot(r) for r in robots}
    bodies = {ind.dimensions for ind in individuals.values()}
    if len(bodies) != 1:
        raise InvalidConfigError(
            f"imported robots {', '.join(robots)}: the group needs one nominal body (one model file)"
        )
    gaits = {r: ind.gait for r, ind in individuals.items()}
    all_steps, detection = extracted or extract_sessions(directories, config.workers)
    write_table(all_steps, out / "steps-imported.parquet")
    steps = usable_steps(all_steps)
    group = dataclasses.replace(config, robots=robots)
    model, target = PLANNING_MODEL
    predictors = {}
    for robot, individual in individuals.items():
        fit_predictor(steps, individual).save(out / "models" / f"{file_stem(robot)}.json")
        fitted = fit_predictor(steps, individual, model=model, target=target)
        fitted.save(out / "models" / f"{file_stem(robot)}-{target}.json")
        predictors[robot] = {
            "learned": fitted.predictor,
            "kinematic": KinematicPredictor(individual.gait, individual.dimensions),
        }
    experiments = run_experiments(
        steps, gaits, group, np.random.default_rng([config.seed, 2]), bodies.pop()
    )
    planned = robots[0]  # the first, the nominal OP3: the planners need a walk that stays up
    rows = evaluate_planning(
        {planned: predictors[planned]},
        config.planning_targets,
        config.seed,
        config.workers,
        individuals={planned: individuals[planned]},
        methods=PLANNERS,  # the naive controller's walks are the longest, and the time is short
    )
    planning = Planning(summarise_planning(rows), rows)
    write_table(pd.DataFrame(rows), out / "planning-imported.parquet")
    metrics = {
        "robots": list(robots),
        "steps": step_counts(all_steps, steps, robots),
        "detection": detection,
        "walked": {d.name: _walked(d) for d in directories},
        **experiments.metrics(),
        "planning": {"summary": planning.summary},
    }
    return Imported(metrics, steps, gaits, experiments, planning)


def step_counts(
    detected: pd.DataFrame, usable: pd.DataFrame, robots: tuple[str, ...]
) -> dict[str, object]:
    """``metrics["steps"]``: steps detected, usable, and usable per robot."""
    per_robot = {robot: int((usable["robot"] == robot).sum()) for robot in robots}
    return {"detected": len(detected), "usable": len(usable), "per_robot": per_robot}


def _jsonable(value: object) -> object:
    """JSON keys are strings (the learning curve's are step counts)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    return value


def reproduce(
    out: Path,
    config: ReproduceConfig | None = None,
    report: Callable[[str, str], None] | None = None,
) -> Results:
    """Run every stage and write the results directory ``out``; returns what it found."""
    from stepcast import __version__
    from stepcast.report.document import write_figures, write_report

    config = config or ReproduceConfig()
    imported = imported_robots(config)
    individuals: dict[str, Individual] = {r: load_robot(r) for r in config.robots}
    gaits = {robot: ind.gait for robot, ind in individuals.items()}
    stages = _Stages(report)
    total_start = time.perf_counter()
    # one thread per process for BLAS and OpenMP (scikit-learn's trees): the work is spread over
    # processes, and on these small problems a thread pool cost 2.6 x the time of one thread
    # (same numbers) and kept an interrupt waiting while its threads spun on a loaded machine
    with threadpool_limits(1), atomic_directory(Path(out)) as tmp:
        (tmp / "sessions").mkdir()
        sessions = stages.run(
            "simulate", lambda: simulate_sessions(config, tmp / "sessions", imported)
        )
        # every session's steps in one pool: each on one core, they took 17-30 s one by one
        extracted = stages.run("steps", lambda: extract_groups(list(sessions), config.workers))
        all_steps, detection = extracted[0]
        write_table(all_steps, tmp / "steps.parquet")
        steps = usable_steps(all_steps)
        feedback_steps = None
        if config.feedback:
            all_fb, detection_fb = extracted[1]
            write_table(all_fb, tmp / "steps-feedback.parquet")
            feedback_steps = usable_steps(all_fb)
        rng = np.random.default_rng(config.seed)

        def fit() -> dict[str, FittedModel]:
            (tmp / "models").mkdir()
            models = {robot: fit_predictor(steps, individuals[robot]) for robot in config.robots}
            for robot, model in models.items():
                model.save(tmp / "models" / f"{robot}.json")
            return models

        def fit_footprint() -> dict[str, FittedModel]:
            model, target = PLANNING_MODEL
            models = {
                robot: fit_predictor(steps, individuals[robot], model=model, target=target)
                for robot in config.robots
            }
            for robot, fitted in models.items():
                fitted.save(tmp / "models" / f"{robot}-{target}.json")
            return models

        stages.run("fit", fit)
        footprint_models = stages.run("fit footprint", fit_footprint)
        experiments = stages.run("experiments", lambda: run_experiments(steps, gaits, config, rng))
        planning = stages.run("planning", lambda: run_planning(footprint_models, gaits, config))
        write_table(pd.DataFrame(planning.rows), tmp / "planning.parquet")
        imported_metrics = None
        if imported:
            imported_metrics = stages.run(
                "imported robots",
                lambda: run_imported(imported, sessions[2], config, tmp, extracted[2]),
            )
        feedback = None
        if feedback_steps is not None:
            feedback = stages.run(
                "feedback",
                lambda: run_feedback(
                    steps, feedback_steps, sessions[:2], individuals, config, tmp / "models"
                ),
            )
            feedback.metrics["detection"] = detection_fb
            write_table(pd.DataFrame(feedback.planning.rows), tmp / "planning-feedback.parquet")
        metrics = _jsonable(
            {
                "format": METRICS_FORMAT,
                # the figures are the same for any number of workers, so it is not recorded
                "config": {
                    k: v
                    for k, v in dataclasses.asdict(config).items()
                    if k != "workers" and k not in _FEEDBACK_CONFIG
                },
                "stepcast": __version__,
                "steps": step_counts(all_steps, steps, config.robots),
                "detection": detection,
                **experiments.metrics(),
                "planning": {"summary": planning.summary},
                **({"feedback": feedback.metrics} if feedback is not None else {}),
                **({"imported": imported_metrics.metrics} if imported_metrics else {}),
            }
        )
        write_json(tmp / "metrics.json", metrics)
        results = Results(
            config,
            metrics,
            steps,
            gaits,
            experiments,
            planning,
            stages.times,
            feedback,
            imported_metrics,
        )
        stages.run("figures", lambda: write_figures(tmp / "figures", results))
        stages.times["total"] = time.perf_counter() - total_start
        write_report(tmp, results)
    return results


__all__ = ["ReproduceConfig", "Results", "reproduce"]
