"""The kick evaluation (issue 29): every method kicking a KidSize ball toward a goal, around
0-3 other robots, walked in the simulator; and ``stepcast kick``, one such kick."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import atomic_directory, write_json
from stepcast.engine import Engine
from stepcast.errors import StepcastError
from stepcast.gait.cpg import LEGS
from stepcast.intervals import share_interval
from stepcast.plan.footstep_model import FootstepModel, limit_for
from stepcast.plan.kick import Kick, kick_ball
from stepcast.plan.planner import FootstepPlanner, PlannerConfig
from stepcast.predict.base import Predictor
from stepcast.report.planning import METHODS, per_method
from stepcast.robot.individuals import Individual
from stepcast.sim.ball import KIDSIZE_BALL, Ball
from stepcast.sim.obstacles import MAX_SPEED, PATROL, RADIUS, Obstacle
from stepcast.sim.render import WalkRecorder
from stepcast.sim.walker import Walker

BALL_DISTANCE = (0.5, 2.0)  # [m] from the start, in any direction
GOAL_DISTANCE = 3.0  # [m]: the goal lies this far from the ball, in any direction
MAX_OBSTACLES = 3
#: where a drawn obstacle may stand: at least this far from the robot's start, the ball, each
#: other, and the ball's first metre of roll toward the goal [m] (centres, wherever it walks).
#: From the ball: the staging pose stands about 0.25 m behind it, and an obstacle 0.6 m from
#: the ball leaves it clear of the robot's reach (0.12-0.19 m) at any approach heading.
KEEP_FROM_START, KEEP_FROM_BALL, KEEP_APART, KEEP_FROM_ROLL = 0.35, 0.6, 0.45, 0.3
#: the field a kick is asked on: a ball farther from the robot than the KidSize field's
#: diagonal (9 m by 6 m, the Humanoid League's) is out of its reach
FIELD_REACH = math.hypot(9.0, 6.0)
TRIES_PER_JOB = 5


class KickInputError(StepcastError):
    """A ball, goal or obstacles file stepcast cannot kick with."""


def _segment_distance(p: NDArray, a: NDArray, b: NDArray) -> float:
    d = b - a
    t = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-18), 0.0, 1.0))
    return float(np.hypot(*(a + t * d - p)))


def _sweep(o: Obstacle) -> tuple[NDArray, NDArray]:
    """The two ends of the segment an obstacle walks along (one point standing)."""
    speed = math.hypot(o.vx, o.vy)
    centre = np.array([o.x, o.y])
    if speed == 0.0:
        return centre, centre
    u = np.array([o.vx, o.vy]) / speed * PATROL
    return centre - u, centre + u


def random_kicks(
    n: int, rng: np.random.Generator
) -> list[tuple[NDArray[np.float64], NDArray[np.float64], list[Obstacle]]]:
    """``n`` kicks: a ball 0.5-2 m from the start in any direction, a goal 3 m beyond it in any
    direction, and 0-3 other robots between the start and the ball (each standing, or walking
    to and fro at ``MAX_SPEED`` in any direction, kept clear of the start, the ball, each other
    and the ball's way to the goal)."""
    out = []
    for _ in range(n):
        distance, bearing = rng.uniform(*BALL_DISTANCE), rng.uniform(-math.pi, math.pi)
        ball = distance * np.array([math.cos(bearing), math.sin(bearing)])
        way = rng.uniform(-math.pi, math.pi)
        goal = ball + GOAL_DISTANCE * np.array([math.cos(way), math.sin(way)])
        roll_end = ball + np.array([math.cos(way), math.sin(way)])
        obstacles: list[Obstacle] = []
        for _ in range(int(rng.integers(0, MAX_OBSTACLES + 1))):
            for _ in range(100):
                at = ball * rng.uniform(0.2, 0.8) + rng.normal(0.0, 0.25, 2)
                walks = rng.uniform() < 0.5
                heading = rng.uniform(-math.pi, math.pi)
                v = MAX_SPEED * np.array([math.cos(heading), math.sin(heading)]) * walks
                o = Obstacle(float(at[0]), float(at[1]), float(v[0]), float(v[1]))
                a, b = _sweep(o)
                if (
                    _segment_distance(np.zeros(2), a, b) >= KEEP_FROM_START
                    and _segment_distance(ball, a, b) >= KEEP_FROM_BALL
                    and min(_segment_distance(ball, a, b), _segment_distance(roll_end, a, b))
                    >= KEEP_FROM_ROLL
                    and _segment_distance_between(a, b, ball, roll_end) >= KEEP_FROM_ROLL
                    and all(
                        _segment_distance_between(a, b, *_sweep(other)) >= KEEP_APART
                        for other in obstacles
                    )
                ):
                    obstacles.append(o)
                    break
        out.append((ball, goal, obstacles))
    return out


def _segment_distance_between(a: NDArray, b: NDArray, c: NDArray, d: NDArray) -> float:
    """The distance between segments a-b and c-d that do not cross (the nearest end to a side)."""
    return min(
        _segment_distance(a, c, d),
        _segment_distance(b, c, d),
        _segment_distance(c, a, b),
        _segment_distance(d, a, b),
    )


def _centroids(walker: Walker) -> list[NDArray[np.float64]]:
    return [offset[:2] for offset in walker.offsets]


def kick_once(
    walker: Walker,
    planner: FootstepPlanner | None,
    ball: NDArray[np.float64],
    goal: NDArray[np.float64],
    obstacles: list[Obstacle],
) -> Kick:
    """``walker`` (its world holds a ball and obstacles) kicks toward ``goal`` from here."""
    assert walker.ball is not None
    walker.place_ball(float(ball[0]), float(ball[1]))
    walker.place_obstacles(obstacles)
    foot_length = walker.individual.dimensions.foot_length
    forward = min(1.0, limit_for(walker.individual.gait))  # as fast as the planners walk it
    return kick_ball(
        walker, planner, goal, _centroids(walker), foot_length, walker.ball.radius, RADIUS, forward
    )


def _kicks(
    settled: Walker,
    planner: FootstepPlanner | None,
    robot: str,
    method: str,
    problems: list[tuple[NDArray[np.float64], NDArray[np.float64], list[Obstacle]]],
    seed: int,
    first: int,
) -> list[dict[str, object]]:
    """A task: one robot and one method over a range of kicks, each from a clone of ``settled``."""
    out = []
    for i, (ball, goal, obstacles) in enumerate(problems, start=first):
        walker = settled.clone(np.random.default_rng([seed, i]))
        k = kick_once(walker, planner, ball, goal, obstacles)
        out.append(
            {
                "robot": robot,
                "method": method,
                "target": i,
                "obstacles": len(obstacles),
                "leg": k.approach.leg,
                "offset_deg": math.degrees(k.approach.heading - k.goal_direction),
                "forecast": k.approach.forecast,
                "approach_steps": k.walk.steps,
                "steps": k.steps,
                "kicked": k.kicked,
                "direction_error_deg": math.degrees(k.direction_error) if k.kicked else math.nan,
                "deflection_deg": math.degrees(k.deflection) if k.kicked else math.nan,
                "roll": k.roll,
                "on_target": k.on_target,
                "obstacle_touches": k.walk.obstacle_touches,
                "ball_touches": k.walk.touches,
                "fell": k.fell,
                "hit": k.success,
            }
        )
    return out


def evaluate_kicks(
    predictors: dict[str, dict[str, Predictor]],
    individuals: dict[str, Individual],
    n: int,
    seed: int,
    engine: Engine | None = None,
    config: PlannerConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    ball: Ball = KIDSIZE_BALL,
) -> list[dict[str, object]]:
    """Every method on the same ``n`` random kicks (``random_kicks`` of ``seed``) for each robot,
    as tasks on ``engine``; one row per kick. A row's ``hit`` is a success: on target, no
    obstacle touched, no fall (``plan.kick.Kick.success``)."""
    engine = engine or Engine()
    problems = random_kicks(n, np.random.default_rng(seed))
    jobs = []
    for robot, preds in predictors.items():
        individual = individuals[robot]
        settled = engine.share(Walker(individual, ball=ball, obstacles=MAX_OBSTACLES))
        for method, key in zip(METHODS, ("learned", "kinematic", None), strict=True):
            planner = (
                None
                if key is None
                else engine.share(
                    FootstepPlanner(FootstepModel(preds[key], individual.gait), config)
                )
            )
            for lo in range(0, n, TRIES_PER_JOB):
                part = problems[lo : lo + TRIES_PER_JOB]
                jobs.append((settled, planner, robot, method, part, seed, lo))
    return [row for part in engine.map(_kicks, jobs, progress) for row in part]


def _kick_summary(mine: list[dict[str, object]]) -> dict[str, object]:
    n, wins = len(mine), sum(r["hit"] for r in mine)
    aimed = sum(r["on_target"] for r in mine)
    # the kicks that met the ball and watched it roll (a fall after the touch has none)
    kicked = [r for r in mine if r["kicked"] and np.isfinite(r["direction_error_deg"])]

    def median(key: str, q: float = 50.0) -> float:
        values = [r[key] for r in kicked]
        if not values:
            return math.nan
        return float(np.median(values) if q == 50.0 else np.percentile(values, q))

    return {
        "kicks": n,
        "hit_share": wins / n,
        "hit_share_ci": list(share_interval(wins, n)[1:]),
        "on_target_share": aimed / n,
        "on_target_share_ci": list(share_interval(aimed, n)[1:]),
        "kicked_share": sum(r["kicked"] for r in mine) / n,
        "direction_error_median_deg": median("direction_error_deg"),
        "direction_error_p95_deg": median("direction_error_deg", 95.0),
        "deflection_median_deg": median("deflection_deg"),
        "roll_median_m": median("roll"),
        "obstacle_touch_steps": int(sum(r["obstacle_touches"] for r in mine)),
        "kicks_touching_obstacles": int(sum(r["obstacle_touches"] > 0 for r in mine)),
        "kicks_with_obstacles": int(sum(r["obstacles"] > 0 for r in mine)),
        "falls": int(sum(r["fell"] for r in mine)),
        "steps_median": float(np.median([r["steps"] for r in mine])),
    }


def summarise_kicks(rows: list[dict[str, object]]) -> dict[str, dict[str, dict[str, object]]]:
    """Per robot and method: the share of successful kicks and of kicks on target (exact
    binomial intervals), the direction error, deflection and roll of the kicks that met the
    ball, obstacle touches (steps, and kicks with any), falls, steps."""
    return per_method(rows, _kick_summary)


def read_obstacles(path: Path) -> list[Obstacle]:
    """Other robots from a TOML file: one ``[[obstacle]]`` table each, with ``x`` and ``y`` [m]
    and, for one that walks to and fro, ``vx`` and ``vy`` [m/s] (docs/planning.md)."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise KickInputError(f"obstacles file {str(path)!r} is not readable TOML: {e}") from None
    tables = doc.get("obstacle", [])
    unknown = set(doc) - {"obstacle"}
    if unknown or not isinstance(tables, list):
        raise KickInputError(
            f"obstacles file {str(path)!r}: expected only [[obstacle]] tables with x, y "
            f"[, vx, vy]; found {sorted(unknown) or 'obstacle = ' + repr(tables)}"
        )
    if len(tables) > MAX_OBSTACLES:
        raise KickInputError(
            f"obstacles file {str(path)!r} has {len(tables)} obstacles; at most {MAX_OBSTACLES}"
        )
    out = []
    for k, t in enumerate(tables, start=1):
        keys = set(t) if isinstance(t, dict) else set()
        if not isinstance(t, dict) or not {"x", "y"} <= keys <= {"x", "y", "vx", "vy"}:
            raise KickInputError(
                f"obstacles file {str(path)!r}, obstacle {k}: expected x, y [m] and optionally "
                f"vx, vy [m/s]; got {t!r}"
            )
        try:
            out.append(Obstacle(**{key: _number(t[key]) for key in t}))
        except (TypeError, ValueError) as e:
            raise KickInputError(f"obstacles file {str(path)!r}, obstacle {k}: {e}") from None
    return out


def _number(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{value!r} is not a number")
    return float(value)


def check_kick(
    ball: NDArray[np.float64],
    goal: NDArray[np.float64],
    obstacles: list[Obstacle],
    ball_radius: float,
) -> None:
    """One line for a kick stepcast cannot walk: a ball or goal not finite, a goal on the ball,
    a ball out of the field's reach, inside or under an obstacle, or an obstacle on the robot."""
    for name, point in (("ball", ball), ("goal", goal)):
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise KickInputError(
                f"--{name} must be two finite numbers X,Y [m]; got {point.tolist()}"
            )
    if np.hypot(*(goal - ball)) < 0.1:
        raise KickInputError(
            "--goal must lie at least 0.1 m from the ball (it gives the direction)"
        )
    if np.hypot(*ball) > FIELD_REACH:
        raise KickInputError(
            f"--ball {ball.tolist()} is {np.hypot(*ball):.1f} m away, out of the field's reach: "
            f"a KidSize field (9 m by 6 m) keeps the ball within {FIELD_REACH:.1f} m of the robot"
        )
    for k, o in enumerate(obstacles, start=1):
        if np.hypot(o.x - ball[0], o.y - ball[1]) < RADIUS + ball_radius:
            raise KickInputError(
                f"the ball ({ball[0]:g}, {ball[1]:g}) lies inside obstacle {k} at ({o.x:g}, {o.y:g}); "
                f"an obstacle is {2 * RADIUS:g} m across: place the ball at least "
                f"{RADIUS + ball_radius:.3f} m from its centre"
            )
        if np.hypot(o.x, o.y) < RADIUS + 0.15:
            raise KickInputError(
                f"obstacle {k} at ({o.x:g}, {o.y:g}) stands on the robot, which starts at the "
                f"origin; place it at least {RADIUS + 0.15:g} m away"
            )


def kick_to(
    individual: Individual,
    predictor: Predictor | None,
    ball: NDArray[np.float64],
    goal: NDArray[np.float64],
    obstacles: list[Obstacle],
    seed: int,
    out: Path,
    gif: bool = True,
) -> Kick:
    """``stepcast kick``: ``individual`` kicks a KidSize ball at ``ball`` toward ``goal`` around
    ``obstacles``, with a planner on ``predictor`` (the naive controller when None); writes the
    directory ``out``: ``kick.json`` (the inputs, footsteps and what the ball did) and, with
    ``gif``, ``kick.gif``."""
    check_kick(ball, goal, obstacles, KIDSIZE_BALL.radius)
    walker = Walker(
        individual, rng=np.random.default_rng(seed), ball=KIDSIZE_BALL, obstacles=len(obstacles)
    )
    planner = (
        None if predictor is None else FootstepPlanner(FootstepModel(predictor, individual.gait))
    )
    with atomic_directory(out) as tmp:
        if gif:  # the GIF streams as the physics runs
            with (
                (tmp / "kick.gif").open("wb") as f,
                WalkRecorder(walker, f, view=_view(ball, goal)) as recorder,
            ):
                k = kick_once(walker, planner, ball, goal, obstacles)
                recorder.hold(1.0)  # a second more, the ball at rest
        else:
            k = kick_once(walker, planner, ball, goal, obstacles)
        write_json(tmp / "kick.json", _kick_doc(individual, ball, goal, obstacles, k))
    return k


def _view(ball: NDArray[np.float64], goal: NDArray[np.float64]) -> tuple[float, float, float]:
    """The stretch of field a kick's GIF shows: the start, the ball and 1.5 m of its roll."""
    way = (goal - ball) / np.hypot(*(goal - ball))
    points = np.array([[0.0, 0.0], ball, ball + 1.5 * way])
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    return float(centre[0]), float(centre[1]), float(np.hypot(*(points - centre).T).max())


def _kick_doc(
    individual: Individual,
    ball: NDArray[np.float64],
    goal: NDArray[np.float64],
    obstacles: list[Obstacle],
    k: Kick,
) -> dict[str, object]:
    """``kick.json``: the inputs, the approach chosen, the footsteps and what the ball did."""
    return {
        "robot": individual.name,
        "feedback": individual.gait.feedback,
        "ball": ball.tolist(),
        "goal": goal.tolist(),
        "obstacles": [vars(o) for o in obstacles],
        "kicking_foot": LEGS[k.approach.leg],
        "heading_offset_deg": math.degrees(k.approach.heading - k.goal_direction),
        "forecast_steps": None if math.isnan(k.approach.forecast) else k.approach.forecast,
        "walked": [
            {"leg": LEGS[leg], "x": x, "y": y, "yaw": yaw} for leg, x, y, yaw in k.walk.walked
        ],
        "steps": k.steps,
        "fell": k.fell,
        "kicked": k.kicked,
        "roll_m": k.roll,
        "direction_error_deg": math.degrees(k.direction_error) if k.kicked else None,
        "on_target": k.on_target,
        "obstacle_touches": k.walk.obstacle_touches,
        "ball_touches_before": k.walk.touches,
        "success": k.success,
    }
