"""Peak memory of a long session and a long animation against short ones (issue 10: flat in 20 %).

    python benchmarks/peak_memory.py [--walk 5 60] [--render 10 60] [--repeats 1]

Each job runs as its own ``stepcast`` process; its peak resident set size comes from the kernel
(``os.wait4``), so it counts MuJoCo's, Arrow's and the renderer's memory too, not only Python's.
Ratios are against the first (shortest) length of the same job, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table


def _peak_mb(argv: list[str]) -> float:
    """Peak RSS [MB] of one stepcast process."""
    process = subprocess.Popen(
        [sys.executable, "-m", "stepcast", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")},
    )
    _, status, usage = os.wait4(process.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"stepcast {' '.join(argv)} failed")
    return usage.ru_maxrss / 1024.0  # Linux reports kilobytes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walk", type=float, nargs="+", default=[5.0, 60.0], help="[min]")
    parser.add_argument("--render", type=float, nargs="+", default=[10.0, 60.0], help="[s]")
    parser.add_argument("--repeats", type=int, default=1, help="runs per length (median)")
    args = parser.parse_args()
    table = Table(title="peak resident memory per stepcast process (median of repeats)")
    for column in ("job", "length", "peak (MB)", "ratio to the shortest"):
        table.add_column(column, justify="right" if column != "job" else "left")
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        jobs: list[tuple[str, str, list[list[str]]]] = []
        for minutes in args.walk:
            out = tmp / f"walk-{minutes:g}"
            argv = ["walk", "--minutes", f"{minutes:g}", "--out", str(out), "--force"]
            jobs.append(("walk", f"{minutes:g} min", [argv] * args.repeats))
        session = tmp / "for-render"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "stepcast",
                "walk",
                "--minutes",
                f"{max(args.render) / 60 + 0.1:g}",
                "--out",
                str(session),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for seconds in args.render:
            out = tmp / f"render-{seconds:g}.gif"
            argv = [
                "render",
                "--session",
                str(session),
                "--seconds",
                f"{seconds:g}",
                "--out",
                str(out),
                "--force",
            ]
            jobs.append(("render", f"{seconds:g} s", [argv] * args.repeats))
        first: dict[str, float] = {}
        for job, length, runs in jobs:
            peak = statistics.median(_peak_mb(argv) for argv in runs)
            first.setdefault(job, peak)
            table.add_row(job, length, f"{peak:.0f}", f"{peak / first[job]:.2f}")
            Console(stderr=True).print(f"{job} {length}: {peak:.0f} MB")
    Console().print(table)


if __name__ == "__main__":
    main()
