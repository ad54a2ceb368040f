"""Peak memory of long jobs against short ones: each job its own ``stepcast`` process, its peak
resident set size from the kernel (``os.wait4``: MuJoCo's, Arrow's and the renderer's too)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from harness import Row, benchmark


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


@benchmark("peak_memory", slow=True)
def peak_memory(quick: bool) -> list[Row]:
    """``walk`` of 5 against 60 minutes; ``steps`` and ``odometry`` (a footprint model fitted on
    the short session) of those two sessions; ``render --session`` of 10 against 60 seconds."""
    walks, renders = ((0.5, 2.0), (2.0, 6.0)) if quick else ((5.0, 60.0), (10.0, 60.0))
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        peaks = [
            _peak_mb(["walk", "--minutes", f"{m:g}", "--out", str(tmp / f"w{m:g}")]) for m in walks
        ]
        rows.append(
            Row(
                f"peak memory of `walk`, {walks[0]:g} vs {walks[1]:g} min",
                f"{peaks[0]:.0f} vs {peaks[1]:.0f} MB (ratio {peaks[1] / peaks[0]:.2f})",
                {"short_mb": peaks[0], "long_mb": peaks[1]},
            )
        )
        sessions = [str(tmp / f"w{m:g}") for m in walks]
        model = str(tmp / "footprint.json")
        _peak_mb(["steps", sessions[0], "--out", str(tmp / "short.parquet")])
        _peak_mb(["fit", str(tmp / "short.parquet"), "--target", "footprint", "--out", model])
        for name, options, out in (
            ("steps", [], "steps{}.parquet"),
            ("odometry", ["--model", model], "odometry{}"),
        ):
            peaks = [
                _peak_mb([name, sessions[i], *options, "--out", str(tmp / out.format(i))])
                for i in range(2)
            ]
            rows.append(
                Row(
                    f"peak memory of `{name}` on a session, {walks[0]:g} vs {walks[1]:g} min",
                    f"{peaks[0]:.0f} vs {peaks[1]:.0f} MB (ratio {peaks[1] / peaks[0]:.2f})",
                    {"short_mb": peaks[0], "long_mb": peaks[1]},
                )
            )
        session = sessions[1]
        peaks = [
            _peak_mb(
                [
                    "render",
                    "--session",
                    str(session),
                    "--seconds",
                    f"{s:g}",
                    "--out",
                    str(tmp / f"r{s:g}.gif"),
                ]
            )
            for s in renders
        ]
        rows.append(
            Row(
                f"peak memory of `render --session`, {renders[0]:g} vs {renders[1]:g} s",
                f"{peaks[0]:.0f} vs {peaks[1]:.0f} MB (ratio {peaks[1] / peaks[0]:.2f})",
                {"short_mb": peaks[0], "long_mb": peaks[1]},
            )
        )
    return rows
