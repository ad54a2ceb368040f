"""Where one physics step's time goes, by MuJoCo's own timers, and how hard the solver works.

    python tools/physics_profile.py [--robot conny] [--seconds 20]

Replays a session's servo set-points with ``mj_step`` one physics step at a time and prints, per
step, the microseconds of each of MuJoCo's pipeline stages (``mjData.timer``), the solver's
iterations (``mjData.solver_niter``), the active contacts and constraint rows, and the model's
solver settings. It is the evidence for which of MuJoCo's settings could pay: a stage that costs
little cannot be made to pay by changing its settings.
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np

from stepcast.sim.commands import random_commands
from stepcast.sim.robots import load_robot
from stepcast.sim.simulator import Body, SimulationConfig, simulate_session

STAGES = (
    "STEP",
    "FORWARD",
    "POSITION",
    "POS_KINEMATICS",
    "POS_INERTIA",
    "POS_COLLISION",
    "POS_MAKE",
    "VELOCITY",
    "ACTUATION",
    "CONSTRAINT",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="conny")
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    individual = load_robot(args.robot)
    sim = SimulationConfig()
    commands, _ = random_commands(args.seconds, sim.gait_dt, np.random.default_rng(1))
    setpoints = simulate_session(individual, commands, sim).joints_commanded
    body = Body(individual, sim)
    model, data = body.model, body.data
    iterations, contacts, rows = [], [], []
    start = time.perf_counter()
    for row in setpoints:
        data.ctrl[body.index.actuators] = row
        for _ in range(sim.substeps):
            mujoco.mj_step(model, data)
            iterations.append(int(data.solver_niter[0]))
            contacts.append(data.ncon)
            rows.append(data.nefc)
    wall = time.perf_counter() - start
    o = model.opt
    print(
        f"robot {individual.name}: {len(iterations)} physics steps, "
        f"{1e6 * wall / len(iterations):.1f} us per step with this loop's Python"
    )
    print(
        f"settings: integrator {mujoco.mjtIntegrator(o.integrator).name}, solver "
        f"{mujoco.mjtSolver(o.solver).name}, iterations <= {o.iterations}, tolerance "
        f"{o.tolerance:g}, cone {mujoco.mjtCone(o.cone).name}; {model.ngeom} geoms"
    )
    print(
        f"solver iterations per step: mean {np.mean(iterations):.2f}, max {max(iterations)}; "
        f"contacts mean {np.mean(contacts):.1f}; constraint rows mean {np.mean(rows):.1f}"
    )
    for name in STAGES:
        timer = data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{name}")]
        print(f"  {name.lower():15s} {1e6 * timer.duration / max(timer.number, 1):6.2f} us")


if __name__ == "__main__":
    main()
