"""How far into the ball to aim the toe (``plan.ball.TOE_OVERLAP``), on tuning placements.

    python tools/ball_aim.py [--robots ariane conny op3] [--overlaps 1 1.5 2 2.5]
                             [--placements 40] [--seed 5] [--models results/models]

Every robot steps onto a tennis ball with the learned planner, as the report's "Stepping on a
tennis ball" walks it (ariane and conny with feedback, the OP3 open loop, the models `stepcast
reproduce` fitted in ``--models``), at the positions of the first of the report's 100 random
targets drawn from ``seed``, once per overlap [cm]. Seed 1 is the report's; seed 5 chose the
overlap. Prints, per robot and overlap: the walks whose foot came down on the ball, those that
touched it before, falls, and the median last step of the chosen foot [cm forward]. 2 minutes
on 2 cores for the defaults.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stepcast.engine import open_engine
from stepcast.plan.ball import step_on_ball
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner
from stepcast.predict.model_file import load_model
from stepcast.report.planning import random_targets
from stepcast.robot.markers import foot_centroid_offset
from stepcast.sim.ball import TENNIS_BALL
from stepcast.sim.robots import load_robot
from stepcast.sim.walker import Walker

DESIGNED = ("ariane", "conny")  # walked with feedback, as in the report


def _walks(
    robot: str, overlap: float, models: str, seed: int, n: int, lo: int, hi: int
) -> list[tuple[bool, bool, bool, float]]:
    individual = load_robot(robot)
    suffix = "footprint"
    if robot in DESIGNED:
        individual, suffix = individual.with_feedback(), "feedback-footprint"
    model = load_model(Path(models) / f"{robot}-{suffix}.json", individual.gait)
    planner = FootstepPlanner(FootstepModel(model, individual.gait))
    settled = Walker(individual, ball=TENNIS_BALL)
    targets, _ = random_targets(max(n, 100), np.random.default_rng(seed))  # as the report's 100
    dims = individual.dimensions
    centroids = [foot_centroid_offset(leg, dims)[:2] for leg in range(2)]
    behind = dims.foot_length / 2 + TENNIS_BALL.radius - overlap
    out = []
    for i in range(lo, hi):
        walker = settled.clone(np.random.default_rng([seed, i]))
        walker.place_ball(*targets[i][:2])
        walk = step_on_ball(walker, planner, centroids, behind=behind)
        mine = [np.array(p[1:]) for p in walk.walked if p[0] == walk.target_leg]
        last = np.nan
        if len(mine) >= 2:
            yaw = mine[-1][2]
            last = float(np.dot(mine[-1][:2] - mine[-2][:2], [np.cos(yaw), np.sin(yaw)]))
        out.append((walk.hit, walk.touches > 0, walk.fell, last))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["ariane", "conny", "op3"])
    parser.add_argument("--overlaps", nargs="+", type=float, default=[1.0, 1.5, 2.0, 2.5])
    parser.add_argument("--placements", type=int, default=40)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--models", default="results/models")
    args = parser.parse_args()
    n, per_job = args.placements, 10
    jobs = [
        (robot, overlap / 100, args.models, args.seed, n, lo, min(n, lo + per_job))
        for robot in args.robots
        for overlap in args.overlaps
        for lo in range(0, n, per_job)
    ]
    with open_engine() as engine:
        parts = engine.map(_walks, jobs)
    print("robot   overlap [cm]  hits  touched before  falls  last step [cm, median]")
    for robot in args.robots:
        for overlap in args.overlaps:
            rows = [
                r
                for job, part in zip(jobs, parts, strict=True)
                if job[0] == robot and job[1] == overlap / 100
                for r in part
            ]
            hit, touched, fell, last = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
            print(
                f"{robot:7s} {overlap:12g}  {int(hit.sum()):2d}/{len(rows)}  {int(touched.sum()):14d}"
                f"  {int(fell.sum()):5d}  {100 * np.nanmedian(last):8.1f}"
            )


if __name__ == "__main__":
    main()
