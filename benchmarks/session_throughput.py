"""Session throughput against raw physics: simulated seconds per wall second on one core.

    python benchmarks/session_throughput.py [--robot ariane] [--seconds 300] [--repeats 5]
                                            [--feedback]

Baseline (the limit): the same compiled model, started in the same pose, stepped by ``mj_step``
in the same chunks of ``substeps`` with the session's own recorded servo set-points replayed, and
nothing else: no gait, no recording, no fall checks. The session figure is ``simulate_session``
end to end (model compile, planning, loop, recording). The two alternate, and the ratio is the
median of the ratios of each pair, so that machine noise hits both alike. Times are this process's
CPU time (``time.process_time``): on a shared machine, time spent waiting for a core is not the
code's. Issue requirement:
ratio >= 0.9. With ``--feedback`` the gait with trunk-attitude feedback (the shipped gains) is
measured too, against raw physics of its own set-points, in the same repeats; issue 13 asks its
ratio to be at least 0.8 of the open loop's.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import mujoco
import numpy as np

from stepcast.sim.commands import random_commands
from stepcast.sim.mjcf import ModelIndex, load_model
from stepcast.sim.robots import load_robot
from stepcast.sim.simulator import SimulationConfig, simulate_session, standing_pose


def raw_physics(individual, setpoints: np.ndarray, sim: SimulationConfig) -> float:
    """Wall time of stepping the model through ``setpoints`` (n_ticks, 12) with nothing else."""
    model = load_model(individual, sim.physics_dt)
    index = ModelIndex.of(model)
    data = mujoco.MjData(model)
    data.qpos[:] = standing_pose(individual, model, index)
    mujoco.mj_forward(model, data)
    ctrl, substeps = index.actuators, sim.substeps
    start = time.process_time()
    for row in setpoints:
        data.ctrl[ctrl] = row
        mujoco.mj_step(model, data, nstep=substeps)
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="ariane")
    parser.add_argument("--seconds", type=float, default=300.0)  # a session of the main job
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--feedback", action="store_true", help="also the gait with feedback")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    individual = load_robot(args.robot)
    variants = {"open loop": individual}
    if args.feedback:
        variants["feedback"] = dataclasses.replace(individual, gait=individual.gait.with_feedback())
    sim = SimulationConfig()
    commands, _ = random_commands(args.seconds, sim.gait_dt, np.random.default_rng(1))
    times: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in variants}
    for _ in range(args.repeats):
        for name, robot in variants.items():
            start = time.process_time()
            rec = simulate_session(robot, commands, sim, imu_rng=np.random.default_rng(1))
            times[name][0].append(time.process_time() - start)
            times[name][1].append(raw_physics(robot, rec.joints_commanded, sim))
    print(f"robot {individual.name}, {args.seconds:g} simulated s, {args.repeats} repeats, medians")
    medians = {}
    for name, (session_times, raw_times) in times.items():
        ratios = [r / s for s, r in zip(session_times, raw_times, strict=True)]
        medians[name] = statistics.median(ratios)
        session = args.seconds / statistics.median(session_times)
        raw = args.seconds / statistics.median(raw_times)
        print(f"{name}:")
        print(f"  raw mj_step        : {raw:8.1f} simulated s per CPU s")
        print(f"  simulate_session   : {session:8.1f} simulated s per CPU s")
        print(
            f"  ratio session / raw: {medians[name]:8.3f}   (median of pairs; "
            f"{min(ratios):.3f}-{max(ratios):.3f}; requirement >= 0.9 open loop)"
        )
    if args.feedback:
        print(
            f"feedback ratio / open-loop ratio: {medians['feedback'] / medians['open loop']:.3f}"
            "   (requirement >= 0.8)"
        )


if __name__ == "__main__":
    main()
