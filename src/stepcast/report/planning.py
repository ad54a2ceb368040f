"""The planning evaluation: every planner on the same random targets, walked in the simulator."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import atomic_directory, write_json
from stepcast.engine import Engine
from stepcast.gait.cpg import LEGS
from stepcast.intervals import mean_interval, share_interval
from stepcast.plan.ball import aim_behind, step_on_ball
from stepcast.plan.closed_loop import TIGHTER_CM, Walk, is_hit, walk_to
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner, PlannerConfig, check_target
from stepcast.predict.base import Predictor
from stepcast.robot.individuals import Individual
from stepcast.sim.ball import Ball
from stepcast.sim.robots import load_robot
from stepcast.sim.walker import Walker

METHODS = ("planner, learned model", "planner, kinematic model", "naive controller")
TARGET_DISTANCE = (0.5, 2.0)  # [m] from the start


def random_targets(
    n: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Targets 0.5-2 m from the start in any direction, with any heading, for either foot."""
    distance = rng.uniform(*TARGET_DISTANCE, n)
    direction = rng.uniform(-math.pi, math.pi, n)
    heading = rng.uniform(-math.pi, math.pi, n)
    targets = np.column_stack([distance * np.cos(direction), distance * np.sin(direction), heading])
    return targets, rng.integers(0, 2, n)


#: Targets per job of the planning evaluation: jobs small enough to keep every worker busy to the
#: end, whatever the number of workers (each job's walks are the same for any number).
TARGETS_PER_JOB = 5


def _walks(
    settled: Walker,
    planner: FootstepPlanner | None,
    robot: str,
    method: str,
    targets: NDArray[np.float64],
    legs: NDArray[np.int64],
    seed: int,
    first: int,
) -> list[dict[str, object]]:
    """A task: one robot and one method (``planner`` None: the naive controller) over a range of
    targets, each walk from a clone of the ``settled`` walker."""
    out = []
    for i, (target, leg) in enumerate(zip(targets, legs, strict=True), start=first):
        walker = settled.clone(np.random.default_rng([seed, i]))
        if settled.ball is None:
            walk = walk_to(walker, planner, target, int(leg))
        else:  # the ball lies where the target is; the foot is the planner's choice
            walker.place_ball(target[0], target[1])
            walk = _onto_ball(walker, planner)
        row = {
            "robot": robot,
            "method": method,
            "target": i,
            "leg": walk.target_leg,
            "steps": walk.steps,
            "position_error": walk.position_error,
            "yaw_error": walk.yaw_error,
            "hit": walk.hit,
            "fell": walk.fell,
        }
        if walk.ball:
            row["touches"] = walk.touches
        out.append(row)
    return out


def _onto_ball(walker: Walker, planner: FootstepPlanner | None) -> Walk:
    """``plan.ball.step_on_ball`` with the walker's feet and ball."""
    assert walker.ball is not None
    centroids = [offset[:2] for offset in walker.offsets]  # the capture's marker centroids
    behind = aim_behind(walker.individual.dimensions.foot_length, walker.ball.radius)
    return step_on_ball(walker, planner, centroids, behind=behind)


def evaluate_planning(
    predictors: dict[str, dict[str, Predictor]],
    n_targets: int,
    seed: int,
    engine: Engine | None = None,
    config: PlannerConfig | None = None,
    individuals: dict[str, Individual] | None = None,
    methods: tuple[str, ...] = METHODS,
    command_limit: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    ball: Ball | None = None,
) -> list[dict[str, object]]:
    """Every method on the same ``n_targets`` random targets for each robot, as tasks on
    ``engine``; the same rows on any engine; ``progress(done, total)`` as the tasks finish.
    With ``ball``, a ball lies at each target's position and the walk is to step on it
    (``plan.ball``): a hit is the foot coming down on it, and each row counts the steps that
    touched it before (``touches``).

    Args:
        predictors: per robot, ``{"learned": ..., "kinematic": ...}`` predictors.
        config: the planners' settings (``PlannerConfig()`` when None); the naive controller has
            none.
        individuals: per robot, the individual that walks (``load_robot`` of the name when
            None): a gait with feedback walks with it.
        methods: which of ``METHODS`` to walk.
        command_limit: the planners' largest |g|_1 (``footstep_model.limit_for`` each robot's
            gait when None).

    Returns:
        One row per walk (robot, method, target, steps, errors [m, rad], hit, fell).
    """
    engine = engine or Engine()
    jobs = planning_jobs(
        predictors, n_targets, seed, config, individuals, methods, command_limit, engine, ball
    )
    return [row for part in engine.map(_walks, jobs, progress) for row in part]


