"""Stability: falls and stumbles in 5-minute sessions of random commands, per robot and seed.

    python tools/stability.py [--minutes 5] [--seeds 1 2 3 4 5] [--feedback [--gains JSON]]
                                   [--falls]

Issue requirement: ariane falls at most once in each 5-minute session; conny falls or stumbles more.
With ``--feedback`` the gaits use the shipped trunk-attitude feedback (issue 13: conny at most 2
falls per session, ariane 0); the IMU's noise comes from ``default_rng([seed, 1])``, as in
``stepcast walk``; ``--gains '{"feedback_inward_share": 1}'`` changes some of the shipped fields
(how docs/gait.md's variants were measured, on the tuning seeds 101-124). ``--falls`` lists each
fall's time and the command the gait walked then. Sessions run in ``--workers`` processes (their
rows do not depend on it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.engine import open_engine
from stepcast.gait.control import TUNED_FEEDBACK
from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.session import IMU_STREAM, truth_table
from stepcast.sim.simulator import SimulationConfig, simulate_session


def session(
    robot: str, seed: int, minutes: float, feedback: bool | dict[str, float] = False
) -> tuple:
    """One session: falls, stumbles, steps, valid share, wall time [s], and per fall its time [s]
    and the command walked; ``feedback`` True is the shipped feedback, a dict those feedback
    gains."""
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
    ticks = np.searchsorted(rec.time, rec.falls)
    falls = [(t, rec.command[k].round(2).tolist()) for t, k in zip(rec.falls, ticks, strict=True)]
    return len(rec.falls), len(rec.stumbles), steps, float(rec.valid.mean()), wall, falls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    parser.add_argument("--robots", nargs="+", default=["ariane", "conny"])
    parser.add_argument("--feedback", action="store_true", help="with trunk-attitude feedback")
    parser.add_argument(
        "--gains", type=json.loads, default={}, help="JSON: feedback fields to change"
    )
    parser.add_argument("--falls", action="store_true", help="list each fall")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if args.gains and not args.feedback:
        parser.error("--gains changes the feedback: give --feedback too")
    feedback = {**TUNED_FEEDBACK, **args.gains} if args.gains else args.feedback
    mode = "trunk-attitude feedback" if args.feedback else "open loop"
    mode += f", changed: {json.dumps(args.gains)}" if args.gains else ""
    table = Table(title=f"Stability over {args.minutes:g}-minute random-command sessions, {mode}")
    for column in ("robot", "seed", "falls", "stumbles", "steps", "valid share", "wall (s)"):
        table.add_column(column, justify="right")
    jobs = [(robot, seed) for robot in args.robots for seed in args.seeds]
    with open_engine(args.workers) as engine:
        rows = engine.map(session, [(r, s, args.minutes, feedback) for r, s in jobs])
    totals: dict[str, list[int]] = {}
    listed = []
    for (robot, seed), (falls, stumbles, steps, valid, wall, at) in zip(jobs, rows, strict=True):
        listed += [f"{robot} seed {seed}: fall at {t:.1f} s, command {g}" for t, g in at]
        totals.setdefault(robot, []).append(falls)
        table.add_row(
            robot, str(seed), str(falls), str(stumbles), str(steps), f"{valid:.1%}", f"{wall:.1f}"
        )
    console = Console()
    console.print(table)
    if args.falls:
        console.print("\n".join(listed) or "no falls")
    for robot, falls in totals.items():
        console.print(f"{robot}: falls per session {falls}, max {max(falls)}, total {sum(falls)}")


if __name__ == "__main__":
    main()
