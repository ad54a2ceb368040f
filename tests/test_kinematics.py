import mujoco
import numpy as np
import pytest

from stepcast.gait.cpg import LEGS
from stepcast.geometry import rot_x, rot_y, rot_z, yaw_of
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import feet_forward_kinematics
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
