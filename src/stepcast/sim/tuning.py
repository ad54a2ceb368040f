"""Gait settings for a robot stepcast has never seen, found by measurement (``stepcast tune``).

A black-box search (optuna's CMA-ES sampler) over the gait settings that shape a walk (step
frequency, halt pose, lift, push, weight shift and its lead, trunk lean, the three step gains,
and, where the user allows it, one scale of the legs' servo gains). Each candidate walks the
robot in simulation, from its model file alone, and is scored by how close it comes to the steps
its commands ask for, with falls and trunk tilt as penalties (``score``):

- the *direction test*: the command held at each of forward, backward, left, right, both turns
  at |g| = 1 and two mixed commands; each asks for ``g`` times the goal step
  (``GOAL_STEP``: 0.25 leg lengths forward or back, 0.08 sideways, 10 deg of turn) and is scored
  by the achieved step's error over the goal's size, per axis (a segment with a fall scores
  ``FALLEN_SEGMENT``);
- *random-command sessions* on the tuning seeds (101, 102 unless told: the report uses 1-5),
  for the falls and the tilt of a walk that changes its mind.

A round asks the sampler for a population of candidates, evaluates them in parallel on the Dask
engine (``engine.Engine``), and tells it their scores, in the candidates' order: the same seeds
give the same search. The trials are kept in a journal file beside the output (optuna's
``JournalFileBackend``), so an interrupted tune started again goes on where it stopped. The
result is a robot TOML that every command takes.

Before the search, the robot must stand: a few halt poses stand for ``STAND_SECONDS`` each; a
robot that falls in all of them is refused (``TuneError``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stepcast.errors import PhysicsError, StepcastError
from stepcast.gait.control import GaitConfig
from stepcast.geometry import quat_yaw
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.individuals import Individual
from stepcast.robot.leg_map import Servo
from stepcast.sim.commands import random_commands
from stepcast.sim.simulator import SimulationConfig, simulate_session


class TuneError(StepcastError):
    """A tune that cannot start: a robot that cannot stand, a journal of another tune."""


#: The step a command of |g| = 1 asks for, per axis: forward/back and sideways as shares of the
#: leg's length (hip to sole), turn in [deg] (issue 28's goals).
GOAL_STEP = (0.25, 0.08, 10.0)
#: The direction test's commands, in the order they are walked (neighbours close, so that the
#: rate limit's ramps are short).
DIRECTIONS: tuple[tuple[float, float, float], ...] = (
    (1.0, 0.0, 0.0),
    (0.5, 0.5, 0.5),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.0, 0.0, -1.0),
    (0.0, -1.0, 0.0),
    (-0.5, -0.5, -0.5),
    (-1.0, 0.0, 0.0),
)
MEASURED_SECONDS = 2.5  # of each direction, after its command has reached its target [s]
RANDOM_SECONDS = 30.0  # of each random-command session [s]
TUNING_SEEDS = (101, 102)
STAND_SECONDS = 4.0
FALLEN_SEGMENT = 2.0  # a direction's error when the robot fell in it (standing still: |g|_1)
#: score = STEP_WEIGHT x the mean direction error + FALL_WEIGHT x falls a minute + TILT_WEIGHT x
#: the RMS tilt: standing still (about 2.3) must score worse than walking with a fall a minute
STEP_WEIGHT = 2.0
FALL_WEIGHT = 1.0  # per fall a minute
TILT_WEIGHT = 5.0  # per rad of RMS trunk tilt
FAILED = 100.0  # the score of a candidate the simulator cannot run (unstable)

#: What the search moves, and in which range: ``(low, high)`` of the setting itself, except
#: ``step_frequency`` (times the pendulum-scaled start, ``start_gait``) and ``push_share``
#: (push_extension over halt_extension, so that every candidate is a valid gait).
SPACE: dict[str, tuple[float, float]] = {
    "step_frequency": (0.6, 1.6),
    "halt_extension": (0.01, 0.15),
    "push_share": (0.0, 1.0),
    "lift_extension": (0.02, 0.2),
    "weight_shift": (0.0, 0.3),
    "weight_shift_lead": (-0.5, 1.0),
    "trunk_lean": (-0.1, 0.25),
    "halt_leg_roll": (-0.03, 0.1),
    "sagittal_gain": (0.05, 0.5),
    "lateral_gain": (0.02, 0.3),
    "turn_gain": (0.05, 0.5),
}
SERVO_SCALE = "servo_scale"  # the legs' servo gains, times the model's, in [1, --servo-scale]


def start_gait(individual: Individual) -> GaitConfig:
    """Where the search starts: stepcast's default gait, its step frequency scaled to the
    robot's leg length by the pendulum law (f ~ sqrt(g / l)) from the design robot's."""
    gait = GaitConfig(thigh_shank_ratio=individual.gait.thigh_shank_ratio)
    scale = math.sqrt(NOMINAL.leg_length / individual.dimensions.leg_length)
    return dataclasses.replace(gait, step_frequency=round(gait.step_frequency * scale, 4))


def candidate(individual: Individual, values: dict[str, float]) -> Individual:
    """The robot with the settings ``values`` (``SPACE``'s names, ``SERVO_SCALE``)."""
    base = start_gait(individual)
    settings = {k: v for k, v in values.items() if k in SPACE and k != "push_share"}
    # rounded as the robot file writes them, so that the file walks what was measured
    settings["step_frequency"] = round(base.step_frequency * values.get("step_frequency", 1.0), 6)
    if "push_share" in values:
        halt = settings.get("halt_extension", base.halt_extension)
        settings["push_extension"] = round(values["push_share"] * halt, 6)
    gait = dataclasses.replace(individual.gait, **settings)
    robot = dataclasses.replace(individual, gait=gait)
    scale = values.get(SERVO_SCALE, 1.0)
    if scale != 1.0:
        robot = with_servo_scale(robot, scale)
    return robot


def with_servo_scale(individual: Individual, scale: float) -> Individual:
    """The robot with its legs' servo gains (kp and kv) ``scale`` times the model's."""
    source = individual.source
    if source is None:
        raise TuneError(
            f"{individual.name} is one of stepcast's own robots: its servos are its imperfections' "
            "(servo_gain_scale); --servo-scale is for a robot from its model file"
        )
    kept = tuple(s for s in source.servos if s.group == "held")
    legs = tuple(Servo(group=g, scale=scale) for g in ("hip", "knee", "ankle"))
    return dataclasses.replace(individual, source=dataclasses.replace(source, servos=legs + kept))


@dataclass(frozen=True)
class Evaluation:
    """What one candidate did: its score and the parts of it."""

    score: float
    step_error: float  # mean over the direction test's commands [1]
    falls: int  # in the direction test and the random-command sessions
    minutes: float  # walked [min]
    tilt: float  # RMS trunk tilt [rad]
    #: per direction command: the achieved step (forward [m], sideways [m], turn [deg]), or
    #: None where the robot fell
    steps: tuple[tuple[float, float, float] | None, ...] = ()

    def to_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Evaluation:
        """The evaluation ``to_dict`` gave (a journal's JSON has lists for tuples)."""
        steps = tuple(None if s is None else tuple(s) for s in data["steps"])
        return cls(**{**data, "steps": steps})


def _tilt(quaternions: np.ndarray) -> np.ndarray:
    """The trunk's tilt [rad] from its quaternions (w, x, y, z), shape (n, 4)."""
    x, y = quaternions[:, 1], quaternions[:, 2]
    return np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def direction_test(individual: Individual, sim: SimulationConfig) -> tuple[list, int, np.ndarray]:
    """Walk ``DIRECTIONS``, each held until its rate-limited command has been at its target for
    ``MEASURED_SECONDS``. Returns each command's achieved step per axis (None where it fell),
    the falls, and the tilts of the valid ticks."""
    gait = individual.gait
    rate = gait.command_rate_limit
    held = round(MEASURED_SECONDS / sim.gait_dt)
    targets, previous = [], np.zeros(3)
    for g in DIRECTIONS:
        ramp = math.ceil(float(np.abs(np.subtract(g, previous)).max()) / rate / sim.gait_dt) + 1
        targets.append(np.tile(g, (ramp + held, 1)))
        previous = np.asarray(g)
    settle = round(sim.settle_time / sim.gait_dt)
    commands = np.concatenate([np.zeros((settle, 3)), *targets])
    rec = simulate_session(individual, commands, sim)
    yaw = np.unwrap(quat_yaw(rec.trunk_quaternion))
    steps, start = [], settle
    for block in targets:
        a, b = start + len(block) - held, start + len(block) - 1
        start += len(block)
        fell = bool(rec.fallen[a - held : b + 1].any()) or not rec.valid[a : b + 1].all()
        if fell:
            steps.append(None)
            continue
        steps.append(advance_per_step(rec, a, b, gait.step_frequency, yaw))
    return steps, len(rec.falls), _tilt(rec.trunk_quaternion[rec.valid])


def advance_per_step(
    rec, a: int, b: int, step_frequency: float, yaw: np.ndarray | None = None
) -> tuple[float, float, float]:
    """How far the trunk went per step from tick ``a`` to tick ``b`` of a session record, in
    its heading at ``a``: forward [m], sideways [m] and turn [deg]; ``yaw``: the record's
    unwrapped trunk yaw, where the caller has it."""
    if yaw is None:
        yaw = np.unwrap(quat_yaw(rec.trunk_quaternion))
    n_steps = (rec.time[b] - rec.time[a]) * step_frequency
    c, s = math.cos(yaw[a]), math.sin(yaw[a])
    dx, dy = rec.trunk_position[b, :2] - rec.trunk_position[a, :2]
    return (
        float(c * dx + s * dy) / n_steps,
        float(-s * dx + c * dy) / n_steps,
        float(np.degrees(yaw[b] - yaw[a])) / n_steps,
    )


def step_errors(steps: Sequence, leg_length: float) -> list[float]:
    """Each direction command's error: per axis, |achieved - g x goal| over the goal's size,
    summed (standing still: |g|_1); ``FALLEN_SEGMENT`` where the robot fell."""
    size = np.array([GOAL_STEP[0] * leg_length, GOAL_STEP[1] * leg_length, GOAL_STEP[2]])
    errors = []
    for g, step in zip(DIRECTIONS, steps, strict=True):
        if step is None:
            errors.append(FALLEN_SEGMENT)
            continue
        wanted = np.asarray(g) * size
        errors.append(float(np.sum(np.abs(np.asarray(step) - wanted) / size)))
    return errors


def evaluate(
    individual: Individual,
    values: dict[str, float],
    seeds: Sequence[int] = TUNING_SEEDS,
    random_seconds: float = RANDOM_SECONDS,
) -> Evaluation:
    """One candidate's walk and score (a task of the engine)."""
    sim = SimulationConfig()
    robot = candidate(individual, values)
    try:
        steps, falls, tilts = direction_test(robot, sim)
        minutes = 0.0
        for seed in seeds:
            commands, _ = random_commands(random_seconds, sim.gait_dt, np.random.default_rng(seed))
            rec = simulate_session(robot, commands, sim)
            falls += len(rec.falls)
            tilts = np.concatenate([tilts, _tilt(rec.trunk_quaternion[rec.valid])])
            minutes += random_seconds / 60.0
    except PhysicsError:
        return Evaluation(FAILED, FALLEN_SEGMENT, 0, 0.0, math.pi)
    errors = step_errors(steps, individual.dimensions.leg_length)
    minutes += len(steps) * MEASURED_SECONDS / 60.0
    tilt = float(np.sqrt(np.mean(tilts**2))) if len(tilts) else math.pi
    step_error = float(np.mean(errors))
    score = STEP_WEIGHT * step_error + FALL_WEIGHT * falls / minutes + TILT_WEIGHT * tilt
    return Evaluation(score, step_error, falls, minutes, tilt, tuple(steps))


def stands(individual: Individual, values: dict[str, float]) -> bool:
    """Whether the robot stands ``STAND_SECONDS`` in the halt pose of ``values`` (a task)."""
    sim = SimulationConfig()
    ticks = round(STAND_SECONDS / sim.gait_dt)
    try:
        rec = simulate_session(candidate(individual, values), np.zeros((ticks, 3)), sim)
    except PhysicsError:
        return False
    return not rec.falls


#: The halt poses the standing check tries: halt extension x trunk lean.
STAND_TRIES = tuple(
    {"halt_extension": e, "trunk_lean": lean, "push_share": 0.5}
    for e in (0.02, 0.05, 0.1, 0.15)
    for lean in (0.0, 0.1)
)


def _space(servo_scale: float | None) -> dict[str, tuple[float, float]]:
    space = dict(SPACE)
    if servo_scale is not None and servo_scale > 1.0:
        space[SERVO_SCALE] = (1.0, servo_scale)
    return space


@dataclass(frozen=True)
class TuneResult:
    settings: dict[str, float]  # the best candidate's ``SPACE`` values
    individual: Individual  # the robot with them
    evaluation: Evaluation
    trials: int  # evaluated, over every run of this tune


def tune(
    individual: Individual,
    journal: Path,
    engine,  # stepcast.engine.Engine
    rounds: int = 12,
    population: int | None = None,
    seeds: Sequence[int] = TUNING_SEEDS,
    servo_scale: float | None = None,
    seed: int = 1,
    say: Callable[[str], None] = lambda line: None,
) -> TuneResult:
    """Search ``rounds`` rounds of ``population`` candidates (CMA-ES's own default: 4 + 3 ln d)
    and return the best candidate; the trials are kept in ``journal`` (a run that finds rounds
    done there does the rest). ``say`` gets a line per round."""
    import optuna
    from optuna.storages.journal import JournalFileBackend

    if individual.source is None:
        raise TuneError(
            f"{individual.name} is one of stepcast's own robots, with its gait in "
            "robot.individuals; stepcast tune is for a robot from its model file (an MJCF .xml, "
            "or a robot file with an [mjcf] table)"
        )
    space = _space(servo_scale)
    population = population or 4 + int(3 * math.log(len(space)))
    about = {"robot": individual.name, "space": sorted(space), "seeds": list(seeds), "seed": seed,
             "population": population}  # fmt: skip
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def open_study():
        storage = optuna.storages.JournalStorage(JournalFileBackend(str(journal)))
        study = optuna.create_study(
            study_name="stepcast-tune", storage=storage, load_if_exists=True
        )
        if study.user_attrs.get("about", about) != about:
            raise TuneError(
                f"{str(journal)!r} is the journal of another tune ({study.user_attrs['about']}); "
                "give another --out, or remove it to start again"
            )
        return study

    if Path(journal).exists():
        open_study()  # another tune's journal: refused before any work
    shared = engine.share(individual)
    extra = {SERVO_SCALE: servo_scale} if SERVO_SCALE in space else {}
    tries = [{**t, **extra} for t in STAND_TRIES]
    standing = engine.map(stands, [(shared, t) for t in tries])
    if not any(standing):
        gains = f"x{servo_scale:g}" if SERVO_SCALE in space else "as published"
        raise TuneError(
            f"the robot falls in {len(tries)} of {len(tries)} standing tries (halt extension "
            f"0.02-0.15, trunk lean 0-0.1 rad, servo gains {gains}); no gait can start from "
            "there: stiffer servos may hold it (--servo-scale 3), or check the model's masses "
            "and servo gains"
        )
    start = start_values(individual, tries[standing.index(True)], space)
    # the start is the middle of every parameter's range (``_values``): CMA-ES's first mean
    study = open_study()
    study.set_user_attr("about", about)
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL)  # cut off by an interrupt
    done = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))
    distributions = {name: optuna.distributions.FloatDistribution(0.0, 1.0) for name in space}
    if done == 0:  # the start itself first: the tune never ends worse than where it began
        study.enqueue_trial(dict.fromkeys(space, 0.5))
        trial = study.ask(distributions)
        result = evaluate(individual, _values(trial.params, space, start), tuple(seeds))
        _tell(study, trial, result)
        say(f"start: score {result.score:.3f} (step error {result.step_error:.2f}, "
            f"{result.falls} falls in {result.minutes:.1f} min)")  # fmt: skip
        done = 1
    for r in range((done - 1) // population, rounds):
        # a sampler per round, seeded by the round: CMA-ES's state comes back from the journal,
        # its random numbers do not, so a resumed tune draws what an uninterrupted one draws
        study.sampler = optuna.samplers.CmaEsSampler(
            seed=seed * 1000 + r, popsize=population, warn_independent_sampling=False
        )
        trials = [study.ask(distributions) for _ in range(population)]
        values = [_values(t.params, space, start) for t in trials]
        results = engine.map(evaluate, [(shared, v, tuple(seeds)) for v in values])
        for trial, result in zip(trials, results, strict=True):
            _tell(study, trial, result)
        best = Evaluation.from_dict(study.best_trial.user_attrs["evaluation"])
        say(
            f"round {r + 1}/{rounds}: best score {best.score:.3f} (step error "
            f"{best.step_error:.2f}, {best.falls} falls in {best.minutes:.1f} min, tilt "
            f"{math.degrees(best.tilt):.1f} deg); this round "
            f"{min(e.score for e in results):.3f} to {max(e.score for e in results):.3f}"
        )
    settings = _values(study.best_trial.params, space, start)
    return TuneResult(
        settings=settings,
        individual=candidate(individual, settings),
        evaluation=Evaluation.from_dict(study.best_trial.user_attrs["evaluation"]),
        trials=len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))),
    )


