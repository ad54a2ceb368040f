"""A tennis ball in the MuJoCo world, seen by the capture, stepped on in closed loop (issue 29)."""

import math

import mujoco
import numpy as np
import pytest

from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import rotate
from stepcast.plan.ball import aim_behind, ball_side, ball_target, facing, step_on_ball
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.robot.individuals import ariane
from stepcast.robot.markers import foot_centroid_offset
from stepcast.sim.ball import NAME, TENNIS_BALL, add_ball
from stepcast.sim.mjcf import load_model
from stepcast.sim.walker import Landing, Walker


def test_the_tennis_ball_is_the_itfs():
    """Rules of Tennis, Appendix I: 6.54-6.86 cm, 56.0-59.4 g; a hollow shell's inertia lies
    between a thin shell's 2/3 m r^2 and a solid ball's 2/5 m r^2."""
    assert 0.0654 <= TENNIS_BALL.diameter <= 0.0686
    assert 0.056 <= TENNIS_BALL.mass <= 0.0594
    ratio = TENNIS_BALL.inertia / (TENNIS_BALL.mass * TENNIS_BALL.radius**2)
    assert 0.4 < ratio < 2 / 3


def _ball_world() -> tuple[mujoco.MjModel, mujoco.MjData, int]:
    spec = mujoco.MjSpec.from_string(
        '<mujoco><worldbody><geom name="floor" type="plane" size="0 0 0.05" '
        'friction="1 0.005 0.0001"/></worldbody></mujoco>'
    )
    add_ball(spec, TENNIS_BALL)
    model = spec.compile()
    return model, mujoco.MjData(model), mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, NAME)


def test_a_ball_at_rest_stays_and_a_rolling_ball_slows_to_a_stop():
    model, data, body = _ball_world()
    mujoco.mj_step(model, data, nstep=500)  # 1 s
    start = data.xpos[body].copy()
    assert np.isclose(data.xpos[body, 2], TENNIS_BALL.radius, atol=1e-3)  # on the floor
    mujoco.mj_step(model, data, nstep=500)
    assert np.allclose(data.xpos[body], start, atol=1e-4)
    # rolling at 1 m/s: rolling resistance stops it; without it, it would roll on for ever
    data.qvel[0] = 1.0
    data.qvel[4] = 1.0 / TENNIS_BALL.radius  # rolling, not sliding
    mujoco.mj_step(model, data, nstep=5000)  # 10 s
    rolled = data.xpos[body, 0] - start[0]
    assert 0.2 < rolled < 5.0
    assert abs(data.qvel[0]) < 0.01


def test_the_robot_with_a_ball_far_away_walks_as_without_it():
    """The ball adds bodies to the model but nothing to the robot's physics: a walk's footsteps
    are the same to rounding (the contact solver's sums run over more degrees of freedom)."""
    with_ball, without = Walker(ariane(), ball=TENNIS_BALL), Walker(ariane())
    assert load_model(ariane(), ball=TENNIS_BALL).nq == load_model(ariane()).nq + 7
    for _ in range(8):
        a, b = with_ball.step([0.5, 0.0, 0.2]), without.step([0.5, 0.0, 0.2])
        assert a.leg == b.leg
        assert np.allclose(a.pose, b.pose, atol=1e-9)
        assert not a.touched_ball and not a.on_ball


def test_the_floor_force_is_what_the_touch_sensors_read_while_the_ball_is_untouched():
    """With a ball in the world, touch-downs are read from the soles' floor contacts (a ball
    pressed against a sole is none); while nothing touches the ball, that is the touch
    sensors' reading, tick by tick through a walk."""
    walker = Walker(ariane(), ball=TENNIS_BALL)
    contacts = walker._contacts
    assert contacts is not None
    landed = 0
    for _ in range(300):
        landed += len(walker.tick([0.6, 0.2, -0.3]))
        sensors = walker.body.contact_force()
        assert np.allclose(contacts.floor_force(walker.body.data), sensors, rtol=1e-9, atol=1e-9)
    assert landed > 5


@pytest.fixture(scope="module")
def settled() -> Walker:
    return Walker(ariane(), ball=TENNIS_BALL)


def test_the_capture_sees_the_ball_with_its_noise(settled):
    walker = settled.clone(np.random.default_rng(1))
    walker.place_ball(0.4, -0.1)
    assert np.allclose(walker.ball_true(), [0.4, -0.1], atol=1e-9)
    seen = np.array([walker.ball_seen() for _ in range(200)])
    assert np.allclose(seen.mean(axis=0), [0.4, -0.1], atol=2e-4)
    assert 0.3 * walker.noise < seen.std(axis=0).min() < 3 * walker.noise


