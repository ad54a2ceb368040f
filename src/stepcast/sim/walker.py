"""Closed-loop walking in MuJoCo, one footstep at a time (for the footstep planner, DESIGN 7).

``Walker`` steps the same tick as ``simulator.simulate_session`` (``gait_schedule`` and
``Body.tick``), one tick at a time, so that a controller can change the command after every
measured footstep. A footstep is measured when a sole lands (``truth.TouchdownDetector``, the
simulator's ground truth one tick at a time); its pose is read at the foot marker group's
centroid, with the motion-capture noise of ``noise`` and ``yaw_noise``.

With a ball in the world (``ball.Ball``), the capture sees the ball as it sees a marker (its
centre, with the same noise), and each landing says whether the robot touched the ball during
its step and whether the landing foot came down on it: touched it while its sole was coming
down (lower than a physics step before), checked after every physics step.

With obstacles (``obstacles.Obstacle``, other robots), the capture sees each as it sees the
ball, they move as placed, and each landing says whether any part of the robot touched one
during its step (checked after every physics step).
"""

from __future__ import annotations

import copy
import itertools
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
from stepcast.sim.ball import NAME as BALL_NAME
from stepcast.sim.ball import Ball
from stepcast.sim.mjcf import model_id
from stepcast.sim.obstacles import PREFIX as OBSTACLE_PREFIX
from stepcast.sim.obstacles import RADIUS as OBSTACLE_RADIUS
from stepcast.sim.obstacles import Obstacle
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
    on_ball: bool = False  # the landing foot came down on the ball during this step
    touched_ball: bool = False  # any part of the robot touched the ball during this step
    touched_obstacle: bool = False  # any part of the robot touched an obstacle in this step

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
        ball: Ball | None = None,
        obstacles: int = 0,
    ) -> None:
        self.individual = individual
        self.sim = sim or SimulationConfig()
        self.rng = rng or np.random.default_rng(0)
        self.noise, self.yaw_noise = noise, yaw_noise  # [m], [rad]
        # the IMU of a gait with feedback draws from a child of ``rng``: the capture noise's
        # draws are those of the open loop
        self.body = Body(individual, self.sim, self.rng.spawn(1)[0], ball, obstacles)
        self.ball = ball
        self._contacts = None
        height = float(self.body.qpos_standing[2])
        if ball is not None:
            self._contacts = BallContacts(self.body.model, self.body.index.sole_sites, height)
            self.body.watch = self._contacts.update
        #: the obstacles placed (``place_obstacles``), and when
        self.obstacles: list[Obstacle] = []
        self._placed_at = 0.0
        self._blocks = None
        if obstacles:
            self._blocks = ObstacleContacts(self.body.model, self.body.index.trunk_body, height)
            self.body.watch = self._blocks.update if ball is None else self._watch_both
        self.threshold = self.sim.contact_threshold * self.body.weight  # [N]
        self.g = np.zeros(3)  # the rate-limited command of the last tick
        self.phase = 0.0  # [rad]
        self.ticks = 0  # gait ticks since the start, settling included
        self.walked = 0  # gait ticks walked
        self.touchdowns = TouchdownDetector(min_airborne_ticks(individual.gait, self.sim.gait_dt))
        self.offsets = [foot_centroid_offset(leg, individual.dimensions) for leg in range(2)]
        for _ in range(round(self.sim.settle_time / self.sim.gait_dt)):
            self.tick(np.zeros(3), stand=True)
        #: how far the robot reaches from its trunk's vertical axis, seen from above, standing
        #: [m]: the farthest corner of its geoms' bounding boxes (what keeps it off obstacles)
        self.radius = _reach(self.body.model, self.body.data, self.body.index.trunk_body)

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
        if self.obstacles:  # they walk on during the tick's physics steps as at its start
            self.body.data.mocap_pos[: len(self.obstacles), :2] = self.obstacles_true()
        self.body.tick(targets, None, phase, command.tolist(), activity)
        self.g, self.phase = command, self.body.phase
        if self.body.fallen():
            raise FellError(f"the robot fell at t = {self.time + self.sim.gait_dt:.2f} s")
        valid = self.ticks >= self.sim.warmup_ticks  # as a session's ground truth
        self.ticks += 1
        # a ball pressed against a sole is no touch-down: with a ball, the soles' floor contacts
        force = (
            self.body.contact_force()
            if self._contacts is None
            else self._contacts.floor_force(self.body.data)
        )
        return self.touchdowns.update(force > self.threshold, valid)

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
        if self._contacts is not None:
            self._contacts.clear()
        if self._blocks is not None:
            self._blocks.touched = False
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
        contacts = self._contacts
        return Landing(
            self.time,
            leg,
            float(x),
            float(y),
            yaw,
            tuple(float(v) for v in self.g),
            on_ball=contacts is not None and contacts.came_down[leg],
            touched_ball=contacts is not None and contacts.touched,
            touched_obstacle=self._blocks is not None and self._blocks.touched,
        )

    def place_ball(self, x: float, y: float) -> None:
        """Put the ball at rest on the floor at (``x``, ``y``) [m]."""
        if self._contacts is None:
            raise ValueError("this walker has no ball in its world")
        data, adr = self.body.data, self._contacts.qpos
        data.qpos[adr : adr + 7] = (x, y, self.ball.radius, 1.0, 0.0, 0.0, 0.0)
        data.qvel[self._contacts.dof : self._contacts.dof + 6] = 0.0
        mujoco.mj_forward(self.body.model, data)

    def ball_true(self) -> NDArray[np.float64]:
        """The ball's centre (x, y) [m], as the simulator knows it."""
        assert self._contacts is not None, "this walker has no ball in its world"
        return self.body.data.xpos[self._contacts.body, :2].copy()

    def ball_seen(self) -> NDArray[np.float64]:
        """The ball's centre (x, y) [m] as the motion capture sees it (its noise)."""
        return self.ball_true() + self.rng.normal(0.0, self.noise, 2)

    def _watch_both(self, data: mujoco.MjData) -> None:
        """The ball's and the obstacles' contacts (a method: ``clone`` copies it with them)."""
        self._contacts.update(data)
        self._blocks.update(data)

    def place_obstacles(self, obstacles: list[Obstacle]) -> None:
        """Put ``obstacles`` on the field, walking from now on (the rest of the world's stay
        parked)."""
        count = 0 if self._blocks is None else len(self._blocks.mocap)
        if len(obstacles) > count:
            raise ValueError(f"this walker's world has {count} obstacles, not {len(obstacles)}")
        self.obstacles, self._placed_at = list(obstacles), self.time
        if obstacles:
            self.body.data.mocap_pos[: len(obstacles), :2] = self.obstacles_true()
            mujoco.mj_forward(self.body.model, self.body.data)

    def obstacles_true(self) -> NDArray[np.float64]:
        """Where each placed obstacle stands now (n, 2) [m], as the simulator knows it."""
        t = self.time - self._placed_at
        return np.array([o.at(t) for o in self.obstacles]).reshape(-1, 2)

    def obstacles_seen(self) -> NDArray[np.float64]:
        """The same as the motion capture sees them (its noise)."""
        true = self.obstacles_true()
        return true + self.rng.normal(0.0, self.noise, true.shape)

    def feet(self) -> NDArray[np.float64]:
        """True poses (x, y, yaw) of both feet now, ``cpg.LEGS`` order, at their marker centroids."""
        out = np.empty((2, 3))
        for leg in range(2):
            point, quat = self._foot(leg)
            out[leg] = point[0], point[1], quat_yaw(quat)
        return out


