"""Throughput of the motion-capture stage: read a C3D file, detect steps, extract footsteps.

    python benchmarks/steps_throughput.py [--minutes 10] [--rate 200] [--repeats 5]

The recording is a real simulated session (ariane, capture at ``--rate``, physics at 1 ms so that
200 Hz frames fall on physics steps), made once and kept in a temporary folder. Timed: ``read_c3d``
plus ``extract_steps`` with the gait log, end to end, median of ``--repeats``. Issue target: a
10-minute 200 Hz recording in under 2 s.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import pandas as pd

from stepcast.gait.control import GaitConfig
from stepcast.mocap.c3d import read_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.steps import extract_steps
from stepcast.sim.robots import load_robot
from stepcast.sim.session import C3D, GAIT_LOG, walk_session
from stepcast.sim.simulator import SimulationConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    sim = SimulationConfig(physics_dt=0.001, capture_rate=args.rate)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "long"
        start = time.perf_counter()
        walk_session(load_robot("ariane"), args.minutes, 1, out, sim)
        print(
            f"made a {args.minutes:g}-minute {args.rate:g} Hz session in {time.perf_counter() - start:.1f} s"
        )
        gait_log = pd.read_parquet(out / GAIT_LOG)
        times, read_times = [], []
        for _ in range(args.repeats):
            start = time.perf_counter()
            recording = read_c3d(out / C3D)
            read_times.append(time.perf_counter() - start)
            steps = extract_steps(
                recording, GroupMap.stepcast().resolve(recording), None, gait_log, GaitConfig()
            )
            times.append(time.perf_counter() - start)
        total, read = statistics.median(times), statistics.median(read_times)
        print(f"{recording.n_frames} frames, {len(steps)} steps, {args.repeats} repeats, medians:")
        print(f"read_c3d                 : {read:6.2f} s")
        print(
            f"read + steps + footsteps : {total:6.2f} s  ({recording.n_frames / total:,.0f} frames/s)  (target < 2 s)"
        )


if __name__ == "__main__":
    main()
