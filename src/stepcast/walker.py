"""Closed-loop walking in MuJoCo, one footstep at a time (for the footstep planner, DESIGN 7).

``Walker`` runs the same robot, gait and servo model as ``simulator.simulate_session``, but computes
the gait tick by tick, so that a controller can change the command after every measured footstep.
A footstep is measured when a sole's contact force rises after the foot was in the air, like the
simulator's ground truth; its pose is read at the foot marker group's centroid, with the
motion-capture noise of ``noise`` and ``yaw_noise``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from stepcast.cpg import LEGS, leg_phases, wrap_phase
from stepcast.gait import joint_targets, validate_command
from stepcast.individuals import Individual
from stepcast.mjcf import ModelIndex, load_model
from stepcast.simulator import GRAVITY, SimulationConfig, standing_pose
from stepcast.truth import foot_centroid_offset, quat_rotate, quat_yaw


class FellError(RuntimeError):
    """The robot fell while walking a plan."""


@dataclass(frozen=True)
class Landing:
    """One measured footstep, world frame."""

    time: float  # [s]
    leg: int  # cpg.LEFT / cpg.RIGHT
    x: float  # [m], foot marker centroid
    y: float
    yaw: float  # [rad]
    command: tuple[float, float, float]  # the command the gait used at touch-down

    @property
    def pose(self) -> NDArray[np.float64]:
        return np.array([self.x, self.y, self.yaw])


class Walker:
    """An individual standing at the origin, ready to walk footstep by footstep."""

    def __init__(
        self,
        individual: Individual,
        sim: SimulationConfig | None = None,
        rng: np.random.Generator | None = None,
        noise: float = 0.0005,
        yaw_noise: float = math.radians(0.3),
    ) -> None:
        self.individual = individual
        self.sim = sim or SimulationConfig()
        self.rng = rng or np.random.default_rng(0)
        self.noise, self.yaw_noise = noise, yaw_noise
        self.model = load_model(individual, self.sim.physics_dt)
        self.index = ModelIndex.of(self.model)
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = standing_pose(individual, self.model, self.index)
        mujoco.mj_forward(self.model, self.data)
        self.threshold = self.sim.contact_threshold * float(
            self.model.body_subtreemass[self.index.trunk_body] * GRAVITY
        )
        self.standing_height = float(self.data.qpos[2])
        self.setpoint = self.data.qpos[self.index.servo_qpos].copy()
        self.g = np.zeros(3)
        self.phase = 0.0
        self.time = 0.0
        self.walking_time = 0.0
        self.airborne = np.zeros(2, dtype=np.int64)
        self.offsets = [foot_centroid_offset(leg, individual.dimensions) for leg in range(2)]
        for _ in range(round(self.sim.settle_time / self.sim.gait_dt)):
            self._tick(np.zeros(3), activity=0.0, advance=False)

    def _tick(self, target: NDArray[np.float64], activity: float, advance: bool) -> None:
        sim, gait = self.sim, self.individual.gait
        step = gait.command_rate_limit * sim.gait_dt
        self.g += np.clip(target - self.g, -step, step)
        if advance:
            self.phase = float(wrap_phase(self.phase + math.pi * gait.step_frequency * sim.gait_dt))
            self.walking_time += sim.gait_dt
        q = joint_targets(self.g, self.phase, gait, activity).reshape(12)
        max_move = self.individual.dimensions.servo_speed * sim.gait_dt
        self.setpoint += np.clip(q - self.setpoint, -max_move, max_move)
        self.data.ctrl[self.index.actuators] = self.setpoint
        mujoco.mj_step(self.model, self.data, nstep=sim.substeps)
        self.time += sim.gait_dt
        trunk = self.index.trunk_body
        if self.data.xpos[trunk, 2] < sim.fall_height * self.standing_height or self.data.xmat[
            trunk, 8
        ] < math.cos(sim.fall_tilt):
            raise FellError(f"the robot fell at t = {self.time:.2f} s")

    @property
    def swing_leg(self) -> int:
        """The leg whose own phase is in swing: the next to land."""
        return int(np.argmax(leg_phases(self.phase) >= 0.0))

    def step(self, command, timeout: float = 2.0) -> Landing:
        """Walk with ``command`` (rate-limited by the gait) until the next foot lands."""
        command = validate_command(command).reshape(3)
        start = self.time
        while self.time - start < timeout:
            activity = (
                min(1.0, self.walking_time / self.sim.start_time) if self.sim.start_time else 1.0
            )
            self._tick(command, activity, advance=True)
            force = self.data.sensordata[self.index.touch_adr]
            for leg in range(2):
                if force[leg] > self.threshold:
                    landed = self.airborne[leg] >= 3 and activity >= 1.0
                    self.airborne[leg] = 0
                    if landed:
                        return self._landing(leg)
                else:
                    self.airborne[leg] += 1
        raise FellError(f"no foot landed within {timeout:g} s")

    def _landing(self, leg: int) -> Landing:
        site = self.index.sole_sites[leg]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[site])
        point = self.data.site_xpos[site] + quat_rotate(quat, self.offsets[leg])
        x, y = point[:2] + self.rng.normal(0.0, self.noise, 2)
        yaw = float(quat_yaw(quat)) + self.rng.normal(0.0, self.yaw_noise)
        return Landing(self.time, leg, float(x), float(y), yaw, tuple(float(v) for v in self.g))

    def feet(self) -> NDArray[np.float64]:
        """True poses (x, y, yaw) of both feet now, ``cpg.LEGS`` order, at their marker centroids."""
        out = np.empty((2, 3))
        for leg in range(2):
            site = self.index.sole_sites[leg]
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, self.data.site_xmat[site])
            out[leg, :2] = (self.data.site_xpos[site] + quat_rotate(quat, self.offsets[leg]))[:2]
            out[leg, 2] = quat_yaw(quat)
        return out


__all__ = ["LEGS", "FellError", "Landing", "Walker"]