def planning_jobs(
    predictors: dict[str, dict[str, Predictor]],
    n_targets: int,
    seed: int,
    config: PlannerConfig | None = None,
    individuals: dict[str, Individual] | None = None,
    methods: tuple[str, ...] = METHODS,
    command_limit: float | None = None,
    engine: Engine | None = None,
    ball: Ball | None = None,
) -> list[tuple]:
    """The evaluation's jobs for ``_walks``, each planner built once and each robot settled once
    (and shared with ``engine``'s workers once)."""
    engine = engine or Engine()
    targets, legs = random_targets(n_targets, np.random.default_rng(seed))
    jobs = []
    for robot, preds in predictors.items():
        individual = (individuals or {}).get(robot) or load_robot(robot)
        settled = engine.share(Walker(individual, ball=ball))  # each walk clones it
        for method, key in zip(METHODS, ("learned", "kinematic", None), strict=True):
            if method not in methods:
                continue
            predictor = None if key is None else preds[key]  # only the methods walked
            planner = (
                None
                if predictor is None
                else engine.share(
                    FootstepPlanner(
                        FootstepModel(predictor, individual.gait, command_limit), config
                    )
                )
            )
            for lo in range(0, n_targets, TARGETS_PER_JOB):
                hi = min(n_targets, lo + TARGETS_PER_JOB)
                jobs.append(
                    (settled, planner, robot, method, targets[lo:hi], legs[lo:hi], seed, lo)
                )
    return jobs


def _method_summary(mine: list[dict[str, object]]) -> dict[str, object]:
    done = [r for r in mine if math.isfinite(r["position_error"])]
    pos = np.array([r["position_error"] for r in done]) * 100
    yaw = np.degrees([r["yaw_error"] for r in done])
    return {
        "targets": len(mine),
        "hit_share": float(np.mean([r["hit"] for r in mine])),
        "hit_share_ci": list(share_interval(sum(r["hit"] for r in mine), len(mine))[1:]),
        "falls": int(sum(r["fell"] for r in mine)),
        # the gait's falls taken out: how often the footsteps themselves were good enough
        "hit_share_standing": float(np.mean([r["hit"] for r in done])) if done else math.nan,
        # the share hit at tighter tolerances (heading still within HIT_YAW)
        "hit_share_within_cm": {
            f"{cm:g}": float(
                np.mean([is_hit(r["position_error"], r["yaw_error"], cm / 100) for r in mine])
            )
            for cm in TIGHTER_CM
        },
        "position_mean_cm": float(pos.mean()) if len(pos) else math.nan,
        "position_p95_cm": float(np.percentile(pos, 95)) if len(pos) else math.nan,
        "yaw_mean_deg": float(np.mean(yaw)) if len(yaw) else math.nan,
        "yaw_p95_deg": float(np.percentile(yaw, 95)) if len(yaw) else math.nan,
        "steps_median": float(np.median([r["steps"] for r in mine])),
    }


def per_method(
    rows: list[dict[str, object]], summary: Callable[[list[dict[str, object]]], dict]
) -> dict[str, dict[str, dict[str, object]]]:
    """``summary`` of each robot and method's rows (``METHODS`` order), per robot and method."""
    out: dict[str, dict[str, dict[str, object]]] = {}
    for robot in sorted({r["robot"] for r in rows}):
        out[robot] = {}
        for method in METHODS:
            mine = [r for r in rows if r["robot"] == robot and r["method"] == method]
            if mine:
                out[robot][method] = summary(mine)
    return out


def _ball_summary(mine: list[dict[str, object]]) -> dict[str, object]:
    hits = sum(r["hit"] for r in mine)
    clean = sum(r["hit"] and r["touches"] == 0 for r in mine)
    return {
        "placements": len(mine),
        "hit_share": hits / len(mine),
        "hit_share_ci": list(share_interval(hits, len(mine))[1:]),
        "clean_hit_share": clean / len(mine),
        "clean_hit_share_ci": list(share_interval(clean, len(mine))[1:]),
        "touched_share": float(np.mean([r["touches"] > 0 for r in mine])),
        "falls": int(sum(r["fell"] for r in mine)),
        "steps_median": float(np.median([r["steps"] for r in mine])),
    }


def summarise_ball(rows: list[dict[str, object]]) -> dict[str, dict[str, dict[str, object]]]:
    """Per robot and method, walks onto a ball: the share whose foot came down on it (exact
    binomial interval), the share that did so without touching it before, falls, steps."""
    return per_method(rows, _ball_summary)


