import dataclasses

import numpy as np
import pytest

from stepcast.errors import ModelFileError, NotFittedError, StepcastError
from stepcast.gait.control import GaitConfig, exchange_leg_poses
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.gait.leg_interface import leg_to_joints
from stepcast.geometry import rot_y, yaw_of
from stepcast.predict import (
    CommandedPredictor,
    KinematicPredictor,
    LearnedPredictor,
    LinearFootstepModel,
    ScaledCommandPredictor,
    leg_angle_features,
    load_model,
    save_model,
)
from stepcast.predict.base import footstep_errors as errors
from stepcast.robot.kinematics import feet_forward_kinematics
from stepcast.robot.markers import foot_centroid_offset
from stepcast.step_transform import step_transform

GAIT = GaitConfig()


def random_commands(rng, n=300):
    return rng.uniform(-1, 1, (n, 3)), rng.integers(0, 2, n)


def test_kinematic_predictor_is_the_nominal_forward_kinematics(rng):
    g, leg = random_commands(rng, 50)
    q = KinematicPredictor(GAIT).predict(g, leg)
    for i in range(len(g)):
        poses = exchange_leg_poses(g[i], leg[i], GAIT)
        p, R = feet_forward_kinematics(leg_to_joints(poses))
        level = rot_y(GAIT.trunk_lean)
        c = [level @ (p[k] + R[k] @ foot_centroid_offset(k)) for k in (LEFT, RIGHT)]
        swing, support = leg[i], 1 - leg[i]
        np.testing.assert_allclose(q[i, :2], (c[swing] - c[support])[:2], atol=1e-12)
        np.testing.assert_allclose(q[i, 2], yaw_of(level @ R[swing]), atol=1e-12)


def test_mirrored_steps_are_mirrored_predictions(rng):
    g, _ = random_commands(rng, 100)
    kin = KinematicPredictor(GAIT)
    left = kin.predict(g, np.full(100, LEFT))
    right = kin.predict(g * [1, -1, -1], np.full(100, RIGHT))
    np.testing.assert_allclose(right, left * [1, -1, -1], atol=1e-12)


def test_forward_command_steps_forward_and_left_steps_land_left():
    kin = KinematicPredictor(GAIT)
    q = kin.predict([[1.0, 0, 0], [0, 0, 0]], [LEFT, RIGHT])
    assert q[0, 0] > 0.08 and q[0, 1] > 0.1  # ahead and to the left of the right foot
    assert abs(q[1, 0]) < 1e-3 and q[1, 1] < -0.1


def test_fitted_lines_equal_least_squares(rng):
    X = rng.normal(0, 0.2, (200, 6))
    y = np.column_stack([0.5 * X[:, 1] + 0.01, -0.3 * X[:, 0] + 0.16, 0.9 * X[:, 2]]) + rng.normal(
        0, 1e-3, (200, 3)
    )
    model = LinearFootstepModel().fit(X, y)
    for axis, angle in enumerate((1, 0, 2)):
        A = np.column_stack([X[:, angle], np.ones(200)])
        coef, intercept = np.linalg.lstsq(A, y[:, axis], rcond=None)[0]
        assert model.coef_[axis] == pytest.approx(coef, abs=1e-12)
        assert model.intercept_[axis] == pytest.approx(intercept, abs=1e-12)
    assert model.score(X, y) > 0.99


def test_support_leg_angles_are_affine_in_the_stepping_leg_s(rng):
    """Why the lines take the stepping leg's angle alone: at the exchange the support leg's angle
    (and so swing minus support) is an affine function of it, so it adds nothing to a line."""
    g, leg = random_commands(rng)
    X = leg_angle_features(g, leg, GAIT)
    for angle in range(3):
        A = np.column_stack([X[:, angle], np.ones(len(X))])
        _, residual, *_ = np.linalg.lstsq(A, X[:, 3 + angle], rcond=None)
        assert residual.sum() < 1e-20 * len(X)  # exact up to rounding


def test_learned_predictor_recovers_the_kinematics_it_is_trained_on(rng):
    g, leg = random_commands(rng, 500)
    q = KinematicPredictor(GAIT).predict(g, leg)
    learned = LearnedPredictor(GAIT).fit(g, leg, q)
    position, yaw = errors(learned.footsteps(g, leg), step_transform(q))
    assert position.mean() < 0.005 and np.degrees(yaw.mean()) < 1.0  # the chain is near linear


def test_baselines(rng):
    g, leg = random_commands(rng)
    q = KinematicPredictor(GAIT).predict(g, leg)
    commanded = CommandedPredictor(GAIT).predict(np.zeros((2, 3)), [LEFT, RIGHT])
    assert commanded[0, 1] == pytest.approx(-commanded[1, 1])  # symmetric stance
    scaled = ScaledCommandPredictor().fit(g, leg, q)
    assert errors(scaled.footsteps(g, leg), step_transform(q))[0].mean() < 0.03


def test_not_fitted_and_too_few_steps():
    with pytest.raises(NotFittedError, match="call fit"):
        LinearFootstepModel().predict(np.zeros((1, 6)))
    with pytest.raises(StepcastError, match="too few"):
        LinearFootstepModel().fit(np.zeros((2, 6)), np.zeros((2, 3)))
    with pytest.raises(StepcastError, match="cannot be fitted"):
        LearnedPredictor(GAIT).fit(
            np.tile([0.5, 0, 0], (20, 1)), np.zeros(20, int), np.zeros((20, 3))
        )


def test_model_file_round_trip_and_configuration_check(tmp_path, rng):
    g, leg = random_commands(rng)
    q = KinematicPredictor(GAIT).predict(g, leg)
    learned = LearnedPredictor(GAIT).fit(g, leg, q)
    path = tmp_path / "model.json"
    save_model(path, learned, {"robot": "ariane", "steps": 300})
    loaded = load_model(path, GAIT)
    np.testing.assert_array_equal(loaded.predict(g, leg), learned.predict(g, leg))
    other = dataclasses.replace(GAIT, sagittal_gain=0.2)
    with pytest.raises(ModelFileError, match="fitted for configuration c"):
        load_model(path, other)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ModelFileError, match="not JSON"):
        load_model(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text('{"format": "something"}')
    with pytest.raises(ModelFileError, match="not a stepcast model"):
        load_model(tmp_path / "other.json")
