import dataclasses

import mujoco
import numpy as np
import pytest

from stepcast.gait.cpg import LEGS
from stepcast.gait.leg_interface import leg_to_joints
from stepcast.geometry import rot_x, rot_y, rot_z, yaw_of
from stepcast.robot import skeleton
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import feet_forward_kinematics, joint_angles
from stepcast.robot.skeleton import (
    REACHED,
    LegChain,
    Skeleton,
    chain_forward_kinematics,
    closed_form,
    sole_targets,
    solve_chain,
)
from stepcast.sim.mjcf import ModelIndex, load_model


@pytest.fixture(scope="module")
def nominal_model():
    model = load_model(Individual("nominal"))
    return model, ModelIndex.of(model)


def test_forward_kinematics_matches_mujoco_to_1e9(nominal_model, rng):
    model, index = nominal_model
    assert np.all(index.gear_qpos == -1)  # the nominal robot has no gear play
    data = mujoco.MjData(model)
    joints = rng.uniform(-0.8, 0.8, (200, 2, 6))
    joints[..., 3] = rng.uniform(0.0, 2.0, (200, 2))  # knee
    p_fk, R_fk = feet_forward_kinematics(joints)
    for k in range(len(joints)):
        data.qpos[:] = model.qpos0
        # a random trunk pose: FK is relative to the trunk, so it must not matter
        data.qpos[:3] = rng.normal(0, 1, 3)
        quat = rng.normal(0, 1, 4)
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        data.qpos[index.servo_qpos] = joints[k].reshape(12)
        mujoco.mj_kinematics(model, data)
        R_trunk = data.xmat[index.trunk_body].reshape(3, 3)
        for leg in range(len(LEGS)):
            site = index.sole_sites[leg]
            p = R_trunk.T @ (data.site_xpos[site] - data.xpos[index.trunk_body])
            R = R_trunk.T @ data.site_xmat[site].reshape(3, 3)
            np.testing.assert_allclose(p_fk[k, leg], p, atol=1e-9)
            np.testing.assert_allclose(R_fk[k, leg], R, atol=1e-9)