def summarise_planning(rows: list[dict[str, object]]) -> dict[str, dict[str, dict[str, object]]]:
    """Per robot and method: final position error (mean, 95th percentile) [cm], heading error
    [deg], steps, share of targets hit (``plan.closed_loop.is_hit``), falls, and the share hit of
    the walks that did not fall."""
    return per_method(rows, _method_summary)


def compare_methods(rows: list[dict[str, object]]) -> dict[str, dict[str, dict[str, object]]]:
    """Per robot, each planner against the next method of ``METHODS`` it was walked beside, on
    the same targets: the difference of their hit shares (A - B; positive: A hits more) with the
    paired bootstrap 95 % interval over targets (independent tries, ``intervals``)."""
    out: dict[str, dict[str, dict[str, object]]] = {}
    for robot in sorted({r["robot"] for r in rows}):
        hits = {(r["method"], r["target"]): float(r["hit"]) for r in rows if r["robot"] == robot}
        walked = [m for m in METHODS if any(k[0] == m for k in hits)]
        out[robot] = {}
        for i, a in enumerate(walked):
            for b in walked[i + 1 :]:
                targets = sorted(t for m, t in hits if m == a and (b, t) in hits)
                d = [hits[a, t] - hits[b, t] for t in targets]
                out[robot][f"{a} vs {b}"] = {
                    "targets": len(targets),
                    "hit_share_difference": list(mean_interval(np.array(d), np.arange(len(d)))),
                }
    return out


def plan_and_walk(
    individual: Individual,
    predictor: Predictor,
    target: NDArray[np.float64],
    target_leg: int,
    seed: int,
) -> Walk:
    """Walk ``individual`` in the simulator to put ``target_leg`` on ``target`` with a planner on
    ``predictor``; the target is checked (finite, not under the other foot, reachable by the
    model's plan within the step cap) before any walking."""
    walker = Walker(individual, rng=np.random.default_rng(seed))
    check_target(target, walker.feet(), target_leg)
    planner = FootstepPlanner(FootstepModel(predictor, individual.gait))
    planner.plan(
        walker.feet(), 1 - walker.swing_leg, walker.g, target, target_leg, must_arrive=True
    )
    return walk_to(walker, planner, target, target_leg)


def write_walk(out: Path, walk: Walk, about: dict[str, object]) -> None:
    """The directory ``out``, atomically: ``plan.json`` (``about``, the first plan, the footsteps
    walked, the result) and ``plan.png`` (``figures.plot_walk``)."""
    import matplotlib.pyplot as plt

    from stepcast.report.figures import plot_walk, save_figure

    def footsteps(points: list[tuple[int, float, float, float]]) -> list[dict[str, object]]:
        return [{"leg": LEGS[leg], "x": x, "y": y, "yaw": yaw} for leg, x, y, yaw in points]

    doc = {
        **about,
        "target": {
            "x": walk.target[0],
            "y": walk.target[1],
            "yaw": walk.target[2],
            "foot": LEGS[walk.target_leg],
        },
        "first_plan": footsteps(walk.first_plan),
        "walked": footsteps(walk.walked),
        "steps": walk.steps,
        "fell": walk.fell,
        "final_position_error_m": None if walk.final is None else walk.position_error,
        "final_yaw_error_rad": None if walk.final is None else walk.yaw_error,
        "hit": walk.hit,
    }
    with atomic_directory(out) as tmp:
        write_json(tmp / "plan.json", doc)
        fig, ax = plt.subplots(figsize=(7, 6))
        plot_walk(walk, ax)
        save_figure(fig, tmp / "plan.png")


def plan_to_target(
    individual: Individual,
    model: Path | None,
    target: tuple[float, float, float],
    foot: str,
    seed: int,
    out: Path,
) -> Walk:
    """``stepcast plan``: ``individual`` walks to put ``foot`` on ``target`` [m, m, rad] with a
    planner on the footprint model file ``model`` (the kinematic model when None); writes the
    directory ``out`` (``write_walk``)."""
    from stepcast.predict.base import FOOTPRINT, require_target
    from stepcast.predict.kinematic import KinematicPredictor
    from stepcast.predict.model_file import load_model

    predictor = (
        load_model(model, individual.gait)
        if model
        else KinematicPredictor(individual.gait, individual.dimensions)
    )
    require_target(
        predictor, FOOTPRINT, "the planner (it steps from where each foot landed)", str(model or "")
    )
    walk = plan_and_walk(individual, predictor, np.array(target), LEGS.index(foot), seed)
    about = {
        "robot": individual.name,
        "model": str(model) if model else "kinematic",
        "feedback": individual.gait.feedback,
    }
    write_walk(out, walk, about)
    return walk
