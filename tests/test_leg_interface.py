import numpy as np
import pytest

from stepcast.gait.leg_interface import (
    EXTENSION,
    HIP_PITCH,
    KNEE,
    joints_to_leg,
    leg_to_joints,
)
from stepcast.robot.dimensions import NOMINAL
from stepcast.robot.kinematics import leg_forward_kinematics


def random_leg_poses(rng: np.random.Generator, n: int) -> np.ndarray:
    pose = np.empty((n, 6))
    pose[:, :5] = rng.uniform(-0.5, 0.5, (n, 5))
    pose[:, EXTENSION] = rng.uniform(0.0, 0.6, n)
    return pose


def test_round_trip_over_random_poses(rng):
    pose = random_leg_poses(rng, 2000)
    np.testing.assert_allclose(joints_to_leg(leg_to_joints(pose)), pose, atol=1e-12)


def test_inverse_then_forward_is_identity_on_joints(rng):
    pose = random_leg_poses(rng, 500)
    joints = leg_to_joints(pose)
    np.testing.assert_allclose(leg_to_joints(joints_to_leg(joints)), joints, atol=1e-12)


def _ankle_point(joints, dims):
    """The left ankle point: the sole pose moved back by the sole's offset in the foot frame."""
    sole, rotation = leg_forward_kinematics(joints, leg=0, dims=dims)
    return sole - rotation @ np.array([dims.foot_forward, 0.0, -dims.ankle_height])


def test_hip_to_ankle_distance_is_2L_times_one_minus_eta(rng):
    pose = random_leg_poses(rng, 500)
    joints = leg_to_joints(pose)
    dims = NOMINAL
    ankle = _ankle_point(joints, dims)
    hip = np.array([0.0, dims.hip_offset_y, -dims.hip_drop])
    distance = np.linalg.norm(ankle - hip, axis=-1)
    np.testing.assert_allclose(
        distance, 2 * dims.thigh_length * (1 - pose[:, EXTENSION]), atol=1e-12
    )


def test_leg_angle_is_the_direction_of_the_hip_to_ankle_axis(rng):
    pose = random_leg_poses(rng, 300)
    pose[:, 0] = 0.0  # pure pitch: the axis must point (-sin pitch, 0, -cos pitch) after yaw
    pose[:, 2] = 0.0
    dims = NOMINAL
    ankle = _ankle_point(leg_to_joints(pose), dims)
    hip = np.array([0.0, dims.hip_offset_y, -dims.hip_drop])
    axis = (ankle - hip) / np.linalg.norm(ankle - hip, axis=-1, keepdims=True)
    expected = np.stack([-np.sin(pose[:, 1]), np.zeros(300), -np.cos(pose[:, 1])], axis=-1)
    np.testing.assert_allclose(axis, expected, atol=1e-12)


def test_soles_level_at_zero_foot_angles(rng):
    pose = random_leg_poses(rng, 500)
    pose[:, 3:5] = 0.0
    for leg in (0, 1):
        _, R = leg_forward_kinematics(leg_to_joints(pose), leg=leg)
        # The sole's normal is the trunk's z axis: the sole is parallel to the trunk's ground plane.
        np.testing.assert_allclose(R[:, :, 2], np.tile([0.0, 0.0, 1.0], (500, 1)), atol=1e-12)


def test_sign_convention_is_pinned():
    joints = leg_to_joints([0.0, 0.2, 0.0, 0.0, 0.0, 0.3])
    a = np.arccos(0.7)
    assert joints[KNEE] == pytest.approx(2 * a)  # positive knee is flexion
    assert joints[HIP_PITCH] == pytest.approx(0.2 - a)
    sole, _ = leg_forward_kinematics(leg_to_joints([0.0, 0.3, 0.0, 0.0, 0.0, 0.0]), leg=0)
    assert sole[0] < -0.05  # positive leg pitch swings the foot backward
    sole, _ = leg_forward_kinematics(leg_to_joints([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]), leg=0)
    assert sole[1] > NOMINAL.hip_offset_y + 0.05  # positive roll moves the foot left


@pytest.mark.parametrize("ratio", [0.7, 1.0013636, 1.4])
def test_unequal_segments_round_trip_and_place_the_ankle_on_the_leg_line(rng, ratio):
    """With thigh a = ratio x shank b, the hip-to-ankle line has length (a + b)(1 - eta) and
    points along the leg angle's pitch, whatever the ratio (planar leg: roll and yaw 0)."""
    pose = random_leg_poses(rng, 500)
    np.testing.assert_allclose(joints_to_leg(leg_to_joints(pose, ratio), ratio), pose, atol=1e-12)
    pose[:, :3] = 0.0
    pose[:, 1] = rng.uniform(-0.5, 0.5, 500)  # pitch
    q = leg_to_joints(pose, ratio)
    a, b = ratio / (1 + ratio), 1 / (1 + ratio)
    thigh = q[:, HIP_PITCH]
    shank = thigh + q[:, KNEE]
    # positive pitch swings the foot back (-x); z down
    ankle = np.column_stack(
        [-a * np.sin(thigh) - b * np.sin(shank), -a * np.cos(thigh) - b * np.cos(shank)]
    )
    np.testing.assert_allclose(np.hypot(*ankle.T), 1 - pose[:, EXTENSION], atol=1e-12)
    np.testing.assert_allclose(np.arctan2(-ankle[:, 0], -ankle[:, 1]), pose[:, 1], atol=1e-12)


def test_ratio_one_is_the_papers_leg_bit_for_bit(rng):
    from stepcast.gait.leg_interface import segment_angles

    pose = random_leg_poses(rng, 200)
    np.testing.assert_array_equal(leg_to_joints(pose, 1.0), leg_to_joints(pose))
    thigh, shank = segment_angles(1 - pose[:, EXTENSION], 1.0)
    np.testing.assert_allclose(thigh, shank, atol=1e-12)
    np.testing.assert_allclose(thigh, np.arccos(1 - pose[:, EXTENSION]), atol=1e-12)
