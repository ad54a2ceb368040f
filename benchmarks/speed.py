"""Speed of what runs on the robot: predicting a footstep, building the planner, planning a walk."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
from harness import Row, benchmark, median_seconds

from stepcast.gait.control import GaitConfig
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner
from stepcast.predict import KinematicPredictor, LearnedPredictor
from stepcast.predict.models import TermPredictor
from stepcast.robot.individuals import ariane
from stepcast.sim.walker import Walker


@benchmark("prediction_speed")
def prediction_speed(quick: bool) -> list[Row]:
    """Learned against kinematic prediction: batch throughput and one call's latency."""
    batch, repeats, calls = (10_000, 3, 200) if quick else (100_000, 7, 2000)
    gait = GaitConfig()
    rng = np.random.default_rng(0)
    g, leg = rng.uniform(-1, 1, (batch, 3)), rng.integers(0, 2, batch)
    kinematic = KinematicPredictor(gait)
    learned = LearnedPredictor(gait).fit(
        g[:2000], leg[:2000], kinematic.predict(g[:2000], leg[:2000])
    )
    found = {}
    for name, predictor in (("kinematic", kinematic), ("learned", learned)):
        rate = batch / median_seconds(lambda p=predictor: p.footsteps(g, leg), repeats)
        single = []
        for i in range(calls):
            start = time.perf_counter()
            predictor.footsteps(g[i : i + 1], leg[i : i + 1])
            single.append(time.perf_counter() - start)
        found[name] = (rate, statistics.median(single))
    (k_rate, k_call), (l_rate, l_call) = found["kinematic"], found["learned"]
    return [
        Row(
            "prediction speed, learned (the paper's lines) vs kinematic",
            f"{l_rate / 1e6:.1f} M vs {k_rate / 1e6:.2f} M predictions/s ({l_rate / k_rate:.1f} x); "
            f"one call {1e6 * l_call:.0f} vs {1e6 * k_call:.0f} us (medians)",
            {
                "learned_per_s": l_rate,
                "kinematic_per_s": k_rate,
                "learned_call_s": l_call,
                "kinematic_call_s": k_call,
            },
        )
    ]


def _learned(gait: GaitConfig) -> TermPredictor:
    """The hybrid footprint model fitted to 2000 kinematic footsteps (the planner's model)."""
    rng = np.random.default_rng(0)
    g, leg = rng.uniform(-1, 1, (2000, 3)), rng.integers(0, 2, 2000)
    kinematic = KinematicPredictor(gait)
    return TermPredictor("hybrid", "footprint", gait).fit(g, leg, kinematic.footsteps(g, leg))


