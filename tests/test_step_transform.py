import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from stepcast.geometry import relative_pose, rotate
from stepcast.step_transform import inverse_step_transform, step_transform

footsteps = arrays(
    np.float64,
    (20, 3),
    elements=st.floats(-1.5, 1.5, allow_nan=False, allow_infinity=False),
)


@given(footsteps)
def test_inverse_undoes_the_transform(q):
    np.testing.assert_allclose(inverse_step_transform(step_transform(q)), q, atol=1e-12)
    np.testing.assert_allclose(step_transform(inverse_step_transform(q)), q, atol=1e-12)


def test_with_feet_symmetric_about_the_trunk_T_gives_the_true_footstep(rng):
    """Composed with true foot poses: the support foot's yaw is -theta relative to the trunk."""
    n = 200
    trunk_yaw = rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-0.4, 0.4, n)
    support_xy = rng.normal(0, 1, (n, 2))
    q_xy = rng.uniform(-0.2, 0.2, (n, 2))
    swing_xy = support_xy + rotate(q_xy, trunk_yaw)
    q = np.column_stack([q_xy, theta])
    true_p = relative_pose(support_xy, trunk_yaw - theta, swing_xy, trunk_yaw + theta)
    np.testing.assert_allclose(step_transform(q), true_p, atol=1e-12)


def test_pure_rotation_example():
    p = step_transform([0.1, 0.0, np.pi / 4])
    np.testing.assert_allclose(p, [0.1 / np.sqrt(2), 0.1 / np.sqrt(2), np.pi / 2], atol=1e-15)
