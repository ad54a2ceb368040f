"""Planning speed: the time to plan the footsteps of a 2 m walk, learned vs kinematic model.

    python benchmarks/plan_speed.py [--repeats 25]

Each planner is built once (tabulating its model), then plans from the start pose to targets 2 m
away in eight directions, headings varied; medians over all plans. Issue target: at most 5 ms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from stepcast.gait.control import GaitConfig
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner
from stepcast.predict import KinematicPredictor, LearnedPredictor
from stepcast.robot.individuals import ariane
from stepcast.sim.walker import Walker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=25)
    args = parser.parse_args()
    gait = GaitConfig()
    rng = np.random.default_rng(0)
    g = rng.uniform(-1, 1, (2000, 3))
    leg = rng.integers(0, 2, 2000)
    kinematic = KinematicPredictor(gait)
    learned = LearnedPredictor(gait).fit(g, leg, kinematic.predict(g, leg))
    feet = Walker(ariane()).feet()
    targets = [
        (2 * math.cos(a), 2 * math.sin(a), h)
        for a, h in zip(
            np.linspace(0, 2 * math.pi, 8, endpoint=False), np.linspace(-3, 3, 8), strict=True
        )
    ]
    for name, predictor in (("learned", learned), ("kinematic", kinematic)):
        start = time.perf_counter()
        planner = FootstepPlanner(FootstepModel(predictor, gait))
        build = time.perf_counter() - start
        times, lengths, done = [], [], 0
        for _ in range(args.repeats):
            for target in targets:
                start = time.perf_counter()
                steps = planner.plan(feet, 0, np.zeros(3), target, 1)
                times.append(time.perf_counter() - start)
                lengths.append(len(steps))
                done += steps[-1].final
        print(
            f"{name:9s}: 2 m plan {1000 * statistics.median(times):.2f} ms median "
            f"({len(times)} plans, {statistics.median(lengths):.0f} steps median, {done}/{len(times)} "
            f"reach the target in the model); building the planner {1000 * build:.0f} ms"
        )


if __name__ == "__main__":
    main()
