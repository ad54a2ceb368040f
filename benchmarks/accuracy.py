"""What the capture and the gait do, against the simulator's ground truth: step detection and
footsteps per capture noise, and the step a robot makes at full command."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from harness import Row, benchmark

from stepcast.sim.capture import CaptureConfig
from stepcast.sim.robots import load_robot
from stepcast.sim.session import detection_report, walk_session
from stepcast.sim.simulator import SimulationConfig, simulate_session

COMMANDS = {
    "forward": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "turn left": (0.0, 0.0, 1.0),
    "turn right": (0.0, 0.0, -1.0),
}


@benchmark("capture_accuracy", slow=True)
def capture_accuracy(quick: bool) -> list[Row]:
    """Step detection and footsteps against ground truth, ariane, seed 1, per capture noise."""
    minutes = 0.5 if quick else 5.0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for noise in (0.5, 2.0):
            out = Path(tmp) / f"noise-{noise:g}"
            capture = CaptureConfig(noise=noise / 1000)
            walk_session(load_robot("ariane"), minutes, 1, out, capture=capture)
            r = detection_report(out)
            rows.append(
                Row(
                    f"step detection vs truth, ariane, {minutes:g} min, {noise:g} mm noise",
                    f"precision {r['precision']:.3f}, recall {r['recall']:.3f}, timing "
                    f"{r['timing_median_frames']:.0f} frames, footstep {1000 * r['position_median']:.1f} mm "
                    f"/ {np.degrees(r['yaw_median']):.1f} deg (medians)",
                    {k: float(v) for k, v in r.items() if isinstance(v, int | float)},
                )
            )
    return rows


def full_command_steps(robot: str, seconds: float = 16.0) -> dict[str, dict[str, float]]:
    """Per command of ``COMMANDS``: the trunk's advance per step after 5 s of walking, forward
    and sideways [cm] and turn [deg], and the falls."""
    from stepcast.sim.tuning import advance_per_step

    sim = SimulationConfig()
    start = round(5.0 / sim.gait_dt)
    individual = load_robot(robot)
    per_step = {}
    for name, g in COMMANDS.items():
        ticks = round(seconds / sim.gait_dt)
        rec = simulate_session(individual, np.tile(g, (ticks, 1)), sim)
        forward, sideways, turn = advance_per_step(
            rec, start, ticks - 1, individual.gait.step_frequency
        )
        per_step[name] = {
            "forward_cm": 100 * forward,
            "lateral_cm": 100 * sideways,
            "turn_deg": turn,
            "falls": len(rec.falls),
        }
    return per_step


def describe_steps(p: dict[str, dict[str, float]]) -> str:
    return (
        f"forward {p['forward']['forward_cm']:.1f} cm, back {-p['back']['forward_cm']:.1f} cm, "
        f"left {p['left']['lateral_cm']:.1f} cm, right {-p['right']['lateral_cm']:.1f} cm, "
        f"turn {p['turn left']['turn_deg']:.1f} / {-p['turn right']['turn_deg']:.1f} deg"
    )


@benchmark("step_size")
def step_size(quick: bool) -> list[Row]:
    """Displacement per step at full command on each axis, after 5 s of walking."""
    from stepcast.sim.robots import t1_available

    seconds = 8.0 if quick else 16.0
    robots = ("ariane", "op3", *(("t1",) if t1_available() else ()))
    rows = []
    for robot in robots:
        per_step = full_command_steps(robot, seconds)
        falls = sum(p["falls"] for p in per_step.values())
        rows.append(
            Row(
                f"step at full command, {robot}",
                describe_steps(per_step) + (f" ({falls} falls)" if falls else ""),
                per_step,
            )
        )
    return rows
