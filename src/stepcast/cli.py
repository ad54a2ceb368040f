"""Command-line interface: a thin adapter over the library (``stepcast --help``)."""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from stepcast.errors import StepcastError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(EXIT_USAGE, f"stepcast: error: {message}\n")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a non-negative finite number")
    return value


def _three_numbers(text: str, names: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: need {names} numbers") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: need three comma-separated values {names}")
    return values  # type: ignore[return-value]


def _pose(text: str) -> tuple[float, float, float]:
    return _three_numbers(text, "X,Y,HEADING")


def _out_path(text: str) -> Path:
    if not text.strip() or text != text.strip():
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a usable path; give a file or directory name"
        )
    return Path(text)


def _seed(text: str) -> int:
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} must be a non-negative integer")
    return int(text)


def _positive_int(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number from 1")
    return int(text)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if value != value or abs(value) == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def _clock_offset(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return _finite_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give seconds (robot clock minus capture clock) or 'auto'"
        ) from None


def _command(text: str) -> tuple[float, float, float]:
    values = _three_numbers(text, "SAGITTAL,LATERAL,TURN")
    if any(not -1.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(
            f"{text!r}: each of SAGITTAL,LATERAL,TURN must be in [-1, 1]"
        )
    return values


#: a comma-separated list of numbers whose first is negative: a value, not an option
_NEGATIVE_LIST = re.compile(r"-[0-9.]\S*,\S*")


def _negative_values(argv: Sequence[str]) -> list[str]:
    """``--command -1,0,0`` as ``--command=-1,0,0``: argparse takes "-1,0,0" for an option."""
    out: list[str] = []
    for token in argv:
        if out and out[-1] in ("--command", "--target") and _NEGATIVE_LIST.fullmatch(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _force_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier output of stepcast's own at --out (never anything else)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="stepcast", description=__doc__)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="subcommand", parser_class=_Parser)
    for add in (
        _walk_arguments,
        _steps_arguments,
        _fit_arguments,
        _predict_arguments,
        _reproduce_arguments,
        _plan_arguments,
        _render_arguments,
        _odometry_arguments,
        _population_arguments,
    ):
        add(sub)
    return parser


def _feedback_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--feedback",
        action="store_true",
        help="walk with trunk-attitude feedback (the shipped gains; docs/gait.md), not open loop",
    )


def _individual(args: argparse.Namespace):  # -> Individual
    """The robot of ``--robot``, with the shipped trunk-attitude feedback if ``--feedback``."""
    import dataclasses

    from stepcast.sim.robots import load_robot

    individual = load_robot(args.robot)
    if getattr(args, "feedback", False):
        individual = dataclasses.replace(individual, gait=individual.gait.with_feedback())
    return individual


def _walk_arguments(sub: argparse._SubParsersAction) -> None:
    walk = sub.add_parser("walk", help="simulate a walking session of random gait commands")
    walk.add_argument(
        "--robot",
        default="ariane",
        help="ariane, conny, random:SEED, op3, op3:worn, op3:random:SEED, an MJCF .xml, or a "
        "robot .toml file (default: ariane)",
    )
    walk.add_argument("--minutes", type=_positive_float, default=5.0, help="session length [min]")
    walk.add_argument("--seed", type=_seed, default=1, help="random seed of the commands")
    walk.add_argument("--out", type=_out_path, required=True, help="session directory to write")
    walk.add_argument("--gait-rate", type=_positive_float, default=100.0, help="gait loop [Hz]")
    walk.add_argument("--physics-dt", type=_positive_float, default=0.002, help="physics step [s]")
    walk.add_argument(
        "--capture-rate",
        type=_positive_float,
        default=100.0,
        help="motion-capture rate [Hz] (50-500; 200 needs --physics-dt 0.001)",
    )
    walk.add_argument(
        "--noise",
        type=_non_negative_float,
        default=0.5,
        help="motion-capture noise, standard deviation per coordinate [mm]",
    )
    walk.add_argument("--no-c3d", action="store_true", help="write no motion-capture file")
    _feedback_argument(walk)
    walk.add_argument(
        "--bag",
        action="store_true",
        help="also write the gait log as a ROS 2 bag, session.gait.bag (docs/your-robot.md)",
    )
    walk.add_argument(
        "--bag-clock-offset",
        type=_finite_float,
        default=0.0,
        help="the bag's clock runs this far ahead of the capture's [s] (to try clock alignment)",
    )
    _force_argument(walk)


def _steps_arguments(sub: argparse._SubParsersAction) -> None:
    steps = sub.add_parser(
        "steps",
        help="detect steps and footsteps in sessions or C3D recordings",
        description="Inputs are stepcast session directories, or one C3D file with --groups.",
    )
    steps.add_argument("inputs", nargs="+", type=Path, help="session directories or a .c3d file")
    steps.add_argument(
        "--out", type=_out_path, required=True, help="steps table to write (.parquet)"
    )
    steps.add_argument("--groups", type=Path, help="group map TOML for a C3D file's labels")
    steps.add_argument(
        "--gait-log",
        type=Path,
        help="the robot's gait log for a C3D file: stepcast's (.parquet, .csv), or with --gait-map "
        "a ROS 2 bag (directory or .mcap / .db3) or a CSV of the robot's own columns",
    )
    steps.add_argument("--gait-map", type=Path, help="TOML map of the gait log's topics or columns")
    steps.add_argument(
        "--clock-offset",
        type=_clock_offset,
        help="the gait log's clock minus the capture's [s], or 'auto' to estimate it (the "
        "default with --gait-map; without, 0)",
    )
    steps.add_argument("--robot", help="robot whose gait config gives leg angles for a C3D file")
    steps.add_argument("--threshold", type=_positive_float, help="step score threshold [m]")
    steps.add_argument("--velocity-weight", type=_positive_float, help="tau of the score [s]")
    steps.add_argument("--max-gap", type=_non_negative_float, help="longest gap to fill [s]")
    steps.add_argument("--lookback", type=_positive_float, help="swing-foot lookback [s]")
    _force_argument(steps)


def _fit_arguments(sub: argparse._SubParsersAction) -> None:
    fit = sub.add_parser("fit", help="fit the learned footstep predictor to a steps table")
    fit.add_argument("steps", type=Path, help="steps table (.parquet) from 'stepcast steps'")
    fit.add_argument("--out", type=_out_path, required=True, help="model file to write (.json)")
    fit.add_argument(
        "--robot",
        help="robot (name or .toml) whose gait config c the model is for; "
        "default: the steps table's robot",
    )
    fit.add_argument(
        "--model",
        default="lines",
        help="lines (the paper's, default), linear, hybrid, kinematic, calibrated or scaled "
        "(docs/predictors.md)",
    )
    fit.add_argument(
        "--target",
        default="paper",
        help="paper (q, p = T(q); default) or footprint (from the other foot's landing)",
    )
    _force_argument(fit)


def _predict_arguments(sub: argparse._SubParsersAction) -> None:
    predict = sub.add_parser("predict", help="print the next footstep for a command")
    predict.add_argument("--model", type=Path, required=True, help="model file from 'stepcast fit'")
    predict.add_argument(
        "--command", type=_command, required=True, help="SAGITTAL,LATERAL,TURN in [-1, 1]"
    )
    predict.add_argument(
        "--leg", choices=("left", "right"), required=True, help="the leg that steps"
    )
    predict.add_argument("--robot", help="check the model against this robot's configuration c")


def _reproduce_arguments(sub: argparse._SubParsersAction) -> None:
    reproduce = sub.add_parser("reproduce", help="the paper's experiments on both robots -> report")
    reproduce.add_argument(
        "--out", type=_out_path, required=True, help="results directory to write"
    )
    reproduce.add_argument("--quick", action="store_true", help="a small version, under a minute")
    reproduce.add_argument("--seed", type=_seed, default=1)
    reproduce.add_argument("--minutes", type=_positive_float, help="walking per robot [min] (5)")
    reproduce.add_argument(
        "--workers",
        type=_positive_int,
        help="processes to use (default: every core); the results are the same for any number",
    )
    _force_argument(reproduce)


def _population_arguments(sub: argparse._SubParsersAction) -> None:
    population = sub.add_parser(
        "population",
        help="every predictor on a population of simulated builds, on Dask -> table and report",
    )
    population.add_argument(
        "--robots", required=True, help="the individuals: random:A-B, or comma-separated random:N"
    )
    population.add_argument(
        "--minutes", type=_positive_float, default=2.0, help="walking per individual [min] (2)"
    )
    population.add_argument("--seed", type=_seed, default=1, help="seed of the sessions' commands")
    population.add_argument(
        "--base", default="ariane", help="the design: ariane or conny (both the KidSize) or a .toml"
    )
    population.add_argument(
        "--out", type=_out_path, required=True, help="study directory (a re-run resumes it)"
    )
    population.add_argument(
        "--scheduler", help="address of a running Dask scheduler (default: a local cluster)"
    )
    population.add_argument(
        "--workers",
        type=_positive_int,
        help="local cluster processes (default: every core); not with --scheduler",
    )


def _plan_arguments(sub: argparse._SubParsersAction) -> None:
    plan = sub.add_parser("plan", help="plan footsteps to a target, walk them in simulation")
    plan.add_argument("--robot", default="ariane", help="robot to walk (default: ariane)")
    plan.add_argument(
        "--model", type=Path, help="learned model file; without it, the kinematic model"
    )
    plan.add_argument(
        "--target",
        type=_pose,
        required=True,
        help="X,Y,HEADING of the foot's target: m, m, rad, from the start (x forward)",
    )
    plan.add_argument("--foot", choices=("left", "right"), required=True, help="the foot to place")
    plan.add_argument(
        "--out", type=_out_path, required=True, help="directory for plan.json and plan.png"
    )
    plan.add_argument("--seed", type=_seed, default=1, help="seed of the capture noise")
    _feedback_argument(plan)
    _force_argument(plan)


def _render_arguments(sub: argparse._SubParsersAction) -> None:
    render = sub.add_parser("render", help="render the robot (PNG) or a session (animated GIF)")
    render.add_argument("--robot", default="ariane", help="robot to picture (default: ariane)")
    render.add_argument(
        "--out", type=_out_path, required=True, help="PNG (picture), or GIF or MP4 (session)"
    )
    render.add_argument("--session", type=Path, help="animate this session directory instead")
    render.add_argument(
        "--seconds",
        type=_positive_float,
        default=None,
        help="seconds to walk before the picture / to animate (3 / 10)",
    )
    render.add_argument(
        "--command",
        type=_command,
        default=(0.6, 0.0, 0.0),
        help="gait command of the picture, SAGITTAL,LATERAL,TURN (0.6,0,0)",
    )
    _force_argument(render)


def _odometry_arguments(sub: argparse._SubParsersAction) -> None:
    odometry = sub.add_parser(
        "odometry",
        help="dead-reckon every step with a footprint model; drift against the capture",
        description="Input: a session directory, a C3D file with --gait-log, or a gait log alone "
        "(.parquet or .csv) with --robot.",
    )
    odometry.add_argument("input", type=Path, help="session directory, .c3d file or gait log")
    odometry.add_argument("--model", type=Path, required=True, help="footprint model file")
    odometry.add_argument("--out", type=_out_path, required=True, help="directory to write")
    odometry.add_argument("--gait-log", type=Path, help="gait log for a C3D file")
    odometry.add_argument(
        "--gait-map", type=Path, help="map of the gait log's topics or columns (as for steps)"
    )
    odometry.add_argument(
        "--clock-offset", type=_clock_offset, help="gait log clock minus capture clock [s], or auto"
    )
    odometry.add_argument("--groups", type=Path, help="group map TOML for a C3D file's labels")
    odometry.add_argument("--robot", help="robot whose gait config gives the leg angles")
    odometry.add_argument(
        "--horizons",
        type=lambda text: tuple(_positive_float(v) for v in text.split(",")),
        help="drift horizons [s], comma-separated (default 1,2,5,10,30, those the recording has)",
    )
    _force_argument(odometry)


class _Progress:
    """Progress of long work on stderr: a rich bar on a terminal; plain lines (start, every
    ``every`` seconds, done) when stderr is a log file or a pipe."""

    def __init__(self, description: str, every: float = 10.0) -> None:
        self.description = description
        self.every = every
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.last = -math.inf

    def __enter__(self) -> _Progress:
        if self.tty:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(
                TextColumn(self.description),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeRemainingColumn(),
                transient=True,
                console=Console(stderr=True),
            )
            self.bar.__enter__()
            self.task = self.bar.add_task(self.description, total=1)
        else:
            _log(f"{self.description}: started")
        self.start = time.monotonic()
        return self

    def update(self, done: float, total: float) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total)
            return
        now = time.monotonic()
        if now - self.last >= self.every and done < total:
            self.last = now
            _log(f"{self.description}: {100 * done / max(total, 1):.0f}%")

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)
        elif exc[0] is None:
            _log(f"{self.description}: done in {time.monotonic() - self.start:.0f} s")


