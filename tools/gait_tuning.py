"""Tune a robot's gait settings by measurement: falls on the tuning seeds, never the report's.

    python tools/gait_tuning.py [--robots op3 op3:worn] [--weights 1 0.2] [--candidates 40]
                                     [--seeds 101 102 103 104] [--minutes 2] [--seed 7]
                                     [--start JSON] [--spread 0.25] [--workers 2]

A local random search over the settings that decide whether a walk stays up (step frequency, hip
height as the halt shortening, lift, push, lateral sway and its lead, trunk lean, halt leg roll,
the command rate limit), starting from the robot's shipped ``[gait]``: candidate 0 is the start,
every other one multiplies each setting by a factor in [1 - spread, 1 + spread]. Each candidate
walks every robot through random-command sessions on the tuning seeds (101-104; the report uses
1-5) and scores the weighted sum of falls. The step gains follow the frequency, times
sqrt(f_start / f) (a faster step is a shorter one), so that the step sizes stay near the start's
(``--start`` sets the gains; check the winner with ``python benchmarks/run.py step_size``). Prints one line
of JSON per candidate as it goes, then the best five.

The OP3's settings (``src/stepcast/robot/op3.toml``) were found with it (docs/robots.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from stepcast.engine import open_engine
from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.simulator import SimulationConfig, simulate_session

TUNED = (
    "step_frequency",
    "halt_extension",
    "lift_extension",
    "push_extension",
    "weight_shift",
    "weight_shift_lead",
    "trunk_lean",
    "halt_leg_roll",
    "command_rate_limit",
)
GAINS = ("sagittal_gain", "lateral_gain", "turn_gain")


def falls(robot: str, settings: dict[str, float], seed: int, minutes: float) -> int:
    individual = load_robot(robot)
    individual = dataclasses.replace(
        individual, gait=dataclasses.replace(individual.gait, **settings)
    )
    sim = SimulationConfig()
    commands, _ = random_commands(minutes * 60, sim.gait_dt, np.random.default_rng(seed))
    try:
        return len(simulate_session(individual, commands, sim).falls)
    except Exception:  # an invalid or unstable candidate
        return 10_000


def candidate(start: dict[str, float], rng: np.random.Generator, spread: float) -> dict[str, float]:
    g = {name: float(start[name] * rng.uniform(1 - spread, 1 + spread)) for name in TUNED}
    g["push_extension"] = min(g["push_extension"], g["halt_extension"])
    scale = start["step_frequency"] / g["step_frequency"]  # the same speed per step cycle
    for name in GAINS:
        g[name] = float(start[name] * scale**0.5)
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["op3", "op3:worn"])
    parser.add_argument("--weights", type=float, nargs="+", default=[1.0, 0.2])
    parser.add_argument("--candidates", type=int, default=40)
    parser.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103, 104])
    parser.add_argument("--minutes", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--start", help="JSON of gait settings to start from")
    parser.add_argument("--spread", type=float, default=0.25)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    gait = load_robot(args.robots[0]).gait
    start = {name: getattr(gait, name) for name in (*TUNED, *GAINS)}
    if args.start:
        start.update(json.loads(args.start))
    rng = np.random.default_rng(args.seed)
    candidates = [start] + [candidate(start, rng, args.spread) for _ in range(args.candidates - 1)]
    results = []
    with open_engine(args.workers) as engine:
        for i, settings in enumerate(candidates):
            keys = [(robot, seed) for robot in args.robots for seed in args.seeds]
            found = dict(
                zip(
                    keys,
                    engine.map(falls, [(r, settings, s, args.minutes) for r, s in keys]),
                    strict=True,
                )
            )
            per_robot = {
                robot: [found[robot, seed] for seed in args.seeds] for robot in args.robots
            }
            score = sum(
                w * sum(per_robot[r]) for w, r in zip(args.weights, args.robots, strict=False)
            )
            results.append((score, settings, per_robot))
            print(
                json.dumps(
                    {"candidate": i, "score": score, "falls": per_robot, "settings": settings}
                ),
                flush=True,
            )
    results.sort(key=lambda r: r[0])
    print("best five:")
    for score, settings, per_robot in results[:5]:
        print(json.dumps({"score": score, "falls": per_robot, "settings": settings}))


if __name__ == "__main__":
    main()
