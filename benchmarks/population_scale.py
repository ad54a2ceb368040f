"""Population study scaling: throughput with 2 Dask workers against 1, and Dask's per-task cost.

    python benchmarks/population_scale.py [--individuals 16] [--minutes 1] [--tasks 200]

1. Throughput: the same individuals (``random:1`` ...) studied on a ``LocalCluster`` of 1 and of
   2 single-threaded worker processes, in one run: individuals per second of the study (from the
   first task submitted to the table written) and the ratio 2 / 1, the issue's goal being at
   least 1.8; and the same ratio with the cluster's start, as a user waits for it. On this
   machine's 2 cores the second worker competes with the client (which writes every result) and
   the OS for the same cores.
2. Per-task overhead: ``--tasks`` tasks that do nothing, submitted to a 1-worker cluster and
   gathered, against a plain Python loop of the same calls; the median over 5 rounds of the
   difference per task.

Each study's table is checked to be identical to the others, since the numbers must not depend on
the number of workers.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import pandas as pd

from stepcast.report.population import StudyConfig, StudyFolder, connect, run_study


def _nothing(i: int) -> int:
    return i


def study(workers: int, config: StudyConfig) -> tuple[float, float, pd.DataFrame]:
    """Wall time [s] of the cluster's start and of the study on it, and the study's table."""
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        client, close = connect(None, workers)
        started = time.perf_counter()
        try:
            table = run_study(StudyFolder(Path(scratch) / "pop", config).open(), client)
        finally:
            close()
        return started - start, time.perf_counter() - started, table


def overhead(tasks: int) -> float:
    client, close = connect(None, 1)
    try:
        per_task = []
        for _ in range(5):
            start = time.perf_counter()
            client.gather(client.map(_nothing, range(tasks), pure=False))
            dask_time = time.perf_counter() - start
            start = time.perf_counter()
            [_nothing(i) for i in range(tasks)]
            per_task.append((dask_time - (time.perf_counter() - start)) / tasks)
        return statistics.median(per_task)
    finally:
        close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--individuals", type=int, default=16)
    parser.add_argument("--minutes", type=float, default=1.0)
    parser.add_argument("--tasks", type=int, default=200)
    args = parser.parse_args()
    config = StudyConfig(
        tuple(f"random:{i}" for i in range(1, args.individuals + 1)), args.minutes, 1, "ariane"
    )
    start_one, one, table_one = study(1, config)
    start_two, two, table_two = study(2, config)
    pd.testing.assert_frame_equal(table_one, table_two)
    n = args.individuals
    print(
        f"{n} individuals x {args.minutes:g} min: 1 worker {one:.1f} s ({n / one:.2f}/s), "
        f"2 workers {two:.1f} s ({n / two:.2f}/s): throughput ratio {one / two:.2f} "
        f"(goal >= 1.8); with the cluster's start ({start_one:.1f} and {start_two:.1f} s) "
        f"{(start_one + one) / (start_two + two):.2f}; tables identical"
    )
    cost = overhead(args.tasks)
    print(
        f"Dask per-task overhead against a plain loop: {1000 * cost:.2f} ms (median of 5 rounds "
        f"of {args.tasks} empty tasks); an individual's task takes about {1000 * one / n:.0f} ms"
    )


if __name__ == "__main__":
    main()
