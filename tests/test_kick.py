"""Other robots on the field, paths around them, and kicking a KidSize ball toward a goal
(issue 29)."""

import json
import math

import numpy as np
import pytest

from stepcast.cli import main
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.kick import OFFSETS, approaches, forecast_steps, staging_target
from stepcast.plan.planner import FootstepPlanner
from stepcast.plan.route import blocked, clear, fit, inflate, inside, route, routes
from stepcast.predict.kinematic import KinematicPredictor
from stepcast.report.kick import KickInputError, kick_once, random_kicks, read_obstacles
from stepcast.robot.individuals import ariane
from stepcast.sim.ball import KIDSIZE_BALL
from stepcast.sim.obstacles import MAX_SPEED, PATROL, RADIUS, Obstacle
from stepcast.sim.walker import Walker


def _legs_clear(start, via, circles) -> bool:
    points = np.vstack([start, via])
    return not blocked(points[:-1], points[1:], circles).any()


def test_a_route_is_the_goal_where_nothing_is_in_the_way():
    circles = np.array([[1.0, 1.0, 0.3]])
    assert route((0, 0), (2, 0), circles).tolist() == [[2.0, 0.0]]
    assert route((0, 0), (2, 0), np.zeros((0, 3))).tolist() == [[2.0, 0.0]]


def test_a_route_goes_around_every_circle_and_is_shortest_either_way():
    rng = np.random.default_rng(4)
    for _ in range(30):
        circles = np.column_stack([rng.uniform(0.4, 1.6, (3, 2)), rng.uniform(0.1, 0.3, 3)])
        start, goal = np.array([0.0, 0.0]), np.array([2.0, 2.0])
        via = route(start, goal, circles)
        assert np.allclose(via[-1], goal)
        assert _legs_clear(start, via, fit(circles, start, goal))
        # at most the length of going around the circles' bounding box
        length = np.hypot(*np.diff(np.vstack([start, via]), axis=0).T).sum()
        assert length <= 4.0 + 1e-9
    # one circle on the line: the path bends round it, the same length either side
    via = route((0, 0), (2, 0), np.array([[1.0, 0.0, 0.3]]))
    assert len(via) > 1 and np.abs(via[:-1, 1]).min() > 0.3


def test_routes_to_several_goals_are_each_goals_route():
    circles = np.array([[1.0, 0.0, 0.3], [1.5, 0.8, 0.25]])
    goals = np.array([[2.0, 0.1], [2.2, 1.4], [0.3, 1.5]])
    for one, many in zip(goals, routes((0, 0), goals, circles), strict=True):
        # one graph for all shrinks circles for every goal; these hold none of them
        np.testing.assert_allclose(route((0, 0), one, circles), many)


def test_circles_over_the_start_or_the_goal_shrink_to_leave_them_out():
    circles = np.array([[0.1, 0.0, 0.3], [2.0, 0.1, 0.3], [1.0, 1.0, 0.2]])
    fitted = fit(circles, (0, 0), (2, 0))
    assert not inside((0, 0), fitted).any() and not inside((2, 0), fitted).any()
    assert fitted[2, 2] == 0.2  # one that holds neither keeps its size
    assert np.allclose(route((0, 0), (2, 0), circles)[-1], (2, 0))


def test_where_robots_close_the_way_the_route_is_the_straight_line():
    """A goal inside a ring of circles has no path around them: the walk goes straight on
    (and counts what it touches) rather than stopping (a reproduce run stopped on one)."""
    angles = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    ring = np.column_stack([2 + np.cos(angles), np.sin(angles), np.full(12, 0.35)])
    assert route((0, 0), (2, 0), ring).tolist() == [[2.0, 0.0]]


def test_the_scalar_segment_check_agrees_with_the_array_one():
    rng = np.random.default_rng(1)
    circles = np.column_stack([rng.uniform(-1, 1, (4, 2)), rng.uniform(0.05, 0.5, 4)])
    a, b = rng.uniform(-1.5, 1.5, (500, 2)), rng.uniform(-1.5, 1.5, (500, 2))
    found = blocked(a, b, circles)
    assert 50 < found.sum() < 450  # both kinds
    assert [not clear(p, q, circles.tolist()) for p, q in zip(a, b, strict=True)] == list(found)


