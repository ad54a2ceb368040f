"""The whole jobs: ``stepcast reproduce`` per stage, and the engine's scaling on a population."""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from harness import Row, benchmark

from stepcast.engine import Engine, open_engine
from stepcast.report.population import StudyConfig, StudyFolder, run_study


def _reproduce_times(out: Path, quick: bool) -> dict[str, float]:
    """One ``stepcast reproduce`` in its own process: its wall time and its stage times [s] (from
    its progress lines)."""
    argv = [sys.executable, "-m", "stepcast", "reproduce", "--out", str(out)]
    start = time.perf_counter()
    done = subprocess.run([*argv, *(["--quick"] if quick else [])], capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"stepcast reproduce failed: {done.stderr[-2000:]}")
    times = {"total": wall}
    for line in done.stderr.splitlines():  # "stepcast: planning: done in 93 s"
        if ": done in " in line:
            stage, seconds = line.removeprefix("stepcast: ").split(": done in ")
            times[stage] = float(seconds.removesuffix(" s"))
    return times


@benchmark("reproduce", slow=True)
def reproduce_time(quick: bool) -> list[Row]:
    """``stepcast reproduce`` end to end (every row: ariane, conny, the OP3s, feedback), 3 runs;
    the median run's stage times."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(1 if quick else 3):
            runs.append(_reproduce_times(Path(tmp) / f"r{i}", quick))
    median = sorted(runs, key=lambda t: t["total"])[len(runs) // 2]
    stages = ", ".join(f"{k} {v:.0f}" for k, v in median.items() if k != "total")
    totals = ", ".join(f"{t['total']:.0f}" for t in runs)
    return [
        Row(
            f"`stepcast reproduce`{' --quick' if quick else ''}, 2 cores",
            f"{median['total']:.0f} s (runs: {totals}); stages of the median run [s]: {stages}",
            {"runs": runs},
        )
    ]


def _study(engine: Engine, config: StudyConfig) -> tuple[float, pd.DataFrame]:
    with tempfile.TemporaryDirectory() as scratch:
        start = time.perf_counter()
        table = run_study(StudyFolder(Path(scratch) / "pop", config).open(), engine)
        return time.perf_counter() - start, table


def _nothing(i: int) -> int:
    return i


@benchmark("population_scale", slow=True)
def population_scale(quick: bool) -> list[Row]:
    """A population study on 2 workers against the same in this process, and the engine's cost
    per task against a plain loop."""
    n, minutes = (4, 0.3) if quick else (16, 1.0)
    config = StudyConfig(tuple(f"random:{i}" for i in range(1, n + 1)), minutes, 1, "ariane")
    one, table_one = _study(Engine(), config)
    start = time.perf_counter()
    with open_engine(workers=2) as engine:
        started = time.perf_counter() - start
        two, table_two = _study(engine, config)
        per_task = []
        for _ in range(5):
            t = time.perf_counter()
            engine.map(_nothing, [(i,) for i in range(200)])
            per_task.append((time.perf_counter() - t) / 200)
    pd.testing.assert_frame_equal(table_one, table_two)
    return [
        Row(
            f"population study, {n} individuals x {minutes:g} min, 2 workers against 1",
            f"{one / two:.2f} x ({one:.0f} s against {two:.0f} s; the cluster's start {started:.1f} s "
            f"more); the same table; {1000 * statistics.median(per_task):.1f} ms per task",
            {
                "one_s": one,
                "two_s": two,
                "start_s": started,
                "per_task_s": statistics.median(per_task),
            },
        )
    ]