def _tell(study, trial, result: Evaluation) -> None:
    """Record a candidate's evaluation with its trial (the result file reads it back), then
    its score."""
    trial.set_user_attr("evaluation", result.to_dict())
    study.tell(trial, result.score)


def start_values(
    individual: Individual, stand: dict[str, float], space: dict[str, tuple[float, float]]
) -> dict[str, float]:
    """Where the search starts, in ``SPACE``'s units: ``start_gait``, in the halt pose that
    stood (``stand``), the servo scale half way to what is allowed."""
    gait = start_gait(individual)
    start = {name: float(getattr(gait, name)) for name in space if hasattr(gait, name)}
    start["step_frequency"] = 1.0
    start["push_share"] = gait.push_extension / gait.halt_extension
    start.update({k: v for k, v in stand.items() if k in ("halt_extension", "trunk_lean")})
    if SERVO_SCALE in space:  # the middle of what is allowed (a bound would flatten half the range)
        start[SERVO_SCALE] = sum(space[SERVO_SCALE]) / 2
    return {k: float(np.clip(v, *space[k])) for k, v in start.items()}


def _values(
    params: dict[str, float], space: dict[str, tuple[float, float]], start: dict[str, float]
) -> dict[str, float]:
    """A trial's parameters, each in [0, 1], in the units of ``SPACE``: 0 is the range's low
    end, 1/2 the start, 1 the high end, linear between."""
    out = {}
    for name, (low, high) in space.items():
        u, mid = params[name], start[name]
        value = low + 2 * u * (mid - low) if u < 0.5 else mid + (2 * u - 1) * (high - mid)
        out[name] = round(value, 6)
    return out


