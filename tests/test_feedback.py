"""Trunk-attitude feedback: the law, the IMU, the session and walker that use them, the inputs."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from stepcast.errors import InvalidConfigError
from stepcast.gait.control import (
    FEEDBACK_FIELDS,
    NO_COMMAND_ENVELOPE,
    TUNED_FEEDBACK,
    GaitConfig,
    command_envelope,
    joint_targets,
    leg_poses,
)
from stepcast.gait.cpg import support_leg
from stepcast.gait.feedback import (
    CORRECTIONS,
    MAX_SPEEDUP,
    PLACEMENT_TIME,
    TERMS,
    AttitudeFeedback,
)
from stepcast.gait.leg_interface import FOOT_PITCH, FOOT_ROLL, PITCH, ROLL, leg_to_joints
from stepcast.mocap.steps import FEEDBACK_STEP_COLUMNS, pair_with_gait_log
from stepcast.robot.individuals import ariane
from stepcast.sim.imu import Imu, trunk_roll_pitch
from stepcast.sim.session import gait_log_table
from stepcast.sim.simulator import SimulationConfig, gait_schedule, simulate_session
from stepcast.sim.walker import Walker

SIM = SimulationConfig()
GAINS = {
    "feedback_step_roll": -0.2,
    "feedback_step_pitch": -0.15,
    "feedback_hip_roll": -0.1,
    "feedback_ankle_roll": 0.3,
    "feedback_roll_rate_time": 0.05,
    "feedback_hip_pitch": -0.1,
    "feedback_ankle_pitch": 0.4,
    "feedback_pitch_rate_time": 0.07,
    "feedback_deadband": 0.01,
    "feedback_reference_time": 0.5,
    "feedback_timing": 1.0,
}
LAW = {**GaitConfig().feedback_gains, **GAINS}  # every field the law reads


def with_gains(gains=None):
    robot = ariane()
    return dataclasses.replace(robot, gait=robot.gait.with_feedback(gains))


def test_the_default_gait_is_open_loop_and_feedback_is_a_config_change():
    assert not GaitConfig().feedback
    on = GaitConfig().with_feedback()
    assert on.feedback and on.feedback_gains == {**GaitConfig().feedback_gains, **TUNED_FEEDBACK}
    assert on.without_feedback() == GaitConfig()
    assert set(GaitConfig().feedback_gains) == set(FEEDBACK_FIELDS)
    with pytest.raises(InvalidConfigError, match=r"unknown feedback field.*feedback_hip_roll"):
        GaitConfig().with_feedback({"feedback_hip": 1.0})
    with pytest.raises(InvalidConfigError, match=r"feedback_ankle_pitch=5\.0 is out of range"):
        GaitConfig().with_feedback({"feedback_ankle_pitch": 5.0})
    # a gait's dictionary round trip keeps the gains (model files, session metadata)
    assert GaitConfig.from_dict(on.to_dict()) == on


def test_the_feedback_law_closed_form():
    fb = AttitudeFeedback(LAW, 0.01)
    fb.update(0.02, 0.10, 0.0, 0.0, 0.5)  # the first reading is the reference: no error
    assert fb.terms[4:] == [0.0] * 6
    fb.update(0.06, 0.04, 0.3, -0.2, 0.6)  # the right leg swings (its phase in [0, pi))
    # the reference is the mean of the readings until it has 1 / alpha = 50 of them
    ref_roll, ref_pitch = (0.02 + 0.06) / 2, (0.10 + 0.04) / 2
    e_roll = (0.06 - ref_roll) - 0.01  # deadband
    e_pitch = (0.04 - ref_pitch) + 0.01
    u_roll, u_pitch = e_roll + 0.05 * 0.3, e_pitch + 0.07 * -0.2
    beta = 0.01 / PLACEMENT_TIME  # the swinging foot's placement moves this share of the way
    expected = [
        -0.1 * u_roll,  # left (support) leg roll: hip
        beta * -0.2 * u_roll,  # right (swing) leg roll: placement
        0.3 * u_roll,  # foot roll
        -0.1 * u_pitch,
        beta * -0.15 * u_pitch,
        0.4 * u_pitch,
    ]
    np.testing.assert_allclose(fb.terms[4:], expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fb.terms[:4], [0.06, 0.04, 0.3, -0.2])
    # at the exchange the right foot lands and keeps its placement; the left one swings
    placed = [fb.terms[5], fb.terms[8]]
    fb.update(0.06, 0.04, 0.3, -0.2, -3.0)
    assert fb.terms[5] == pytest.approx(placed[0] - 0.1 * fb.terms[6] / 0.3, abs=1e-15)
    assert fb.terms[8] == pytest.approx(placed[1] - 0.1 * fb.terms[9] / 0.4, abs=1e-15)
    fb.reset()
    assert fb.readings == [0] and not any(fb.terms)


@pytest.mark.parametrize("share", [0.0, 0.5, 1.0])
def test_a_roll_placement_inward_is_scaled_by_the_inward_share(share):
    """At phase 0.6 the right leg swings; its outward roll is negative (``cpg.OUTWARD_SIGN``). A
    trunk rolling right (+) places it outward whatever the share, one rolling left inward, by the
    share of the law's placement."""
    law = {**LAW, "feedback_roll_rate_time": 0.0, "feedback_deadband": 0.0}
    placed = {}
    for roll in (0.05, -0.05):
        fb = AttitudeFeedback({**law, "feedback_inward_share": share}, 0.01)
        fb.update(0.0, 0.0, 0.0, 0.0, 0.6)
        fb.update(roll, 0.0, 0.0, 0.0, 0.6)
        placed[roll] = fb.terms[5]
    beta = 0.01 / PLACEMENT_TIME
    u = 0.05 / 2  # half: the reference is the mean of the two readings
    assert placed[0.05] == pytest.approx(beta * -0.2 * u, abs=1e-15)  # outward: the law's
    assert placed[0.05] < 0.0
    assert placed[-0.05] == pytest.approx(share * beta * 0.2 * u, abs=1e-15)


