"""Omnidirectional gait control and the gait chain g, phi -> leg poses -> joints (DESIGN 3.3-3.4).

The gait command ``g`` has shape (..., 3) with components ``COMMAND_FIELDS`` (sagittal, lateral,
turn), each in [-1, 1]. The paper names them g_y, g_x and g_z; ``docs/conventions.md`` maps names to
the paper's symbols.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import InvalidCommandError, InvalidConfigError
from stepcast.gait.cpg import LEFT, OUTWARD_SIGN, RIGHT, leg_phases, shortening_wave, swing_wave
from stepcast.gait.leg_interface import (
    EXTENSION,
    FOOT_PITCH,
    FOOT_ROLL,
    PITCH,
    ROLL,
    YAW,
    leg_to_joints,
    segment_angles,
)

COMMAND_FIELDS: tuple[str, ...] = ("sagittal", "lateral", "turn")
SAGITTAL, LATERAL, TURN = range(3)
#: The gains of the trunk-attitude feedback; any of them not 0 closes the loop.
FEEDBACK_GAINS: tuple[str, ...] = (
    "feedback_timing",
    "feedback_step_roll",
    "feedback_step_pitch",
    "feedback_hip_roll",
    "feedback_ankle_roll",
    "feedback_hip_pitch",
    "feedback_ankle_pitch",
)
#: Every field of the feedback (``gait.feedback``), and the command envelope the feedback gait
#: walks with (``feedback_command_l1_limit``).
FEEDBACK_FIELDS: tuple[str, ...] = (
    *FEEDBACK_GAINS,
    "feedback_roll_rate_time",
    "feedback_pitch_rate_time",
    "feedback_deadband",
    "feedback_reference_time",
    "feedback_phase_bins",
    "feedback_inward_share",
    "feedback_command_l1_limit",
)
#: ``feedback_command_l1_limit`` at this value or above: no envelope (|g|_1 <= 3 always).
NO_COMMAND_ENVELOPE = 3.0
#: The feedback stepcast ships (``GaitConfig.with_feedback``), tuned by measurement on the tuning
#: seeds 101-108 (``tools/feedback_tuning.py``, ``docs/gait.md``); the inward share and the
#: command envelope were chosen later on seeds 101-112 (5-minute sessions, both robots).
TUNED_FEEDBACK: dict[str, float] = {
    "feedback_step_roll": -0.3019,
    "feedback_step_pitch": -0.0204,
    "feedback_hip_roll": -0.1114,
    "feedback_hip_pitch": 0.0335,
    "feedback_ankle_roll": 0.0017,
    "feedback_ankle_pitch": 0.2574,
    "feedback_roll_rate_time": 0.0965,
    "feedback_pitch_rate_time": 0.0715,
    "feedback_deadband": 0.0081,
    "feedback_reference_time": 2.0,
    "feedback_phase_bins": 8.0,
    "feedback_timing": 1.1513,
    "feedback_inward_share": 0.0,
    "feedback_command_l1_limit": 1.5,
}


@dataclass(frozen=True)
class GaitConfig:
    """Everything that shapes the CPG walk; one instance per robot (the paper's vector c and more).

    Angles in [rad], frequencies in [steps/s], extensions as the relative shortening eta in [1].
    The defaults were tuned in simulation for the KidSize robots of ``stepcast.robot.dimensions``: stability
    terms by a random search that minimised falls in random-command sessions (tuning seeds
    101-104, kept apart from the seeds that are reported), gains for the step sizes of
    ``docs/gait.md``.
    """

    #: f: steps per second; one step is pi of gait phase (paper eq. 2).
    step_frequency: float = 3.53
    #: c_sagittal: leg pitch amplitude at |g_sagittal| = 1 [rad] (paper eq. 6).
    sagittal_gain: float = 0.22
    #: c_lateral: leg roll amplitude and outward offset at |g_lateral| = 1 [rad] (paper eq. 5).
    lateral_gain: float = 0.1
    #: c_turn: leg yaw amplitude and outward offset at |g_turn| = 1 [rad] (paper eq. 7).
    turn_gain: float = 0.16
    #: Halt pose: leg shortening eta of both legs at rest (slightly bent knees).
    halt_extension: float = 0.05
    #: Halt pose: outward leg roll of each leg at rest, added to the hip spacing [rad].
    halt_leg_roll: float = 0.014
    #: Swing leg lift: extra shortening at Pw = +1 (paper's Pw > 0 half).
    lift_extension: float = 0.09
    #: Support leg push: lengthening at Pw = -1 (the smaller, negative half of Pw).
    push_extension: float = 0.032
    #: Lateral weight shift: roll of both legs, in phase with lifting, moving the trunk over the
    #: support foot [rad].
    weight_shift: float = 0.115
    #: Phase lead of the weight shift over the lift, so that the trunk is on its way over the
    #: support foot before the swing foot leaves the ground [rad of gait phase].
    weight_shift_lead: float = 0.254
    #: Forward trunk lean; legs and soles are pitched by -lean so that the soles stay level [rad].
    trunk_lean: float = 0.084
    #: Largest change of any command component per second [1/s] (1/s fell in a prototype).
    command_rate_limit: float = 0.5
    #: The leg interface's leg: thigh length over shank length (1: the paper's equal segments;
    #: the robot's own for an imported robot) [1].
    thigh_shank_ratio: float = 1.0
    # Trunk-attitude feedback (``gait.feedback``): all gains 0, the default, is the paper's open
    # loop. The leg and foot angles move by gain x (tilt error + rate time x tilt rate).
    #: swing leg: leg roll per rad of trunk roll error, the foot's placement [rad/rad]
    feedback_step_roll: float = 0.0
    #: swing leg: leg pitch per rad of trunk pitch error, the foot's placement [rad/rad]
    feedback_step_pitch: float = 0.0
    #: support leg: leg roll per rad of trunk roll error [rad/rad]
    feedback_hip_roll: float = 0.0
    #: sole roll per rad of trunk roll error [rad/rad]
    feedback_ankle_roll: float = 0.0
    #: weight of the roll rate against the roll error [s]
    feedback_roll_rate_time: float = 0.0
    #: support leg: leg pitch per rad of trunk pitch error [rad/rad]
    feedback_hip_pitch: float = 0.0
    #: sole pitch per rad of trunk pitch error [rad/rad]
    feedback_ankle_pitch: float = 0.0
    #: weight of the pitch rate against the pitch error [s]
    feedback_pitch_rate_time: float = 0.0
    #: tilt errors smaller than this are not corrected [rad]
    feedback_deadband: float = 0.0
    #: time constant of the reference attitude, a running average of the measured one [s]
    feedback_reference_time: float = 2.0
    #: step timing: relative change of the phase's speed per rad of roll toward the swing leg
    #: [1/rad]
    feedback_timing: float = 0.0
    #: the reference per this many bins of the gait cycle (1: one for the whole cycle) [1]
    feedback_phase_bins: float = 1.0
    #: the share of the swinging foot's placement kept when it would put the foot inward, toward
    #: the other leg (1: placed either way; 0: outward only, never across the other foot) [1]
    feedback_inward_share: float = 1.0
    #: the command envelope: a target command with a larger |g|_1 is scaled down to it before
    #: the rate limit (3 or more: none, the open loop's) [1]
    feedback_command_l1_limit: float = NO_COMMAND_ENVELOPE

    def __post_init__(self) -> None:
        limits = {
            "step_frequency": (0.2, 6.0),
            "sagittal_gain": (0.0, 0.6),
            "lateral_gain": (0.0, 0.4),
            "turn_gain": (0.0, 0.6),
            "halt_extension": (0.0, 0.5),
            "halt_leg_roll": (-0.2, 0.3),
            "lift_extension": (0.0, 0.4),
            "push_extension": (0.0, 0.2),
            "weight_shift": (0.0, 0.4),
            "weight_shift_lead": (-1.5, 1.5),
            "trunk_lean": (-0.3, 0.5),
            "command_rate_limit": (0.01, 100.0),
            "thigh_shank_ratio": (0.5, 2.0),
            "feedback_step_roll": (-3.0, 3.0),
            "feedback_step_pitch": (-3.0, 3.0),
            "feedback_hip_roll": (-3.0, 3.0),
            "feedback_ankle_roll": (-3.0, 3.0),
            "feedback_roll_rate_time": (0.0, 0.5),
            "feedback_hip_pitch": (-3.0, 3.0),
            "feedback_ankle_pitch": (-3.0, 3.0),
            "feedback_pitch_rate_time": (0.0, 0.5),
            "feedback_deadband": (0.0, 0.2),
            "feedback_reference_time": (0.1, 60.0),
            "feedback_phase_bins": (1.0, 64.0),
            "feedback_timing": (-20.0, 20.0),
            "feedback_inward_share": (0.0, 1.0),
            "feedback_command_l1_limit": (0.1, NO_COMMAND_ENVELOPE),
        }
        for name, (low, high) in limits.items():
            value = getattr(self, name)
            if not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
                and low <= value <= high
            ):
                raise InvalidConfigError(
                    f"gait config {name}={value!r} is out of range; valid: {low} to {high}"
                )
        if self.halt_extension + self.lift_extension >= 0.9:
            raise InvalidConfigError(
                "gait config halt_extension + lift_extension must stay below 0.9 (a straight "
                f"knee at 1.0); got {self.halt_extension + self.lift_extension:g}"
            )
        if self.push_extension > self.halt_extension:
            raise InvalidConfigError(
                f"gait config push_extension={self.push_extension:g} exceeds halt_extension="
                f"{self.halt_extension:g}: the support leg cannot extend past straight"
            )

    @property
    def gains(self) -> NDArray[np.float64]:
        """The configuration vector c = (c_sagittal, c_lateral, c_turn), in [rad]."""
        return np.array([self.sagittal_gain, self.lateral_gain, self.turn_gain])

    @property
    def feedback_gains(self) -> dict[str, float]:
        """The ``feedback_*`` fields (``gait.feedback.AttitudeFeedback``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name in FEEDBACK_FIELDS}

    @property
    def feedback(self) -> bool:
        """Whether the gait closes the loop on the trunk's attitude (any feedback gain not 0)."""
        return any(getattr(self, name) != 0.0 for name in FEEDBACK_GAINS)

    def with_feedback(self, gains: dict[str, float] | None = None) -> GaitConfig:
        """This gait with trunk-attitude feedback: ``gains`` (``feedback_*`` fields), by default
        the shipped ``TUNED_FEEDBACK``."""
        gains = TUNED_FEEDBACK if gains is None else gains
        unknown = sorted(set(gains) - set(FEEDBACK_FIELDS))
        if unknown:
            raise InvalidConfigError(
                f"unknown feedback field(s) {', '.join(unknown)}; valid: {', '.join(FEEDBACK_FIELDS)}"
            )
        return dataclasses.replace(self, **gains)

    def without_feedback(self) -> GaitConfig:
        """This gait open loop: every feedback field at its default (the gains 0)."""
        defaults = {f.name: f.default for f in fields(self) if f.name in FEEDBACK_FIELDS}
        return dataclasses.replace(self, **defaults)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> GaitConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidConfigError(
                f"unknown gait config field(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}"
            )
        return cls(**data)  # type: ignore[arg-type]


def validate_command(g: ArrayLike) -> NDArray[np.float64]:
    """Return ``g`` as a float array of shape (..., 3), or raise if any component leaves [-1, 1]."""
    arr = np.asarray(g, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise InvalidCommandError(
            f"gait command must have 3 components (sagittal, lateral, turn); got shape {arr.shape}"
        )
    bad = ~np.isfinite(arr) | (np.abs(arr) > 1.0)
    if bad.any():
        index = np.argwhere(bad)[0]
        raise InvalidCommandError(
            f"gait command {COMMAND_FIELDS[index[-1]]}={float(arr[tuple(index)])!r} is outside [-1, 1]"
        )
    return arr


def leg_poses(
    g: ArrayLike, phi: ArrayLike, config: GaitConfig, activity: ArrayLike = 1.0
) -> NDArray[np.float64]:
    """Abstract leg poses of both legs for command ``g`` at gait phase ``phi`` (paper eqs. 5-7).

    Args:
        g: shape (..., 3), components in [-1, 1].
        phi: gait phase, shape broadcastable with ``g[..., 0]``, in [rad].
        config: the gait configuration.
        activity: in [0, 1], broadcastable like ``phi``: scales the rhythmic terms (lift, push,
            weight shift) so that the gait starts and stops smoothly; 0 is the halt pose.

    Returns:
        Leg poses, shape (..., 2, 6): legs in ``cpg.LEGS`` order, fields ``LEG_POSE_FIELDS``.
    """
    g = validate_command(g)
    phi = np.asarray(phi, dtype=np.float64)
    act = np.asarray(activity, dtype=np.float64)
    shape = np.broadcast_shapes(g.shape[:-1], phi.shape, act.shape)
    g = np.broadcast_to(g, (*shape, 3))
    phase = leg_phases(np.broadcast_to(phi, shape))  # (..., 2)
    act = np.broadcast_to(act, shape)[..., None]
    return _leg_poses_from_waves(g, swing_wave(phase), shortening_wave(phase), phase, config, act)


def _leg_poses_from_waves(
    g: NDArray[np.float64],
    ps: NDArray[np.float64],
    pw: NDArray[np.float64],
    phase: NDArray[np.float64],
    config: GaitConfig,
    activity: NDArray[np.float64] | float = 1.0,
) -> NDArray[np.float64]:
    s = OUTWARD_SIGN
    g_sag = g[..., SAGITTAL, None]
    g_lat = g[..., LATERAL, None]
    g_turn = g[..., TURN, None]
    pose = np.zeros((*ps.shape, 6))
    # Weight shift: both hips roll toward the swing leg's side, moving the trunk over the support
    # foot; it follows the right leg's lift, sin(phi_right), which is minus the left's.
    shift = (
        -activity * config.weight_shift * np.sin(phase[..., RIGHT, None] + config.weight_shift_lead)
    )
    pose[..., ROLL] = (
        config.lateral_gain * (ps * g_lat + s * np.abs(g_lat)) + s * config.halt_leg_roll + shift
    )
    # Negative pitch swings the foot forward, so positive g_sagittal walks forward.
    pose[..., PITCH] = -config.sagittal_gain * ps * g_sag - config.trunk_lean
    pose[..., YAW] = config.turn_gain * (ps * g_turn + s * np.abs(g_turn))
    pose[..., FOOT_ROLL] = 0.0
    pose[..., FOOT_PITCH] = -config.trunk_lean
    pose[..., EXTENSION] = config.halt_extension + activity * (
        config.lift_extension * np.maximum(pw, 0.0) + config.push_extension * np.minimum(pw, 0.0)
    )
    return pose


def joint_targets(
    g: ArrayLike, phi: ArrayLike, config: GaitConfig, activity: ArrayLike = 1.0
) -> NDArray[np.float64]:
    """The gait chain (DESIGN 3.4): joint angles of both legs, shape (..., 2, 6), in [rad]."""
    return leg_to_joints(leg_poses(g, phi, config, activity), config.thigh_shank_ratio)


def joint_targets_one(
    g: Sequence[float], phi: float, config: GaitConfig, activity: float
) -> list[float]:
    """``joint_targets`` of one tick as 12 plain floats (legs in ``cpg.LEGS`` order): the gait
    loop of a gait whose timing feedback moves the phase calls it every tick (the same numbers
    to rounding, tests/test_gait.py). ``g`` (3 floats) must be valid (``validate_command``).

    Why a second path: ``joint_targets`` on one row costs 137 us against this one's 5 us, and a
    whole gait tick (physics included) costs about 120 us, so the array chain would double the
    time of every session with feedback (measured on the 2-core development machine)."""
    g_sag, g_lat, g_turn = g
    lateral, halt_roll, sagittal, lean, turn, halt, lift, push, shift_amp, lead, ratio = _constants(
        config
    )
    # ``_leg_poses_from_waves`` for the two legs' own phases, then ``leg_to_joints``
    pi, tau = math.pi, 2.0 * math.pi
    shift = -activity * shift_amp * math.sin((phi + pi) % tau - pi + lead)
    q: list[float] = []
    for offset, s in ((pi, 1.0), (0.0, -1.0)):
        p = (phi + offset + pi) % tau - pi
        ps = -math.cos(p) if p >= 0.0 else -1.0 - 2.0 * p / pi
        pw = math.sin(p)
        roll = lateral * (ps * g_lat + s * abs(g_lat)) + s * halt_roll + shift
        pitch = -sagittal * ps * g_sag - lean
        eta = halt + activity * (lift * max(pw, 0.0) + push * min(pw, 0.0))
        if ratio == 1.0:
            a = b = math.acos(1.0 - eta)
        else:
            a, b = (float(x) for x in segment_angles(1.0 - eta, ratio))
        yaw = turn * (ps * g_turn + s * abs(g_turn))
        q += (yaw, roll, pitch - a, a + b, -lean - pitch - b, -roll)
    return q


@functools.lru_cache(maxsize=64)
def _constants(c: GaitConfig) -> tuple[float, ...]:
    return (
        c.lateral_gain,
        c.halt_leg_roll,
        c.sagittal_gain,
        c.trunk_lean,
        c.turn_gain,
        c.halt_extension,
        c.lift_extension,
        c.push_extension,
        c.weight_shift,
        c.weight_shift_lead,
        c.thigh_shank_ratio,
    )


def halt_pose(config: GaitConfig) -> NDArray[np.float64]:
    """Joint angles of the halt pose (standing, gait inactive), shape (2, 6), in [rad]."""
    return joint_targets(np.zeros(3), 0.0, config, activity=0.0)


def exchange_phase(landing_leg: ArrayLike) -> NDArray[np.float64]:
    """Gait phase at which ``landing_leg`` (``LEFT`` or ``RIGHT``) touches down: 0 or -pi."""
    return np.where(np.asarray(landing_leg) == LEFT, 0.0, -np.pi)


def exchange_leg_poses(
    g: ArrayLike, landing_leg: ArrayLike, config: GaitConfig
) -> NDArray[np.float64]:
    """Leg poses at the support exchange where ``landing_leg`` lands, shape (..., 2, 6).

    This is the input of both predictors (DESIGN 3.4, 6): at that moment the landing leg ends its
    swing (Ps = +1) and the other leg ends its support (Ps = -1); Pw is zero for both.
    """
    g = validate_command(g)
    leg = np.asarray(landing_leg)
    shape = np.broadcast_shapes(g.shape[:-1], leg.shape)
    g = np.broadcast_to(g, (*shape, 3))
    leg = np.broadcast_to(leg, shape)
    is_left = (leg == LEFT)[..., None]
    ps = np.where(is_left, [1.0, -1.0], [-1.0, 1.0])
    pw = np.zeros_like(ps)
    # Each leg's own phase at the exchange: the landing leg's is pi (wrapped to -pi), the other's 0.
    phase = np.where(is_left, [-np.pi, 0.0], [0.0, -np.pi])
    return _leg_poses_from_waves(g, ps, pw, phase, config)


def command_envelope(g_target: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    """``g_target`` (n, 3) with every command whose |g|_1 exceeds ``limit`` scaled down to it
    (its direction kept); at ``NO_COMMAND_ENVELOPE`` or above, ``g_target`` itself.

    The feedback gait's envelope (``GaitConfig.feedback_command_l1_limit``): walk engines bound
    the combined command, since several large components at once are what topples a KidSize
    robot (``docs/gait.md``).
    """
    if limit >= NO_COMMAND_ENVELOPE:
        return g_target
    l1 = np.abs(g_target).sum(axis=-1)
    over = l1 > limit
    if not over.any():
        return g_target
    out = np.array(g_target, dtype=np.float64)
    out[over] *= (limit / l1[over])[:, None]
    return out


def limit_rate(
    g_target: ArrayLike, dt: float, rate: float, g_start: ArrayLike = (0.0, 0.0, 0.0)
) -> NDArray[np.float64]:
    """Rate-limit a command sequence: each component moves at most ``rate * dt`` per sample.

    Args:
        g_target: shape (n, 3), desired commands in [-1, 1], one per gait tick.
        dt: gait tick [s].
        rate: largest change per second [1/s].
        g_start: the command before the first sample, shape (3,).

    Returns:
        The commands the gait actually uses, shape (n, 3).
    """
    target = validate_command(g_target).reshape(-1, 3)
    out = np.empty_like(target)
    step = rate * dt
    g0, g1, g2 = (float(v) for v in validate_command(g_start))
    # runs of equal targets: once the command has reached a run's target it stays (each step adds
    # an exact 0), so the rest of the run is filled at once
    starts = np.flatnonzero(np.r_[True, (target[1:] != target[:-1]).any(axis=1)])
    ends = np.r_[starts[1:], len(target)]
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        t0, t1, t2 = target[a].tolist()
        k = a
        # sequential by nature; plain floats, one component at a time, are fastest here
        while k < b and (g0 != t0 or g1 != t1 or g2 != t2):
            g0 += min(max(t0 - g0, -step), step)
            g1 += min(max(t1 - g1, -step), step)
            g2 += min(max(t2 - g2, -step), step)
            out[k] = g0, g1, g2
            k += 1
        out[k:b] = g0, g1, g2
    return out
