"""Step size at full command: forward, lateral and turning displacement per step.

    python benchmarks/step_size.py [--robot ariane] [--seconds 16]

The robot walks each command for ``--seconds``; the trunk's displacement between 5 s (after the
settle, start and rate-limited ramp) and the end, in the heading frame at 5 s, is divided by the
number of steps in between. Issue requirement at |g| = 1: forward >= 10 cm, lateral >= 4 cm, turning
>= 15 degrees per step.
"""

from __future__ import annotations

import argparse

import numpy as np
from rich.console import Console
from rich.table import Table

from stepcast.geometry import quat_yaw
from stepcast.sim.robots import load_robot
from stepcast.sim.simulator import SimulationConfig, simulate_session

COMMANDS = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "turn left": (0.0, 0.0, 1.0),
    "turn right": (0.0, 0.0, -1.0),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ariane")
    parser.add_argument("--seconds", type=float, default=16.0)
    args = parser.parse_args()
    individual = load_robot(args.robot)
    sim = SimulationConfig()
    start = round(5.0 / sim.gait_dt)
    table = Table(title=f"{individual.name}: displacement per step at full command")
    for column in ("command", "forward (cm)", "lateral (cm)", "turn (deg)", "falls"):
        table.add_column(column, justify="right")
    for name, g in COMMANDS.items():
        n = round(args.seconds / sim.gait_dt)
        rec = simulate_session(individual, np.tile(g, (n, 1)), sim)
        steps = (rec.time[-1] - rec.time[start]) * individual.gait.step_frequency
        yaw = np.unwrap(quat_yaw(rec.trunk_quaternion))
        c, s = np.cos(yaw[start]), np.sin(yaw[start])
        dx, dy = rec.trunk_position[-1, :2] - rec.trunk_position[start, :2]
        forward, lateral = c * dx + s * dy, -s * dx + c * dy
        table.add_row(
            name,
            f"{100 * forward / steps:+.1f}",
            f"{100 * lateral / steps:+.1f}",
            f"{np.degrees(yaw[-1] - yaw[start]) / steps:+.1f}",
            str(len(rec.falls)),
        )
    Console(width=200).print(table)


if __name__ == "__main__":
    main()