def test_the_command_envelope_scales_combined_commands_down_to_its_l1_limit(rng):
    g = rng.uniform(-1.0, 1.0, (500, 3))
    out = command_envelope(g, 1.5)
    l1 = np.abs(g).sum(axis=1)
    np.testing.assert_array_equal(out[l1 <= 1.5], g[l1 <= 1.5])
    np.testing.assert_allclose(np.abs(out[l1 > 1.5]).sum(axis=1), 1.5, rtol=1e-12)
    scale = out[l1 > 1.5] / g[l1 > 1.5]  # the direction is kept: one scale per command
    np.testing.assert_allclose(scale, scale[:, :1].repeat(3, axis=1), rtol=1e-12)
    assert command_envelope(g, NO_COMMAND_ENVELOPE) is g  # the open loop's: none
    assert GaitConfig().feedback_command_l1_limit == NO_COMMAND_ENVELOPE
    # the gait walks the enveloped command, and the session logs that one, not the one asked for
    gait = GaitConfig().with_feedback()
    wanted = np.tile([1.0, -0.8, 0.9], (300, 1))
    command, _, _, _ = gait_schedule(wanted, gait, SIM)
    assert np.abs(command).sum(axis=1).max() == pytest.approx(1.5, rel=1e-12)
    np.testing.assert_allclose(command[-1], np.array([1.0, -0.8, 0.9]) * 1.5 / 2.7, rtol=1e-12)


@pytest.mark.parametrize(
    "phase, roll, sooner", [(0.5, 0.05, True), (0.5, -0.05, False), (-2.0, -0.05, True)]
)
def test_timing_puts_the_swinging_foot_down_sooner_when_the_trunk_rolls_toward_it(
    phase, roll, sooner
):
    """Positive roll tilts the trunk to the right; at phase 0.5 the right leg swings, at -2 the
    left. The speed-up is timing x the roll error toward the swing side, within MAX_SPEEDUP."""
    fb = AttitudeFeedback({**LAW, "feedback_roll_rate_time": 0.0, "feedback_deadband": 0.0}, 0.01)
    fb.update(0.0, 0.0, 0.0, 0.0, phase)
    fb.update(roll, 0.0, 0.0, 0.0, phase)
    assert (fb.speedup > 0) == sooner
    assert abs(fb.speedup) == pytest.approx(1.0 * abs(roll) / 2, rel=1e-12)  # half: the mean
    fb.update(50.0, 0.0, 0.0, 0.0, phase)
    assert abs(fb.speedup) == MAX_SPEEDUP


def test_with_timing_the_gait_walks_its_own_phase(closed):
    """The logged phase is the gait's: it advances by pi f dt (1 + speed-up) each walking tick,
    and the support leg follows it."""
    advance = np.diff(np.unwrap(closed.phase))
    nominal = math.pi * GaitConfig().step_frequency * SIM.gait_dt
    walking = advance > 0
    assert walking.sum() > 400
    assert np.abs(advance[walking] / nominal - 1).max() <= MAX_SPEEDUP + 1e-9
    assert np.abs(advance[walking] / nominal - 1).max() > 0.01  # it did move the timing
    np.testing.assert_array_equal(closed.support, support_leg(closed.phase))


