"""Dead-reckoning drift of every model and target, time-block cross-validated, per robot (issue 11).

    python tools/dead_reckoning.py [--steps results/steps.parquet] [--minutes 5] [--seed 1]

Without ``--steps`` it simulates and captures one session per robot first. Each model is fitted on
three of four contiguous time blocks and chained on the fourth; every window (starting at every
fifth step, ``horizon`` seconds of uninterrupted walking) lies inside one held-out block. Ratios
are against the kinematic model (paper target) on the same windows. Also times dead reckoning of a
10-minute log (predict every step, chain them), median of repeats.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from rich.console import Console
from rich.table import Table

from stepcast.predict.models import MODELS, TARGETS, TermPredictor, target_values
from stepcast.predict.odometry import HORIZONS, chain, cross_validated_drift
from stepcast.predict.validation import step_arrays, usable_steps
from stepcast.sim.robots import load_robot
from stepcast.sim.session import session_steps, walk_session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=Path, help="a steps table (both robots); else simulate")
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--robots", nargs="+", default=["ariane", "conny"])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    console = Console()
    if args.steps:
        steps = usable_steps(pd.read_parquet(args.steps))
    else:
        with tempfile.TemporaryDirectory() as folder:
            parts = []
            for robot in args.robots:
                out = Path(folder) / f"{robot}-{args.seed}"
                walk_session(load_robot(robot), args.minutes, args.seed, out)
                parts.append(session_steps(out))
            steps = usable_steps(pd.concat(parts, ignore_index=True))
    models = [(m, t) for m in MODELS for t in TARGETS]
    for robot in args.robots:
        mine = steps[steps["robot"] == robot].reset_index(drop=True)
        gait = load_robot(robot).gait
        result = cross_validated_drift(mine, gait, models)
        base = result["kinematic/paper"]
        table = Table(title=f"{robot}: drift after each horizon, cm / deg (ratio to kinematic)")
        table.add_column("model/target")
        for h in HORIZONS:
            table.add_column(f"{h:g} s", justify="right")
        for name, by_horizon in result.items():
            cells = []
            for h in HORIZONS:
                r, k = by_horizon[f"{h:g}"], base[f"{h:g}"]
                if not r["windows"]:
                    cells.append("-")
                    continue
                cells.append(
                    f"{r['position_mean_cm']:.2f} / {r['yaw_mean_deg']:.2f} "
                    f"({r['position_mean_cm'] / k['position_mean_cm']:.2f}, "
                    f"{r['yaw_mean_deg'] / k['yaw_mean_deg']:.2f})"
                )
            table.add_row(name, *cells)
        console.print(table)
        windows = {h: base[f"{h:g}"]["windows"] for h in HORIZONS}
        console.print(f"windows per horizon: {windows}")
    # runtime: dead reckoning of a 10-minute log with a fitted model
    g, leg, _, _ = step_arrays(steps)
    model = TermPredictor("hybrid", "footprint", load_robot(args.robots[0]).gait)
    model.fit(g, leg, target_values(steps, "footprint"))
    reps = max(1, int(np.ceil(600.0 / max(1.0, steps["time"].max()))))  # about 10 minutes
    g10, leg10 = np.tile(g, (reps, 1)), np.tile(leg, reps)
    seconds, single = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        chain(np.zeros(3), model.footsteps(g10, leg10))
        seconds.append(time.perf_counter() - start)
        start = time.perf_counter()
        model.footsteps(g10[:1], leg10[:1])
        single.append(time.perf_counter() - start)
    console.print(
        f"dead reckoning of {len(g10)} steps (about 10 minutes of walking): "
        f"{1000 * statistics.median(seconds):.1f} ms median; one predictor call "
        f"{1e6 * statistics.median(single):.0f} us (ratio {statistics.median(seconds) / statistics.median(single):.0f})"
    )


if __name__ == "__main__":
    main()
