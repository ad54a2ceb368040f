"""The physical system: an individual walking the CPG gait in MuJoCo (DESIGN 4).

One gait tick is the same everywhere: ``gait_schedule`` turns target commands into rate-limited
commands, phases and joint targets, and ``Body.tick`` applies the servos' speed limit and steps the
physics. ``simulate_session`` (a whole recorded session, its joint targets computed ahead for every
tick) and ``walker.Walker`` (closed loop, one tick at a time) both step through them, so a planned
walk and a recorded session are the same physics by construction. The session's loop over time is
the one Python loop of stepcast; it fills preallocated buffers by index and returns plain arrays
(``SessionRecord``), never MuJoCo objects.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from stepcast.errors import InvalidConfigError, PhysicsError
from stepcast.gait.control import (
    GaitConfig,
    command_envelope,
    joint_targets_one,
    leg_poses,
    limit_rate,
    validate_command,
)
from stepcast.gait.cpg import LEGS, support_leg
from stepcast.gait.feedback import TERMS, AttitudeFeedback
from stepcast.geometry import quat_yaw, wrap_angle
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import BodyPlan, joint_angles, solved_legs
from stepcast.sim.ball import Ball
from stepcast.sim.imported import hold_posture
from stepcast.sim.imu import Imu
from stepcast.sim.mjcf import DataGather, ModelIndex, load_model, matrix_quaternions
from stepcast.sim.names import LAST_WARNING

GRAVITY = 9.81  # [m/s^2]
#: MuJoCo's warnings that mean the simulation has gone wrong (it resets the state on them).
UNSTABLE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


@dataclass(frozen=True)
class SimulationConfig:
    """Simulation clock, fall detection and reset behaviour."""

    physics_dt: float = 0.002  # MuJoCo time step [s]
    gait_dt: float = 0.01  # gait loop period: 100 Hz [s]
    fall_height: float = 0.6  # fall when the pelvis is below this share of its standing height [1]
    fall_tilt: float = math.radians(45)  # fall when the trunk tilts more than this [rad]
    stumble_tilt: float = math.radians(15)  # a stumble: tilt beyond this, recovered [rad]
    settle_time: float = 1.0  # standing still (g = 0) at the start and after each reset [s]
    start_time: float = 0.3  # after settling, the gait's rhythm ramps in over this time [s]
    contact_threshold: float = 0.05  # a foot is in contact above this share of body weight [1]
    capture_rate: float = 100.0  # motion-capture sampling of the marker sites [Hz]
    # the IMU of a gait with trunk-attitude feedback (``imu.Imu``); unused by an open-loop gait
    imu_latency: float = 0.02  # bus and attitude filter [s], a whole number of gait ticks
    imu_noise: float = math.radians(0.3)  # attitude noise, standard deviation [rad]
    imu_rate_noise: float = math.radians(1.0)  # gyro noise, standard deviation [rad/s]
    imu_bias: float = math.radians(0.5)  # attitude bias, drawn per start, standard deviation [rad]

    def __post_init__(self) -> None:
        if not (0 < self.physics_dt <= 0.01):
            raise InvalidConfigError(f"physics_dt={self.physics_dt} s; valid: 0 to 0.01 s")
        ratio = self.gait_dt / self.physics_dt
        if not (self.gait_dt > 0 and abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1):
            raise InvalidConfigError(
                f"gait_dt={self.gait_dt} s must be a whole multiple of physics_dt={self.physics_dt} s"
            )
        for name in ("fall_height", "contact_threshold"):
            if not 0 < getattr(self, name) < 1:
                raise InvalidConfigError(f"{name}={getattr(self, name)}; valid: between 0 and 1")
        if not 0 < self.stumble_tilt < self.fall_tilt < math.pi / 2:
            raise InvalidConfigError("need 0 < stumble_tilt < fall_tilt < pi/2 [rad]")
        frames_per_tick = self.capture_rate * self.gait_dt
        if not 50.0 <= self.capture_rate <= 500.0 or not (
            (_is_whole(frames_per_tick) and _is_whole(self.substeps / frames_per_tick))
            or _is_whole(1.0 / frames_per_tick)
        ):
            raise InvalidConfigError(
                f"capture_rate={self.capture_rate:g} Hz: valid are 50-500 Hz whose frame period is a "
                f"whole number of physics steps ({self.physics_dt:g} s) and that divides or is "
                f"divided by the gait period ({self.gait_dt:g} s); for 200 Hz use physics_dt=0.001"
            )
        if self.settle_time < 0 or self.start_time < 0:
            raise InvalidConfigError("settle_time and start_time must not be negative [s]")
        ticks = self.imu_latency / self.gait_dt
        if not (0 <= self.imu_latency <= 0.2 and abs(ticks - round(ticks)) < 1e-9):
            raise InvalidConfigError(
                f"imu_latency={self.imu_latency:g} s; valid: 0 to 0.2 s in whole gait ticks "
                f"({self.gait_dt:g} s)"
            )
        for name in ("imu_noise", "imu_rate_noise", "imu_bias"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= 0.5):
                raise InvalidConfigError(f"{name}={value!r}; valid: 0 to 0.5 [rad, rad/s]")

    @property
    def warmup_ticks(self) -> int:
        """Ticks of settling and gait start after each (re)start; their data are not valid."""
        return round((self.settle_time + self.start_time) / self.gait_dt)

    @property
    def imu_latency_ticks(self) -> int:
        return round(self.imu_latency / self.gait_dt)

    @property
    def substeps(self) -> int:
        return round(self.gait_dt / self.physics_dt)

    @property
    def capture_schedule(self) -> tuple[int, int]:
        """``(chunks per gait tick, gait ticks per capture frame)``; one of the two is 1."""
        frames_per_tick = self.capture_rate * self.gait_dt
        if frames_per_tick >= 1 - 1e-9:
            return round(frames_per_tick), 1
        return 1, round(1.0 / frames_per_tick)


def _is_whole(x: float) -> bool:
    return abs(x - round(x)) < 1e-9 and round(x) >= 1


@dataclass
class SessionRecord:
    """Everything one walking session produced, sampled at the gait rate (n ticks).

    All poses are in the world frame; positions in [m], quaternions (w, x, y, z), angles in [rad].
    """

    time: NDArray[np.float64]  # (n,) [s], time at the end of each tick
    command_target: NDArray[np.float64]  # (n, 3) the command asked for
    command: NDArray[np.float64]  # (n, 3) the rate-limited command the gait used
    phase: NDArray[np.float64]  # (n,) gait phase [rad]
    support: NDArray[np.int64]  # (n,) support leg of the gait (cpg.LEFT or cpg.RIGHT)
    joints_commanded: NDArray[np.float64]  # (n, 12) servo set-points after the speed limit [rad]
    joints_measured: NDArray[np.float64]  # (n, 12) servo encoders [rad]
    trunk_position: NDArray[np.float64]  # (n, 3)
    trunk_quaternion: NDArray[np.float64]  # (n, 4)
    sole_position: NDArray[np.float64]  # (n, 2, 3) sole centres, cpg.LEGS order
    sole_matrix: NDArray[np.float64]  # (n, 2, 9) orientations, row-major rotation matrices
    contact_force: NDArray[np.float64]  # (n, 2) normal force on each sole [N]
    markers: NDArray[np.float64]  # (n_frames, n_markers, 3) true marker site positions [m]
    marker_time: NDArray[np.float64]  # (n_frames,) [s], frame j at (j + 1) / capture_rate
    fallen: NDArray[np.bool_]  # (n,) True on the tick a fall was detected (then reset)
    valid: NDArray[np.bool_]  # (n,) False from a fall until the settle after the reset ends
    #: (n,) True where a leg's scheduled pose was out of its chain's reach (inverse kinematics,
    #: ``robot.kinematics.joint_angles``): its joints reach the nearest pose
    unreachable: NDArray[np.bool_]
    #: (n, len(gait.feedback.TERMS)) the IMU's readings and the feedback's corrections of each
    #: tick, for a gait with trunk-attitude feedback; (n, 0) for an open-loop gait
    feedback: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 0)))
    falls: list[float] = field(default_factory=list)  # fall times [s]
    stumbles: list[float] = field(default_factory=list)  # recovered stumbles: start times [s]
    body_weight: float = 0.0  # [N]

    @property
    def n_ticks(self) -> int:
        return len(self.time)

    @property
    def sole_quaternion(self) -> NDArray[np.float64]:
        """(n, 2, 4) the soles' orientations as quaternions (w, x, y, z), as MuJoCo converts."""
        return matrix_quaternions(self.sole_matrix)


