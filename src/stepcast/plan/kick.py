"""Kicking a ball toward a goal with an in-walk kick, around obstacles (issue 29).

The kick is a step: the robot walks to a staging pose behind the ball, the kicking foot's toe a
few centimetres from it and both feet facing the kick's direction, then walks straight on, and
the kicking foot's swing meets the ball and pushes it on. Which foot, and which of a few
headings either side of the goal's direction (``OFFSETS``, well within the 15 degrees a kick
may be off), is chosen by forecasting the steps to each staging pose with the planner's own
model (``forecast_steps``); the naive controller, which has none, kicks straight at the goal
with the foot on the ball's side.

On the way, the stance keeps out of circles around the obstacles (other robots) and around the
ball itself (``route``), re-read with the ball before every step.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import FellError
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import midpose, wrap_angle
from stepcast.plan.ball import BallRobot, ball_side, ball_target
from stepcast.plan.closed_loop import MeasuredStep, Walk, walk_to
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FACE_GOAL, FootstepPlanner
from stepcast.plan.route import inflate, routes

#: the kick's headings tried either side of the direction from the ball to the goal [rad]
OFFSETS = tuple(math.radians(d) for d in (-1.5, -0.5, 0.5, 1.5))
#: [m]: from the kicking foot's toe to the ball at the staging pose, a run-up. On tuning seed 5
#: (15 kicks per robot, kinematic planner), with the other foot stepping first: 17.5 cm, 40 of
#: 45 successes and median rolls of 1.78, 1.28, 0.70 m (ariane, conny, the OP3); 15 cm, 37;
#: 20 cm with either foot first (as before), 38 and 1.22, 0.81, 0.57 m
KICK_GAP = 0.175
#: walking on through the ball, forward: the open-loop gait's command limit (``COMMAND_LIMIT``)
#: by default; a gait that can walk faster kicks harder (``kick_ball``'s ``forward``)
KICK_FORWARD = 0.6
KICK_STEPS = 8  # steps of walking on that may pass before the kicking foot meets the ball
CLEARANCE = 0.05  # [m]: what the robot keeps from an obstacle, on the planned path
#: a robot that moved more than ``MOVING`` [m] since the step before is walking: its circle
#: covers where it goes in the next ``AHEAD`` steps at that pace
MOVING, AHEAD = 0.004, 4
BALL_CLEARANCE = 0.03  # [m]: the same from the ball on the way to the staging pose
#: before the kick: steps on the spot until every command component is below ``SETTLED``, and
#: walks to the staging pose again (at most ``RESTAGE``) until the kicking foot stands within
#: ``STAGED`` [m] and ``STAGED_YAW`` [rad] of it
SETTLE_STEPS, SETTLED, RESTAGE = 6, 0.05, 2
STAGED, STAGED_YAW = 0.03, math.radians(5.0)
ROLL_STEPS = 16  # the most steps the robot walks on the spot while the ball rolls
STOPPED = 0.001  # [m]: a ball that moves less than this in a step has stopped
#: the kick's goals: within this of the goal's direction, rolling at least ``MIN_ROLL``
DIRECTION_TOLERANCE = math.radians(15.0)
MIN_ROLL = 0.5  # [m]


class KickRobot(BallRobot, Protocol):
    """A robot with a ball and other robots in its world that its capture sees
    (``sim.walker.Walker``)."""

    radius: float  # [m]: how far it reaches from its trunk's vertical axis, seen from above

    def obstacles_seen(self) -> NDArray[np.float64]:
        """Where the other robots stand (n, 2) [m], as measured now."""
        ...

    def ball_true(self) -> NDArray[np.float64]:
        """The ball's centre (x, y) [m], as the simulator (or a second capture) knows it."""
        ...


@dataclass(frozen=True)
class Approach:
    """A way to kick: the kicking foot and the kick's heading [rad]; with its forecast."""

    leg: int
    heading: float
    forecast: float = math.nan  # steps to its staging pose, as forecast


