"""A GIF of a robot stepping onto a tennis ball in closed loop (the picture in docs/planning.md).

    MUJOCO_GL=osmesa python tools/ball_gif.py [--robot ariane] [--ball 0.6,0.2]
                                              [--model results/models/ariane-footprint.json]
                                              [--out docs/ball.gif]

The walk is ``plan.ball.step_on_ball`` with the learned planner where ``--model`` is given (the
kinematic one without), from the robot's start, rendered from the tracking camera at 12.5 frames
a second as the physics runs. Prints the walk's one-line summary.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from stepcast.atomic import atomic_file
from stepcast.plan.ball import aim_behind, step_on_ball
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.predict.model_file import load_model
from stepcast.sim.ball import TENNIS_BALL
from stepcast.sim.render import WalkRecorder
from stepcast.sim.robots import load_robot
from stepcast.sim.walker import Walker

FPS = 12.5


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ariane")
    parser.add_argument("--ball", default="0.6,0.2", help="x,y [m] from the robot's start")
    parser.add_argument("--model", help="a footprint model file (stepcast fit --target footprint)")
    parser.add_argument("--size", default="360,270")
    parser.add_argument("--out", default="docs/ball.gif")
    args = parser.parse_args()
    individual = load_robot(args.robot)
    predictor = (
        load_model(args.model, individual.gait)
        if args.model
        else KinematicPredictor(individual.gait, individual.dimensions)
    )
    planner = FootstepPlanner(FootstepModel(predictor, individual.gait))
    walker = Walker(individual, rng=np.random.default_rng(1), ball=TENNIS_BALL)
    walker.place_ball(*(float(v) for v in args.ball.split(",")))
    width, height = (int(v) for v in args.size.split(","))
    centroids = [offset[:2] for offset in walker.offsets]
    behind = aim_behind(individual.dimensions.foot_length, TENNIS_BALL.radius)
    with atomic_file(Path(args.out)) as tmp, tmp.open("wb") as f:
        with WalkRecorder(walker, f, (width, height), FPS) as recorder:
            walk = step_on_ball(walker, planner, centroids, behind=behind)
            recorder.hold(1.0)  # a second more, to see where the ball went
    print(walk.describe(), "->", args.out)


if __name__ == "__main__":
    main()
