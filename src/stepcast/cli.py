"""Command-line interface: each subcommand parses, calls one library function, prints."""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from stepcast.errors import StepcastError
from stepcast.interrupts import Interrupted, handled
from stepcast.progress import Progress, stages

EXIT_USAGE = 2
ROBOTS = "ariane, conny, random:SEED, op3, op3:worn, op3:random:SEED, t1, an MJCF .xml or a .toml"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(EXIT_USAGE, f"stepcast: error: {message}\n")


def _number(valid: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and valid(value)):
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
        return value

    return parse


def _count(least: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if not text.isdigit() or int(text) < least:
            raise argparse.ArgumentTypeError(f"{text!r} must be {what}")
        return int(text)

    return parse


_positive = _number(lambda v: v > 0, "a positive finite number")
_non_negative = _number(lambda v: v >= 0, "a non-negative finite number")
_finite = _number(lambda v: True, "a finite number")
_seed, _workers = _count(0, "a non-negative integer"), _count(1, "a whole number from 1")


def _numbers(text: str, names: str) -> tuple[float, ...]:
    """As many comma-separated numbers as ``names`` has; the stage that takes them says which
    values it can use."""
    count = len(names.split(","))
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: need {names} numbers") from None
    if len(values) != count:
        raise argparse.ArgumentTypeError(
            f"{text!r}: need {('two', 'three')[count - 2]} comma-separated values {names}"
        )
    return values


def _three(text: str, names: str = "X,Y,HEADING") -> tuple[float, float, float]:
    return _numbers(text, names)  # type: ignore[return-value]


def _two(text: str) -> tuple[float, float]:
    return _numbers(text, "X,Y")  # type: ignore[return-value]


def _command(text: str) -> tuple[float, float, float]:
    values = _three(text, "SAGITTAL,LATERAL,TURN")
    if not all(-1.0 <= v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(
            f"{text!r}: each of SAGITTAL,LATERAL,TURN must be in [-1, 1]"
        )
    return values


MAX_CLOCK_OFFSET = 86400.0  # [s]: two clocks of one recording day


def _clock_offset(text: str) -> float | str:
    try:
        value = text if text == "auto" else _finite(text)
    except argparse.ArgumentTypeError:
        message = f"{text!r}: give seconds (robot clock minus capture clock) or 'auto'"
        raise argparse.ArgumentTypeError(message) from None
    if value != "auto" and abs(value) > MAX_CLOCK_OFFSET:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a clock offset of at most {MAX_CLOCK_OFFSET:g} s either way, or 'auto'"
        )
    return value


def _out(text: str) -> Path:
    if not text.strip() or text != text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not a usable path; give a file or directory")
    return Path(text)


def _horizons(text: str) -> tuple[float, ...]:
    return tuple(_positive(v) for v in text.split(","))


#: a comma-separated list of numbers whose first is negative: a value, not an option
_NEGATIVE_LIST = re.compile(r"-[0-9.]\S*,\S*")


def _negative_values(argv: Sequence[str]) -> list[str]:
    """``--command -1,0,0`` as ``--command=-1,0,0``: argparse takes "-1,0,0" for an option."""
    out: list[str] = []
    for token in argv:
        lists = ("--command", "--target", "--ball", "--goal")
        if out and out[-1] in lists and _NEGATIVE_LIST.fullmatch(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def build_parser() -> argparse.ArgumentParser:
    """Every subcommand's arguments. Long on purpose: one declaration per option, read top to
    bottom, subcommand by subcommand."""
    parser = _Parser(prog="stepcast", description=__doc__)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="subcommand", parser_class=_Parser)

    def command(name: str, text: str, out: str | None, force: bool = True, **kw) -> _Parser:
        p = sub.add_parser(name, help=text, **kw)
        if out is not None:
            p.add_argument("--out", type=_out, required=True, help=out)
            p.add_argument("--wait", action="store_true", help="wait for a run writing --out")
        if force:
            p.add_argument("--force", action="store_true", help="replace stepcast's own output")
        return p

    def feedback(p: argparse.ArgumentParser) -> None:
        p.add_argument("--feedback", action="store_true", help="trunk-attitude feedback on")

    def engine(p: argparse.ArgumentParser) -> None:
        p.add_argument("--workers", type=_workers, help="local processes (all)")
        p.add_argument("--scheduler", help="address of a running Dask scheduler")

    p = command("walk", "simulate a session of random gait commands", "session directory")
    p.add_argument("--robot", default="ariane", help=f"{ROBOTS} (default: ariane)")
    p.add_argument("--minutes", type=_positive, default=5.0, help="session length [min]")
    p.add_argument("--seed", type=_seed, default=1, help="seed of the commands")
    p.add_argument("--gait-rate", type=_positive, default=100.0, help="gait loop [Hz]")
    p.add_argument("--physics-dt", type=_positive, default=0.002, help="physics step [s]")
    p.add_argument("--capture-rate", type=_positive, default=100.0, help="capture [Hz] (50-500)")
    p.add_argument("--noise", type=_non_negative, default=0.5, help="capture noise [mm]")
    p.add_argument("--no-c3d", action="store_true", help="write no motion-capture file")
    p.add_argument("--bag", action="store_true", help="also write the gait log as a ROS 2 bag")
    p.add_argument("--bag-clock-offset", type=_finite, default=0.0, help="bag clock ahead [s]")
    feedback(p)

    p = command("steps", "detect steps in sessions or a C3D recording", "steps table (.parquet)")
    p.add_argument("inputs", nargs="+", type=Path, help="session directories or one .c3d file")
    p.add_argument("--groups", type=Path, help="group map TOML for a C3D file's labels")
    p.add_argument("--gait-log", type=Path, help="the robot's gait log for a C3D file")
    p.add_argument("--gait-map", type=Path, help="TOML map of the gait log's topics or columns")
    p.add_argument("--clock-offset", type=_clock_offset, help="log minus capture clock [s], auto")
    p.add_argument("--robot", help="robot whose gait gives leg angles for a C3D file")
    for name, kind, text in (
        ("threshold", _positive, "step score threshold [m]"),
        ("velocity-weight", _positive, "tau of the score [s]"),
        ("max-gap", _non_negative, "longest gap to fill [s]"),
        ("lookback", _positive, "swing-foot lookback [s]"),
    ):
        p.add_argument(f"--{name}", type=kind, help=text)

    p = command("fit", "fit a footstep predictor to a steps table", "model file (.json)")
    p.add_argument("steps", type=Path, help="steps table (.parquet)")
    p.add_argument("--robot", help="robot the model is for (default: the table's)")
    p.add_argument("--model", default="lines", help="lines, linear, hybrid, kinematic, ...")
    p.add_argument("--target", default="paper", help="paper or footprint")

    p = command("predict", "print the next footstep for a command", None, force=False)
    p.add_argument("--model", type=Path, required=True, help="model file from 'stepcast fit'")
    p.add_argument("--command", type=_command, required=True, help="SAGITTAL,LATERAL,TURN")
    p.add_argument("--leg", choices=("left", "right"), required=True, help="the leg that steps")
    p.add_argument("--robot", help="check the model against this robot's configuration c")

    p = command("reproduce", "the paper's experiments and beyond -> report", "results directory")
    p.add_argument("--quick", action="store_true", help="a small version, in about a minute")
    p.add_argument("--seed", type=_seed, default=1)
    p.add_argument("--minutes", type=_positive, help="walking per robot [min] (5)")
    engine(p)

    p = command("report", "render a results folder's report again", None, force=False)
    p.add_argument("folder", type=Path, help="a results folder of 'stepcast reproduce'")

    p = command("population", "every predictor on a population of builds", "study directory")
    p.add_argument("--robots", required=True, help="random:A-B, or comma-separated random:N")
    p.add_argument("--minutes", type=_positive, default=2.0, help="walking per individual [min]")
    p.add_argument("--seed", type=_seed, default=1, help="seed of the commands")
    p.add_argument("--base", default="ariane", help="the design: ariane, conny, op3 or a .toml")
    engine(p)

    p = command("plan", "plan footsteps to a target and walk them", "directory for the plan")
    p.add_argument("--robot", default="ariane", help="robot to walk (default: ariane)")
    p.add_argument("--model", type=Path, help="footprint model file (default: kinematic)")
    p.add_argument(
        "--target", type=_three, required=True, help="the foot's X,Y,HEADING [m, m, rad]"
    )
    p.add_argument("--foot", choices=("left", "right"), required=True, help="the foot to place")
    p.add_argument("--seed", type=_seed, default=1, help="capture noise seed")
    feedback(p)

    p = command("kick", "walk to a ball and kick it toward a goal", "directory for the kick")
    p.add_argument("--robot", default="ariane", help="robot to walk (default: ariane)")
    p.add_argument("--ball", type=_two, required=True, help="the ball's X,Y [m] from the robot")
    p.add_argument("--goal", type=_two, required=True, help="X,Y [m] to kick the ball toward")
    p.add_argument("--obstacles", type=Path, help="other robots, a TOML file (docs/planning.md)")
    p.add_argument("--model", type=Path, help="footprint model file (default: kinematic)")
    p.add_argument("--naive", action="store_true", help="the naive controller, no planner")
    p.add_argument("--seed", type=_seed, default=1, help="capture noise seed")
    p.add_argument("--no-gif", action="store_true", help="write no GIF of the walk")
    feedback(p)

    p = command("render", "picture the robot (PNG) or animate a session", "PNG, GIF or MP4")
    p.add_argument("--robot", default="ariane", help="robot to picture (default: ariane)")
    p.add_argument("--session", type=Path, help="animate this session directory")
    p.add_argument("--seconds", type=_positive, help="walked before the picture / animated")
    p.add_argument("--command", type=_command, default=(0.6, 0.0, 0.0), help="of the picture")

    p = command("odometry", "dead-reckon a recording with a footprint model", "directory")
    p.add_argument("input", type=Path, help="session directory, .c3d file or gait log")
    p.add_argument("--model", type=Path, required=True, help="footprint model file")
    p.add_argument("--gait-log", type=Path, help="gait log for a C3D file")
    p.add_argument("--gait-map", type=Path, help="map of the gait log's topics or columns")
    p.add_argument("--clock-offset", type=_clock_offset, help="log minus capture clock [s], auto")
    p.add_argument("--groups", type=Path, help="group map TOML for a C3D file's labels")
    p.add_argument("--robot", help="robot whose gait config gives the leg angles")
    p.add_argument("--horizons", type=_horizons, help="drift horizons [s] (1,2,5,10,30)")
    p = command("tune", "find gait settings that walk a robot -> robot TOML", "robot file (.toml)")
    p.add_argument("--robot", required=True, help=f"{ROBOTS}: a robot from its model file")
    p.add_argument("--rounds", type=_workers, default=12, help="rounds of the search (12)")
    p.add_argument("--population", type=_count(2, "a whole number from 2"), help="per round")
    p.add_argument("--seeds", type=_seeds, default=(101, 102), help="tuning seeds (101,102)")
    p.add_argument("--servo-scale", type=_number(lambda v: v >= 1, "1 or more"),
                   help="let the legs' servo gains grow up to this times the model's")  # fmt: skip
    p.add_argument("--seed", type=_seed, default=1, help="seed of the search")
    engine(p)

    p = command("study", "the whole pipeline for one robot -> report", "study directory")
    p.add_argument("robot", help=f"{ROBOTS}; one without a gait is tuned first")
    p.add_argument("--minutes", type=_positive, default=5.0, help="walking [min] (5)")
    p.add_argument("--seed", type=_seed, default=1)
    p.add_argument("--targets", type=_workers, default=100, help="planned walks (100)")
    p.add_argument("--servo-scale", type=_number(lambda v: v >= 1, "1 or more"),
                   help="the tune's largest scale of the legs' servo gains")  # fmt: skip
    p.add_argument("--rounds", type=_workers, default=12, help="the tune's rounds (12)")
    engine(p)
    return parser


def _seeds(text: str) -> tuple[int, ...]:
    return tuple(_seed(v) for v in text.split(","))


def _claim(args: argparse.Namespace, kind: str, *inputs: Path | None) -> None:
    from stepcast.atomic import claim_output

    claim_output(args.out, kind, args.force, [p for p in inputs if p is not None], args.wait)


def _robot(args: argparse.Namespace):  # -> Individual, with the shipped feedback if asked
    from stepcast.sim.robots import load_robot

    individual = load_robot(args.robot)
    return individual.with_feedback() if getattr(args, "feedback", False) else individual


def _walk(args: argparse.Namespace) -> str:
    from stepcast.sim.capture import CaptureConfig
    from stepcast.sim.session import walk_session
    from stepcast.sim.simulator import SimulationConfig

    sim = SimulationConfig(args.physics_dt, 1.0 / args.gait_rate, capture_rate=args.capture_rate)
    capture = None if args.no_c3d else CaptureConfig(noise=args.noise / 1000.0)
    individual = _robot(args)
    _claim(args, "directory")
    with Progress(f"walking {individual.name}") as progress:
        s = walk_session(individual, args.minutes, args.seed, args.out, sim, None,
                         progress.update, capture, args.bag, args.bag_clock_offset)  # fmt: skip
    unreachable = f", {s.unreachable_ticks} ticks out of reach" if s.unreachable_ticks else ""
    return (
        f"{s.robot} seed {s.seed}: {s.simulated_seconds:.0f} s walked, {s.steps} steps, "
        f"{s.falls} falls, {s.stumbles} stumbles{unreachable}, {s.distance:.1f} m -> {args.out}"
    )


def _steps(args: argparse.Namespace) -> str:
    from stepcast.atomic import write_table
    from stepcast.mocap.steps import StepDetector
    from stepcast.sim.session import steps_of

    if args.out.suffix != ".parquet":
        raise StepcastError(
            f"--out {str(args.out)!r}: the steps table is Parquet; name it *.parquet"
        )
    names = ("threshold", "velocity_weight", "max_gap", "lookback")
    detector = StepDetector(**{k: getattr(args, k) for k in names if getattr(args, k) is not None})
    _claim(args, "file", *args.inputs, args.groups, args.gait_log, args.gait_map)
    steps = steps_of(args.inputs, detector, args.groups, args.gait_log, args.gait_map,
                     args.clock_offset, args.robot)  # fmt: skip
    write_table(steps, args.out)
    notes = [f"{steps.attrs['implausible_samples']} implausible marker samples made gaps",
             f"{steps.attrs['rejected_footsteps']} footsteps beyond the legs' reach dropped",
             steps.attrs.get("clock", "")]  # fmt: skip
    kept = [n for n in notes if n and not n.startswith("0 ")]
    return "; ".join([f"{len(steps)} steps from {len(args.inputs)} input(s) -> {args.out}", *kept])


def _fit(args: argparse.Namespace) -> str:
    from stepcast.predict.fit import fit_steps_file
    from stepcast.sim.robots import load_robot

    _claim(args, "file", args.steps)
    fitted = fit_steps_file(args.steps, args.robot, load_robot, args.model, args.target)
    fitted.save(args.out)
    return f"{fitted.describe()} -> {args.out}"


def _predict(args: argparse.Namespace) -> str:
    from stepcast.predict.model_file import describe_footstep, load_model
    from stepcast.sim.robots import load_robot

    predictor = load_model(args.model, load_robot(args.robot).gait if args.robot else None)
    return describe_footstep(predictor, args.command, args.leg)


def _reproduce(args: argparse.Namespace) -> str:
    import dataclasses

    from stepcast.engine import open_engine
    from stepcast.report.reproduce import ReproduceConfig, reproduce

    config = ReproduceConfig.quick(args.seed) if args.quick else ReproduceConfig(seed=args.seed)
    if args.minutes is not None:
        config = dataclasses.replace(config, minutes=args.minutes)
    _claim(args, "directory")
    with open_engine(args.workers, args.scheduler) as engine:
        results = reproduce(args.out, config, stages(), engine)
    return f"{results.headline()}\nreport: {args.out / 'report.html'}"


def _report(args: argparse.Namespace) -> str:
    from stepcast.report.document import render_results

    return f"report: {render_results(args.folder)}"


def _population(args: argparse.Namespace) -> str:
    from stepcast.report.population import StudyConfig, parse_robots
    from stepcast.report.population_report import study_population

    config = StudyConfig(parse_robots(args.robots), args.minutes, args.seed, args.base)
    with Progress(f"population of {len(config.robots)}", every=30.0) as progress:
        a = study_population(config, args.out, args.scheduler, args.workers, progress.update)
    return (
        f"{a['evaluated']} of {a['individuals']} individuals evaluated ({len(a['failed'])} "
        f"failed) in {a['wall_s']:.0f} s; report: {args.out / 'report.html'}"
    )


def _plan(args: argparse.Namespace) -> str:
    from stepcast.report.planning import plan_to_target

    individual = _robot(args)
    _claim(args, "directory", args.model)
    walk = plan_to_target(individual, args.model, args.target, args.foot, args.seed, args.out)
    return f"{args.foot} foot: {walk.describe()} -> {args.out}", 1 if walk.fell else 0


def _kick(args: argparse.Namespace) -> tuple[str, int]:
    import numpy as np

    from stepcast.report.kick import KickInputError, kick_to, read_obstacles

    if args.naive and args.model:
        raise KickInputError("--naive walks without a model: give --naive or --model, not both")
    individual = _robot(args)
    _claim(args, "directory", args.model, args.obstacles)
    obstacles = read_obstacles(args.obstacles) if args.obstacles else []
    predictor = None if args.naive else _footprint_predictor(args.model, individual)
    k = kick_to(individual, predictor, np.array(args.ball), np.array(args.goal), obstacles,
                args.seed, args.out, gif=not args.no_gif)  # fmt: skip
    return f"{k.describe()} -> {args.out}", 1 if k.fell else 0


def _footprint_predictor(model: Path | None, individual):  # -> Predictor
    """The planner's predictor: a footprint model file, or the kinematic model."""
    from stepcast.predict.base import FOOTPRINT, require_target
    from stepcast.predict.kinematic import KinematicPredictor
    from stepcast.predict.model_file import load_model

    if model is None:
        return KinematicPredictor(individual.gait, individual.dimensions)
    predictor = load_model(model, individual.gait)
    require_target(
        predictor, FOOTPRINT, "the planner (it steps from where each foot landed)", str(model)
    )
    return predictor


def _render(args: argparse.Namespace) -> str:
    from stepcast.sim.render import render

    _claim(args, "file", args.session)
    with Progress("rendering") as progress:
        out = render(
            args.out, args.robot, args.session, args.seconds, args.command, progress.update
        )
    return f"wrote {out}"


def _odometry(args: argparse.Namespace) -> str:
    from stepcast.report.odometry import odometry

    _claim(args, "directory", args.input, args.model, args.gait_log, args.groups, args.gait_map)
    options = {k: getattr(args, k) for k in ("gait_log", "gait_map", "clock_offset", "groups")}
    result = odometry(args.input, args.model, args.out, args.horizons, robot=args.robot, **options)
    return f"{result['summary']} -> {args.out}"


def _tune(args: argparse.Namespace) -> str:
    from stepcast.atomic import write_toml
    from stepcast.engine import open_engine
    from stepcast.progress import log
    from stepcast.sim.tuning import describe, robot_file_text, tune

    individual = _robot(args)
    _claim(args, "file")
    journal = args.out.with_name(f"{args.out.name}.journal")
    with open_engine(args.workers, args.scheduler) as engine:
        result = tune(individual, journal, engine, args.rounds, args.population, args.seeds,
                      args.servo_scale, args.seed, say=log)  # fmt: skip
    lines = describe(result, args.seeds)
    write_toml(args.out, robot_file_text(result, args.out, lines))
    return f"{individual.name}: {lines[1]} -> {args.out} (trials: {journal})"


def _study(args: argparse.Namespace) -> str:
    from stepcast.engine import open_engine
    from stepcast.report.reproduce import study

    _claim(args, "directory")
    with open_engine(args.workers, args.scheduler) as engine:
        results = study(args.robot, args.out, args.minutes, args.seed, args.targets,
                        args.servo_scale, args.rounds, stages(), engine)  # fmt: skip
    return f"{results.headline()}\nreport: {args.out / 'report.html'}"


HANDLERS = {"tune": _tune, "study": _study, "walk": _walk, "steps": _steps, "fit": _fit, "predict": _predict, "plan": _plan, "kick": _kick,
            "reproduce": _reproduce, "report": _report, "render": _render,
            "odometry": _odometry, "population": _population}  # fmt: skip


def run() -> None:
    """The ``stepcast`` command: ``main``, then exit. A job ended by a signal has cleaned up by
    the time ``main`` returns, so the process ends at once (``os._exit``): the interpreter's
    shutdown would join the engine's helper threads."""
    code = main()
    if code > 128:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    raise SystemExit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 success, 1 a fall or a failure of the machine or of
    stepcast, 2 bad input, 128 + N on signal N)."""
    parser = build_parser()
    args = parser.parse_args(_negative_values(sys.argv[1:] if argv is None else argv))
    if args.version:
        from stepcast import __version__

        print(__version__)
        return 0
    if args.subcommand not in HANDLERS:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from stepcast.atomic import holding_claims

    with handled() as received, holding_claims():
        try:
            said = HANDLERS[args.subcommand](args)
            text, code = said if isinstance(said, tuple) else (said, 0)
            print(text)
            return code
        except StepcastError as exc:
            print(f"stepcast: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt as exc:
            signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
            print(f"stepcast: stopped by {signal.Signals(signum).name}", file=sys.stderr)
            return 128 + signum
        except OSError as exc:  # the machine, not stepcast: a full disk, a vanished folder
            if os.environ.get("STEPCAST_DEBUG"):
                raise
            print(f"stepcast: error: {exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}", file=sys.stderr)  # fmt: skip
            return 1
        except Exception as exc:  # a bug, not bad input: one line, unless the user asks for more
            if received:  # an interrupt that surfaced as another error (in an import, C code)
                print(f"stepcast: stopped by {signal.Signals(received[0]).name}", file=sys.stderr)
                return 128 + received[0]
            if os.environ.get("STEPCAST_DEBUG"):
                raise
            print(f"stepcast: internal error: {type(exc).__name__}: {exc} (set STEPCAST_DEBUG=1 "
                  "for the traceback)", file=sys.stderr)  # fmt: skip
            return 1
