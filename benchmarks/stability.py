"""Stability: falls and stumbles in 5-minute sessions of random commands, per robot and seed.

    python benchmarks/stability.py [--minutes 5] [--seeds 1 2 3 4 5]

Issue requirement: ariane falls at most once in each 5-minute session; conny falls or stumbles more.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.robot.individuals import load_individual
from stepcast.sim.commands import random_commands
from stepcast.sim.session import truth_table
from stepcast.sim.simulator import SimulationConfig, simulate_session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--robots", nargs="+", default=["ariane", "conny"])
    args = parser.parse_args()
    sim = SimulationConfig()
    table = Table(title=f"Stability over {args.minutes:g}-minute random-command sessions")
    for column in ("robot", "seed", "falls", "stumbles", "steps", "valid share", "wall (s)"):
        table.add_column(column, justify="right")
    totals: dict[str, list[int]] = {}
    for robot in args.robots:
        individual = load_individual(robot)
        for seed in args.seeds:
            commands, _ = random_commands(
                args.minutes * 60, sim.gait_dt, np.random.default_rng(seed)
            )
            start = time.perf_counter()
            rec = simulate_session(individual, commands, sim)
            wall = time.perf_counter() - start
            steps = len(truth_table(rec, sim))
            totals.setdefault(robot, []).append(len(rec.falls))
            table.add_row(
                robot,
                str(seed),
                str(len(rec.falls)),
                str(len(rec.stumbles)),
                str(steps),
                f"{rec.valid.mean():.1%}",
                f"{wall:.1f}",
            )
    console = Console()
    console.print(table)
    for robot, falls in totals.items():
        console.print(f"{robot}: falls per session {falls}, max {max(falls)}, total {sum(falls)}")


if __name__ == "__main__":
    main()