@dataclass
class Kick:
    """One kick: the walk to the staging pose, and what the ball did."""

    approach: Approach
    goal_direction: float  # [rad]: from the ball, as it lay at the start, to the goal
    walk: Walk
    kicked: bool = False  # the robot touched the ball while walking on through it
    direction: float = math.nan  # [rad]: the way the ball rolled, from the kick to its rest
    roll: float = 0.0  # [m]: how far it rolled
    steps: int = 0  # every step, the walk to the staging pose's and the kick's

    @property
    def fell(self) -> bool:
        return self.walk.fell

    @property
    def direction_error(self) -> float:
        return abs(float(wrap_angle(self.direction - self.goal_direction)))

    @property
    def deflection(self) -> float:
        """How far the ball left outward of the kick's heading [rad] (to the kicking foot's
        side: left of it for the left foot)."""
        side = 1.0 if self.approach.leg == LEFT else -1.0
        return side * float(wrap_angle(self.direction - self.approach.heading))

    @property
    def on_target(self) -> bool:
        """The ball rolled within ``DIRECTION_TOLERANCE`` of the goal's way, ``MIN_ROLL`` far."""
        return self.kicked and self.direction_error <= DIRECTION_TOLERANCE and self.roll >= MIN_ROLL

    @property
    def success(self) -> bool:
        """On target, touching no obstacle, without a fall."""
        return self.on_target and not self.fell and self.walk.obstacle_touches == 0

    def describe(self) -> str:
        if self.fell:
            return f"the robot fell after {self.walk.steps} steps"
        if not self.kicked:
            return f"reached the ball after {self.walk.steps} steps, but the kick missed it"
        touches = self.walk.obstacle_touches
        return (
            f"kicked after {self.steps} steps: the ball rolled {self.roll:.2f} m, "
            f"{math.degrees(self.direction_error):.1f} deg off the goal's direction "
            f"({'on target' if self.on_target else 'off target'}: "
            f"{math.degrees(DIRECTION_TOLERANCE):g} deg, {MIN_ROLL:g} m); "
            f"{touches} step{'s' if touches != 1 else ''} touched an obstacle"
        )


def staging_target(
    ball: ArrayLike, heading: float, centroid: ArrayLike, foot_length: float, ball_radius: float
) -> NDArray[np.float64]:
    """The kicking foot's pose (marker centroid, world) at the staging pose: its sole centre on
    the line through the ball along ``heading``, the toe ``KICK_GAP`` short of the ball."""
    return ball_target(ball, heading, centroid, foot_length / 2 + ball_radius + KICK_GAP)


def _trapezoid(effort: float, top: float, change: float) -> float:
    """Steps to cover ``effort`` (steps' worth of advance at a command of 1) from standing to
    standing, the command rising and falling by ``change`` a step to at most ``top``."""
    if effort <= top * top / change:
        return 2.0 * math.sqrt(effort / change)
    return effort / top + top / change