def _log(line: str) -> None:
    print(f"stepcast: {line}", file=sys.stderr, flush=True)


def _claim(args: argparse.Namespace, kind: str, inputs: Sequence[Path] = ()) -> Path:
    from stepcast.atomic import claim_output

    return claim_output(args.out, kind, force=args.force, inputs=inputs)


def _walk(args: argparse.Namespace) -> int:
    from stepcast.sim.capture import CaptureConfig
    from stepcast.sim.session import MAX_MINUTES, walk_session
    from stepcast.sim.simulator import SimulationConfig

    sim = SimulationConfig(
        physics_dt=args.physics_dt, gait_dt=1.0 / args.gait_rate, capture_rate=args.capture_rate
    )
    capture = None if args.no_c3d else CaptureConfig(noise=args.noise / 1000.0)
    individual = _individual(args)
    if args.minutes > MAX_MINUTES:
        raise StepcastError(
            f"--minutes {args.minutes:g}; valid: more than 0, at most {MAX_MINUTES:g}"
        )
    _claim(args, "directory")
    start = time.perf_counter()
    with _Progress(f"walking {individual.name}") as progress:
        summary = walk_session(
            individual,
            args.minutes,
            args.seed,
            args.out,
            sim,
            progress=progress.update,
            capture=capture,
            bag=args.bag,
            bag_clock_offset=args.bag_clock_offset,
        )
    wall = time.perf_counter() - start
    print(
        f"{summary.robot} seed {summary.seed}: {summary.simulated_seconds:.0f} s walked, "
        f"{summary.steps} steps, {summary.falls} falls, {summary.stumbles} stumbles, "
        f"{summary.distance:.1f} m; {summary.simulated_seconds / wall:.0f}x real time -> {args.out}"
    )
    return 0


