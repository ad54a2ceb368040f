"""Throughput of the long-running stages: simulating a session, and turning a recording into steps."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import pandas as pd
from harness import Row, benchmark, median_seconds

from stepcast.gait.control import GaitConfig
from stepcast.mocap.c3d import read_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.steps import extract_steps, pair_with_gait_log
from stepcast.sim.commands import random_commands
from stepcast.sim.mjcf import ModelIndex, load_model
from stepcast.sim.robots import load_robot
from stepcast.sim.session import C3D, GAIT_LOG, walk_session
from stepcast.sim.simulator import SimulationConfig, simulate_session, standing_pose


def _raw_physics(individual, setpoints: np.ndarray, sim: SimulationConfig) -> float:
    """CPU time of stepping the model through ``setpoints`` (n_ticks, 12) with nothing else."""
    model = load_model(individual, sim.physics_dt)
    index = ModelIndex.of(model)
    data = mujoco.MjData(model)
    data.qpos[:] = standing_pose(individual, model, index)
    mujoco.mj_forward(model, data)
    start = time.process_time()
    for row in setpoints:
        data.ctrl[index.actuators] = row
        mujoco.mj_step(model, data, nstep=sim.substeps)
    return time.process_time() - start


@benchmark("session_throughput", slow=True)
def session_throughput(quick: bool) -> list[Row]:
    """A session against raw ``mj_step`` of its own servo set-points (the limit), open loop and
    with feedback, alternated in pairs; CPU time, median of the pairs' ratios."""
    seconds, repeats = (20.0, 1) if quick else (300.0, 5)
    sim = SimulationConfig()
    commands, _ = random_commands(seconds, sim.gait_dt, np.random.default_rng(1))
    rows = []
    for name in ("ariane", "op3"):
        robot = load_robot(name)
        ratios: dict[str, list[float]] = {"open loop": [], "feedback": []}
        for _ in range(repeats):
            for variant, individual in (("open loop", robot), ("feedback", robot.with_feedback())):
                start = time.process_time()
                rec = simulate_session(individual, commands, sim, imu_rng=np.random.default_rng(1))
                session = time.process_time() - start
                ratios[variant].append(
                    _raw_physics(individual, rec.joints_commanded, sim) / session
                )
        open_loop, feedback = (statistics.median(ratios[v]) for v in ("open loop", "feedback"))
        rows.append(
            Row(
                f"session throughput against raw `mj_step`, {name}, {seconds:g} s",
                f"open loop {open_loop:.2f}, feedback {feedback:.2f} ({feedback / open_loop:.2f} of "
                f"open loop); CPU time, median of {repeats} pairs",
                {"open_loop": open_loop, "feedback": feedback},
            )
        )
    return rows


@benchmark("steps_throughput")
def steps_throughput(quick: bool) -> list[Row]:
    """Reading a C3D recording and detecting its steps and footsteps, against reading alone."""
    minutes, repeats = (1.0, 1) if quick else (10.0, 5)
    sim = SimulationConfig(physics_dt=0.001, capture_rate=200.0)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "long"
        walk_session(load_robot("ariane"), minutes, 1, out, sim)
        gait_log = pd.read_parquet(out / GAIT_LOG)
        totals, reads = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            recording = read_c3d(out / C3D)
            reads.append(time.perf_counter() - start)
            groups = GroupMap.stepcast().resolve(recording)
            pair_with_gait_log(extract_steps(recording, groups), gait_log, GaitConfig())
            totals.append(time.perf_counter() - start)
    total, read = statistics.median(totals), statistics.median(reads)
    return [
        Row(
            f"reading and the steps of a {minutes:g}-min 200 Hz C3D recording",
            f"{total:.2f} s ({recording.n_frames / total:,.0f} frames/s; reading alone {read:.2f} s), "
            f"median of {repeats}",
            {"total_s": total, "read_s": read, "frames": recording.n_frames},
        )
    ]


@benchmark("gait_log_reading")
def gait_log_reading(quick: bool) -> list[Row]:
    """A gait log read from a ROS 2 bag and from CSV against the same log from Parquet."""
    from stepcast.mocap.robot_log import GaitMap, read_gait_log
    from stepcast.mocap.steps import read_table
    from stepcast.sim.session import BAG

    minutes, repeats = (1.0, 1) if quick else (10.0, 3)
    csv_map = GaitMap.from_dict(
        {
            "time": "time",
            "command": {"sagittal": "sagittal", "lateral": "lateral", "turn": "turn"},
            "phase": {"field": "phase"},
        }
    )
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "bag"
        walk_session(load_robot("ariane"), minutes, 1, out, capture=None, bag=True)
        log = pd.read_parquet(out / GAIT_LOG)
        csv = Path(folder) / "log.csv"
        log[["time", "sagittal", "lateral", "turn", "phase"]].to_csv(csv, index=False)
        parquet = median_seconds(lambda: read_table(out / GAIT_LOG, "gait log"), repeats)
        bag = median_seconds(lambda: read_gait_log(out / BAG, GaitMap.stepcast()), repeats)
        from_csv = median_seconds(lambda: read_gait_log(csv, csv_map), repeats)
    return [
        Row(
            f"a {minutes:g}-minute gait log from a ROS 2 bag, from CSV, from Parquet",
            f"{bag:.2f} s ({bag / parquet:.0f} x Parquet), {1000 * from_csv:.0f} ms "
            f"({from_csv / parquet:.1f} x), {1000 * parquet:.0f} ms; medians of {repeats}",
            {"bag_s": bag, "csv_s": from_csv, "parquet_s": parquet},
        )
    ]
