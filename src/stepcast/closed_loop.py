"""Walking to a target in the simulator, re-planning from every measured footstep (DESIGN 7)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stepcast.individuals import Individual
from stepcast.planner import FootstepPlanner, PlannerConfig, check_target, naive_command
from stepcast.step_transform import wrap_angle
from stepcast.walker import FellError, Walker

HIT_POSITION = 0.0335  # [m]: half a tennis ball (6.7 cm)
HIT_YAW = math.radians(5.0)
TIGHTER_CM = (1.0, 1.5, 2.0)  # tolerances [cm] the summary also reports, to show precision


@dataclass
class Walk:
    """One closed-loop walk: what was planned and what the robot did."""

    target: tuple[float, float, float]
    target_leg: int
    planned: list[tuple[int, float, float, float]] = field(default_factory=list)  # leg, x, y, yaw
    walked: list[tuple[int, float, float, float]] = field(default_factory=list)
    first_plan: list[tuple[int, float, float, float]] = field(default_factory=list)
    final: tuple[float, float, float] | None = None  # the target foot's last landing
    fell: bool = False

    @property
    def steps(self) -> int:
        return len(self.walked)

    @property
    def position_error(self) -> float:
        return (
            math.inf
            if self.final is None
            else math.hypot(self.final[0] - self.target[0], self.final[1] - self.target[1])
        )

    @property
    def yaw_error(self) -> float:
        return (
            math.inf
            if self.final is None
            else abs(float(wrap_angle(self.final[2] - self.target[2])))
        )

    @property
    def hit(self) -> bool:
        return is_hit(self.position_error, self.yaw_error)


def is_hit(position_error: float, yaw_error: float, position: float = HIT_POSITION) -> bool:
    """Whether a final foot pose ``position_error`` [m] and ``yaw_error`` [rad] from the target
    counts as a hit: within ``position`` and 5 degrees."""
    return position_error <= position and yaw_error <= HIT_YAW


def walk_to(
    individual: Individual,
    planner: FootstepPlanner | None,
    target: NDArray[np.float64],
    target_leg: int,
    rng: np.random.Generator,
    max_steps: int = 150,
) -> Walk:
    """Walk ``individual`` to put ``target_leg`` on ``target``: with ``planner``, re-planning after
    every measured footstep; with ``planner=None``, the naive proportional controller. A walk that
    has not finished after ``max_steps`` (as long as the planner's own longest plan) ends there,
    scored by the chosen foot's last landing."""
    walker = Walker(individual, rng=rng)
    feet = walker.feet()
    target = check_target(target, feet, target_leg)
    walk = Walk(tuple(float(v) for v in target), target_leg)
    support = 1 - walker.swing_leg
    stopping = False
    partner = planner.partner_goal(target, target_leg) if planner is not None else None
    try:
        for _ in range(max_steps):
            if planner is not None:
                if not walk.first_plan:
                    plan = planner.plan(feet, support, walker.g, target, target_leg, check=False)
                    walk.first_plan = [(s.leg, *s.pose) for s in plan]
                # the plan's first step, without planning the rest again: the policy is stateless
                command, pose, final = planner.choose(
                    feet, support, walker.g, target, target_leg, partner
                )
                walk.planned.append((1 - support, *pose.tolist()))
            else:
                partner = _naive_partner(target, target_leg, feet)
                command = naive_command(feet, target, target_leg, partner)
                stopping = stopping or not command.any()
                command = np.zeros(3) if stopping else command
                final = stopping and float(np.abs(walker.g).max()) < 0.02
            support_before = support
            landing = walker.step(command)
            feet[landing.leg] = landing.pose
            support = landing.leg
            walk.walked.append((landing.leg, *landing.pose.tolist()))
            if landing.leg == target_leg:
                walk.final = tuple(landing.pose.tolist())
                if final and (planner is None or landing.leg == 1 - support_before):
                    break
    except FellError:
        walk.fell = True
        walk.final = None
    return walk


def _naive_partner(
    target: NDArray[np.float64], target_leg: int, feet: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Where the naive controller wants the other foot: beside the target at the current width."""
    width = float(np.hypot(*(feet[0, :2] - feet[1, :2])))
    side = -1.0 if target_leg == 0 else 1.0  # the right foot stands to the left foot's right
    c, s = math.cos(target[2]), math.sin(target[2])
    return np.array([target[0] - s * side * width, target[1] + c * side * width, target[2]])


def random_targets(
    n: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Targets 0.5-2 m from the start in any direction, with any heading, for either foot."""
    distance = rng.uniform(0.5, 2.0, n)
    direction = rng.uniform(-math.pi, math.pi, n)
    heading = rng.uniform(-math.pi, math.pi, n)
    targets = np.column_stack([distance * np.cos(direction), distance * np.sin(direction), heading])
    return targets, rng.integers(0, 2, n)


METHODS = ("planner, learned model", "planner, kinematic model", "naive controller")


def _walks(job: tuple) -> list[dict[str, object]]:
    """Worker: one robot and one method over a list of targets (runs in a process)."""
    from stepcast.individuals import load_individual
    from stepcast.planner import FootstepModel

    robot, method, predictor, targets, legs, seed, seed_offset, config = job
    individual = load_individual(robot)
    planner = (
        None
        if predictor is None
        else FootstepPlanner(FootstepModel(predictor, individual.gait), config)
    )
    out = []
    for i, (target, leg) in enumerate(zip(targets, legs, strict=True), start=seed_offset):
        walk = walk_to(individual, planner, target, int(leg), np.random.default_rng([seed, i]))
        out.append(
            {
                "robot": robot,
                "method": method,
                "target": i,
                "leg": int(leg),
                "steps": walk.steps,
                "position_error": walk.position_error,
                "yaw_error": walk.yaw_error,
                "hit": walk.hit,
                "fell": walk.fell,
            }
        )
    return out


def evaluate_planning(
    predictors: dict[str, dict[str, object]],
    n_targets: int,
    seed: int,
    workers: int = 2,
    config: PlannerConfig | None = None,
) -> list[dict[str, object]]:
    """Every method on the same ``n_targets`` random targets for each robot.

    Args:
        predictors: per robot, ``{"learned": ..., "kinematic": ...}`` predictors.
        config: the planners' settings (``PlannerConfig()`` when None); the naive controller has
            none.

    Returns:
        One row per walk (robot, method, target, steps, errors [m, rad], hit, fell).
    """
    from concurrent.futures import ProcessPoolExecutor

    targets, legs = random_targets(n_targets, np.random.default_rng(seed))
    jobs = []
    for robot, preds in predictors.items():
        for method, predictor in zip(
            METHODS, (preds["learned"], preds["kinematic"], None), strict=True
        ):
            # split each job in two so that both workers stay busy
            half = n_targets // 2
            for lo, hi in ((0, half), (half, n_targets)):
                jobs.append(
                    (robot, method, predictor, targets[lo:hi], legs[lo:hi], seed, lo, config)
                )
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(_walks, jobs))
    return [row for part in results for row in part]


def summarise_planning(rows: list[dict[str, object]]) -> dict[str, dict[str, dict[str, float]]]:
    """Per robot and method: final position error (mean, 95th percentile) [cm], heading error
    [deg], steps, share of targets hit (within 3.35 cm and 5 degrees), falls, and the share hit of
    the walks that did not fall."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for robot in sorted({r["robot"] for r in rows}):
        out[robot] = {}
        for method in METHODS:
            mine = [r for r in rows if r["robot"] == robot and r["method"] == method]
            if not mine:
                continue
            done = [r for r in mine if math.isfinite(r["position_error"])]
            pos = np.array([r["position_error"] for r in done]) * 100
            yaw = np.degrees([r["yaw_error"] for r in done])
            out[robot][method] = {
                "targets": len(mine),
                "hit_share": float(np.mean([r["hit"] for r in mine])),
                "falls": int(sum(r["fell"] for r in mine)),
                # the gait's falls taken out: how often the footsteps themselves were good enough
                "hit_share_standing": float(np.mean([r["hit"] for r in done]))
                if done
                else math.nan,
                # the share hit at tighter tolerances (heading still within 5 degrees)
                "hit_share_within_cm": {
                    f"{cm:g}": float(
                        np.mean(
                            [is_hit(r["position_error"], r["yaw_error"], cm / 100) for r in mine]
                        )
                    )
                    for cm in TIGHTER_CM
                },
                "position_mean_cm": float(pos.mean()) if len(pos) else math.nan,
                "position_p95_cm": float(np.percentile(pos, 95)) if len(pos) else math.nan,
                "yaw_mean_deg": float(np.mean(yaw)) if len(yaw) else math.nan,
                "yaw_p95_deg": float(np.percentile(yaw, 95)) if len(yaw) else math.nan,
                "steps_median": float(np.median([r["steps"] for r in mine])),
            }
    return out