def _steps(args: argparse.Namespace) -> int:
    import dataclasses

    import pandas as pd

    from stepcast.atomic import write_table
    from stepcast.mocap.steps import StepDetector, recording_steps
    from stepcast.sim.robots import load_robot
    from stepcast.sim.session import session_steps

    settings = {
        "threshold": args.threshold,
        "velocity_weight": args.velocity_weight,
        "max_gap": args.max_gap,
        "lookback": args.lookback,
    }
    detector = dataclasses.replace(
        StepDetector(), **{k: v for k, v in settings.items() if v is not None}
    )
    if args.out.suffix != ".parquet":
        raise StepcastError(
            f"--out {str(args.out)!r}: the steps table is Parquet; name it *.parquet"
        )
    seen: dict[Path, Path] = {}
    for given in args.inputs:
        resolved = given.resolve()
        if resolved in seen:
            raise StepcastError(
                f"input {str(given)!r} is given twice (as {str(seen[resolved])!r}); its steps "
                "would count twice"
            )
        seen[resolved] = given
    files = [p for p in args.inputs if p.suffix.lower() == ".c3d"]
    if files and (len(files) > 1 or len(args.inputs) > 1):
        raise StepcastError("give one C3D file, or any number of session directories")
    if not files and (args.groups or args.gait_log or args.gait_map):
        raise StepcastError(
            "--groups, --gait-log and --gait-map go with a C3D file, not session directories"
        )
    if (args.gait_map or args.clock_offset is not None) and not args.gait_log:
        raise StepcastError("--gait-map and --clock-offset need the --gait-log they are about")
    inputs = [
        *args.inputs,
        *(p for p in (args.groups, args.gait_log, args.gait_map) if p is not None),
    ]
    _claim(args, "file", inputs)
    if files:
        gait = load_robot(args.robot).gait if args.robot else None
        steps = recording_steps(
            files[0],
            args.groups,
            args.gait_log,
            gait,
            detector,
            robot=args.robot or "",
            gait_map=args.gait_map,
            clock_offset=args.clock_offset,
        )
        parts = [steps]
    else:
        parts = [session_steps(d, detector) for d in args.inputs]
        steps = pd.concat(parts, ignore_index=True)
    dropped = sum(p.attrs.get("implausible_samples", 0) for p in parts)
    rejected = sum(p.attrs.get("rejected_footsteps", 0) for p in parts)
    if not len(steps):
        raise StepcastError(
            f"no steps detected in {', '.join(str(p) for p in args.inputs)}: nothing to write "
            "(are the detector settings sensible? see 'stepcast steps --help')"
        )
    write_table(steps, args.out)
    print(
        f"{len(steps)} steps from {len(args.inputs)} input(s) -> {args.out}"
        + (f"; {dropped} implausible marker samples made gaps" if dropped else "")
        + (f"; {rejected} footsteps beyond the legs' reach dropped" if rejected else "")
        + (f"; {steps.attrs['clock']}" if "clock" in steps.attrs else "")
    )
    return 0


