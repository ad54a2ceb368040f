"""Step detection and footstep accuracy against the simulator's ground truth, per capture noise.

    python benchmarks/capture_accuracy.py [--robot ariane] [--minutes 5] [--noise 0 0.5 2]

One session per noise level (same seed, so the same walk; only the capture differs). Issue
targets at the default 0.5 mm: precision and recall >= 98 %, median timing error <= 1 frame,
footstep position error median <= 3 mm, yaw error median <= 1 degree.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.sim.capture import CaptureConfig
from stepcast.sim.robots import load_robot
from stepcast.sim.session import detection_report, walk_session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ariane")
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5, 2.0], help="[mm]")
    args = parser.parse_args()
    individual = load_robot(args.robot)
    table = Table(
        title=f"{individual.name}, {args.minutes:g} min, seed {args.seed}: detection vs truth"
    )
    columns = (
        "noise (mm)",
        "steps",
        "precision",
        "recall",
        "recall (seen)",
        "timing (frames)",
        "pos median (mm)",
        "pos p95 (mm)",
        "yaw median (deg)",
        "yaw p95 (deg)",
    )
    for column in columns:
        table.add_column(column, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        for noise in args.noise:
            out = Path(tmp) / f"noise-{noise:g}"
            walk_session(
                individual, args.minutes, args.seed, out, capture=CaptureConfig(noise=noise / 1000)
            )
            r = detection_report(out)
            table.add_row(
                f"{noise:g}",
                f"{r['detected']}/{r['true']}",
                f"{r['precision']:.3f}",
                f"{r['recall']:.3f}",
                f"{r['recall_observable']:.3f}",
                f"{r['timing_median_frames']:.1f}",
                f"{1000 * r['position_median']:.2f}",
                f"{1000 * r['position_p95']:.2f}",
                f"{np.degrees(r['yaw_median']):.2f}",
                f"{np.degrees(r['yaw_p95']):.2f}",
            )
    Console(width=200).print(table)


if __name__ == "__main__":
    main()
