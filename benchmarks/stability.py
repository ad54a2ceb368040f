"""Stability: falls and stumbles in 5-minute sessions of random commands, per robot and seed.

    python benchmarks/stability.py [--minutes 5] [--seeds 1 2 3 4 5] [--feedback]

Issue requirement: ariane falls at most once in each 5-minute session; conny falls or stumbles more.
With ``--feedback`` the gaits use the shipped trunk-attitude feedback (issue 13: conny at most 2
falls per session, ariane 0); the IMU's noise comes from ``default_rng([seed, 1])``, as in
``stepcast walk``. Sessions run in ``--workers`` processes (their rows do not depend on it).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.session import IMU_STREAM, truth_table
from stepcast.sim.simulator import SimulationConfig, simulate_session


def session(
    robot: str, seed: int, minutes: float, feedback: bool | dict[str, float] = False
) -> tuple:
    """One session: falls, stumbles, steps, valid share, wall time [s]; ``feedback`` True is the
    shipped feedback, a dict those feedback gains."""
    individual = load_robot(robot)
    if feedback:
        gains = None if feedback is True else feedback
        individual = dataclasses.replace(individual, gait=individual.gait.with_feedback(gains))
    sim = SimulationConfig()
    commands, _ = random_commands(minutes * 60, sim.gait_dt, np.random.default_rng(seed))
    start = time.perf_counter()
    rec = simulate_session(
        individual, commands, sim, imu_rng=np.random.default_rng([seed, IMU_STREAM])
    )
    wall = time.perf_counter() - start
    steps = len(truth_table(rec, sim, gait=individual.gait))
    return len(rec.falls), len(rec.stumbles), steps, float(rec.valid.mean()), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--robots", nargs="+", default=["ariane", "conny"])
    parser.add_argument("--feedback", action="store_true", help="with trunk-attitude feedback")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    mode = "trunk-attitude feedback" if args.feedback else "open loop"
    table = Table(title=f"Stability over {args.minutes:g}-minute random-command sessions, {mode}")
    for column in ("robot", "seed", "falls", "stumbles", "steps", "valid share", "wall (s)"):
        table.add_column(column, justify="right")
    jobs = [(robot, seed) for robot in args.robots for seed in args.seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(
            pool.map(
                session,
                *zip(*jobs, strict=True),
                [args.minutes] * len(jobs),
                [args.feedback] * len(jobs),
            )
        )
    totals: dict[str, list[int]] = {}
    for (robot, seed), (falls, stumbles, steps, valid, wall) in zip(jobs, rows, strict=True):
        totals.setdefault(robot, []).append(falls)
        table.add_row(
            robot, str(seed), str(falls), str(stumbles), str(steps), f"{valid:.1%}", f"{wall:.1f}"
        )
    console = Console()
    console.print(table)
    for robot, falls in totals.items():
        console.print(f"{robot}: falls per session {falls}, max {max(falls)}, total {sum(falls)}")


if __name__ == "__main__":
    main()