def _fit(args: argparse.Namespace) -> int:
    from stepcast.mocap.steps import read_table
    from stepcast.predict.fit import fit_predictor
    from stepcast.predict.validation import usable_steps
    from stepcast.sim.robots import load_robot

    _claim(args, "file", [args.steps])
    steps = usable_steps(read_table(args.steps, "steps table"))
    robots = sorted(steps["robot"].astype(str).unique())
    if args.robot is None and len(robots) != 1:
        raise StepcastError(
            f"the steps come from {len(robots)} robots ({', '.join(robots) or 'none named'}); "
            "name the one whose configuration c the model is for with --robot"
        )
    individual = load_robot(args.robot or robots[0])
    named = [r for r in robots if r]
    if named and individual.name not in named and args.robot not in named:
        raise StepcastError(
            f"the steps table holds steps of {', '.join(named)}, none of {individual.name}: a "
            f"model for {individual.name} needs its own steps; valid --robot: {', '.join(named)}"
        )
    fitted = fit_predictor(
        steps, individual, source=str(args.steps), model=args.model, target=args.target
    )
    fitted.save(args.out)
    if (args.model, args.target) != ("lines", "paper"):
        cv = fitted.provenance.get("cv_blocks", {})
        error = (
            f"; cross-validated {cv['position_mean_cm']:.2f} cm, {cv['yaw_mean_deg']:.2f} deg"
            if cv
            else ""
        )
        print(
            f"fitted {args.model} ({args.target} target) on {fitted.steps} steps of "
            f"{individual.name}{error} -> {args.out}"
        )
        return 0
    m = fitted.predictor.model
    print(
        f"fitted on {fitted.steps} steps of {individual.name}: "
        + ", ".join(
            f"{a} = {m.coef_[i]:.4g} x + {m.intercept_[i]:.4g} (sigma {m.residual_std_[i]:.3g})"
            for i, a in enumerate(("sagittal", "lateral", "yaw"))
        )
        + f" -> {args.out}"
    )
    return 0


