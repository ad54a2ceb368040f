import numpy as np

from stepcast.geometry import quat_yaw
from stepcast.sim.truth import touchdown_ticks, touchdowns


def test_touchdowns_of_a_known_contact_signal():
    contact = np.zeros(100, dtype=bool)
    contact[:10] = True  # standing at the start: not a touch-down
    contact[20:40] = True  # lands at 20
    contact[41] = True  # a one-tick bounce is not a new touch-down
    contact[42:44] = True
    contact[60:] = True  # lands at 60
    valid = np.ones(100, dtype=bool)
    np.testing.assert_array_equal(touchdown_ticks(contact, valid, min_airborne=3), [20, 60])
    valid[55:65] = False
    np.testing.assert_array_equal(touchdown_ticks(contact, valid, min_airborne=3), [20])


def test_touchdown_table_reads_the_pose_at_touchdown():
    n = 50
    time = 0.01 * np.arange(1, n + 1)
    force = np.zeros((n, 2))
    force[10:, 0] = 30.0
    force[:5, 1] = 30.0
    force[25:, 1] = 30.0
    pos = np.arange(n * 2 * 3, dtype=float).reshape(n, 2, 3)
    yaw = 0.3
    quat = np.tile([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], (n, 2, 1))
    c, s = np.cos(yaw), np.sin(yaw)
    matrix = np.tile([c, -s, 0, s, c, 0, 0, 0, 1], (n, 2, 1))  # the soles' orientation
    table = touchdowns(time, force, pos, matrix, np.ones(n, bool), threshold=5.0)
    assert list(table["leg"]) == ["left", "right"]
    assert list(table["tick"]) == [10, 25]
    np.testing.assert_allclose(table[["x", "y", "z"]].to_numpy()[1], pos[25, 1])
    np.testing.assert_allclose(table["yaw"], yaw)
    np.testing.assert_allclose(table[["qw", "qx", "qy", "qz"]].to_numpy()[0], quat[0, 0])
    np.testing.assert_allclose(quat_yaw(quat[0, 0]), yaw)


def test_a_scuff_of_the_support_foot_is_no_touchdown():
    """A touch-down ends a swing of at least a quarter step: the support foot that leaves the
    ground for a few ticks as the other lands (the OP3's) is not a step."""
    from stepcast.gait.control import GaitConfig
    from stepcast.sim.truth import min_airborne_ticks, touchdown_ticks

    assert min_airborne_ticks(GaitConfig(), 0.01) == 7  # 0.25 / 3.53 steps/s = 71 ms
    assert min_airborne_ticks(GaitConfig(step_frequency=1.0), 0.01) == 25
    assert min_airborne_ticks(GaitConfig(step_frequency=6.0), 0.01) == 4
    contact = np.ones(100, dtype=bool)
    contact[20:25] = False  # a 5-tick scuff: lands again at 25
    contact[50:75] = False  # a 25-tick swing: lands at 75
    valid = np.ones(100, dtype=bool)
    np.testing.assert_array_equal(touchdown_ticks(contact, valid, 7), [75])
    np.testing.assert_array_equal(touchdown_ticks(contact, valid, 3), [25, 75])
