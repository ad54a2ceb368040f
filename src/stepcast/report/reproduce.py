"""``stepcast reproduce``: the paper's experiments on both robots, from simulation to report.

Stages: simulate (both robots in parallel processes), steps (capture -> footsteps), fit, experiments,
planning, figures, report. Everything lands in one output directory, written atomically.
``metrics.json`` holds no timings, so the same seed gives the same file on the same machine and
build; the report lists the time of each stage. Schema of ``metrics.json``: ``docs/metrics.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from stepcast.atomic import atomic_directory, write_json, write_table
from stepcast.engine import Engine, open_engine
from stepcast.errors import InvalidConfigError
from stepcast.gait.control import GaitConfig
from stepcast.predict.fit import FittedModel, fit_predictor
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.validation import (
    BASELINE_PREDICTORS,
    PREDICTORS,
    evaluate,
    make_predictors,
    usable_steps,
)
from stepcast.report.experiments import (
    dead_reckoning,
    drift_limits,
    error_against_step_size,
    fitted_lines,
    learning_curve,
    model_comparison,
    paper_step_sizes,
    paper_table,
    residual_correlations,
    step_sizes,
)
from stepcast.report.results import (
    _FEEDBACK_CONFIG,
    FEEDBACK_SUFFIX,
    PLANNING_MODEL,
    Experiments,
    Feedback,
    Imported,
    Planning,
    ReproduceConfig,
    Results,
)
from stepcast.report.tables import about_run, metrics_document, tidy
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import BodyPlan
from stepcast.sim.robots import load_robot


class _Stages:
    """Times each stage and reports it to an optional progress callback."""

    def __init__(self, report: Callable[[str, object], None] | None) -> None:
        self.times: dict[str, float] = {}
        self.report = report or (lambda stage, state: None)

    def progress(self, name: str) -> Callable[[int, int], None]:
        """How far stage ``name`` is, as ``(done, total)``, to the progress callback."""
        return lambda done, total: self.report(name, (done, total))

    def run(self, name: str, work: Callable[[], object]) -> object:
        self.report(name, "start")
        start = time.perf_counter()
        result = work()
        self.times[name] = time.perf_counter() - start
        self.report(name, "done")
        return result


def _simulate_one(
    robot: str | Individual, minutes: float, seed: int, out: str, feedback: bool
) -> str:
    from stepcast.sim.session import walk_session

    individual = load_robot(robot) if isinstance(robot, str) else robot
    walk_session(individual.with_feedback() if feedback else individual, minutes, seed, Path(out))
    return out


def file_stem(robot: str) -> str:
    """A robot's name in file names (``op3:worn`` -> ``op3-worn``)."""
    return robot.replace(":", "-")


def simulate_sessions(
    config: ReproduceConfig,
    folder: Path,
    imported: tuple[str, ...] = (),
    engine: Engine | None = None,
    individuals: dict[str, Individual] | None = None,
) -> tuple[list[Path], list[Path], list[Path]]:
    """One session per robot, one more with feedback (``config.feedback``), and one per
    ``imported`` robot, as tasks on ``engine``; returns the open-loop, the feedback and the
    imported robots' sessions. ``individuals``: the robots of ``config.robots`` by name, where
    they are not to be loaded by it (a tuned robot of ``study``)."""
    jobs = [(robot, False, f"{robot}-{config.seed}") for robot in config.robots]
    if config.feedback:
        jobs += [(r, True, f"{r}-{FEEDBACK_SUFFIX}-{config.seed}") for r in config.robots]
    jobs += [(r, False, f"{file_stem(r)}-{config.seed}") for r in imported]
    folder.mkdir()
    # the longest first, so that no worker is left with one at the end
    order = sorted(range(len(jobs)), key=lambda i: (jobs[i][0] not in imported, i))
    given = individuals or {}
    tasks = [
        (given.get(jobs[i][0], jobs[i][0]), config.minutes, config.seed, str(folder / jobs[i][2]),
         jobs[i][1])
        for i in order
    ]  # fmt: skip
    found = (engine or Engine()).map(_simulate_one, tasks)
    done = dict(zip(order, found, strict=True))
    paths = [Path(done[i]) for i in range(len(jobs))]
    n = len(config.robots)
    m = 2 * n if config.feedback else n
    return paths[:n], paths[n:m], paths[m:]