def _predict(args: argparse.Namespace) -> int:
    from stepcast.predict.model_file import load_model
    from stepcast.sim.robots import load_robot

    gait = load_robot(args.robot).gait if args.robot else None
    predictor = load_model(args.model, gait)
    p = predictor.footsteps(np.array([args.command]), np.array([args.leg]))[0]
    if getattr(predictor, "target", "paper") == "footprint":
        print(
            f"{args.leg} foot lands at x = {100 * p[0]:+.2f} cm, y = {100 * p[1]:+.2f} cm, "
            f"yaw = {np.degrees(p[2]):+.2f} deg from where the other foot landed"
        )
        return 0
    q = predictor.predict(np.array([args.command]), np.array([args.leg]))[0]
    print(
        f"{args.leg} foot lands at x = {100 * p[0]:+.2f} cm, y = {100 * p[1]:+.2f} cm, "
        f"yaw = {np.degrees(p[2]):+.2f} deg in the support foot's frame "
        f"(trunk frame: sagittal {100 * q[0]:+.2f} cm, lateral {100 * q[1]:+.2f} cm, "
        f"yaw {np.degrees(q[2]):+.2f} deg)"
    )
    return 0


def _population(args: argparse.Namespace) -> int:
    from stepcast.report.population import (
        StudyConfig,
        StudyFolder,
        connect,
        parse_robots,
        run_study,
    )
    from stepcast.report.population_report import analyse, report_markdown, write_figures
    from stepcast.report.reproduce import available_cores

    config = StudyConfig(parse_robots(args.robots), args.minutes, args.seed, args.base)
    if args.scheduler is not None and args.workers is not None:
        raise StepcastError("--workers sizes the local cluster; a --scheduler has its own workers")
    folder = StudyFolder(args.out, config)
    folder.check()  # before the cluster starts, and nothing written until it has
    start = time.perf_counter()
    client, close = connect(args.scheduler, args.workers or available_cores())
    try:
        folder.open()
        with _Progress(f"population of {len(config.robots)}", every=30.0) as progress:
            table = run_study(folder, client, progress.update)
    finally:
        close()
    wall = time.perf_counter() - start
    answers = analyse(folder)
    from stepcast.atomic import write_json
    from stepcast.report.document import markdown_to_html

    write_figures(folder.path, table, answers)
    write_json(folder.path / "answers.json", {"format": "stepcast-population-answers/1", **answers})
    markdown = report_markdown(answers, config.to_dict(), wall)
    _write_text(folder.path / "report.md", markdown)
    _write_text(folder.path / "report.html", markdown_to_html(markdown))
    print(
        f"{answers['evaluated']} of {answers['individuals']} individuals evaluated "
        f"({len(answers['failed'])} failed) in {wall:.0f} s; report: {folder.path / 'report.html'}"
    )
    return 0


def _write_text(path: Path, text: str) -> None:
    from stepcast.atomic import atomic_file

    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _reproduce(args: argparse.Namespace) -> int:
    import dataclasses

    from stepcast.report.reproduce import ReproduceConfig, reproduce

    config = ReproduceConfig.quick(args.seed) if args.quick else ReproduceConfig(seed=args.seed)
    if args.workers is not None:
        config = dataclasses.replace(config, workers=args.workers)
    if args.minutes is not None:
        config = dataclasses.replace(config, minutes=args.minutes)
    _claim(args, "directory")
    start = time.perf_counter()
    if sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        bar = Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            TimeElapsedColumn(),
            console=Console(stderr=True),
        )
        tasks: dict[str, object] = {}

        def report(stage: str, state: str) -> None:
            if state == "start":
                tasks[stage] = bar.add_task(stage, total=1)
            else:
                bar.update(tasks[stage], completed=1, description=f"{stage} [green]done")

        with bar:
            results = reproduce(args.out, config, report)
    else:

        def report(stage: str, state: str) -> None:
            _log(f"{time.perf_counter() - start:5.0f} s  {stage} {state}")

        results = reproduce(args.out, config, report)
    rows = [r for r in results.metrics["table"] if r["folds"] in ("random", "transfer")]
    for row in rows:
        k, lr = row["kinematic"]["position_mean_cm"], row["learned"]["position_mean_cm"]
        print(f"{row['data']:<50} kinematic {k:5.2f} cm   learned {lr:5.2f} cm")
    print(f"report: {args.out / 'report.html'} ({time.perf_counter() - start:.0f} s)")
    return 0


