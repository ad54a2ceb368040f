import dataclasses

import numpy as np
import pytest

from stepcast.errors import InvalidCommandError, InvalidConfigError
from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.robot.individuals import ariane
from stepcast.sim.session import truth_table
from stepcast.sim.simulator import SimulationConfig, simulate_session

SIM = SimulationConfig()


@pytest.fixture(scope="module")
def forward_walk():
    """Ten seconds of ariane walking forward at half speed."""
    commands = np.tile([0.5, 0.0, 0.0], (1000, 1))
    return simulate_session(ariane(), commands, SIM)


def test_walks_forward_without_falling(forward_walk):
    rec = forward_walk
    assert rec.falls == []
    assert rec.trunk_position[-1, 0] - rec.trunk_position[0, 0] > 0.5  # [m] in 10 s
    assert np.abs(rec.trunk_position[-1, 1]) < 0.3


def test_touchdowns_alternate_and_match_the_gait_clock(forward_walk):
    truth = truth_table(forward_walk, SIM)
    legs = truth["leg"].to_numpy()
    assert len(truth) > 28  # 3.53 steps/s for 8.5 s after settling and starting
    assert np.mean(legs[1:] != legs[:-1]) > 0.95
    # the support leg that the gait commands after a touch-down is the leg that touched down
    support = forward_walk.support[truth["tick"].to_numpy() + 3]
    expected = np.where(legs == "left", LEFT, RIGHT)
    assert np.mean(support == expected) > 0.9


def test_same_commands_give_identical_bits():
    commands = np.tile([0.3, 0.2, -0.4], (300, 1))
    a = simulate_session(ariane(), commands, SIM)
    b = simulate_session(ariane(), commands, SIM)
    for field in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, field.name), getattr(b, field.name))


def test_a_fall_is_detected_reset_and_the_session_goes_on():
    # No weight shift and a high lift: the robot tips over toward its swing leg.
    clumsy = dataclasses.replace(ariane(), gait=GaitConfig(weight_shift=0.0, lift_extension=0.2))
    rec = simulate_session(clumsy, np.zeros((600, 3)), SIM)
    assert len(rec.falls) >= 1
    assert rec.fallen.sum() == len(rec.falls)
    first = int(np.flatnonzero(rec.fallen)[0])
    assert not rec.valid[first : first + 50].any()  # the reset and settle are marked invalid
    # after the reset the robot stands again
    assert rec.trunk_position[first + 20, 2] > 0.25
    # the tilt that ended in a fall is not counted as a (recovered) stumble
    for fall in rec.falls:
        assert not any(fall - 1.0 < t <= fall for t in rec.stumbles)


def test_commands_are_validated_before_simulating():
    with pytest.raises(InvalidCommandError, match="sagittal"):
        simulate_session(ariane(), np.tile([2.0, 0, 0], (10, 1)))


def test_simulation_config_is_validated():
    with pytest.raises(InvalidConfigError, match="whole multiple"):
        SimulationConfig(gait_dt=0.003)
    with pytest.raises(InvalidConfigError, match="physics_dt"):
        SimulationConfig(physics_dt=-1)
    with pytest.raises(InvalidConfigError, match=r"imu_latency=0\.015 s; valid: 0 to 0\.2 s"):
        SimulationConfig(imu_latency=0.015)  # not a whole number of 10 ms ticks
    with pytest.raises(InvalidConfigError, match="imu_noise"):
        SimulationConfig(imu_noise=float("nan"))