Extracted = tuple[pd.DataFrame, dict[str, dict]]  # the steps, and detection per session


#: eq. 9 as the paper weighs it: height and velocity differences summed, tau = 1 s
PAPER_DETECTOR = {"velocity_weight": 1.0}


def _extract_one(directory: str) -> tuple[pd.DataFrame, dict[str, object]]:
    """A session's steps, and its step detection against the truth, with stepcast's weighting
    of eq. 9 and with the paper's (``PAPER_DETECTOR``) under ``"paper_weighting"``."""
    from stepcast.mocap.steps import StepDetector
    from stepcast.sim.session import detection_report, read_metadata, session_steps

    steps = session_steps(Path(directory))
    found = detection_report(Path(directory), steps=steps)
    paper = detection_report(Path(directory), StepDetector(**PAPER_DETECTOR))
    robot = read_metadata(Path(directory))["robot"]["name"]
    return steps, {**found, "robot": robot, "paper_weighting": paper}


def extract_sessions(directories: list[Path], engine: Engine | None = None) -> Extracted:
    """The steps of every session, and its step detection against ground truth; a task per
    session (the same tables on any engine)."""
    return extract_groups([directories], engine)[0]


def extract_groups(groups: list[list[Path]], engine: Engine | None = None) -> list[Extracted]:
    """``extract_sessions`` of each group of sessions, all of them as tasks on ``engine`` at
    once; a table per group (their columns may differ: feedback steps have more)."""
    flat = [d for group in groups for d in group]
    found = (engine or Engine()).map(_extract_one, [(str(d),) for d in flat])
    out, at = [], 0
    for group in groups:
        mine, at = found[at : at + len(group)], at + len(group)
        if not group:
            out.append((pd.DataFrame(), {}))
            continue
        steps = pd.concat([f[0] for f in mine], ignore_index=True)
        out.append((steps, {d.name: f[1] for d, f in zip(group, mine, strict=True)}))
    return out


def _call(work: Callable[..., object], *args: object, **kwargs: object) -> object:
    """A task: ``work(*args, **kwargs)``."""
    return work(*args, **kwargs)


def _drawn_experiments(
    steps: pd.DataFrame,
    gaits: dict[str, GaitConfig],
    config: ReproduceConfig,
    rng: np.random.Generator,
    dims: BodyPlan,
    same_config: bool,
) -> tuple[list, dict, dict]:
    """The experiments that draw their folds from ``rng``, one after another (one task): the
    paper's table, the richer models, the learning curve."""
    pooled_gait = gaits[config.robots[0]]
    table = paper_table(steps, gaits, rng, config.transfer_steps, dims=dims) if same_config else []
    models = model_comparison(steps, pooled_gait, rng)
    curve = learning_curve(steps, pooled_gait, list(config.learning_sizes), rng)
    return table, models, curve


def _in_sample(
    steps: pd.DataFrame, gait: GaitConfig, dims: BodyPlan
) -> tuple[NDArray[np.float64], dict, dict, dict]:
    """Step sizes, and every predictor fitted on all the steps with its errors (the figures)."""
    sizes = step_sizes(steps, gait, dims)
    predictors = make_predictors(steps, gait, dims=dims)
    return sizes, predictors, evaluate(predictors, steps)