def _plan(args: argparse.Namespace) -> int:
    from stepcast.gait.cpg import LEGS
    from stepcast.plan.closed_loop import HIT_POSITION, HIT_YAW
    from stepcast.predict.base import FOOTPRINT, require_target
    from stepcast.predict.kinematic import KinematicPredictor
    from stepcast.predict.model_file import load_model
    from stepcast.report.planning import plan_and_walk, write_walk

    individual = _individual(args)
    predictor = (
        load_model(args.model, individual.gait)
        if args.model
        else KinematicPredictor(individual.gait, individual.dimensions)
    )
    require_target(
        predictor,
        FOOTPRINT,
        "the planner (it steps from where each foot landed)",
        str(args.model or ""),
    )
    _claim(args, "directory", [args.model] if args.model else [])
    leg = LEGS.index(args.foot)
    start = time.perf_counter()
    walk = plan_and_walk(individual, predictor, np.array(args.target), leg, args.seed)
    wall = time.perf_counter() - start
    about = {
        "robot": individual.name,
        "model": str(args.model) if args.model else "kinematic",
        "feedback": individual.gait.feedback,
    }
    write_walk(args.out, walk, about)
    if walk.fell:
        print(f"the robot fell after {walk.steps} steps; see {args.out / 'plan.json'}")
        return 1
    print(
        f"{args.foot} foot landed {100 * walk.position_error:.2f} cm and "
        f"{math.degrees(walk.yaw_error):.2f} deg from the target after {walk.steps} steps "
        f"({'hit' if walk.hit else 'miss'}: {100 * HIT_POSITION:g} cm, "
        f"{math.degrees(HIT_YAW):g} deg) in {wall:.1f} s -> {args.out}"
    )
    return 0


#: what ``render`` writes, by the suffix of --out
PICTURE_SUFFIXES = (".png",)
ANIMATION_SUFFIXES = (".gif", ".mp4")


def _render(args: argparse.Namespace) -> int:
    from stepcast.sim.render import render_picture, render_session
    from stepcast.sim.robots import load_robot
    from stepcast.sim.session import read_metadata

    suffix = args.out.suffix.lower()
    if args.session is not None:
        if suffix not in ANIMATION_SUFFIXES:
            raise StepcastError(
                f"--out {str(args.out)!r}: a session is animated as GIF or MP4; name it *.gif or "
                "*.mp4"
            )
        _claim(args, "file", [args.session])
        read_metadata(args.session)  # before any progress: a missing session is one line
        with _Progress("rendering") as progress:
            out = render_session(
                args.session, args.out, seconds=args.seconds or 10.0, progress=progress.update
            )
    else:
        if suffix not in PICTURE_SUFFIXES:
            raise StepcastError(
                f"--out {str(args.out)!r}: a picture is PNG; name it *.png (or animate a session "
                "with --session)"
            )
        individual = load_robot(args.robot)
        _claim(args, "file")
        out = render_picture(
            individual, args.out, command=args.command, seconds=args.seconds or 3.0
        )
    print(f"wrote {out}")
    return 0


