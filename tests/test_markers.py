import math

import numpy as np
import pytest

from stepcast.errors import RecordingError
from stepcast.mocap.groups import GroupIndex, GroupMap
from stepcast.mocap.markers import centroid, circular_mean, fill_gaps, group_yaw


def test_short_gaps_are_interpolated_long_ones_kept():
    t = np.arange(100, dtype=float)
    points = np.stack([t, 2 * t, -t], axis=-1)[:, None, :].repeat(2, axis=1)
    points[10:13, 0] = np.nan  # short: 3 frames
    points[40:60, 0] = np.nan  # long: 20 frames
    points[:4, 1] = np.nan  # at the start: nothing to interpolate from
    filled = fill_gaps(points, max_gap=5)
    np.testing.assert_allclose(
        filled[10:13, 0], points[[9], 0] + np.arange(1, 4)[:, None] * [1, 2, -1]
    )
    assert np.isnan(filled[40:60, 0]).all()
    assert np.isnan(filled[:4, 1]).all()
    np.testing.assert_array_equal(filled[4:, 1], points[4:, 1])


def test_centroid_and_yaw_of_a_rotated_group():
    layout = np.array([[-0.05, 0.02, 0.0], [0.06, 0.0, 0.0], [0.0, 0.04, 0.0]])
    yaw = np.linspace(-3, 3, 50)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.stack(
        [np.stack([c, -s, 0 * c], -1), np.stack([s, c, 0 * c], -1), np.tile([0, 0, 1.0], (50, 1))],
        1,
    )
    points = np.einsum("nij,mj->nmi", R, layout) + np.array([1.0, 2.0, 0.1])
    d = layout[1] - layout[0]
    group = GroupIndex("g", np.arange(3), np.array([0]), np.array([1]), math.atan2(d[1], d[0]))
    np.testing.assert_allclose(group_yaw(points, group), yaw, atol=1e-12)
    np.testing.assert_allclose(centroid(points, group)[0], R[0] @ layout.mean(axis=0) + [1, 2, 0.1])


def test_stepcast_group_map_covers_the_robot():
    groups = GroupMap.stepcast().groups
    assert groups["hip"].labels == ("HIP1", "HIP2", "HIP3")
    assert groups["left_foot"].forward_to == ("LFOOT2",)


def test_circular_mean_wraps():
    assert circular_mean(np.array([np.pi - 0.1, -np.pi + 0.1])) == pytest.approx(
        np.pi, abs=1e-12
    ) or circular_mean(np.array([np.pi - 0.1, -np.pi + 0.1])) == pytest.approx(-np.pi, abs=1e-12)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[hip]\nmarkers = ['A', 'B']\n", "needs forward"),
        ("[hip]\nmarkers = []\n", "needs markers"),
        ("[tail]\nmarkers = ['A']\n", "unknown group"),
        ("[hip]\nmarkers = ['A', 'B']\nforward = { from = ['A'], to = ['C'] }\n", "not in markers"),
        ("[hip]\nmarkers = ['A', 'B']\nforward = { from = ['A'], to = ['B'] }\n", "lacks group"),
        ("hip = [", "not valid TOML"),
    ],
)
def test_bad_group_maps(tmp_path, text, match):
    path = tmp_path / "map.toml"
    path.write_text(text)
    with pytest.raises(RecordingError, match=match):
        GroupMap.from_toml(path)
