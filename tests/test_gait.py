import dataclasses

import numpy as np
import pytest

from stepcast.errors import InvalidCommandError, InvalidConfigError
from stepcast.gait.control import (
    GaitConfig,
    exchange_leg_poses,
    exchange_phase,
    halt_pose,
    joint_targets,
    leg_poses,
    limit_rate,
    validate_command,
)
from stepcast.gait.cpg import LEFT, RIGHT, leg_phases
from stepcast.gait.leg_interface import HIP_PITCH, HIP_ROLL, HIP_YAW, KNEE, PITCH, ROLL, YAW

CONFIG = GaitConfig()


def test_mirrored_command_gives_mirrored_joints_with_legs_swapped(rng):
    g = rng.uniform(-1, 1, (400, 3))
    phi = rng.uniform(-np.pi, np.pi, 400)
    mirrored = g * [1, -1, -1]
    q = joint_targets(g, phi, CONFIG)
    # The mirror swaps the legs, and the left leg's phase is the right's plus pi.
    q_mirror = joint_targets(mirrored, phi + np.pi, CONFIG)
    sign = np.array([-1, -1, 1, 1, 1, -1])  # yaw and roll flip, pitches do not
    np.testing.assert_allclose(q_mirror[:, LEFT], sign * q[:, RIGHT], atol=1e-12)
    np.testing.assert_allclose(q_mirror[:, RIGHT], sign * q[:, LEFT], atol=1e-12)


def test_long_and_short_steps_lateral():
    """Walking left: the left leg swings out far (long step), the right is pulled in (short)."""
    c = CONFIG.lateral_gain
    cfg = dataclasses.replace(CONFIG, weight_shift=0.0, halt_leg_roll=0.0)
    pose = exchange_leg_poses([0.0, 1.0, 0.0], LEFT, cfg)
    assert pose[LEFT, ROLL] == pytest.approx(2 * c)  # left lands far out
    assert pose[RIGHT, ROLL] == pytest.approx(-2 * c)  # right support leg swung out to the right
    pose = exchange_leg_poses([0.0, 1.0, 0.0], RIGHT, cfg)
    assert pose[RIGHT, ROLL] == pytest.approx(0.0)  # right lands under its hip: the short step
    assert pose[LEFT, ROLL] == pytest.approx(0.0)


def test_long_and_short_steps_turn():
    c = CONFIG.turn_gain
    pose = exchange_leg_poses([0.0, 0.0, 1.0], LEFT, CONFIG)
    assert pose[LEFT, YAW] == pytest.approx(2 * c) and pose[RIGHT, YAW] == pytest.approx(-2 * c)
    pose = exchange_leg_poses([0.0, 0.0, 1.0], RIGHT, CONFIG)
    assert pose[RIGHT, YAW] == pytest.approx(0.0) and pose[LEFT, YAW] == pytest.approx(0.0)


def test_forward_command_puts_the_landing_foot_ahead():
    pose = exchange_leg_poses([1.0, 0.0, 0.0], LEFT, CONFIG)
    lean = CONFIG.trunk_lean
    assert pose[LEFT, PITCH] == pytest.approx(-CONFIG.sagittal_gain - lean)  # negative: forward
    assert pose[RIGHT, PITCH] == pytest.approx(CONFIG.sagittal_gain - lean)


def test_exchange_poses_equal_the_chain_at_the_exchange_phase(rng):
    cfg = dataclasses.replace(CONFIG, weight_shift_lead=0.3)
    g = rng.uniform(-1, 1, (100, 3))
    for leg in (LEFT, RIGHT):
        phi = exchange_phase(leg)
        # Just before the exchange: the landing leg is at the end of its swing.
        chain = leg_poses(g, phi - 1e-9, cfg)
        np.testing.assert_allclose(exchange_leg_poses(g, leg, cfg), chain, atol=1e-7)