@pytest.fixture(scope="module")
def planner() -> FootstepPlanner:
    robot = ariane()
    return FootstepPlanner(
        FootstepModel(KinematicPredictor(robot.gait, robot.dimensions), robot.gait)
    )


@pytest.fixture(scope="module")
def standing() -> Walker:
    return Walker(ariane().with_feedback(), ball=KIDSIZE_BALL, obstacles=3)


def test_a_plan_around_obstacles_keeps_its_footsteps_off_them(planner, standing):
    """Three robots between the start and the target: every planned footstep's sole stays
    outside each of them (its centroid farther than the obstacle's radius and half the sole's
    diagonal), and the plan still puts the foot on the target."""
    feet = standing.feet()
    others = np.array([[0.7, 0.0], [1.3, 0.25], [1.0, -0.45]])
    circles = inflate(others, RADIUS, 0.05, standing.radius)
    target = (2.0, 0.0, 0.0)
    steps = planner.plan(feet, 0, np.zeros(3), target, 1, circles=circles)
    assert steps[-1].final
    poses = np.array([s.pose for s in steps])
    near = np.hypot(poses[:, None, 0] - others[None, :, 0], poses[:, None, 1] - others[None, :, 1])
    sole = math.hypot(ariane().dimensions.foot_length / 2, 0.035)
    assert near.min() > RADIUS + sole
    # without them the same plan walks straight through the first
    straight = np.array([s.pose for s in planner.plan(feet, 0, np.zeros(3), target, 1)])
    assert np.hypot(*(straight[:, :2] - others[0]).T).min() < RADIUS