def run_experiments(
    steps: pd.DataFrame,
    gaits: dict[str, GaitConfig],
    config: ReproduceConfig,
    rng: np.random.Generator,
    dims: BodyPlan = NOMINAL,
    engine: Engine | None = None,
) -> Experiments:
    """The paper's table, Table 1, richer models, learning curve, drift and step sizes, for
    robots of one nominal body ``dims``: independent experiments as tasks on ``engine``."""
    engine = engine or Engine()
    pooled_gait = gaits[config.robots[0]]
    same_config = len({gaits[r] for r in config.robots}) == 1
    same_folds = copy.deepcopy(rng)  # the baseline table's random folds are the paper table's
    shared = engine.share(steps)
    by_time = steps.sort_values(["robot", "session", "time"], kind="stable").reset_index(drop=True)
    jobs = [
        (_drawn_experiments, shared, gaits, config, rng, dims, same_config),
        (_in_sample, shared, pooled_gait, dims),
        (paper_step_sizes, shared, pooled_gait, dims),
        (fitted_lines, shared, pooled_gait),
        (residual_correlations, shared, pooled_gait),
        (functools.partial(residual_correlations, held_out=True), by_time, pooled_gait),
        (dead_reckoning, shared, gaits, dims),
    ]
    if same_config:
        jobs.append(
            (
                functools.partial(paper_table, names=BASELINE_PREDICTORS, dims=dims),
                shared,
                gaits,
                same_folds,
                config.transfer_steps,
            )
        )
    jobs += [(drift_limits, steps[steps["robot"] == r], gaits[r], dims) for r in config.robots]
    found = engine.map(_call, jobs)
    (table, models, curve), (sizes, predictors, errs), paper_sizes, lines = found[:4]
    found = found[:3] + found[4:]
    shares = {f"{n}_error_share": float(errs[n][0].mean() / sizes.mean()) for n in PREDICTORS}
    return Experiments(
        table=table,
        correlations=found[3],
        models=models,
        learning_curve=curve,
        step_size={**paper_sizes, "mean_cm": float(100 * sizes.mean()), **shares},
        sizes=sizes,
        errors=errs,
        predictors=predictors,
        baseline_table=found[6] if same_config else [],
        correlations_held_out=found[4],
        dead_reckoning=found[5],
        drift_limits=dict(zip(config.robots, found[-len(config.robots) :], strict=True)),
        lines=lines,
        error_vs_step_size=error_against_step_size(sizes, errs),
    )


def run_planning(
    models: dict[str, FittedModel],
    individuals: dict[str, Individual],
    config: ReproduceConfig,
    engine: Engine | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Planning:
    """The planners with each robot's learned footprint model (``PLANNING_MODEL``) and the
    kinematic model, and the naive controller, on the same random targets."""
    from stepcast.report.planning import evaluate_planning, summarise_planning

    predictors = {
        robot: {
            "learned": model.predictor,
            "kinematic": KinematicPredictor(individuals[robot].gait, individuals[robot].dimensions),
        }
        for robot, model in models.items()
    }
    rows = evaluate_planning(
        predictors,
        config.planning_targets,
        config.seed,
        engine,
        individuals=individuals,
        progress=progress,
    )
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
    engine: Engine | None = None,
) -> Feedback:
    """Open loop and feedback side by side, per robot: falls, every predictor's per-step error
    and 5-s drift, which feedback inputs matter, and the planners walked with feedback on (their
    learned model fitted on the feedback steps, saved as ``<robot>-feedback-footprint.json``)."""
    from stepcast.report.feedback import compare_predictors, feedback_inputs
    from stepcast.report.planning import evaluate_planning, summarise_planning

    walkers = {robot: ind.with_feedback() for robot, ind in individuals.items()}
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
        engine,
        individuals=walkers,
        methods=PLANNERS,
        command_limit=config.feedback_command_limit,
    )
    planning = Planning(summarise_planning(rows), rows)
    metrics = {
        "gains": next(iter(walkers.values())).gait.feedback_gains,
        "command_limit": config.feedback_command_limit,
        "robots": per_robot,
        "planning": planning.metrics(),
    }
    return Feedback(metrics, feedback_steps, planning)