@benchmark("plan_speed")
def plan_speed(quick: bool) -> list[Row]:
    """Building the planner for a model, and planning a 2 m walk, against one predictor call."""
    repeats = 3 if quick else 25
    gait = ariane().gait
    kinematic, learned = KinematicPredictor(gait), _learned(gait)
    feet = Walker(ariane()).feet()
    directions = np.linspace(0, 2 * math.pi, 8, endpoint=False)
    targets = [
        (2 * math.cos(a), 2 * math.sin(a), h)
        for a, h in zip(directions, np.linspace(-3, 3, 8), strict=True)
    ]
    one_g, one_leg = np.array([[0.4, -0.1, 0.2]]), np.array([0])
    rows = []
    for name, predictor in (("learned (hybrid, footprint)", learned), ("kinematic", kinematic)):
        call = median_seconds(lambda p=predictor: p.footsteps(one_g, one_leg), 200)
        build = median_seconds(lambda p=predictor: FootstepModel(p, gait), max(3, repeats // 5))
        planner = FootstepPlanner(FootstepModel(predictor, gait))
        times = []
        for _ in range(repeats):
            for target in targets:
                start = time.perf_counter()
                planner.plan(feet, 0, np.zeros(3), target, 1)
                times.append(time.perf_counter() - start)
        plan = statistics.median(times)
        rows.append(
            Row(
                f"a 2 m plan and building the planner, {name} model",
                f"plan {1000 * plan:.1f} ms ({plan / call:.0f} predictor calls; median of "
                f"{len(times)}); built in {1000 * build:.0f} ms ({build / call:.0f} calls)",
                {"plan_s": plan, "build_s": build, "call_s": call},
            )
        )
    return rows


@benchmark("ball_contacts")
def ball_contacts(quick: bool) -> list[Row]:
    """A gait tick with a tennis ball in the world (its contacts read every physics step, the
    touch-downs from the floor contacts) against one without, on the same walk of ariane with
    feedback, the ball out of the robot's reach."""
    from stepcast.sim.ball import TENNIS_BALL

    steps, repeats = (20, 3) if quick else (60, 7)
    individual = ariane().with_feedback()
    settled = {ball: Walker(individual, ball=ball) for ball in (None, TENNIS_BALL)}

    ticks = {}

    def walk(ball: object) -> None:
        walker = settled[ball].clone()
        start = walker.ticks
        for _ in range(steps):
            walker.step([0.5, 0.1, 0.2])
        ticks[ball] = walker.ticks - start

    without = median_seconds(lambda: walk(None), repeats) / ticks[None]
    with_ball = median_seconds(lambda: walk(TENNIS_BALL), repeats) / ticks[TENNIS_BALL]
    return [
        Row(
            "a gait tick with a tennis ball in the world, ariane with feedback",
            f"{1e6 * with_ball:.0f} us against {1e6 * without:.0f} us without "
            f"({with_ball / without:.2f} x; medians of {repeats} walks of {steps} steps)",
            {"with_ball_s": with_ball, "without_s": without},
        )
    ]


@benchmark("approach_speed")
def approach_speed(quick: bool) -> list[Row]:
    """A 2 m approach around 3 obstacles (other robots between the start and the target) planned
    with the learned model of ``plan_speed``, against the same plans with nothing in the way;
    and the forecast of 8 kick approaches (``plan.kick.forecast_steps``) against one such plan,
    with how well it ranks the plans' own step counts."""
    from scipy.stats import spearmanr

    from stepcast.plan.kick import approaches, forecast_steps, staging_target
    from stepcast.plan.route import inflate
    from stepcast.sim.obstacles import RADIUS

    repeats = 3 if quick else 25
    gait = ariane().gait
    learned = _learned(gait)
    planner = FootstepPlanner(FootstepModel(learned, gait))
    walker = Walker(ariane())
    feet, reach = walker.feet(), walker.radius
    problems = []  # per direction: the target, and three robots on the way (left, on, right)
    for a, h in zip(np.linspace(0, 2 * math.pi, 8, endpoint=False), np.linspace(-3, 3, 8),
                    strict=True):  # fmt: skip
        u, n = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
        others = [0.7 * u + 0.2 * n, 1.1 * u - 0.05 * n, 1.5 * u + 0.25 * n]
        problems.append(((2 * u[0], 2 * u[1], h), inflate(others, RADIUS, 0.05, reach)))
    times = {"around": [], "straight": []}
    for _ in range(repeats):
        for target, circles in problems:
            for name, c in (("around", circles), ("straight", None)):
                start = time.perf_counter()
                planner.plan(feet, 0, np.zeros(3), target, 1, circles=c)
                times[name].append(time.perf_counter() - start)
    around, straight = (statistics.median(times[k]) for k in ("around", "straight"))
    # the forecast: a ball 1.5 m away in each direction, the goal beyond it
    cents = [offset[:2] for offset in walker.offsets]
    forecasts, plans, forecast_times = [], [], []
    for target, circles in problems:
        ball = 0.75 * np.array(target[:2])
        cands = approaches(float(target[2]))
        targets = [staging_target(ball, c.heading, cents[c.leg], 0.12, 0.0685) for c in cands]
        legs = [c.leg for c in cands]
        for _ in range(repeats):
            start = time.perf_counter()
            f = forecast_steps(planner.model, feet, walker.swing_leg, targets, legs, circles)
            forecast_times.append(time.perf_counter() - start)
        forecasts += f.tolist()
        plans += [len(planner.plan(feet, 1 - walker.swing_leg, np.zeros(3), t, lg, check=False,
                                   circles=circles)) for t, lg in zip(targets, legs, strict=True)]  # fmt: skip
    forecast = statistics.median(forecast_times)
    rho = float(spearmanr(forecasts, plans)[0])
    error = float(np.median(np.abs(np.array(forecasts) - np.array(plans))))
    n = len(times["around"])
    return [
        Row(
            "a 2 m approach around 3 obstacles, learned (hybrid, footprint) model",
            f"{1000 * around:.1f} ms against {1000 * straight:.1f} ms with nothing in the way "
            f"({around / straight:.2f} x; medians of {n})",
            {"around_s": around, "straight_s": straight},
        ),
        Row(
            "a forecast of the steps of 8 kick approaches, 3 obstacles",
            f"{1000 * forecast:.2f} ms ({forecast / around:.2f} x one approach's plan; median of "
            f"{len(forecast_times)}); against the plans' step counts: Spearman {rho:.2f}, "
            f"median error {error:.0f} steps",
            {"forecast_s": forecast, "spearman": rho, "median_error_steps": error},
        ),
    ]


@benchmark("leg_solver")
def leg_solver(quick: bool) -> list[Row]:
    """The Booster T1's joints through its own chain (inverse kinematics), per gait tick, against
    the closed form on the same leg poses and against a whole simulated tick of the T1."""
    from stepcast.gait.control import leg_poses
    from stepcast.gait.leg_interface import leg_to_joints
    from stepcast.robot.kinematics import joint_angles
    from stepcast.sim.robots import SHARED_FOLDERS, load_robot
    from stepcast.sim.simulator import simulate_session

    path = next(
        (
            f / "data/booster-t1/t1.xml"
            for f in SHARED_FOLDERS
            if (f / "data/booster-t1/t1.xml").is_file()
        ),
        None,
    )
    if path is None:
        return [Row("leg solver (T1)", "not measured: ../shared/data/booster-t1/t1.xml not found")]
    t1 = load_robot(str(path))
    gait, dims = t1.gait, t1.dimensions
    repeats = 3 if quick else 15
    rng = np.random.default_rng(0)
    ticks = 100  # one second of a schedule, as the session plans it
    g = rng.uniform(-1, 1, (ticks, 3))
    phi = np.linspace(-math.pi, math.pi, ticks)
    poses = leg_poses(g, phi, gait, 1.0)
    batch = median_seconds(lambda: joint_angles(poses, gait.thigh_shank_ratio, dims), repeats)
    closed = median_seconds(lambda: leg_to_joints(poses, gait.thigh_shank_ratio), repeats)
    one = median_seconds(
        lambda: joint_angles(poses[:1], gait.thigh_shank_ratio, dims), 10 * repeats
    )
    seconds = 2.0 if quick else 10.0
    n = round(seconds / 0.01)
    start = time.perf_counter()
    simulate_session(t1, np.zeros((n, 3)))
    tick = (time.perf_counter() - start) / n
    per_tick = batch / ticks
    return [
        Row(
            "leg solver (T1, inverse kinematics), per gait tick",
            f"{1e6 * per_tick:.0f} us in a 1-s schedule, {1e6 * one:.0f} us one tick alone; closed "
            f"form {1e6 * closed / ticks:.1f} us; a whole simulated T1 tick {1e6 * tick:.0f} us "
            f"({per_tick / tick:.2f} x of it, medians)",
            {"solver_tick_s": per_tick, "solver_one_s": one, "closed_tick_s": closed / ticks,
             "sim_tick_s": tick},
        )
    ]  # fmt: skip