def test_walking_into_the_ball_touches_it_and_the_landing_says_so(settled):
    """Walking straight at a ball in front of the left foot: a step touches it and pushes it
    forward; a ball that nothing reaches is never touched."""
    walker = settled.clone()
    feet = walker.feet()
    walker.place_ball(feet[LEFT, 0] + 0.2, feet[LEFT, 1])
    landings = [walker.step([0.5, 0.0, 0.0]) for _ in range(12)]
    assert any(step.touched_ball for step in landings)
    assert walker.ball_true()[0] > feet[LEFT, 0] + 0.25  # pushed ahead
    walker = settled.clone()
    walker.place_ball(-0.5, 0.0)  # behind the robot
    assert not any(walker.step([0.5, 0.0, 0.0]).touched_ball for _ in range(12))


def test_the_ball_target_puts_the_sole_behind_the_ball_by_the_aim():
    centroid = np.array([-0.003, 0.02])
    behind = aim_behind(0.12, TENNIS_BALL.radius)
    assert math.isclose(behind, 0.06 + TENNIS_BALL.radius - 0.02)
    for yaw in (0.0, 1.0, -2.5):
        t = ball_target([1.0, 2.0], yaw, centroid, behind)
        sole = t[:2] - np.array(
            [
                math.cos(yaw) * centroid[0] - math.sin(yaw) * centroid[1],
                math.sin(yaw) * centroid[0] + math.cos(yaw) * centroid[1],
            ]
        )
        assert np.allclose(sole + behind * np.array([math.cos(yaw), math.sin(yaw)]), [1.0, 2.0])
        assert t[2] == yaw


def test_the_robot_faces_the_ball_and_the_foot_on_its_side_is_chosen():
    feet = np.array([[0.0, 0.05, 0.0], [0.0, -0.05, 0.0]])
    assert math.isclose(facing(feet, [1.0, 1.0]), math.pi / 4)
    assert ball_side(feet, [1.0, 0.3], 0.3) == LEFT
    assert ball_side(feet, [1.0, -0.3], -0.3) == RIGHT


def _to_left_landing(walker: Walker) -> list[Landing]:
    """Steps forward until the left foot lands."""
    steps = [walker.step([0.5, 0.0, 0.0])]
    while steps[-1].leg != LEFT:
        steps.append(walker.step([0.5, 0.0, 0.0]))
    return steps


def test_a_foot_that_comes_down_on_the_ball_lands_on_it(settled):
    """The left foot's next landing, walked once with the ball out of the way: with the ball
    where that foot's toe comes down 1 cm into it, the landing is on the ball and nothing
    touched it before; with the ball a foot's width to the side, nothing touches it."""
    free = _to_left_landing(settled.clone())
    x, y, yaw = free[-1].pose
    sole = np.array([x, y]) - rotate(foot_centroid_offset(LEFT)[:2], yaw)
    ahead = np.array([math.cos(yaw), math.sin(yaw)])
    reach = settled.individual.dimensions.foot_length / 2 + TENNIS_BALL.radius - 0.01
    walker = settled.clone()
    walker.place_ball(*(sole + reach * ahead))
    steps = _to_left_landing(walker)
    assert len(steps) == len(free)
    assert steps[-1].on_ball and steps[-1].touched_ball
    assert not any(s.touched_ball for s in steps[:-1])
    walker = settled.clone()
    walker.place_ball(*(sole + reach * ahead + 0.1 * np.array([-ahead[1], ahead[0]])))
    assert not any(s.touched_ball for s in _to_left_landing(walker))


def test_a_walk_onto_the_ball_re_plans_to_where_the_ball_is_seen(settled):
    """In closed loop with the kinematic model, a ball 0.8 m ahead and to the left: the walk
    ends on the ball or at the planner's last step, its target is the ball's as last seen, its
    target foot lands within 5 cm of that, and its touches are the steps that touched the ball
    before the last. (Whether the foot comes down on it is the report's question, over 100
    placements.)"""
    individual = settled.individual
    planner = FootstepPlanner(FootstepModel(KinematicPredictor(individual.gait), individual.gait))
    walker = settled.clone(np.random.default_rng(3))
    walker.place_ball(0.8, 0.3)
    landings: list[Landing] = []
    step = walker.step
    walker.step = lambda command: landings.append(step(command)) or landings[-1]  # type: ignore[method-assign]
    centroids = [foot_centroid_offset(leg)[:2] for leg in range(2)]
    behind = aim_behind(individual.dimensions.foot_length, TENNIS_BALL.radius)
    walk = step_on_ball(walker, planner, centroids, behind=behind)
    assert walk.ball and not walk.fell and 5 < walk.steps < 60
    assert len(landings) == walk.steps
    assert walk.on_ball == landings[-1].on_ball == walk.hit
    assert walk.touches == sum(s.touched_ball for s in landings[:-1])
    expected = ball_target(walker.ball_true(), walk.target[2], centroids[walk.target_leg], behind)
    if not landings[-1].touched_ball:  # the ball lies where it was last seen
        assert np.allclose(walk.target, expected, atol=5 * walker.noise)
    assert walk.position_error < 0.05
    assert ("came down on" if walk.hit else "missed") in walk.describe()