def test_with_phase_bins_the_robot_s_own_sway_is_not_corrected():
    """A sway that repeats every gait cycle is the reference, bin by bin: once learnt, it gives no
    correction; a tilt on top of it does."""
    fb = AttitudeFeedback(
        {**LAW, "feedback_phase_bins": 16, "feedback_deadband": 0.0, "feedback_reference_time": 4},
        0.01,
    )
    phases = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    for _ in range(100):  # 100 cycles, each visiting every bin 4 times at the same phases
        for phi in phases:
            fb.update(0.05 * math.sin(phi), 0.03 * math.cos(phi), 0.2 * math.cos(phi), 0.0, phi)
    assert np.abs(fb.terms[4:]).max() < 2e-3  # the bins' spread: 4 phases each
    phi = phases[10]
    fb.update(0.05 * math.sin(phi) + 0.1, 0.03 * math.cos(phi), 0.2 * math.cos(phi), 0.0, phi)
    # the right leg supports (phase < 0): hip_roll x the tilt, less the share the reference
    # takes at once, 16 x 0.01 s / 4 s
    hip = fb.terms[5] - fb.placement[1][0]  # less where the right foot was placed
    assert hip == pytest.approx(-0.1 * 0.1 * (1 - 0.04), rel=0.02)


def test_the_correction_is_the_leg_interface_of_the_corrected_leg_pose():
    """Adding the corrections to the joints is the leg interface of the leg pose whose leg and
    foot angles carry them (the interface is linear in those angles)."""
    rng = np.random.default_rng(3)
    gait = GaitConfig()
    fb = AttitudeFeedback(LAW, 0.01)
    fb.update(0.0, 0.0, 0.0, 0.0)
    for _ in range(20):
        fb.update(*rng.normal(0, 0.1, 4), rng.uniform(-math.pi, math.pi))
        g, phi = rng.uniform(-1, 1, 3), rng.uniform(-math.pi, math.pi)
        pose = leg_poses(g, phi, gait)
        left_roll, right_roll, foot_roll, left_pitch, right_pitch, foot_pitch = fb.terms[4:]
        pose[:, ROLL] += [left_roll, right_roll]
        pose[:, FOOT_ROLL] += foot_roll
        pose[:, PITCH] += [left_pitch, right_pitch]
        pose[:, FOOT_PITCH] += foot_pitch
        out = fb.correct(joint_targets(g, phi, gait).reshape(12))
        np.testing.assert_allclose(out, leg_to_joints(pose).reshape(12), rtol=0, atol=1e-12)


def test_the_imu_is_late_biased_and_noisy_as_configured():
    n, latency = 4000, 3
    roll = np.sin(np.arange(n) * 0.01)
    pitch = 0.5 * np.cos(np.arange(n) * 0.013)
    R = [np.array(_rotation(r, p)) for r, p in zip(roll, pitch, strict=True)]
    ideal = Imu(latency, 0.0, 0.0, 0.0, np.random.default_rng(1))
    got = np.array([ideal.read(R[k], np.array([k, -k, 0.0]))[:4] for k in range(n)])
    np.testing.assert_allclose(got[latency:, 0], roll[:-latency], atol=1e-12)
    np.testing.assert_allclose(got[latency:, 1], pitch[:-latency], atol=1e-12)
    np.testing.assert_array_equal(got[latency:, 2], np.arange(n - latency))
    noisy = Imu(latency, 0.005, 0.02, 0.01, np.random.default_rng(2))
    readings = np.array([noisy.read(R[k], np.zeros(3)) for k in range(n)])
    error = readings[latency:, :2] - np.column_stack([roll, pitch])[:-latency]
    # the bias is constant; the noise around it has the configured spread (4000 samples: 5 %)
    np.testing.assert_allclose(error.mean(axis=0), noisy.bias, atol=4 * 0.005 / math.sqrt(n))
    np.testing.assert_allclose(error.std(axis=0), 0.005, rtol=0.05)
    np.testing.assert_allclose(readings[:, 2:].std(axis=0), 0.02, rtol=0.05)
    bias = noisy.bias
    noisy.reseed(np.random.default_rng(9))
    assert noisy.bias == bias  # the same board


def _rotation(roll, pitch):
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # R = Ry(pitch) Rx(roll), row-major (a heading would not change roll and pitch)
    return [cp, sp * sr, sp * cr, 0.0, cr, -sr, -sp, cp * sr, cp * cr]