def forecast_steps(
    model: FootstepModel,
    feet: NDArray[np.float64],
    swing_leg: int,
    targets: ArrayLike,
    target_legs: ArrayLike,
    circles: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The steps the planner's walk from ``feet`` (``swing_leg`` stepping first) to put each of
    ``target_legs`` on its pose of ``targets`` (k, 3) is forecast to take, in closed form from
    its model: the path around ``circles`` and the turns it takes, at the model's advance per
    step, the rate limiter's change per step and the command limit, plus the two steps that
    place the feet, and one where the last would be the other foot's. One visibility graph for
    all (``route.routes``). Compared with the plans' own counts in ``benchmarks/speed.py``."""
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    legs = np.asarray(target_legs, dtype=np.int64).reshape(-1)
    stance = midpose(tuple(feet[0]), tuple(feet[1]))
    # each goal stance: midway between the target foot and where the halt puts the other
    halt = model.halt[legs]  # (k, 3): the target foot in the other's frame
    c, s = np.cos(targets[:, 2]), np.sin(targets[:, 2])
    goals = targets[:, :2] - 0.5 * np.column_stack(
        [c * halt[:, 0] - s * halt[:, 1], s * halt[:, 0] + c * halt[:, 1]]
    )
    paths = routes(stance[:2], goals, np.zeros((0, 3)) if circles is None else circles)
    ax, _, ayaw = model.advance.tolist()
    top = min(1.0, model.command_limit)
    out = np.empty(len(targets))
    for k, (via, yaw, leg) in enumerate(zip(paths, targets[:, 2].tolist(), legs, strict=True)):
        points = [stance[:2], *via.tolist()]
        legs_of_path = [(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(points)]
        length = sum(math.hypot(dx, dy) for dx, dy in legs_of_path)
        # facing the way it walks along a path longer than ``FACE_GOAL``, as the planner does
        headings = [math.atan2(dy, dx) for dx, dy in legs_of_path]
        turns = [stance[2], *headings, yaw] if length > FACE_GOAL else [stance[2], yaw]
        turn = sum(abs(wrap_angle(b - a)) for a, b in itertools.pairwise(turns))
        n = math.ceil(_trapezoid(length / ax + turn / ayaw, top, model.max_change)) + 2
        last = swing_leg if n % 2 else 1 - swing_leg  # legs alternate from ``swing_leg``
        out[k] = n + (last != leg)
    return out


def approaches(goal_direction: float) -> list[Approach]:
    """The candidates: each foot, at each of ``OFFSETS`` from the goal's direction."""
    return [Approach(leg, goal_direction + d) for leg in (LEFT, RIGHT) for d in OFFSETS]


def choose_approach(
    planner: FootstepPlanner | None,
    feet: NDArray[np.float64],
    ball: ArrayLike,
    goal_direction: float,
    centroids: NDArray[np.float64],
    foot_length: float,
    ball_radius: float,
    circles: NDArray[np.float64],
    swing_leg: int,
) -> Approach:
    """The approach with the fewest forecast steps (``forecast_steps``, the planner's model);
    without a planner, straight at the goal with the foot on the ball's side."""
    if planner is None:
        return Approach(ball_side(feet, ball, goal_direction), goal_direction)
    candidates = approaches(goal_direction)
    targets = [
        staging_target(ball, a.heading, centroids[a.leg], foot_length, ball_radius)
        for a in candidates
    ]
    legs = [a.leg for a in candidates]
    steps = forecast_steps(planner.model, feet, swing_leg, targets, legs, circles)
    best = int(np.argmin(steps))  # the first of the fewest: ``approaches``' order
    return Approach(candidates[best].leg, candidates[best].heading, float(steps[best]))


def kick_ball(
    robot: KickRobot,
    planner: FootstepPlanner | None,
    goal: ArrayLike,
    centroids: ArrayLike,
    foot_length: float,
    ball_radius: float,
    obstacle_radius: float,
    forward: float = KICK_FORWARD,
) -> Kick:
    """Walk ``robot`` to kick its ball toward ``goal`` (x, y) [m], around the other robots
    (``obstacle_radius`` [m]), re-planned from every measured footstep, ball and obstacle; then
    walk on through the ball with the command ``forward`` and step on the spot while it rolls.
    ``centroids`` (2, 2): each foot's marker centroid from its sole centre, foot frame [m]."""
    centroids = np.asarray(centroids, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    feet = robot.feet()
    width = float(np.hypot(*(feet[0, :2] - feet[1, :2])))
    reach = math.hypot(width / 2, foot_length / 2)  # the feet from the stance's centre

    def direction(ball: NDArray[np.float64]) -> float:
        return math.atan2(goal[1] - ball[1], goal[0] - ball[0])

    sighted: list[NDArray[np.float64]] = []  # the obstacles where last seen

    def circles(ball: NDArray[np.float64]) -> NDArray[np.float64]:
        now = robot.obstacles_seen()
        # a walking robot: the circle covers where it walks in the next ``AHEAD`` steps, from
        # its motion since the last sighting (one step: the capture's noise is far smaller)
        moved = now - sighted[0] if sighted else np.zeros_like(now)
        sighted[:] = [now]
        moved[np.hypot(*moved.T) < MOVING] = 0.0
        others = inflate(now + AHEAD / 2 * moved, obstacle_radius, CLEARANCE, robot.radius)
        others[:, 2] += AHEAD / 2 * np.hypot(*moved.T)
        # the ball's circle: for the feet (arms pass over it), within what the staging stance
        # leaves (it stands beside the ball)
        behind = foot_length / 2 + ball_radius + KICK_GAP
        room = 0.95 * math.hypot(behind, width / 2)
        radius = min(ball_radius + BALL_CLEARANCE + reach, room)
        return np.vstack([others, [ball[0], ball[1], radius]])

    ball = robot.ball_seen()
    goal_direction = direction(ball)
    approach = choose_approach(
        planner, feet, ball, goal_direction, centroids, foot_length, ball_radius, circles(ball),
        robot.swing_leg,
    )  # fmt: skip
    offset = approach.heading - goal_direction
    seen = [ball]  # the ball as last measured: ``walk_to`` asks for the target, then the circles

    def target_now() -> NDArray[np.float64]:
        seen[0] = b = robot.ball_seen()
        return staging_target(
            b, direction(b) + offset, centroids[approach.leg], foot_length, ball_radius
        )

    def circles_now() -> NDArray[np.float64]:
        return circles(seen[0])

    start = staging_target(
        ball, approach.heading, centroids[approach.leg], foot_length, ball_radius
    )
    walk = walk_to(robot, planner, start, approach.leg, moving=target_now, obstacles=circles_now)
    kick = Kick(approach, goal_direction, walk, steps=walk.steps)

    def step(command: ArrayLike, counted: bool = True) -> MeasuredStep:
        """One step of the kick's own (``counted`` in its steps), its obstacle touches kept."""
        landing = robot.step(command)
        kick.steps += int(counted)
        walk.obstacle_touches += int(landing.touched_obstacle)
        return landing

    try:
        # the walk may end on a step still turning or walking (the rate limiter carries the
        # command on) and turn the robot off the ball's line: step on the spot until it has
        # stopped, and walk to the staging pose again where the kicking foot is not on it (4 of
        # 15 of ariane's kicks on tuning seed 5 met no ball without it, docs/planning.md)
        for _ in range(RESTAGE):
            if walk.fell:
                return kick
            for _ in range(SETTLE_STEPS):
                if float(np.abs(robot.g).max()) < SETTLED:
                    break
                step(np.zeros(3))
            target = target_now()
            foot = robot.feet()[approach.leg]
            off = float(np.hypot(*(foot[:2] - target[:2])))
            if off <= STAGED and abs(float(wrap_angle(foot[2] - target[2]))) <= STAGED_YAW:
                break
            again = walk_to(
                robot, planner, target, approach.leg, moving=target_now, obstacles=circles_now
            )
            kick.steps += again.steps
            walk.obstacle_touches += again.obstacle_touches
            walk.touches += again.touches
            walk.fell = again.fell
        if walk.fell:
            return kick
        # the run-up starts with the other foot's step: the kicking foot meets the ball at the
        # same point of its swing whichever foot the walk ended on (tuning seed 5, ``KICK_GAP``)
        if robot.swing_leg == approach.leg:
            step(np.zeros(3))
        before = robot.ball_true()
        for _ in range(KICK_STEPS):
            if step((forward, 0.0, 0.0)).touched_ball:
                kick.kicked = True
                break
        last = robot.ball_true()
        for _ in range(ROLL_STEPS if kick.kicked else 0):
            step(np.zeros(3), counted=False)  # watching the ball roll
            now = robot.ball_true()
            if float(np.hypot(*(now - last))) < STOPPED:
                break
            last = now
    except FellError:
        walk.fell = True
        return kick
    moved = robot.ball_true() - before
    kick.roll = float(np.hypot(*moved))
    kick.direction = math.atan2(moved[1], moved[0])
    return kick