def _soccer_robots(
    footprint: dict[str, FittedModel],
    individuals: dict[str, Individual],
    imported: tuple[str, ...],
    config: ReproduceConfig,
    models_folder: Path,
) -> tuple[dict[str, Individual], dict[str, dict[str, object]], dict[str, dict[str, str]]]:
    """The robots that walk onto a ball and kick one: ``config.robots`` with feedback where the
    run has it (their learned models fitted on those steps) and the first of ``imported``, open
    loop; per robot its individual, its learned and kinematic predictors, its group and mode."""
    from stepcast.predict.model_file import load_model
    from stepcast.report.tables import DESIGNED, FEEDBACK, IMPORTED, OPEN_LOOP

    walkers, predictors, about = {}, {}, {}
    _, target = PLANNING_MODEL
    for robot, individual in individuals.items():
        if config.feedback:
            individual = individual.with_feedback()
            path = models_folder / f"{robot}-{FEEDBACK_SUFFIX}-{target}.json"
            learned = load_model(path, individual.gait)
        else:
            learned = footprint[robot].predictor
        walkers[robot] = individual
        predictors[robot] = {"learned": learned}
        about[robot] = {"group": DESIGNED, "mode": FEEDBACK if config.feedback else OPEN_LOOP}
    for robot in imported[:1]:
        walkers[robot] = load_robot(robot)
        path = models_folder / f"{file_stem(robot)}-{target}.json"
        predictors[robot] = {"learned": load_model(path, walkers[robot].gait)}
        about[robot] = {"group": IMPORTED, "mode": OPEN_LOOP}
    for robot, individual in walkers.items():
        predictors[robot]["kinematic"] = KinematicPredictor(individual.gait, individual.dimensions)
    return walkers, predictors, about