def test_roll_and_pitch_do_not_depend_on_the_heading():
    R = np.array(_rotation(0.2, -0.3)).reshape(3, 3)
    for yaw in (0.0, 1.0, -2.5):
        Rz = np.array(
            [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
        )
        r, p = trunk_roll_pitch((Rz @ R).ravel())
        assert r == pytest.approx(0.2, abs=1e-12) and p == pytest.approx(-0.3, abs=1e-12)


@pytest.fixture(scope="module")
def commands():
    rng = np.random.default_rng(4)
    return np.repeat(rng.uniform(-0.5, 0.5, (6, 3)), 100, axis=0)  # 6 s, a command a second


@pytest.fixture(scope="module")
def closed(commands):
    return simulate_session(with_gains(GAINS), commands, SIM, imu_rng=np.random.default_rng(5))


def test_an_open_loop_session_has_no_feedback(commands):
    rec = simulate_session(ariane(), commands[:200], SIM)
    assert rec.feedback.shape == (200, 0)
    assert not set(TERMS) & set(gait_log_table(rec).columns)


def test_a_feedback_session_records_what_its_imu_read_and_what_it_corrected(commands, closed):
    rec = closed
    assert rec.feedback.shape == (len(commands), len(TERMS))
    log = gait_log_table(rec)
    assert set(TERMS) <= set(log.columns)
    # the IMU reads the trunk 2 ticks late (20 ms), within its bias and noise (0.3 deg, 0.5 deg)
    true = np.array([trunk_roll_pitch(_matrix(q)) for q in rec.trunk_quaternion])
    late = rec.feedback[2:, :2] - true[:-2]
    assert np.abs(np.median(late, axis=0)).max() < 3 * SIM.imu_bias
    assert np.std(late, axis=0).max() < 2 * SIM.imu_noise
    assert np.abs(rec.feedback[:, 4:]).max() > 1e-3  # it did correct
    # and the same seed gives the same bits
    again = simulate_session(with_gains(GAINS), commands, SIM, imu_rng=np.random.default_rng(5))
    np.testing.assert_array_equal(again.feedback, rec.feedback)
    np.testing.assert_array_equal(again.joints_measured, rec.joints_measured)


def _matrix(q):
    import mujoco

    R = np.empty(9)
    mujoco.mju_quat2Mat(R, q)
    return R


def test_the_walker_walks_the_feedback_session_s_physics(commands, closed):
    """The walker's IMU draws from a child of its generator; given the same one, a feedback walk
    is the feedback session tick for tick."""
    walker = Walker(with_gains(GAINS), SIM, rng=np.random.default_rng(0))
    rec = simulate_session(
        with_gains(GAINS), commands, SIM, imu_rng=np.random.default_rng(0).spawn(1)[0]
    )
    assert not rec.falls  # the comparison needs a walk without resets
    settle = walker.ticks
    measured = []
    for k in range(settle, len(commands)):
        walker.tick(commands[k])
        measured.append(walker.body.data.qpos[walker.body.index.servo_qpos].copy())
    np.testing.assert_array_equal(np.array(measured), rec.joints_measured[settle:])
    # clones draw their own IMU noise
    a, b = walker.clone(np.random.default_rng(1)), walker.clone(np.random.default_rng(2))
    a.tick(commands[-1])
    b.tick(commands[-1])
    assert a.body.feedback.terms[0] != b.body.feedback.terms[0]


def test_steps_carry_the_corrections_at_the_touchdown_and_over_the_step():
    t = np.arange(1, 201) * 0.01
    log = pd.DataFrame(
        {
            "time": t,
            "sagittal": 0.0,
            "lateral": 0.0,
            "turn": 0.0,
            "phase": 0.0,
            "support": "left",
            **{name: (i + 1) * t for i, name in enumerate(CORRECTIONS)},
        }
    )
    steps = pd.DataFrame({"time": [1.0, 1.5], "leg": ["left", "right"]})
    gait = GaitConfig(step_frequency=4.0)  # a step: 25 rows
    out = pair_with_gait_log(steps, log, gait)
    assert set(FEEDBACK_STEP_COLUMNS) <= set(out.columns)
    at, mean = np.array([1.0, 1.5]), np.array([0.88, 1.38])  # the 25 rows up to the step's
    # CORRECTIONS: left, right leg roll, foot roll, left, right leg pitch, foot pitch (x 1..6)
    for axis, (left, right, foot) in (("roll", (1, 2, 3)), ("pitch", (4, 5, 6))):
        for values, suffix in ((at, ""), (mean, "_step")):
            np.testing.assert_allclose(
                out[f"fb_swing_leg_{axis}{suffix}"], [left, right] * values, rtol=1e-12
            )
            np.testing.assert_allclose(
                out[f"fb_support_leg_{axis}{suffix}"], [right, left] * values, rtol=1e-12
            )
            np.testing.assert_allclose(out[f"fb_foot_{axis}{suffix}"], foot * values, rtol=1e-12)
