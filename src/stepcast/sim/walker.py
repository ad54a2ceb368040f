"""Closed-loop walking in MuJoCo, one footstep at a time (for the footstep planner, DESIGN 7).

``Walker`` steps the same tick as ``simulator.simulate_session`` (``gait_schedule`` and
``Body.tick``), one tick at a time, so that a controller can change the command after every
measured footstep. A footstep is measured when a sole lands (``truth.TouchdownDetector``, the
simulator's ground truth one tick at a time); its pose is read at the foot marker group's
centroid, with the motion-capture noise of ``noise`` and ``yaw_noise``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import FellError
from stepcast.gait.control import validate_command
from stepcast.gait.cpg import LEGS, leg_phases
from stepcast.geometry import quat_rotate, quat_yaw
from stepcast.robot.individuals import Individual
from stepcast.robot.markers import foot_centroid_offset
from stepcast.sim.simulator import Body, SimulationConfig, gait_activity, gait_schedule
from stepcast.sim.truth import TouchdownDetector, min_airborne_ticks

STEP_TIMEOUT = 2.0  # [s]: a foot lands every 1 / step_frequency s; none in this long is a failure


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
        self.noise, self.yaw_noise = noise, yaw_noise  # [m], [rad]
        # the IMU of a gait with feedback draws from a child of ``rng``: the capture noise's
        # draws are those of the open loop
        self.body = Body(individual, self.sim, self.rng.spawn(1)[0])
        self.threshold = self.sim.contact_threshold * self.body.weight  # [N]
        self.g = np.zeros(3)  # the rate-limited command of the last tick
        self.phase = 0.0  # [rad]
        self.ticks = 0  # gait ticks since the start, settling included
        self.walked = 0  # gait ticks walked
        self.touchdowns = TouchdownDetector(min_airborne_ticks(individual.gait, self.sim.gait_dt))
        self.offsets = [foot_centroid_offset(leg, individual.dimensions) for leg in range(2)]
        for _ in range(round(self.sim.settle_time / self.sim.gait_dt)):
            self.tick(np.zeros(3), stand=True)

    @property
    def time(self) -> float:
        """Time since the start [s]."""
        return self.ticks * self.sim.gait_dt

    def tick(self, target: ArrayLike, stand: bool = False) -> list[int]:
        """One gait tick toward the command ``target`` (3,); ``stand`` holds the halt pose.

        Returns the legs that touched down on this tick. Raises ``FellError`` on a fall.
        """
        settle = 1 if stand else 0
        command, phase, targets, _ = gait_schedule(
            np.reshape(target, (1, 3)),
            self.individual.gait,
            self.sim,
            g_start=self.g,
            walked=self.walked,
            settle=settle,
            dims=self.individual.dimensions,
        )
        activity = gait_activity(1, self.sim, self.walked, settle)
        self.walked += 0 if stand else 1
        return self._tick(command[0], float(phase[0]), targets[0], float(activity[0]))

    def _tick(
        self,
        command: NDArray[np.float64],
        phase: float,
        targets: NDArray[np.float64],
        activity: float,
    ) -> list[int]:
        """The tick of a scheduled ``command``, ``phase``, joint ``targets`` (12,) and
        ``activity``; the phase the gait used is the body's (timing feedback moves it)."""
        self.body.tick(targets, None, phase, command.tolist(), activity)
        self.g, self.phase = command, self.body.phase
        if self.body.fallen():
            raise FellError(f"the robot fell at t = {self.time + self.sim.gait_dt:.2f} s")
        valid = self.ticks >= self.sim.warmup_ticks  # as a session's ground truth
        self.ticks += 1
        return self.touchdowns.update(self.body.contact_force() > self.threshold, valid)

    def clone(self, rng: np.random.Generator | None = None) -> Walker:
        """An independent walker in exactly this state (the physics continues bit for bit the
        same), with its own measurement noise ``rng``: a settled walker cloned for each walk
        saves compiling the model and settling again. The compiled model is shared (MuJoCo
        never writes to it)."""
        model = self.body.model
        twin = copy.deepcopy(self, {id(model): model, id(self.rng): None})
        twin.rng = rng or np.random.default_rng(0)
        if twin.body.imu is not None:
            twin.body.imu.reseed(twin.rng.spawn(1)[0])
        return twin

    @property
    def swing_leg(self) -> int:
        """The leg whose own phase is in swing: the next to land."""
        return int(np.argmax(leg_phases(self.phase) >= 0.0))

    def step(self, command: ArrayLike, timeout: float = STEP_TIMEOUT) -> Landing:
        """Walk with ``command`` (rate-limited by the gait) until the next foot lands."""
        command = validate_command(command).reshape(3)
        start = self.time
        # the gait of the ticks ahead, scheduled at once (the same numbers as tick by tick,
        # tests/test_walker.py); a step takes 1 / step_frequency s, a block holds a little more
        block = math.ceil(1.25 / (self.individual.gait.step_frequency * self.sim.gait_dt))
        wanted = np.broadcast_to(command, (block, 3))
        while True:
            commands, phases, targets, _ = gait_schedule(
                wanted,
                self.individual.gait,
                self.sim,
                g_start=self.g,
                walked=self.walked,
                dims=self.individual.dimensions,
            )
            activity = gait_activity(block, self.sim, self.walked).tolist()
            for k in range(block):
                if self.time - start >= timeout:
                    raise FellError(f"no foot landed within {timeout:g} s")
                self.walked += 1
                landed = self._tick(commands[k], float(phases[k]), targets[k], activity[k])
                if landed:
                    self.body.check_stable()
                    return self._landing(landed[0])

    def _foot(self, leg: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True marker centroid (3,) [m] and sole quaternion (4,) of one foot now."""
        site = self.body.index.sole_sites[leg]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, self.body.data.site_xmat[site])
        return self.body.data.site_xpos[site] + quat_rotate(quat, self.offsets[leg]), quat

    def _landing(self, leg: int) -> Landing:
        point, quat = self._foot(leg)
        x, y = point[:2] + self.rng.normal(0.0, self.noise, 2)
        yaw = float(quat_yaw(quat)) + self.rng.normal(0.0, self.yaw_noise)
        return Landing(self.time, leg, float(x), float(y), yaw, tuple(float(v) for v in self.g))

    def feet(self) -> NDArray[np.float64]:
        """True poses (x, y, yaw) of both feet now, ``cpg.LEGS`` order, at their marker centroids."""
        out = np.empty((2, 3))
        for leg in range(2):
            point, quat = self._foot(leg)
            out[leg] = point[0], point[1], quat_yaw(quat)
        return out


__all__ = ["LEGS", "Landing", "Walker"]
