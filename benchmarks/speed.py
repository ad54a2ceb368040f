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


@benchmark("plan_speed")
def plan_speed(quick: bool) -> list[Row]:
    """Building the planner for a model, and planning a 2 m walk, against one predictor call."""
    repeats = 3 if quick else 25
    gait = ariane().gait
    rng = np.random.default_rng(0)
    g, leg = rng.uniform(-1, 1, (2000, 3)), rng.integers(0, 2, 2000)
    kinematic = KinematicPredictor(gait)
    learned = TermPredictor("hybrid", "footprint", gait).fit(g, leg, kinematic.footsteps(g, leg))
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