def test_an_obstacle_walks_to_and_fro_and_refuses_to_run():
    o = Obstacle(1.0, 2.0, MAX_SPEED, 0.0)
    assert o.at(0.0) == (1.0, 2.0)
    assert o.at(PATROL / MAX_SPEED) == pytest.approx((1.0 + PATROL, 2.0))
    assert o.at(3 * PATROL / MAX_SPEED) == pytest.approx((1.0 - PATROL, 2.0))
    assert o.at(4 * PATROL / MAX_SPEED) == pytest.approx((1.0, 2.0))
    assert Obstacle(1.0, 2.0).at(10.0) == (1.0, 2.0)
    with pytest.raises(ValueError, match="at most"):
        Obstacle(0.0, 0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        Obstacle(float("nan"), 0.0)


def test_the_walker_knows_when_the_robot_touches_an_obstacle(standing):
    """Walking into a robot 0.4 m ahead touches it (the simulator's contacts); the same walk
    with the robot 1 m to the side touches nothing. The capture sees each as it sees a marker."""
    for where, touches in (((0.4, 0.0), True), ((0.4, 1.0), False)):
        walker = standing.clone(np.random.default_rng(2))
        walker.place_obstacles([Obstacle(*where)])
        np.testing.assert_allclose(walker.obstacles_seen(), [where], atol=0.003)
        touched = False
        for _ in range(12):
            try:
                touched |= walker.step((0.6, 0.0, 0.0)).touched_obstacle
            except Exception:  # walking into it may topple the robot: it touched first
                break
        assert touched == touches
    walker = standing.clone()
    with pytest.raises(ValueError, match="3 obstacles"):
        walker.place_obstacles([Obstacle(5.0, float(k)) for k in range(4)])


def test_the_robot_reaches_about_as_far_as_its_feet(standing):
    """Its radius seen from above: ariane's widest part, standing, is her feet."""
    feet = standing.feet()
    half_width = np.hypot(*(feet[0, :2] - feet[1, :2])) / 2
    assert half_width < standing.radius < half_width + ariane().dimensions.foot_length


def test_a_kick_around_a_robot_rolls_the_ball_toward_the_goal(planner, standing):
    """A planned kick around a robot standing between the start and the ball: the kicking foot
    meets the ball, which rolls at least 0.5 m within 15 degrees of the goal's direction, and
    nothing of the robot touches the obstacle."""
    walker = standing.clone(np.random.default_rng(7))
    feedback = FootstepPlanner(
        FootstepModel(
            KinematicPredictor(walker.individual.gait, walker.individual.dimensions),
            walker.individual.gait,
        )
    )
    k = kick_once(walker, feedback, np.array([1.2, 0.0]), np.array([4.2, 0.6]),
                  [Obstacle(0.55, 0.0)])  # fmt: skip
    assert k.kicked and k.on_target and k.success, k.describe()
    assert k.walk.obstacle_touches == 0 and not k.fell
    assert k.approach.leg in (LEFT, RIGHT) and np.isfinite(k.approach.forecast)


def test_the_forecast_grows_with_the_distance_and_is_fast_to_ask(planner, standing):
    """Eight candidates in one call; a staging pose farther away forecasts more steps, and a
    detour around a robot more than the straight way."""
    feet, cents = standing.feet(), [o[:2] for o in standing.offsets]
    foot = ariane().dimensions.foot_length

    def forecast(ball, circles=None):
        cands = approaches(0.0)
        targets = [staging_target(ball, a.heading, cents[a.leg], foot, 0.07) for a in cands]
        legs = [a.leg for a in cands]
        return forecast_steps(planner.model, feet, standing.swing_leg, targets, legs, circles)

    near, far = forecast((0.8, 0.0)), forecast((1.8, 0.0))
    assert near.shape == (2 * len(OFFSETS),) and (far > near).all()
    detour = forecast((1.8, 0.0), inflate([[0.9, 0.0]], RADIUS, 0.05, standing.radius))
    assert (detour > far).all()


def test_drawn_kicks_keep_obstacles_off_the_start_the_ball_and_its_way():
    for ball, goal, obstacles in random_kicks(50, np.random.default_rng(9)):
        assert 0.5 <= np.hypot(*ball) <= 2.0 and np.isclose(np.hypot(*(goal - ball)), 3.0)
        assert len(obstacles) <= 3
        for o in obstacles:
            assert math.hypot(o.x - ball[0], o.y - ball[1]) >= 0.6 - 1e-9
            assert math.hypot(o.x, o.y) >= 0.35 - 1e-9


def test_an_obstacles_file_reads_standing_and_walking_robots(tmp_path):
    path = tmp_path / "o.toml"
    path.write_text("[[obstacle]]\nx = 0.6\ny = 0.1\n\n[[obstacle]]\nx = 1\ny = -0.3\nvy = 0.04\n")
    assert read_obstacles(path) == [Obstacle(0.6, 0.1), Obstacle(1.0, -0.3, 0.0, 0.04)]
    path.write_text("")
    assert read_obstacles(path) == []
    path.write_text("[[obstacle]]\nx = true\ny = 0\n")
    with pytest.raises(KickInputError, match="not a number"):
        read_obstacles(path)


def test_stepcast_kick_writes_the_kick_and_its_gif(tmp_path, capsys):
    """The command walks the naive controller (quickest here) to a ball around a robot; its
    folder holds kick.json and an animated kick.gif, and it prints the kick's one line."""
    from PIL import Image

    obstacles = tmp_path / "obstacles.toml"
    obstacles.write_text("[[obstacle]]\nx = 0.5\ny = 0.25\n")
    out = tmp_path / "kick"
    argv = ["kick", "--ball", "1.2,0", "--goal", "4,0.5", "--obstacles", str(obstacles),
            "--naive", "--feedback", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "kicked after" in said and str(out) in said
    doc = json.loads((out / "kick.json").read_text())
    assert doc["kicked"] and doc["obstacles"] == [{"x": 0.5, "y": 0.25, "vx": 0.0, "vy": 0.0}]
    assert doc["walked"] and doc["kicking_foot"] in ("left", "right")
    with Image.open(out / "kick.gif") as gif:
        assert gif.n_frames > 20
