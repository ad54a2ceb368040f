"""SE(2) poses, angles and quaternions: one copy each, checked against each other."""

import math

import numpy as np

from stepcast.geometry import (
    compose,
    dead_reckon,
    midpose,
    quat_rotate,
    quat_yaw,
    relative,
    relative_pose,
    rot_z,
    wrap_angle,
)


def poses(rng, n):
    return np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(-math.pi, math.pi, n)])


def test_wrap_angle_floats_and_arrays_agree(rng):
    angles = rng.uniform(-20, 20, 1000)
    wrapped = wrap_angle(angles)
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    assert [wrap_angle(float(a)) for a in angles] == list(wrapped)
    assert isinstance(wrap_angle(1.0), float) and wrap_angle(math.pi) == -math.pi


def test_compose_and_relative_are_inverse_and_match_the_array_form(rng):
    for frame, pose in zip(poses(rng, 200), poses(rng, 200), strict=True):
        local = relative(frame, pose)
        np.testing.assert_allclose(compose(frame, local), pose, atol=1e-12)
        expected = relative_pose(frame[:2], frame[2], pose[:2], pose[2])
        np.testing.assert_allclose(local, expected, atol=1e-12)


def test_midpose_and_dead_reckoning(rng):
    a, b = np.array([0.0, 0.0, 3.0]), np.array([1.0, 2.0, -3.0])  # headings across the seam
    mid = midpose(a, b)
    np.testing.assert_allclose(mid[:2], [0.5, 1.0], atol=1e-12)
    assert abs(wrap_angle(float(mid[2] - math.pi))) < 1e-12
    steps = poses(rng, 20) * [0.1, 0.1, 0.2]
    pose = np.array([0.3, -0.2, 0.5])
    for step in steps:
        pose = compose(pose, step)
    xy, heading = dead_reckon([0.3, -0.2], 0.5, steps)
    np.testing.assert_allclose(xy, pose[:2], atol=1e-12)
    assert wrap_angle(float(heading)) == pytest_approx(pose[2])


def pytest_approx(value):
    import pytest

    return pytest.approx(value, abs=1e-12)


def test_quaternions(rng):
    yaw = rng.uniform(-math.pi, math.pi, 50)
    quat = np.column_stack([np.cos(yaw / 2), np.zeros(50), np.zeros(50), np.sin(yaw / 2)])
    np.testing.assert_allclose(quat_yaw(quat), yaw, atol=1e-12)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(
        quat_rotate(quat, v), np.einsum("nij,nj->ni", rot_z(yaw), v), atol=1e-12
    )