def test_halt_pose_is_symmetric_and_bent():
    q = halt_pose(CONFIG)
    np.testing.assert_array_equal(q, joint_targets([0.0, 0.0, 0.0], 1.234, CONFIG, activity=0.0))
    np.testing.assert_allclose(q[LEFT, [HIP_PITCH, KNEE]], q[RIGHT, [HIP_PITCH, KNEE]])
    assert q[LEFT, KNEE] > 0.3  # slightly bent legs
    assert q[LEFT, HIP_ROLL] == pytest.approx(-q[RIGHT, HIP_ROLL])
    assert q[LEFT, HIP_YAW] == 0.0


def test_the_swing_leg_lifts():
    phi = np.linspace(0.05, np.pi - 0.05, 20)  # right leg swings
    pose = leg_poses(np.zeros(3), phi, CONFIG)
    assert np.all(pose[:, RIGHT, -1] > pose[:, LEFT, -1])
    assert np.all(leg_phases(phi)[:, RIGHT] >= 0)


@pytest.mark.parametrize(
    "bad, match",
    [
        ([1.5, 0, 0], "sagittal=1.5 is outside"),
        ([0, -1.01, 0], "lateral=-1.01 is outside"),
        ([0, 0, np.nan], "turn=nan is outside"),
        ([0, 0], "3 components"),
    ],
)
def test_command_outside_unit_box_raises(bad, match):
    with pytest.raises(InvalidCommandError, match=match):
        validate_command(bad)
    with pytest.raises(InvalidCommandError):
        joint_targets(bad, 0.0, CONFIG)


@pytest.mark.parametrize(
    "field, value",
    [
        ("step_frequency", 0.0),
        ("sagittal_gain", -0.1),
        ("weight_shift", np.inf),
        ("lift_extension", 2),
    ],
)
def test_config_out_of_range_raises(field, value):
    with pytest.raises(InvalidConfigError, match=field):
        dataclasses.replace(CONFIG, **{field: value})


def test_rate_limit_bounds_the_change_per_second(rng):
    target = np.repeat(rng.uniform(-1, 1, (20, 3)), 50, axis=0)
    out = limit_rate(target, dt=0.01, rate=0.5)
    assert np.abs(np.diff(out, axis=0)).max() <= 0.5 * 0.01 + 1e-15
    steady = limit_rate(np.tile([0.3, -0.2, 0.1], (200, 1)), dt=0.01, rate=0.5)
    np.testing.assert_allclose(steady[-1], [0.3, -0.2, 0.1], atol=1e-15)


def test_rate_limit_is_the_plain_recursion_bit_for_bit(rng):
    """Runs of equal targets are filled at once; the numbers are the step-by-step recursion's."""
    step = 0.5 * 0.01
    for target in (
        np.repeat(rng.uniform(-1, 1, (30, 3)), rng.integers(1, 80, 30), axis=0),
        rng.uniform(-1, 1, (300, 3)),  # a new target every tick
        np.repeat([[0.3, 0.0, -1.0], [0.3, 0.0, -1.0], [-0.1, 0.0, 1.0]], 150, axis=0),
    ):
        g = np.array([0.2, -0.7, 0.05])
        expected = np.empty_like(target)
        for k, row in enumerate(target):
            g = g + np.clip(row - g, -step, step)
            expected[k] = g
        np.testing.assert_array_equal(limit_rate(target, 0.01, 0.5, (0.2, -0.7, 0.05)), expected)


@pytest.mark.parametrize("ratio", [1.0, 1.0013636])  # stepcast's legs, the OP3's
def test_one_tick_of_the_gait_chain_in_floats_is_the_array_chain(ratio):
    """``joint_targets_one`` (the gait loop of timing feedback) is ``joint_targets`` to rounding."""
    from stepcast.gait.control import joint_targets_one

    rng = np.random.default_rng(8)
    gait = GaitConfig(thigh_shank_ratio=ratio)
    for _ in range(500):
        g, phi, act = rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1)
        out = joint_targets_one(g.tolist(), phi, gait, act)
        np.testing.assert_allclose(out, joint_targets(g, phi, gait, act).reshape(12), atol=1e-15)
