"""Stepping on a ball (issue 29): the paper's question whether its accuracy "is enough for a
step planning algorithm to hit a small target such as a tennis ball", asked of a real ball.

The target is the foot pose that puts the sole's centre over the ball's centre, facing along the
line from the robot's stance to the ball where the walk starts. The ball moves when the robot
touches it, so the walk re-reads the ball before every step (``closed_loop.walk_to`` with
``moving``). Which foot: the planner forecasts the steps of both with its own model and takes
the one that needs fewer; the naive controller, which has no model, the foot on the ball's side.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import Pose, midpose, rotate
from stepcast.plan.closed_loop import SteppingRobot, Walk, walk_to
from stepcast.plan.planner import FootstepPlanner

#: How far the landing foot's toe reaches into the ball, were the ball not there [m]. The ball
#: (6.7 cm) is taller than these robots lift a foot (the OP3 about 1.8 cm): no foot can come
#: down on top of it, so the foot is aimed to meet it with its front while it comes down.
#: Chosen on placements of seed 5 (``tools/ball_aim.py``; docs/planning.md has the table).
TOE_OVERLAP = 0.02


def aim_behind(foot_length: float, ball_radius: float) -> float:
    """How far behind the ball's centre the landing foot's sole centre is aimed [m]."""
    return foot_length / 2 + ball_radius - TOE_OVERLAP


class BallRobot(SteppingRobot, Protocol):
    """A robot with a ball in its world that its motion capture sees (``sim.walker.Walker``)."""

    def ball_seen(self) -> NDArray[np.float64]:
        """The ball's centre (x, y) [m], as measured now."""
        ...


def ball_target(
    ball: ArrayLike, yaw: float, centroid: ArrayLike, behind: float = 0.0
) -> NDArray[np.float64]:
    """The foot pose (marker centroid, world) whose sole centre is ``behind`` [m] behind
    ``ball`` (x, y), heading ``yaw``; ``centroid``: the marker centroid from the sole centre,
    foot frame (x, y) [m]."""
    offset = np.asarray(centroid, dtype=np.float64)[:2] - np.array([behind, 0.0])
    x, y = np.asarray(ball, dtype=np.float64)[:2] + rotate(offset, yaw)
    return np.array([x, y, yaw])


def facing(feet: NDArray[np.float64], ball: ArrayLike) -> float:
    """The heading from the midpoint of the feet to the ball [rad]."""
    stance: Pose = midpose(tuple(feet[0]), tuple(feet[1]))
    b = np.asarray(ball, dtype=np.float64)
    return math.atan2(b[1] - stance[1], b[0] - stance[0])


def ball_side(feet: NDArray[np.float64], ball: ArrayLike, yaw: float) -> int:
    """The foot on the ball's side of the stance's heading (left where the ball is to the left
    of the robot's own heading, the mean of its feet's)."""
    stance = midpose(tuple(feet[0]), tuple(feet[1]))
    b = np.asarray(ball, dtype=np.float64)
    left = -math.sin(stance[2]) * (b[0] - stance[0]) + math.cos(stance[2]) * (b[1] - stance[1])
    return LEFT if left >= 0.0 else RIGHT


def choose_foot(
    planner: FootstepPlanner | None,
    robot: SteppingRobot,
    ball: ArrayLike,
    yaw: float,
    centroids: NDArray[np.float64],
    behind: float = 0.0,
) -> int:
    """The foot to put on the ball: with a planner, the one its plan from here reaches in fewer
    steps (the foot on the ball's side where both need as many); without, the foot on its side."""
    feet = robot.feet()
    side = ball_side(feet, ball, yaw)
    if planner is None:
        return side
    support = 1 - robot.swing_leg
    steps = {}
    for leg in (LEFT, RIGHT):
        target = ball_target(ball, yaw, centroids[leg], behind)
        steps[leg] = len(planner.plan(feet, support, robot.g, target, leg, check=False))
    return side if steps[LEFT] == steps[RIGHT] else min(steps, key=steps.__getitem__)


def step_on_ball(
    robot: BallRobot,
    planner: FootstepPlanner | None,
    centroids: ArrayLike,
    leg: int | None = None,
    behind: float = 0.0,
) -> Walk:
    """Walk ``robot`` to bring a foot down on the ball, re-planned from every measured footstep
    and the ball as measured before each step; ``centroids`` (2, 2): each foot's marker centroid
    from its sole centre, foot frame [m]; ``leg``: the foot (``choose_foot`` when None). The
    walk's ``hit`` is the chosen foot coming down on the ball; it ends there, at the planner's
    final step (or the naive controller's), or after ``closed_loop.MAX_STEPS``."""
    centroids = np.asarray(centroids, dtype=np.float64)
    ball = robot.ball_seen()
    yaw = facing(robot.feet(), ball)
    leg = choose_foot(planner, robot, ball, yaw, centroids, behind) if leg is None else leg

    def target_now() -> NDArray[np.float64]:
        return ball_target(robot.ball_seen(), yaw, centroids[leg], behind)

    start = ball_target(ball, yaw, centroids[leg], behind)
    return walk_to(robot, planner, start, leg, moving=target_now, onto_ball=True)