def test_rotations_are_orthonormal_and_right_handed(rng):
    a = rng.uniform(-np.pi, np.pi, 50)
    for rot in (rot_x, rot_y, rot_z):
        R = rot(a)
        np.testing.assert_allclose(
            R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(rot_z(0.5)[:, 0], [np.cos(0.5), np.sin(0.5), 0.0])
    np.testing.assert_allclose(yaw_of(rot_z(a)), a, atol=1e-12)


# --- inverse kinematics through a chain that is not the closed form's (issue 28, item 2) ---


def _chain(order=(0, 1, 2, 3, 4, 5), tilt: float = 0.0) -> LegChain:
    """A made-up leg: the hip joints in ``order`` 2 cm apart, thigh and shank 0.1 m, the sole
    3 cm below the ankle; ``tilt`` [rad] leans the first hip joint's axis forward (about y)."""
    axes = {0: (0.0, 0.0, 1.0), 1: (1.0, 0.0, 0.0), 2: (0.0, 1.0, 0.0)}
    first = np.array(axes[order[0]])
    first = rot_y(tilt) @ first
    joint_axis = [first, *(axes[j] for j in order[1:3]), (0, 1, 0), (0, 1, 0), (1, 0, 0)]
    body_pos = [
        (0.0, 0.05, -0.05),
        (0, 0, -0.02),
        (0, 0, -0.02),
        (0, 0, -0.1),
        (0, 0, -0.1),
        (0, 0, 0),
    ]
    return LegChain(
        body_pos=body_pos,
        body_quat=[(1.0, 0.0, 0.0, 0.0)] * 6,
        joint_pos=[(0.0, 0.0, 0.0)] * 6,
        joint_axis=joint_axis,
        sole_pos=(0.01, 0.0, -0.03),
        order=order,
    )


def _poses(rng, n):
    poses = np.empty((n, 6))
    poses[:, :5] = rng.uniform(-0.3, 0.3, (n, 5))
    poses[:, 5] = rng.uniform(0.02, 0.3, n)  # extension: a bent knee
    return poses


def test_the_leg_pose_means_the_closed_forms_sole_pose_on_a_yaw_roll_pitch_hip(rng):
    """``sole_targets`` is where ``leg_to_joints``'s joints put the sole, on a leg whose hip axes
    meet at one point (the closed form's leg), and ``solve_chain`` finds those joints."""
    chain = dataclasses.replace(
        _chain(),
        body_pos=[(0.0, 0.05, -0.05), (0, 0, 0), (0, 0, 0), (0, 0, -0.1), (0, 0, -0.1), (0, 0, 0)],
    )
    assert closed_form(chain)
    poses = _poses(rng, 300)
    joints = leg_to_joints(poses)
    p, R = chain_forward_kinematics(joints, chain)
    p_t, R_t = sole_targets(poses, chain)
    np.testing.assert_allclose(p_t, p, atol=1e-15)  # the same algebra: rounding only
    np.testing.assert_allclose(R_t, R, atol=1e-15)
    solved, residual = solve_chain(p_t, R_t, chain, [0.0, 0.0, -0.2, 0.4, -0.2, 0.0])
    assert residual.max() < REACHED
    np.testing.assert_allclose(solved, joints, atol=1e-8)  # REACHED of a 0.2-m leg, in angles


@pytest.mark.parametrize(
    "chain",
    [
        _chain(order=(2, 1, 0, 3, 4, 5)),
        _chain(tilt=0.25),
        _chain(order=(1, 2, 0, 3, 4, 5), tilt=-0.3),
    ],
    ids=["pitch-roll-yaw hip", "yaw axis tilted 14 deg", "roll-pitch-yaw, roll tilted"],
)
def test_a_pure_leg_yaw_yaws_the_sole_and_moves_nothing_else(chain):
    """On chains where the closed form is wrong, the joints from ``joint_angles`` turn the sole
    about the vertical through the hip by the leg's yaw: position and attitude otherwise kept."""
    assert not closed_form(chain)
    dims = Skeleton(
        legs=(chain, chain), thigh_length=0.1, shank_length=0.1, leg_length=0.25,
        foot_length=0.1, foot_width=0.05, servo_speed=5.0,
    )  # fmt: skip
    pose = np.array([0.05, -0.1, 0.0, 0.0, -0.05, 0.08])  # a standing leg: bent, leaning
    yaws = np.linspace(-0.6, 0.6, 13)
    poses = np.broadcast_to(pose, (13, 2, 6)).copy()
    poses[..., 2] = yaws[:, None]
    joints, unreachable = joint_angles(poses, 1.0, dims)
    assert not unreachable.any()
    p, R = feet_forward_kinematics(joints, dims)
    hip = skeleton._zero_pose(chain)[2][2]  # the hip pitch axis's anchor, legs straight
    p0, R0 = p[6, 0], R[6, 0]  # yaw 0
    for k, yaw in enumerate(yaws):
        np.testing.assert_allclose(p[k, 0] - hip, rot_z(yaw) @ (p0 - hip), atol=1e-6)
        np.testing.assert_allclose(R[k, 0], rot_z(yaw) @ R0, atol=1e-6)
    # the closed form's joints on this chain are off: the test fails without the solver
    p_cf, _ = chain_forward_kinematics(leg_to_joints(poses[:, 0]), chain)
    assert np.abs(p_cf - p[:, 0]).max() > 1e-3


def test_an_unreachable_pose_is_counted_and_its_joints_reach_the_nearest_pose(rng):
    """A leg asked to stretch past straight (a negative extension) cannot: it is flagged, and
    its joints are a least-squares minimum of the weighted error (no small move that keeps the
    knee from bending backward does better)."""
    chain = _chain(order=(2, 1, 0, 3, 4, 5))
    pose = np.array([0.05, -0.1, 0.1, 0.0, -0.05, -0.05])
    p_t, R_t = sole_targets(pose, chain)
    q, residual = solve_chain(p_t, R_t, chain, leg_to_joints([*pose[:5], 0.05]))
    assert residual > REACHED and np.isfinite(q).all()

    def error(joints):
        p, R = chain_forward_kinematics(joints, chain)
        E = R_t @ R.T
        turn = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        return np.sum(((p_t - p) / 0.24) ** 2) + np.sum(turn**2)

    best = error(q)
    assert 0.0 <= q[3] < 1e-9  # straight (its last step's rounding depends on the BLAS kernels)
    for dq in rng.normal(0, 1e-3, (200, 6)):
        moved = q + dq
        moved[3] = max(moved[3], 0.0)
        assert error(moved) >= best - 1e-12