def _odometry(args: argparse.Namespace) -> int:
    import matplotlib.pyplot as plt

    from stepcast.atomic import atomic_directory, write_json, write_table
    from stepcast.mocap.steps import gait_log_steps, read_table, recording_steps
    from stepcast.predict.base import FOOTPRINT, require_target
    from stepcast.predict.model_file import load_model
    from stepcast.predict.models import TermPredictor
    from stepcast.predict.odometry import HORIZONS, dead_reckon, drift
    from stepcast.predict.validation import usable_steps
    from stepcast.report.figures import plot_drift, save_figure
    from stepcast.sim.robots import load_robot
    from stepcast.sim.session import read_metadata, session_steps

    predictor = load_model(args.model)
    require_target(predictor, FOOTPRINT, "dead reckoning (it chains footprints)", str(args.model))
    source = args.input
    suffix = source.suffix.lower()
    inputs = [source, args.model, *(p for p in (args.gait_log, args.groups, args.gait_map) if p)]
    _claim(args, "directory", inputs)
    if source.is_dir():
        gait = predictor.gait
        read_metadata(source)
        steps = session_steps(source)
    elif suffix == ".c3d":
        if args.gait_log is None:
            raise StepcastError("a C3D file needs its robot's --gait-log for the commands")
        gait = load_robot(args.robot).gait if args.robot else predictor.gait
        steps = recording_steps(
            source,
            args.groups,
            args.gait_log,
            gait,
            gait_map=args.gait_map,
            clock_offset=args.clock_offset,
        )
    elif suffix in (".parquet", ".csv"):
        gait = load_robot(args.robot).gait if args.robot else predictor.gait
        steps = gait_log_steps(read_table(source, "gait log"), gait, str(source))
    else:
        raise StepcastError(
            f"{str(source)!r}: give a session directory, a .c3d file or a gait log (.parquet/.csv)"
        )
    captured = "swing_foot_x" in steps.columns
    if captured:
        steps = usable_steps(steps)
    if len(steps) < 2:
        raise StepcastError(f"{str(source)!r}: {len(steps)} usable steps; dead reckoning needs 2")
    duration = float(steps["time"].max() - steps["time"].min())
    if args.horizons and max(args.horizons) > duration:
        raise StepcastError(
            f"--horizons {max(args.horizons):g} s is longer than the recording's "
            f"{duration:.1f} s of steps"
        )
    horizons = args.horizons or tuple(h for h in HORIZONS if h <= duration)
    first = None
    if captured:
        s = steps.sort_values("time")
        first = s[["support_foot_x", "support_foot_y", "support_foot_yaw"]].to_numpy()[0]
    poses = dead_reckon(steps, predictor, first)
    result: dict[str, object] = {"model": str(args.model), "steps": len(poses)}
    with atomic_directory(args.out) as tmp:
        if captured:
            s = steps.sort_values("time", kind="stable").reset_index(drop=True)
            for axis, column in (
                ("x", "swing_foot_x"),
                ("y", "swing_foot_y"),
                ("yaw", "swing_foot_yaw"),
            ):
                poses[f"measured_{axis}"] = s[column].to_numpy(dtype=float)
            g, leg = s[["sagittal", "lateral", "turn"]].to_numpy(dtype=float), s["leg"].to_numpy()
            kinematic = TermPredictor("kinematic", "paper", gait, predictor.dims)
            footsteps = {
                f"{predictor.name} (footprint)": (predictor.footsteps(g, leg), "footprint"),
                "kinematic": (kinematic.footsteps(g, leg), "paper"),
            }
            result["drift"] = drift(s, footsteps, horizons)
            fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
            for ax, quantity in zip(axes, ("position", "heading"), strict=True):
                plot_drift(result["drift"], ax, quantity)
            save_figure(fig, tmp / "drift.png")
        write_table(poses, tmp / "odometry.parquet")
        write_json(tmp / "odometry.json", result)
    line = f"{len(poses)} steps dead-reckoned -> {args.out}"
    if captured:
        mine, base = result["drift"][f"{predictor.name} (footprint)"], result["drift"]["kinematic"]
        h = "5" if "5" in mine else list(mine)[-1]
        line += (
            f"; drift after {h} s {mine[h]['position_mean_cm']:.2f} cm, "
            f"{mine[h]['yaw_mean_deg']:.2f} deg (kinematic {base[h]['position_mean_cm']:.2f} cm, "
            f"{base[h]['yaw_mean_deg']:.2f} deg; {mine[h]['windows']} windows)"
        )
    print(line)
    return 0


class _Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP), raised in the main thread so that every ``finally`` and atomic output
    cleans up as for Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_received: list[int] = []  # signals received during this run
#: How often an interrupt is sent again until the job has acted on it [s].
RESEND_EVERY = 0.25


class _Resender:
    """Sends the run's first interrupt to the main thread again every ``RESEND_EVERY`` until the
    run ends (``stop``).

    The handler's exception can be lost where Python runs it: inside a lookup that C code makes
    and whose error it clears. NumPy does so when it looks for ``__array_ufunc__`` on a class
    whose metaclass has ``__getattr__``, as an ``enum`` has: an interrupt landing there in
    scikit-learn's gradient boosting (``monotonic_cst != MonotonicConstraint.NO_CST``) was gone,
    and the job ran on (the signal test's hangs). Sent again, it lands elsewhere. While the job
    is already stopping for it, the handlers ignore it (``_stopping``), so that no clean-up is cut.
    """

    def __init__(self) -> None:
        self.done = threading.Event()
        self.thread: threading.Thread | None = None

    def start(self, signum: int) -> None:
        if self.thread is not None or self.done.is_set():
            return
        main = threading.main_thread().ident

        def again() -> None:
            while not self.done.wait(RESEND_EVERY):
                signal.pthread_kill(main, signum)

        self.thread = threading.Thread(target=again, name="stepcast-resend", daemon=True)
        self.thread.start()

    def stop(self) -> None:
        self.done.set()
        if self.thread is not None:
            self.thread.join()


