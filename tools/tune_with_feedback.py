"""``stepcast tune`` with the trunk-attitude feedback in the search: does feedback let a robot
stepcast has never seen take larger steps without falling?

    python tools/tune_with_feedback.py ROBOT --out FILE.toml [--rounds 14] [--servo-scale 3]

The same search, score, tuning seeds and journal as ``stepcast tune`` (``sim.tuning``), with two
settings more: a scale of the shipped feedback's roll gains (foot placement, hip, ankle) and one
of its pitch gains, each in [0, 3] and starting at 1 (``gait.control.TUNED_FEEDBACK``, tuned on
ariane and conny). The step-timing gain is left at 0: on a leg solved by inverse kinematics it
costs a solve per tick (about 11 ms on the Booster T1, ten times its physics). The robot file it
writes walks with those gains. It runs in this process (the search's functions are changed
here, not in a cluster's workers): about 35 minutes for the T1's 14 rounds. How it answered for
the T1: docs/imported-robots.md, "The Booster T1".
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from stepcast.engine import Engine
from stepcast.gait.control import TUNED_FEEDBACK
from stepcast.sim import tuning
from stepcast.sim.robots import load_robot

ROLL = ("feedback_step_roll", "feedback_hip_roll", "feedback_ankle_roll")
PITCH = ("feedback_step_pitch", "feedback_hip_pitch", "feedback_ankle_pitch")
SCALES = {"feedback_roll": ROLL, "feedback_pitch": PITCH}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robot")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--rounds", type=int, default=14)
    parser.add_argument("--servo-scale", type=float, default=3.0)
    args = parser.parse_args()

    open_loop, start_values = tuning.candidate, tuning.start_values

    def candidate(individual, values):
        robot = open_loop(individual, {k: v for k, v in values.items() if k not in SCALES})
        gains = dict(TUNED_FEEDBACK, feedback_timing=0.0)
        for scale, names in SCALES.items():
            for name in names:
                gains[name] *= values.get(scale, 1.0)
        return dataclasses.replace(robot, gait=robot.gait.with_feedback(gains))

    def start(individual, stand, space):
        return {**start_values(individual, stand, space), **dict.fromkeys(SCALES, 1.0)}

    tuning.candidate, tuning.start_values = candidate, start
    tuning.SPACE.update(dict.fromkeys(SCALES, (0.0, 3.0)))
    individual = load_robot(args.robot)
    journal = Path(f"{args.out}.journal")
    result = tuning.tune(
        individual, journal, Engine(), args.rounds, servo_scale=args.servo_scale, say=print
    )
    lines = tuning.describe(result, tuning.TUNING_SEEDS)
    print("\n".join(lines))
    print(result.settings)
    args.out.write_text(tuning.robot_file_text(result, args.out, lines))


if __name__ == "__main__":
    main()