def gait_schedule(
    command_target: NDArray[np.float64],
    gait: GaitConfig,
    sim: SimulationConfig,
    g_start: NDArray[np.float64] | tuple[float, float, float] = (0.0, 0.0, 0.0),
    walked: int = 0,
    settle: int = 0,
    dims: BodyPlan = NOMINAL,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """The gait side of ``n`` consecutive ticks: rate-limited commands, phases, joint targets
    (on the body plan ``dims``).

    A feedback gait's command envelope (``GaitConfig.feedback_command_l1_limit``) scales the
    wanted commands down first; the rate limit then smooths them.

    The CPG halts (phase held at 0, activity 0: the halt pose, command 0) for the first ``settle``
    ticks, then walks: its phase advances by pi f dt per tick from the right swing on, while its
    activity ramps from 0 to 1 over ``sim.start_time``.

    Args:
        command_target: shape (n, 3), the wanted command of each tick, in [-1, 1].
        g_start: the rate-limited command before the first tick, shape (3,).
        walked: ticks the gait has walked before the first tick (not counting settling).
        settle: how many of the n ticks stand before the walk starts.

    Returns:
        ``(command (n, 3), phase (n,) [rad], joint targets (n, 12) [rad], unreachable (n,))``:
        ``unreachable`` where a leg's pose is out of the reach of ``dims``'s chain
        (``robot.kinematics.joint_angles``).
    """
    n = len(command_target)
    wanted = np.array(command_target, dtype=np.float64)
    wanted[:settle] = 0.0
    wanted = command_envelope(wanted, gait.feedback_command_l1_limit)
    command = limit_rate(wanted, sim.gait_dt, gait.command_rate_limit, g_start)
    ticks = np.maximum(walked + np.arange(1, n + 1) - settle, 0)
    phase = wrap_angle(math.pi * gait.step_frequency * sim.gait_dt * ticks)
    activity = gait_activity(n, sim, walked, settle)
    joints, unreachable = joint_angles(
        leg_poses(command, phase, gait, activity), gait.thigh_shank_ratio, dims
    )
    return command, phase, joints.reshape(n, 12), unreachable.any(axis=-1)


def gait_activity(
    n: int, sim: SimulationConfig, walked: int = 0, settle: int = 0
) -> NDArray[np.float64]:
    """The activity (n,) of ``gait_schedule``'s ticks (same ``walked`` and ``settle``)."""
    ticks = np.maximum(walked + np.arange(1, n + 1) - settle, 0)
    if sim.start_time > 0:
        return np.clip(ticks * sim.gait_dt / sim.start_time, 0.0, 1.0)
    return (ticks > 0).astype(float)


def standing_pose(individual: Individual, model: mujoco.MjModel, index: ModelIndex) -> NDArray:
    """qpos of the individual in the halt pose, feet on the floor, at the origin."""
    data = mujoco.MjData(model)
    hold_posture(model, data.qpos)  # an imported robot's arms, head, waist: its keyframe's pose
    halt = joint_angles(
        leg_poses(np.zeros(3), 0.0, individual.gait, 0.0),
        individual.gait.thigh_shank_ratio,
        individual.dimensions,
    )[0].reshape(12)
    data.qpos[index.servo_qpos] = halt
    mujoco.mj_kinematics(model, data)
    sole_z = data.site_xpos[index.sole_sites, 2].min()
    data.qpos[2] -= sole_z - 0.0005  # soles half a millimetre above the floor
    return data.qpos.copy()


class Body:
    """An individual in MuJoCo, standing at the origin: the servos and physics of one gait tick.

    ``tick`` applies the servos' speed limit to the joint targets, sets them as the position
    actuators' set-points and steps the physics for one gait period (in capture chunks).
    """

    def __init__(
        self,
        individual: Individual,
        sim: SimulationConfig,
        imu_rng: np.random.Generator | None = None,
        ball: Ball | None = None,
        obstacles: int = 0,
    ) -> None:
        self.sim = sim
        self.model = load_model(individual, sim.physics_dt, ball, obstacles)
        self.index = ModelIndex.of(self.model)
        self.data = mujoco.MjData(self.model)
        self.qpos_standing = standing_pose(individual, self.model, self.index)
        self.data.qpos[:] = self.qpos_standing
        mujoco.mj_forward(self.model, self.data)
        self.weight = float(self.model.body_subtreemass[self.index.trunk_body]) * GRAVITY  # [N]
        self.setpoint = self.qpos_standing[self.index.servo_qpos].copy()  # servo set-points [rad]
        self.max_move = individual.dimensions.servo_speed * sim.gait_dt  # per tick [rad]
        self.chunks = sim.capture_schedule[0]
        self.chunk = sim.substeps // self.chunks
        self.fall_z = sim.fall_height * float(self.qpos_standing[2])
        self.cos_fall = math.cos(sim.fall_tilt)
        #: the gait's trunk-attitude feedback and its IMU, when the gait has feedback gains
        self.feedback: AttitudeFeedback | None = None
        self.imu: Imu | None = None
        self.gait = individual.gait
        self.dims = individual.dimensions
        self.solved = solved_legs(self.dims)  # the legs whose joints need inverse kinematics
        self.phase = 0.0  # the phase of the last tick [rad]
        self.phase_offset = 0.0  # what timing feedback has added to the schedule's phase [rad]
        self.phase_per_tick = math.pi * individual.gait.step_frequency * sim.gait_dt
        #: called with the data after every physics step, where set (``walker.BallContacts``)
        self.watch: Callable[[mujoco.MjData], None] | None = None
        if individual.gait.feedback:
            self.feedback = AttitudeFeedback(individual.gait.feedback_gains, sim.gait_dt)
            self.imu = Imu(
                sim.imu_latency_ticks,
                sim.imu_noise,
                sim.imu_rate_noise,
                sim.imu_bias,
                imu_rng if imu_rng is not None else np.random.default_rng(0),
            )
        self._bind()

    _VIEWS = ("_move", "_ctrl", "trunk_xpos", "trunk_xmat", "_omega", "_targets")

    def _bind(self) -> None:
        """The per-tick work's views into the data and scratch, bound once (MuJoCo never moves
        its arrays; a copy of the body binds its own, ``__setstate__``)."""
        self._move = np.empty(12)
        self._targets = np.empty(12)
        actuators = self.index.actuators
        contiguous = np.array_equal(actuators, np.arange(actuators[0], actuators[0] + 12))
        self._ctrl = self.data.ctrl[actuators[0] : actuators[0] + 12] if contiguous else None
        self.trunk_xpos = self.data.xpos[self.index.trunk_body]  # (3,) view
        self.trunk_xmat = self.data.xmat[self.index.trunk_body]  # (9,) view
        self._omega = self.data.qvel[3:6]  # the free joint's angular velocity, trunk frame

    def __getstate__(self) -> dict[str, object]:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._bind()

    def tick(
        self,
        targets: NDArray[np.float64],
        frames: NDArray[np.float64] | None = None,
        phase: float = 0.0,
        command: Sequence[float] | None = None,
        activity: float = 0.0,
    ) -> None:
        """One gait tick toward joint ``targets`` (12,) [rad], scheduled for gait ``phase`` [rad],
        ``command`` (3,) and ``activity`` (``gait_schedule``); ``frames`` (chunks, n_markers, 3),
        if given, receives the marker sites after each capture chunk [m].

        With feedback the targets are corrected from the IMU; with timing feedback the gait runs
        at the phase ``phase`` plus what the feedback has added (``self.phase`` afterwards: the
        phase this tick used), and its targets are those of that phase.
        """
        model, data, move = self.model, self.data, self._move
        self.phase = phase
        feedback = self.feedback
        if feedback is not None:  # the gait's correction from what the IMU reads now
            reading = self.imu.read(self.trunk_xmat, self._omega)  # type: ignore[union-attr]
            if feedback.timing and activity > 0.0 and command is not None:
                self.phase_offset += self.phase_per_tick * feedback.speedup
                self.phase = wrap_angle(phase + self.phase_offset)
                targets = self._targets_at(command, activity)
            feedback.update(*reading, self.phase)
            self._targets[:] = feedback.correct(targets)  # one conversion to an array
            targets = self._targets
        # setpoint += clip(targets - setpoint, -max_move, max_move), without np.clip's overhead
        np.subtract(targets, self.setpoint, out=move)
        np.maximum(move, -self.max_move, out=move)
        np.minimum(move, self.max_move, out=move)
        self.setpoint += move
        if self._ctrl is not None:
            self._ctrl[:] = self.setpoint
        else:
            data.ctrl[self.index.actuators] = self.setpoint
        watch = self.watch
        for c in range(self.chunks):
            if watch is None:
                mujoco.mj_step(model, data, nstep=self.chunk)
            else:  # a touch can last less than a tick (a toe meeting a ball)
                for _ in range(self.chunk):
                    mujoco.mj_step(model, data)
                    watch(data)
            if frames is not None:
                frames[c] = data.site_xpos[self.index.marker_sites]

    def _targets_at(self, command: Sequence[float], activity: float) -> NDArray[np.float64]:
        """The joint targets of ``self.phase`` (timing feedback has moved it)."""
        if not self.solved:
            return joint_targets_one(command, self.phase, self.gait, activity)  # type: ignore[return-value]
        poses = leg_poses(np.asarray(command), self.phase, self.gait, activity)
        return joint_angles(poses, self.gait.thigh_shank_ratio, self.dims, self.solved)[0].reshape(
            12
        )

    def check_stable(self) -> None:
        """Raise ``PhysicsError`` if MuJoCo has warned that the simulation went unstable."""
        for kind in UNSTABLE:
            if self.data.warning[kind].number:
                what = LAST_WARNING[0] if LAST_WARNING else mujoco.mjtWarning(kind).name
                raise PhysicsError(
                    f"MuJoCo found the simulation unstable by t = {self.data.time:.2f} s ({what}); "
                    "the robot's servo gains, masses or inertias, or the physics step, do not "
                    "simulate: lower servo_gain or physics_dt (docs/robot-file.md)"
                )

    @property
    def cos_tilt(self) -> float:
        """Cosine of the trunk's tilt: its z axis dotted with the world's."""
        return float(self.trunk_xmat[8])

    def fallen(self) -> bool:
        """The fall test: pelvis too low or trunk tilted too far."""
        return bool(self.trunk_xpos[2] < self.fall_z or self.trunk_xmat[8] < self.cos_fall)

    def contact_force(self) -> NDArray[np.float64]:
        """Normal force on each sole [N], ``cpg.LEGS`` order."""
        return self.data.sensordata[self.index.touch_adr]

    def reset(self) -> None:
        """Stand the robot up where it fell, facing the way it faced, at rest."""
        data, model = self.data, self.model
        x, y = data.qpos[0], data.qpos[1]
        yaw = float(quat_yaw(data.qpos[3:7]))
        heading = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        mujoco.mj_resetData(model, data)
        data.qpos[:] = self.qpos_standing
        data.qpos[0], data.qpos[1] = x, y
        data.qpos[3:7] = heading
        mujoco.mj_forward(model, data)
        self.setpoint[:] = self.qpos_standing[self.index.servo_qpos]
        self.phase_offset = 0.0
        if self.feedback is not None and self.imu is not None:
            self.feedback.reset()
            self.imu.reset()


#: The row a session records each tick (``tick_gather``): columns of each quantity.
_JOINTS = slice(0, 12)  # measured servo angles
_TRUNK_POSITION = slice(12, 15)
TRUNK_Z = 14
_TRUNK_QUATERNION = slice(15, 19)
TILT = 19  # the trunk z axis's world z component: cosine of its tilt
_SOLE_POSITION = slice(20, 26)
_SOLE_MATRIX = slice(26, 44)
_TOUCH = slice(44, 46)
_MARKERS = slice(46, None)  # the marker sites, when the capture takes a frame every tick


def tick_gather(data: mujoco.MjData, index: ModelIndex, markers: bool) -> DataGather:
    """The gather of one tick's record (the columns above), marker sites included if asked."""
    trunk, soles = index.trunk_body, index.sole_sites
    fields = [
        ("qpos", index.servo_qpos),
        ("xpos", 3 * trunk + np.arange(3)),
        ("xquat", 4 * trunk + np.arange(4)),
        ("xmat", np.array([9 * trunk + 8])),
        ("site_xpos", (3 * soles[:, None] + np.arange(3)).ravel()),
        ("site_xmat", (9 * soles[:, None] + np.arange(9)).ravel()),
        ("sensordata", index.touch_adr),
    ]
    if markers:
        fields.append(("site_xpos", (3 * index.marker_sites[:, None] + np.arange(3)).ravel()))
    return DataGather(data, fields)


def _new_record(
    command_target: NDArray[np.float64], sim: SimulationConfig, body: Body, start: int = 0
) -> SessionRecord:
    """Empty buffers for ticks ``start`` to ``start + len(command_target)`` of a session."""
    n = len(command_target)
    chunks, ticks_per_frame = sim.capture_schedule
    first_frame = start * chunks // ticks_per_frame
    n_frames = (start + n) * chunks // ticks_per_frame - first_frame
    return SessionRecord(
        time=sim.gait_dt * np.arange(start + 1, start + n + 1),
        command_target=command_target.copy(),
        command=np.empty((n, 3)),
        phase=np.empty(n),
        support=np.empty(n, dtype=np.int64),
        joints_commanded=np.empty((n, 12)),
        joints_measured=np.empty((n, 12)),
        trunk_position=np.empty((n, 3)),
        trunk_quaternion=np.empty((n, 4)),
        sole_position=np.empty((n, 2, 3)),
        sole_matrix=np.empty((n, 2, 9)),
        contact_force=np.empty((n, 2)),
        markers=np.empty((n_frames, len(body.index.marker_sites), 3)),
        marker_time=np.arange(first_frame + 1, first_frame + n_frames + 1) / sim.capture_rate,
        fallen=np.zeros(n, dtype=bool),
        valid=np.ones(n, dtype=bool),
        unreachable=np.zeros(n, dtype=bool),
        feedback=np.zeros((n, len(TERMS) if body.feedback is not None else 0)),
        body_weight=body.weight,
    )


#: Simulated seconds per piece of a streamed session: its buffers, and a Parquet row group.
CHUNK_SECONDS = 60.0


def _plan(
    rec: SessionRecord,
    targets: NDArray[np.float64],
    activity: NDArray[np.float64] | None,
    command_target: NDArray[np.float64],
    a: int,
    b: int,
    k: int,
    since_start: int,
    g_start: NDArray[np.float64],
    body: Body,
    sim: SimulationConfig,
) -> int:
    """The open-loop gait from tick ``k`` on, for ``PLAN_TICKS`` ticks at most or to the end of
    the piece of ticks [a, b), for a gait that (re)started ``since_start`` ticks before ``k``:
    settling first, then walking. Returns the tick it planned up to.

    A fall plans again from the next tick; so that a fall costs no more than a window's plan (an
    imported robot's joints are solved by inverse kinematics), the plan goes no further than a
    window. Planned in windows or at once, the numbers are the same (the rate limit runs tick by
    tick from ``g_start``)."""
    settle = round(sim.settle_time / sim.gait_dt)
    walked, standing = max(since_start - settle, 0), max(settle - since_start, 0)
    end = min(b, k + PLAN_TICKS)
    (
        rec.command[k - a : end - a],
        rec.phase[k - a : end - a],
        targets[k - a : end - a],
        rec.unreachable[k - a : end - a],
    ) = (  # fmt: skip
        gait_schedule(
            command_target[k:end],
            body.gait,
            sim,
            g_start=g_start,
            walked=walked,
            settle=standing,
            dims=body.dims,
        )
    )
    if activity is not None:  # the gait's activity, for timing feedback
        activity[k - a : end - a] = gait_activity(end - k, sim, walked, standing)
    return end


#: The most ticks ``_plan`` plans at once (5 s at 100 Hz).
PLAN_TICKS = 500


def session_chunks(
    individual: Individual,
    command_target: NDArray[np.float64],
    sim: SimulationConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[mujoco.MjModel, mujoco.MjData], None] | None = None,
    frame_every: int = 1,
    chunk_seconds: float = CHUNK_SECONDS,
    imu_rng: np.random.Generator | None = None,
) -> Iterator[SessionRecord]:
    """Walk ``individual`` through a command sequence, one command per gait tick, yielding the
    record in pieces of ``chunk_seconds`` as it is simulated, so that memory does not grow with
    the session.

    Each piece is a ``SessionRecord`` of its ticks (times, and marker frames, continue from the
    previous piece); its ``falls`` and ``stumbles`` are the session's lists so far (a stumble
    may still turn into a fall in the next piece: read them from the last piece).

    Args:
        individual: the robot, with its imperfections and gait configuration.
        command_target: shape (n_ticks, 3), the desired command at each tick, in [-1, 1]; the gait
            rate-limits it. The session starts (and restarts after each fall) with
            ``sim.settle_time`` of standing.
        sim: clock and fall detection; defaults to ``SimulationConfig()``.
        progress: called as ``progress(done_ticks, n_ticks)`` about once per simulated second.
        on_frame: called with the model and data every ``frame_every`` ticks, for rendering only;
            it must not change the data.
        imu_rng: the generator of the IMU's bias and noise, for a gait with feedback.

    Long on purpose: it is the one Python loop over simulated time (STYLE), with its buffers
    preallocated and filled by index; split, they would be handed between functions every tick.
    """
    sim = sim or SimulationConfig()
    command_target = validate_command(command_target).reshape(-1, 3)
    n = len(command_target)
    body = Body(individual, sim, imu_rng)
    model, data, index = body.model, body.data, body.index
    feedback = body.feedback
    retimed = feedback is not None and feedback.timing != 0.0  # the gait walks its own phase
    chunks, ticks_per_frame = sim.capture_schedule
    per_chunk = ticks_per_frame * max(1, round(chunk_seconds / sim.gait_dt / ticks_per_frame))
    every_tick = (chunks, ticks_per_frame) == (1, 1)  # a capture frame per tick: in the row
    gather = tick_gather(data, index, every_tick)
    fall_z, cos_fall = body.fall_z, body.cos_fall
    cos_stumble, cos_recovered = math.cos(sim.stumble_tilt), math.cos(0.5 * sim.stumble_tilt)
    report_every = max(1, round(1.0 / sim.gait_dt))
    falls: list[float] = []
    stumbles: list[float] = []
    stumbling = False
    restart = 0  # tick at which the gait last (re)started, settling first
    g_last = np.zeros(3)  # the rate-limited command before the piece's first tick
    invalid_until = sim.warmup_ticks  # ticks before this one are settling or recovering

    for a in range(0, n, per_chunk):
        b = min(n, a + per_chunk)
        rec = _new_record(command_target[a:b], sim, body, a)
        rec.falls, rec.stumbles = falls, stumbles
        targets = np.empty((b - a, 12))

        activity = np.empty(b - a) if retimed else None
        planned = _plan(
            rec, targets, activity, command_target, a, b, a, a - restart, g_last, body, sim
        )
        rec.valid[: max(0, invalid_until - a)] = False
        markers = rec.markers
        frame = 0
        rows = np.empty((b - a, gather.size))  # what each tick records, in ``gather``'s order
        commanded = rec.joints_commanded
        terms = rec.feedback
        # the feedback reads the phase, timing feedback also the command and activity, as floats
        phases = rec.phase.tolist() if feedback is not None else []
        commands, acts = (
            (rec.command.tolist(), activity.tolist()) if activity is not None else ([], [])
        )
        for k in range(a, b):
            j = k - a
            if k == planned:  # the next window of the gait, from where the last one ended
                planned = _plan(
                    rec, targets, activity, command_target, a, b, k, k - restart,
                    rec.command[j - 1].copy(), body, sim,
                )  # fmt: skip
                phases = rec.phase.tolist() if feedback is not None else []
                if activity is not None:
                    commands, acts = rec.command.tolist(), activity.tolist()
            captured = not every_tick and (k + 1) % ticks_per_frame == 0
            frames = markers[frame : frame + chunks] if captured else None
            if retimed:
                body.tick(targets[j], frames, phases[j], commands[j], acts[j])
                rec.phase[j] = body.phase
            elif feedback is not None:
                body.tick(targets[j], frames, phases[j])
            else:
                body.tick(targets[j], frames)
            frame += chunks if captured else 0

            commanded[j] = body.setpoint
            if feedback is not None:
                terms[j] = feedback.terms
            row = rows[j]
            gather(row)
            cos_tilt = row[TILT]
            if row[TRUNK_Z] < fall_z or cos_tilt < cos_fall:  # Body.fallen, from the row
                falls.append(float(rec.time[j]))
                rec.fallen[j] = True
                if stumbling:  # the tilt that led to the fall is not a stumble: not recovered
                    stumbles.pop()
                stumbling = False
                invalid_until = k + 1 + sim.warmup_ticks
                rec.valid[j : invalid_until - a] = False
                body.reset()
                restart = k + 1
                if k + 1 < b:
                    planned = _plan(
                        rec,
                        targets,
                        activity,
                        command_target,
                        a,
                        b,
                        k + 1,
                        0,
                        np.zeros(3),
                        body,
                        sim,
                    )
                    phases = rec.phase.tolist() if feedback is not None else []
                    if activity is not None:
                        commands, acts = rec.command.tolist(), activity.tolist()
            elif cos_tilt < cos_stumble:
                if not stumbling:
                    stumbles.append(float(rec.time[j]))
                    stumbling = True
            elif stumbling and cos_tilt > cos_recovered:
                stumbling = False
            if on_frame is not None and k % frame_every == 0:
                on_frame(model, data)
            if progress is not None and (k + 1) % report_every == 0:
                progress(k + 1, n)
        n_rows = len(rows)
        rec.joints_measured[:] = rows[:, _JOINTS]
        rec.trunk_position[:] = rows[:, _TRUNK_POSITION]
        rec.trunk_quaternion[:] = rows[:, _TRUNK_QUATERNION]
        rec.sole_position[:] = rows[:, _SOLE_POSITION].reshape(n_rows, 2, 3)
        rec.sole_matrix[:] = rows[:, _SOLE_MATRIX].reshape(n_rows, 2, 9)
        rec.contact_force[:] = rows[:, _TOUCH]
        if every_tick:
            markers[:] = rows[:, _MARKERS].reshape(n_rows, -1, 3)
        del rows
        body.check_stable()
        g_last = np.zeros(3) if restart == b else rec.command[-1].copy()
        rec.support[:] = support_leg(rec.phase)
        yield rec
        del rec, targets  # before the next piece is allocated: one piece in memory at a time
    if progress is not None:
        progress(n, n)


