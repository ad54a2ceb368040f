"""Trunk-attitude feedback: the measured trunk roll and pitch fed back into the leg interface.

The open-loop gait (paper, DESIGN 3) has no sensors; with the gains of ``GaitConfig`` that start
``feedback_`` all at 0 (the default) this module is never used. With them set, the gait reads an
attitude sensor (an IMU: fused trunk roll and pitch, and the gyro's rates) every tick and corrects
the leg poses, as the KidSize gaits of today do (the NimbRo-OP gaits' fused-angle feedback;
Allgeuer and Behnke, "Bipedal walking with corrective actions in the tilt phase space", 2018).
Per axis:

    e  = deadband(angle - reference)            reference: the usual angle at this part of the
                                                gait cycle (a running average per phase bin), so
                                                that the robot's own sway, lean and the IMU's bias
                                                are not corrected
    u  = e + rate_time * (rate - usual rate)    rate from the gyro [rad/s], rate_time in [s]
    swing leg angle   -> step_gain * u          foot placement: the swinging foot is put toward
                                                the fall, and held where it landed for its stance;
                                                in roll, a placement inward (toward the other
                                                foot) is scaled by ``feedback_inward_share``
    support leg angle += hip_gain * u           moves the hip over the stance foot (a sway)
    foot angles       += ankle_gain * u         both soles: pushes the stance foot against the
                                                tilt, and lands the swing foot flatter

    phase speed       *= 1 + timing * u_roll    step timing: a trunk rolling toward the swinging
                      (toward the swing side)   leg puts it down sooner, one rolling away later
                                                (within +-``MAX_SPEEDUP``)

with roll corrections on the leg and foot roll and pitch corrections on the leg and foot pitch
(``leg_interface.LEG_POSE_FIELDS``). A leg swings while its own phase is in [0, pi)
(``cpg.leg_phases``); its placement moves to step_gain * u with the time constant
``PLACEMENT_TIME`` during the swing. The corrections are the feedback terms, which the gait log
records (``TERMS``) so that a predictor may use them; the phase the gait walked is the log's.

Everything is plain floats, one tick at a time: the one loop over time calls it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from stepcast.gait.cpg import OUTWARD_SIGN
from stepcast.geometry import TAU

#: What one tick's feedback reports, in this order: the sensor's readings [rad, rad/s] and the
#: corrections of the leg poses [rad]: each leg's leg angles, and the foot angles of both.
TERMS: tuple[str, ...] = (
    "imu_roll",
    "imu_pitch",
    "imu_roll_rate",
    "imu_pitch_rate",
    "fb_left_leg_roll",
    "fb_right_leg_roll",
    "fb_foot_roll",
    "fb_left_leg_pitch",
    "fb_right_leg_pitch",
    "fb_foot_pitch",
)
CORRECTIONS: tuple[str, ...] = TERMS[4:]
#: Time constant of a swinging foot's placement [s]: fast against a step (0.28 s), slow against
#: the 10 ms tick, so that the servos are not jerked.
PLACEMENT_TIME = 0.03
#: The most that timing feedback speeds up or slows down the phase, relative [1].
MAX_SPEEDUP = 0.5

_OUTWARD = tuple(float(sign) for sign in OUTWARD_SIGN)  # per leg: the sign of an outward roll
# joint columns of one leg (leg_interface.JOINT_NAMES): hip roll, hip pitch, ankle pitch, ankle roll
_HIP_ROLL, _HIP_PITCH, _ANKLE_PITCH, _ANKLE_ROLL = 1, 2, 4, 5


def _deadband(x: float, width: float) -> float:
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


class AttitudeFeedback:
    """The feedback law of one robot's gait, with its state (the reference and the last terms).

    Args:
        gains: the ``feedback_*`` fields of ``GaitConfig`` (``GaitConfig.feedback_gains``).
        dt: the gait tick [s].
    """

    def __init__(self, gains: dict[str, float], dt: float) -> None:
        self.step_roll = gains["feedback_step_roll"]
        self.step_pitch = gains["feedback_step_pitch"]
        self.inward_share = gains["feedback_inward_share"]
        self.beta = min(1.0, dt / PLACEMENT_TIME)
        self.hip_roll = gains["feedback_hip_roll"]
        self.ankle_roll = gains["feedback_ankle_roll"]
        self.rate_time_roll = gains["feedback_roll_rate_time"]
        self.hip_pitch = gains["feedback_hip_pitch"]
        self.ankle_pitch = gains["feedback_ankle_pitch"]
        self.rate_time_pitch = gains["feedback_pitch_rate_time"]
        self.deadband = gains["feedback_deadband"]
        self.timing = gains["feedback_timing"]
        #: the relative change of the phase's speed for the next tick (timing feedback) [1]
        self.speedup = 0.0
        self.bins = max(1, round(gains["feedback_phase_bins"]))
        # each phase bin is visited once in ``bins`` ticks, on average: its low-pass is faster
        self.alpha = min(1.0, self.bins * dt / max(gains["feedback_reference_time"], dt))
        #: this tick's ``TERMS``, a list of floats (the one loop copies it into its record)
        self.terms = [0.0] * len(TERMS)
        self.reset()

    def reset(self) -> None:
        """Forget the reference (after a fall, or at a start): the next readings make it."""
        #: per phase bin: the usual roll, pitch, roll rate, pitch rate there, and readings so far
        self.reference = [[0.0, 0.0, 0.0, 0.0] for _ in range(self.bins)]
        self.readings = [0] * self.bins
        self.placement = [[0.0, 0.0], [0.0, 0.0]]  # per leg (cpg.LEGS): roll, pitch [rad]
        self.speedup = 0.0
        self.terms[:] = [0.0] * len(TERMS)

    def update(
        self, roll: float, pitch: float, roll_rate: float, pitch_rate: float, phase: float = 0.0
    ) -> None:
        """One tick's corrections from the sensor's readings: trunk roll and pitch [rad] and their
        rates [rad/s], at gait ``phase`` [rad]; they are in ``terms`` afterwards.

        With ``feedback_phase_bins`` > 1 the reference is the usual attitude and rate at this part
        of the gait cycle: the feedback corrects departures from the robot's own sway, not the sway.
        """
        k = int((phase + math.pi) * self.bins / TAU) % self.bins
        self.readings[k] += 1
        alpha = max(self.alpha, 1.0 / self.readings[k])
        ref = self.reference[k]
        ref[0] += alpha * (roll - ref[0])
        ref[1] += alpha * (pitch - ref[1])
        rate_roll, rate_pitch = roll_rate, pitch_rate
        if self.bins > 1:  # rates about the usual ones too
            ref[2] += alpha * (roll_rate - ref[2])
            ref[3] += alpha * (pitch_rate - ref[3])
            rate_roll, rate_pitch = roll_rate - ref[2], pitch_rate - ref[3]
        u_roll = _deadband(roll - ref[0], self.deadband) + self.rate_time_roll * rate_roll
        u_pitch = _deadband(pitch - ref[1], self.deadband) + self.rate_time_pitch * rate_pitch
        # the right leg's own phase is the gait phase, the left's half a cycle on (cpg)
        right_swings = phase >= 0.0
        t = self.terms
        t[0], t[1], t[2], t[3] = roll, pitch, roll_rate, pitch_rate
        for leg, swings in ((0, not right_swings), (1, right_swings)):
            placed = self.placement[leg]
            if swings:
                want = self.step_roll * u_roll
                if want * _OUTWARD[leg] < 0.0:  # inward, toward the other foot
                    want *= self.inward_share
                placed[0] += self.beta * (want - placed[0])
                placed[1] += self.beta * (self.step_pitch * u_pitch - placed[1])
                t[4 + leg], t[7 + leg] = placed
            else:
                t[4 + leg] = placed[0] + self.hip_roll * u_roll
                t[7 + leg] = placed[1] + self.hip_pitch * u_pitch
        # roll toward the swing leg (+roll tilts to the right) puts it down sooner
        toward_swing = u_roll if right_swings else -u_roll
        self.speedup = max(-MAX_SPEEDUP, min(MAX_SPEEDUP, self.timing * toward_swing))
        t[6] = self.ankle_roll * u_roll
        t[9] = self.ankle_pitch * u_pitch

    def correct(self, targets: Sequence[float]) -> list[float]:
        """Joint ``targets`` (12 floats, or an array) [rad] with the last corrections applied.

        The leg interface is linear in the leg and foot angles (``leg_interface.leg_to_joints``):
        the hip takes the leg angle, the ankle the foot angle less the leg angle.
        """
        t = self.terms
        foot_roll, foot_pitch = t[6], t[9]
        q = targets.tolist() if isinstance(targets, np.ndarray) else list(targets)
        for leg, base in ((0, 0), (1, 6)):
            leg_roll, leg_pitch = t[4 + leg], t[7 + leg]
            q[base + _HIP_ROLL] += leg_roll
            q[base + _ANKLE_ROLL] += foot_roll - leg_roll
            q[base + _HIP_PITCH] += leg_pitch
            q[base + _ANKLE_PITCH] += foot_pitch - leg_pitch
        return q
