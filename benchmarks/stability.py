"""Stability: falls in 5-minute sessions of random commands, seeds 1-5, open loop and with the
trunk-attitude feedback, as tasks on the engine."""

from __future__ import annotations

import numpy as np
from harness import Row, benchmark

from stepcast.engine import open_engine
from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.session import IMU_STREAM
from stepcast.sim.simulator import SimulationConfig, simulate_session

SEEDS = (1, 2, 3, 4, 5)


def falls(robot: str, seed: int, minutes: float, feedback: bool) -> int:
    """The falls of one session of random commands (seed ``seed``)."""
    individual = load_robot(robot)
    individual = individual.with_feedback() if feedback else individual
    sim = SimulationConfig()
    commands, _ = random_commands(minutes * 60, sim.gait_dt, np.random.default_rng(seed))
    imu = np.random.default_rng([seed, IMU_STREAM])
    return len(simulate_session(individual, commands, sim, imu_rng=imu).falls)


@benchmark("stability", slow=True)
def stability(quick: bool) -> list[Row]:
    """Falls per 5-minute session, seeds 1-5, per robot, open loop and with feedback."""
    minutes, seeds = (0.5, (1,)) if quick else (5.0, SEEDS)
    robots = ("ariane", "conny", "op3", "op3:worn")
    jobs = [(r, s, minutes, fb) for fb in (False, True) for r in robots for s in seeds]
    with open_engine() as engine:
        counts = engine.map(falls, jobs)
    found: dict[tuple[str, bool], list[int]] = {}
    for (robot, _, _, feedback), n in zip(jobs, counts, strict=True):
        found.setdefault((robot, feedback), []).append(n)
    return [
        Row(
            f"falls, {robot}, {minutes:g} min of random commands, seeds {seeds[0]}-{seeds[-1]}",
            f"open loop {', '.join(map(str, found[robot, False]))}; with feedback "
            f"{', '.join(map(str, found[robot, True]))}",
            {"open_loop": found[robot, False], "feedback": found[robot, True]},
        )
        for robot in robots
    ]