def _toml_value(value: object) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def robot_file_text(result: TuneResult, path: Path, lines: Sequence[str]) -> str:
    """The robot TOML of a tune's result: the model file (relative to ``path``'s folder), the
    leg map and servo settings it was tuned with, its gait; ``lines`` go first, as comments."""
    robot = result.individual
    source = robot.source
    assert source is not None
    out = [f"# {line}" for line in lines]
    out += ["", f"name = {_toml_value(robot.name)}", "", "[mjcf]"]
    model = Path(source.path)
    try:  # beside the robot file or below it: relative, so that the two move together
        model_text = os.path.relpath(model, Path(path).resolve().parent)
    except ValueError:  # another drive
        model_text = str(model)
    if model_text.startswith(".."):
        model_text = str(model)
    out.append(f"file = {_toml_value(model_text)}")
    defaults = {f.name: f.default for f in dataclasses.fields(type(source))}
    for key in ("servo_speed", "servo_gain", "servo_torque", "keyframe"):
        if getattr(source, key) != defaults[key]:
            out.append(f"{key} = {_toml_value(getattr(source, key))}")
    for servo in source.servos:
        out += ["", f"[mjcf.servos.{servo.group}]"]
        out += [f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(servo).items()
                if k != "group" and v is not None]  # fmt: skip
    if source.legs is not None:
        legs = source.legs
        out += ["", "[mjcf.legs]"]
        out += [f"{k} = {_toml_value(getattr(legs, k))}" for k in ("trunk", "head")
                if getattr(legs, k) is not None]  # fmt: skip
        for i, leg in enumerate(("left", "right")):
            out += ["", f"[mjcf.legs.{leg}]", f"joints = {_toml_value(list(legs.joints[i]))}"]
            if legs.signs is not None:
                out.append(f"signs = {_toml_value(list(legs.signs[i]))}")
            if legs.sole_geoms[i]:
                out.append(f"sole_geoms = {_toml_value(list(legs.sole_geoms[i]))}")
    gait = robot.gait
    default = GaitConfig(thigh_shank_ratio=gait.thigh_shank_ratio)
    out += ["", "[gait]"]
    out += [f"{f.name} = {_toml_value(round(getattr(gait, f.name), 6))}"
            for f in dataclasses.fields(gait)
            if f.name != "thigh_shank_ratio" and getattr(gait, f.name) != getattr(default, f.name)]  # fmt: skip
    imperfections = robot.imperfections
    changed = [f for f in dataclasses.fields(imperfections)
               if getattr(imperfections, f.name) != f.default]  # fmt: skip
    if changed:
        out += ["", "[imperfections]"]
        out += [f"{f.name} = {_toml_value(getattr(imperfections, f.name))}" for f in changed]
    return "\n".join(out) + "\n"


def describe(result: TuneResult, seeds: Sequence[int]) -> list[str]:
    """A tune's result in lines: what was done, the score, the steps per direction."""
    e = result.evaluation
    lines = [
        f"written by stepcast tune: {result.trials} candidates, tuning seeds "
        f"{', '.join(map(str, seeds))}",
        f"score {e.score:.3f}: step error {e.step_error:.2f}, {e.falls} falls in "
        f"{e.minutes:.1f} min, RMS tilt {math.degrees(e.tilt):.1f} deg",
        "steps per direction (forward cm, sideways cm, turn deg):",
    ]
    for g, step in zip(DIRECTIONS, e.steps, strict=True):
        where = (
            "fell"
            if step is None
            else f"{100 * step[0]:+.1f}, {100 * step[1]:+.1f}, {step[2]:+.1f}"
        )
        lines.append(f"  g = {g}: {where}")
    return lines