class BallContacts:
    """Which parts of the robot touch the ball, physics step by physics step, since ``clear``."""

    def __init__(self, model: mujoco.MjModel, soles: NDArray[np.int64], height: float) -> None:
        self.soles = soles  # the sole sites, ``cpg.LEGS`` order
        self.sole_z = (0.0, 0.0)  # their heights a physics step before [m]
        self.body = model_id(model, mujoco.mjtObj.mjOBJ_BODY, BALL_NAME)
        self.geom = model_id(model, mujoco.mjtObj.mjOBJ_GEOM, BALL_NAME)
        joint = model_id(model, mujoco.mjtObj.mjOBJ_JOINT, BALL_NAME)
        self.qpos, self.dof = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        #: the squared distance from a sole beyond which nothing of the robot touches the ball:
        #: ``height`` (the trunk's, standing [m]) and the ball's radius [m^2]
        self.reach_sq = (height + float(model.geom_size[self.geom, 0])) ** 2
        feet = [model_id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_foot") for leg in LEGS]
        # each geom's leg, where it belongs to a foot or a body below it (-1 elsewhere), and
        # whether it is fixed to the world (the floor); lists, for the code of every tick
        self._leg_of_geom = []
        for g in range(model.ngeom):
            b = int(model.geom_bodyid[g])
            while b > 0 and b not in feet:
                b = int(model.body_parentid[b])
            self._leg_of_geom.append(feet.index(b) if b in feet else -1)
        self._world = (model.geom_bodyid == 0).tolist()
        self.model = model
        self._force = np.zeros(6)
        self.clear()

    def clear(self) -> None:
        self.touched = False
        self.came_down = [False, False]  # per foot: touched the ball while coming down

    def floor_force(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """The normal force of the floor (and anything fixed to the world) on each foot now [N],
        ``cpg.LEGS`` order: what the soles' touch sensors read without a ball in the world
        (tests/test_ball.py)."""
        out = np.zeros(2)
        world, leg_of = self._world, self._leg_of_geom  # lists: this runs every tick
        for i, (a, b) in enumerate(data.contact.geom[: data.ncon].tolist()):
            leg = leg_of[b] if world[a] else leg_of[a] if world[b] else -1
            if leg >= 0:
                mujoco.mj_contactForce(self.model, data, i, self._force)
                out[leg] += self._force[0]
        return out

    def update(self, data: mujoco.MjData) -> None:
        (lx, ly, lz), (rx, ry, rz) = data.site_xpos[self.soles].tolist()
        down = (lz < self.sole_z[0], rz < self.sole_z[1])
        self.sole_z = (lz, rz)
        # nothing of a walking robot reaches farther from its soles than it stands tall: beyond
        # that, no contact of the ball with it needs looking for (most physics steps of a walk)
        bx, by = data.xpos[self.body, :2].tolist()
        near = min((lx - bx) ** 2 + (ly - by) ** 2, (rx - bx) ** 2 + (ry - by) ** 2)
        if near > self.reach_sq:
            return
        for a, b in data.contact.geom[: data.ncon].tolist():
            if self.geom not in (a, b):
                continue
            other = b if a == self.geom else a
            if self._world[other]:
                continue
            self.touched = True
            leg = self._leg_of_geom[other]
            if leg >= 0 and down[leg]:
                self.came_down[leg] = True


def _reach(model: mujoco.MjModel, data: mujoco.MjData, trunk: int) -> float:
    robot = np.flatnonzero(model.body_rootid[model.geom_bodyid] == model.body_rootid[trunk])
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3)
    local = model.geom_aabb[robot, None, :3] + corners[None] * model.geom_aabb[robot, None, 3:]
    world = data.geom_xpos[robot, None] + np.einsum(
        "gij,gcj->gci", data.geom_xmat[robot].reshape(-1, 3, 3), local
    )
    return float(np.hypot(*(world[..., :2] - data.xpos[trunk, :2]).reshape(-1, 2).T).max())


class ObstacleContacts:
    """Whether any part of the robot touched an obstacle since ``touched`` was cleared."""

    def __init__(self, model: mujoco.MjModel, trunk: int, height: float) -> None:
        bodies = [b for b in range(model.nbody) if model.body(b).name.startswith(OBSTACLE_PREFIX)]
        self.mocap = [int(model.body_mocapid[b]) for b in bodies]
        geoms = set(np.flatnonzero(np.isin(model.geom_bodyid, bodies)).tolist())
        robot = (model.body_rootid[model.geom_bodyid] == model.body_rootid[trunk]).tolist()
        #: per geom, whether it is an obstacle's (1), the robot's (2) or neither (0)
        self._kind = [1 if g in geoms else 2 if robot[g] else 0 for g in range(model.ngeom)]
        self.trunk = trunk
        #: nothing of the robot reaches farther from its trunk than it stands tall [m^2]
        self.reach_sq = (height + OBSTACLE_RADIUS) ** 2
        self.touched = False

    def update(self, data: mujoco.MjData) -> None:
        tx, ty = data.xpos[self.trunk, :2].tolist()
        near = min(
            (x - tx) ** 2 + (y - ty) ** 2 for x, y in data.mocap_pos[self.mocap, :2].tolist()
        )
        if near > self.reach_sq:
            return
        kind = self._kind
        for a, b in data.contact.geom[: data.ncon].tolist():
            if kind[a] * kind[b] == 2:  # an obstacle's geom and the robot's
                self.touched = True


__all__ = ["LEGS", "BallContacts", "Landing", "ObstacleContacts", "Walker"]