_resender = _Resender()


def _stopping() -> bool:
    """Whether the job is already stopping for an interrupt: the handler runs in an ``except``,
    ``finally`` or ``__exit__`` that handles one (a clean-up), which it must not cut short, or
    the run has ended (a resent interrupt still on its way)."""
    if not _received:
        return False
    return _resender.done.is_set() or isinstance(sys.exc_info()[1], KeyboardInterrupt)


def _raise_terminated(signum: int, frame: object) -> None:
    if _stopping():
        return
    _received.append(signum)
    _resender.start(signum)
    raise _Terminated(signum)


def _raise_interrupt(signum: int, frame: object) -> None:
    if _stopping():
        return
    _received.append(signum)
    _resender.start(signum)
    raise KeyboardInterrupt


#: How long after an interrupt was swallowed it is sent again [s]: time for the garbage
#: collector's callback to have returned.
REDELIVER_AFTER = 0.01


def _redeliver_swallowed(hook: Callable[[object], None]) -> Callable[[object], None]:
    """A ``sys.unraisablehook`` for the job's run: Python runs a signal handler at any line, and
    when that line is in a finalizer or a weakref callback of the garbage collector, the handler's
    exception cannot propagate, is printed as ignored, and the job went on as if no signal had
    come (the signal test's hangs). Such an interrupt of ours is marked again for the main thread,
    to be raised at its next line outside; anything else goes to ``hook``."""

    def unraisable(info: object) -> None:
        exc = getattr(info, "exc_value", None)
        if isinstance(exc, KeyboardInterrupt) and _received:
            signum = exc.signum if isinstance(exc, _Terminated) else signal.SIGINT
            # sent from another thread, a moment later: sent from here, Python would run the
            # handler at this function's next line, where it is swallowed again
            main = threading.main_thread().ident
            again = threading.Timer(REDELIVER_AFTER, signal.pthread_kill, (main, signum))
            again.daemon = True
            again.start()
            return
        hook(info)

    return unraisable


#: What ``main`` returns for a job ended by a signal: 128 + N.
INTERRUPTED = {128 + s for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}


def run() -> None:
    """The ``stepcast`` command: ``main``, then exit. A job ended by a signal has cleaned up
    (no partial output, no worker left) by the time ``main`` returns, so the process then ends at
    once (``os._exit``) instead of shutting the interpreter down: that shutdown joins the helper
    threads of killed process pools, which took 0.4-0.8 s, and on a loaded machine, now and then,
    longer than the 10 s an interrupted job has to be gone."""
    code = main()
    if code in INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    raise SystemExit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 success, 2 bad input, 1 other failure, 128 + N on
    signal N)."""
    parser = build_parser()
    args = parser.parse_args(_negative_values(sys.argv[1:] if argv is None else argv))
    if args.version:
        from stepcast import __version__

        print(__version__)
        return 0
    handlers = {
        "walk": _walk,
        "steps": _steps,
        "fit": _fit,
        "predict": _predict,
        "plan": _plan,
        "reproduce": _reproduce,
        "render": _render,
        "odometry": _odometry,
        "population": _population,
    }
    if args.subcommand not in handlers:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    _received.clear()
    global _resender
    _resender = _Resender()
    hook = sys.unraisablehook
    sys.unraisablehook = _redeliver_swallowed(hook)
    previous = {s: signal.signal(s, _raise_terminated) for s in (signal.SIGTERM, signal.SIGHUP)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when ignored
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _raise_interrupt)
    try:
        return handlers[args.subcommand](args)
    except StepcastError as exc:
        print(f"stepcast: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except _Terminated as exc:
        print(f"stepcast: stopped by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print("stepcast: stopped by SIGINT", file=sys.stderr)
        return 128 + signal.SIGINT
    except OSError as exc:  # the machine, not stepcast: a full disk, a vanished folder
        if os.environ.get("STEPCAST_DEBUG"):
            raise
        where = f": {exc.filename}" if exc.filename else ""
        print(f"stepcast: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug, not bad input: one line, unless the user asks for more
        if _received:  # an interrupt that surfaced as another error (in an import, a C library)
            print(f"stepcast: stopped by {signal.Signals(_received[0]).name}", file=sys.stderr)
            return 128 + _received[0]
        if os.environ.get("STEPCAST_DEBUG"):
            raise
        print(
            f"stepcast: internal error: {type(exc).__name__}: {exc} (set STEPCAST_DEBUG=1 for the "
            "traceback)",
            file=sys.stderr,
        )
        return 1
    finally:
        _resender.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
        sys.unraisablehook = hook