def concatenate_records(pieces: Iterable[SessionRecord]) -> SessionRecord:
    """One record from the consecutive pieces ``session_chunks`` yields."""
    pieces = list(pieces)
    arrays = {
        f.name: np.concatenate([getattr(p, f.name) for p in pieces])
        for f in dataclasses.fields(SessionRecord)
        if f.name not in ("falls", "stumbles", "body_weight")
    }
    last = pieces[-1]
    return SessionRecord(
        **arrays, falls=list(last.falls), stumbles=list(last.stumbles), body_weight=last.body_weight
    )


def simulate_session(
    individual: Individual,
    command_target: NDArray[np.float64],
    sim: SimulationConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_frame: Callable[[mujoco.MjModel, mujoco.MjData], None] | None = None,
    frame_every: int = 1,
    imu_rng: np.random.Generator | None = None,
) -> SessionRecord:
    """The whole record of ``session_chunks`` (same arguments) at once, at the gait rate."""
    return concatenate_records(
        session_chunks(
            individual, command_target, sim, progress, on_frame, frame_every, imu_rng=imu_rng
        )
    )


__all__ = [
    "LEGS",
    "Body",
    "SessionRecord",
    "SimulationConfig",
    "concatenate_records",
    "gait_schedule",
    "session_chunks",
    "simulate_session",
    "standing_pose",
]
