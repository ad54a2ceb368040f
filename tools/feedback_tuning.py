"""Tune the trunk-attitude feedback gains by measurement: falls on the tuning seeds, never the report's.

    python tools/feedback_tuning.py [--candidates 24] [--seed 5] [--start shipped|JSON]
                                         [--seeds 101 ... 108] [--minutes 5] [--workers 2]

A local random search: candidate 0 is the start (by default the shipped ``TUNED_FEEDBACK``), every
other one multiplies each gain of the start by a factor in [0.7, 1.3] and adds N(0, 0.01) (the
reference time and phase bins stay). Each candidate walks conny and ariane through 5-minute
random-command sessions on the tuning seeds (101-108; the report uses 1-5) and scores
falls(conny) + 2 falls(ariane), ariane's goal being none. Prints one line of JSON per candidate
as it goes, then the best five. The IMU's noise comes from ``default_rng([seed, 1])`` as in
``stepcast walk``.

How the shipped gains were found (docs/gait.md): a broad random search over each group of terms
(ankle, hip, step placement, timing), then this local search around the best.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from stepcast.engine import open_engine
from stepcast.gait.control import TUNED_FEEDBACK
from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.session import IMU_STREAM
from stepcast.sim.simulator import SimulationConfig, simulate_session

FIXED = (
    "feedback_reference_time",
    "feedback_phase_bins",
    "feedback_inward_share",
    "feedback_command_l1_limit",
)
NON_NEGATIVE = ("feedback_deadband", "feedback_roll_rate_time", "feedback_pitch_rate_time")


def candidate(start: dict[str, float], rng: np.random.Generator) -> dict[str, float]:
    g = dict(start)
    for name in g:
        if name not in FIXED:
            g[name] = float(g[name] * rng.uniform(0.7, 1.3) + rng.normal(0.0, 0.01))
    for name in NON_NEGATIVE:
        if name in g:
            g[name] = abs(g[name])
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=24)
    parser.add_argument("--seed", type=int, default=5, help="seed of the search's draws")
    parser.add_argument("--start", default="shipped", help="'shipped' or a JSON object of gains")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(101, 109)))
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if set(args.seeds) & set(range(1, 6)):
        parser.error("seeds 1-5 are the report's; tune on others")
    start = dict(TUNED_FEEDBACK) if args.start == "shipped" else json.loads(args.start)
    rng = np.random.default_rng(args.seed)
    scored = []
    with open_engine(args.workers) as engine:
        for i in range(args.candidates):
            gains = start if i == 0 else candidate(start, rng)
            jobs = [(robot, seed) for robot in ("conny", "ariane") for seed in args.seeds]
            rows = engine.map(_falls, [(r, s, args.minutes, gains) for r, s in jobs])
            conny = sum(f for (robot, _), f in zip(jobs, rows, strict=True) if robot == "conny")
            ariane = sum(rows) - conny
            line = {"score": conny + 2 * ariane, "conny": conny, "ariane": ariane, "gains": gains}
            print(json.dumps({**line, "per_session": rows}), flush=True)
            scored.append(line)
    print("best:")
    for line in sorted(scored, key=lambda r: r["score"])[:5]:
        print(json.dumps(line))


def _falls(robot: str, seed: int, minutes: float, gains: dict[str, float]) -> int:
    """The falls of one session of random commands with these feedback gains."""
    individual = load_robot(robot)
    individual = dataclasses.replace(individual, gait=individual.gait.with_feedback(gains))
    sim = SimulationConfig()
    commands, _ = random_commands(minutes * 60, sim.gait_dt, np.random.default_rng(seed))
    imu = np.random.default_rng([seed, IMU_STREAM])
    return len(simulate_session(individual, commands, sim, imu_rng=imu).falls)


if __name__ == "__main__":
    main()