def run_soccer(
    task: str,
    footprint: dict[str, FittedModel],
    individuals: dict[str, Individual],
    imported: tuple[str, ...],
    config: ReproduceConfig,
    models_folder: Path,
    engine: Engine | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Planning, dict[str, dict[str, str]]]:
    """On ``_soccer_robots``, every method ``task``: "ball", stepping onto a tennis ball
    (``planning.evaluate_planning`` with a ball, ``config.ball_placements`` per robot and
    method), or "kick", kicking a KidSize ball toward a goal around 0-3 other robots
    (``kick.evaluate_kicks``, ``config.kicks``); returns the walks and, per robot, its group
    and mode (``metrics[task]["robots"]``)."""
    from stepcast.report.kick import evaluate_kicks, summarise_kicks
    from stepcast.report.planning import evaluate_planning, summarise_ball
    from stepcast.sim.ball import TENNIS_BALL

    walkers, predictors, about = _soccer_robots(
        footprint, individuals, imported, config, models_folder
    )
    if task == "kick":
        rows = evaluate_kicks(predictors, walkers, config.kicks, config.seed, engine,
                              progress=progress)  # fmt: skip
        return Planning(summarise_kicks(rows), rows), about
    rows = evaluate_planning(predictors, config.ball_placements, config.seed, engine,
                             individuals=walkers, progress=progress, ball=TENNIS_BALL)  # fmt: skip
    return Planning(summarise_ball(rows), rows), about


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
    engine: Engine | None = None,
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
    all_steps, detection = extracted or extract_sessions(directories, engine)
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
        steps, gaits, group, np.random.default_rng([config.seed, 2]), bodies.pop(), engine
    )
    planned = robots[0]  # the first, the nominal OP3: the planners need a walk that stays up
    rows = evaluate_planning(
        {planned: predictors[planned]},
        config.planning_targets,
        config.seed,
        engine,
        individuals={planned: individuals[planned]},
        methods=PLANNERS,  # the naive controller's walks are the longest, and the time is short
    )
    planning = Planning(summarise_planning(rows), rows)
    write_table(pd.DataFrame(rows), out / "planning-imported.parquet")
    metrics = {
        "robots": list(robots),
        "steps": step_counts(all_steps, steps, robots),
        "detection": detection,
        "walked": {r: _walked(d) for r, d in zip(robots, directories, strict=True)},
        **experiments.metrics(),
        "planning": planning.metrics(),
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


def _fit_models(
    steps: pd.DataFrame, individuals: dict[str, Individual], folder: Path, model: str, target: str
) -> dict[str, FittedModel]:
    """Each robot's ``model`` for ``target`` fitted on ``steps``, saved in ``folder``
    (``<robot>.json`` for the paper's lines, else ``<robot>-<target>.json``)."""
    folder.mkdir(exist_ok=True)
    name = (
        "{robot}.json" if (model, target) == ("lines", "paper") else "{robot}-" + target + ".json"
    )
    models = {}
    for robot, individual in individuals.items():
        models[robot] = fit_predictor(steps, individual, model=model, target=target)
        models[robot].save(folder / name.format(robot=robot))
    return models


def _metrics(
    config: ReproduceConfig,
    extracted: Extracted,
    steps: pd.DataFrame,
    experiments: Experiments,
    planning: Planning,
    feedback: Feedback | None,
    imported: Imported | None,
    ball: tuple[Planning, dict[str, dict[str, str]]] | None = None,
    kick: tuple[Planning, dict[str, dict[str, str]]] | None = None,
) -> dict[str, object]:
    """Every measured number, nested by experiment (``Results.metrics``); ``report.tables.tidy``
    makes ``metrics.json`` and ``tables.parquet`` of it (``docs/metrics.md``)."""
    from stepcast import __version__

    all_steps, detection = extracted
    return _jsonable(
        {
            "config": {
                k: v for k, v in dataclasses.asdict(config).items() if k not in _FEEDBACK_CONFIG
            },
            "stepcast": __version__,
            "steps": step_counts(all_steps, steps, config.robots),
            "detection": detection,
            **experiments.metrics(),
            "planning": planning.metrics(),
            **({"feedback": feedback.metrics} if feedback is not None else {}),
            **({"imported": imported.metrics} if imported else {}),
            **({"ball": {**ball[0].metrics(), "robots": ball[1]}} if ball else {}),
            **({"kick": {**kick[0].metrics(), "robots": kick[1]}} if kick else {}),
        }
    )


def reproduce(
    out: Path,
    config: ReproduceConfig | None = None,
    report: Callable[[str, object], None] | None = None,
    engine: Engine | None = None,
    individuals: dict[str, Individual] | None = None,
    files: dict[str, str] | None = None,
) -> Results:
    """Run every stage and write the results directory ``out``; returns what it found. The
    parallel stages run on ``engine`` (a local cluster of every core when None).
    ``individuals``: ``config.robots`` by name where they are not loaded by it; ``files``: text
    files written into ``out`` beside the results (``study``'s tuned robot file)."""
    from stepcast.atomic import write_toml
    from stepcast.report.document import write_figures, write_report

    config = config or ReproduceConfig()
    if engine is None:
        with open_engine() as engine:
            return reproduce(out, config, report, engine, individuals, files)
    imported = imported_robots(config)
    given = individuals or {}
    individuals = {r: given[r] if r in given else load_robot(r) for r in config.robots}
    gaits = {robot: ind.gait for robot, ind in individuals.items()}
    bodies = {ind.dimensions for ind in individuals.values()}
    if len(bodies) != 1:
        raise InvalidConfigError(
            f"robots {', '.join(config.robots)}: the group needs one nominal body (one design or "
            "one model file)"
        )
    dims = bodies.pop()
    stages, total_start = _Stages(report), time.perf_counter()
    # one thread for BLAS and OpenMP here too (scikit-learn's trees): on these small problems a
    # thread pool cost 2.6 x the time of one thread, with the same numbers
    with threadpool_limits(1), atomic_directory(Path(out)) as tmp:
        for name, text in (files or {}).items():
            write_toml(tmp / name, text)
        sessions = stages.run(
            "simulate",
            lambda: simulate_sessions(config, tmp / "sessions", imported, engine, individuals),
        )
        extracted = stages.run("steps", lambda: extract_groups(list(sessions), engine))
        write_table(extracted[0][0], tmp / "steps.parquet")
        steps = usable_steps(extracted[0][0])
        stages.run("fit", lambda: _fit_models(steps, individuals, tmp / "models", "lines", "paper"))
        footprint = stages.run(
            "fit footprint",
            lambda: _fit_models(steps, individuals, tmp / "models", *PLANNING_MODEL),
        )
        rng = np.random.default_rng(config.seed)
        experiments = stages.run(
            "experiments", lambda: run_experiments(steps, gaits, config, rng, dims, engine)
        )
        planning = stages.run(
            "planning",
            lambda: run_planning(
                footprint, individuals, config, engine, stages.progress("planning")
            ),
        )
        write_table(pd.DataFrame(planning.rows), tmp / "planning.parquet")
        found = None
        if imported:
            of_imported = (imported, sessions[2], config, tmp, extracted[2], engine)
            found = stages.run("imported robots", lambda: run_imported(*of_imported))
        feedback = None
        if config.feedback:
            write_table(extracted[1][0], tmp / "steps-feedback.parquet")
            with_fb = (steps, usable_steps(extracted[1][0]), sessions[:2], individuals, config)
            feedback = stages.run(
                "feedback", lambda: run_feedback(*with_fb, tmp / "models", engine)
            )
            feedback.metrics["detection"] = extracted[1][1]
            write_table(pd.DataFrame(feedback.planning.rows), tmp / "planning-feedback.parquet")
        soccer = {}  # the tennis ball's walks and the kicks, where the config asks for them
        for task, asked in (("ball", config.ball_placements), ("kick", config.kicks)):
            if asked:
                of_task = (task, footprint, individuals, imported if found else (), config,
                           tmp / "models", engine, stages.progress(task))  # fmt: skip
                soccer[task] = stages.run(task, lambda of_task=of_task: run_soccer(*of_task))
                write_table(pd.DataFrame(soccer[task][0].rows), tmp / f"{task}.parquet")
        ball, kick = soccer.get("ball"), soccer.get("kick")
        metrics = _metrics(
            config, extracted[0], steps, experiments, planning, feedback, found, ball, kick
        )
        table = tidy(metrics)
        write_table(table, tmp / "tables.parquet")
        write_json(tmp / "metrics.json", metrics_document(table, about_run(metrics)))
        results = Results(
            config, metrics, steps, gaits, experiments, planning, stages.times, feedback, found,
            ball[0] if ball else None, table,
        )  # fmt: skip
        stages.run("figures", lambda: write_figures(tmp / "figures", results))
        stages.times["total"] = time.perf_counter() - total_start
        write_report(tmp, table, about_run(metrics), stages.times)
    return results


def needs_gait(robot: str) -> bool:
    """Whether a robot spec has no gait of its own yet: a model file alone, or a robot file of a
    model without a ``[gait]`` table."""
    from stepcast.robot.individuals import read_robot_toml

    path = Path(robot)
    if path.suffix.lower() == ".xml":
        return True
    if path.suffix == ".toml" and path.is_file():
        data = read_robot_toml(path)
        return "mjcf" in data and "gait" not in data
    return False


def study(
    robot: str,
    out: Path,
    minutes: float = 5.0,
    seed: int = 1,
    targets: int = 100,
    servo_scale: float | None = None,
    rounds: int = 12,
    report: Callable[[str, object], None] | None = None,
    engine: Engine | None = None,
    population: int | None = None,
) -> Results:
    """The whole pipeline for one robot (``stepcast study``): a tune first where the robot has
    no gait yet (its trials in ``{out}.journal``, its robot file in ``out/robot.toml``), then
    ``reproduce`` on that robot alone: a session of random commands with motion capture, steps,
    every model, the paper's experiments, dead reckoning, ``targets`` planned walks, the report."""
    from stepcast.progress import log
    from stepcast.sim.tuning import TUNING_SEEDS, describe, robot_file_text, tune

    if engine is None:
        with open_engine() as engine:
            return study(
                robot, out, minutes, seed, targets, servo_scale, rounds, report, engine, population
            )
    individual = load_robot(robot)
    files = {}
    if needs_gait(robot):
        journal = Path(f"{out}.journal")
        log(f"{individual.name} has no gait yet: tuning it first (trials in {journal})")
        found = tune(
            individual, journal, engine, rounds, population, servo_scale=servo_scale, say=log
        )
        individual = found.individual
        files["robot.toml"] = robot_file_text(
            found, Path(out) / "robot.toml", describe(found, TUNING_SEEDS)
        )
    config = ReproduceConfig(
        minutes=minutes,
        seed=seed,
        robots=(individual.name,),
        planning_targets=targets,
        ball_placements=targets,
        kicks=targets,
        feedback=False,
        imported=(),
    )
    return reproduce(out, config, report, engine, {individual.name: individual}, files)


__all__ = ["ReproduceConfig", "Results", "reproduce", "study"]
