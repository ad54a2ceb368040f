"""Walking to a target in closed loop, re-planning from every measured footstep (DESIGN 7).

The robot is anything that walks footstep by footstep (``SteppingRobot``): the simulator's
``sim.walker.Walker``, or a real robot's controller with its motion capture. Nothing here imports
the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import FellError
from stepcast.gait.cpg import LEGS
from stepcast.geometry import midpose, wrap_angle
from stepcast.plan.naive import naive_command, naive_partner, naive_toward
from stepcast.plan.planner import MAX_STEPS, FootstepPlanner, check_target
from stepcast.plan.route import route

HIT_POSITION = 0.0335  # [m]: half a tennis ball (6.7 cm)
HIT_YAW = math.radians(5.0)  # [rad]
TIGHTER_CM = (1.0, 1.5, 2.0)  # tolerances [cm] the summary also reports, to show precision
STOPPED = 0.02  # the naive controller's walk ends once every command component is below this


class MeasuredStep(Protocol):
    """A measured footstep: which foot landed, and its world pose (x [m], y [m], yaw [rad])."""

    @property
    def leg(self) -> int: ...

    @property
    def pose(self) -> NDArray[np.float64]: ...

    @property
    def on_ball(self) -> bool:
        """Whether the landing foot came down on the ball (always False with no ball)."""
        ...

    @property
    def touched_ball(self) -> bool:
        """Whether the robot touched the ball during this step."""
        ...

    @property
    def touched_obstacle(self) -> bool:
        """Whether the robot touched an obstacle during this step (always False with none)."""
        ...


class SteppingRobot(Protocol):
    """A robot that walks footstep by footstep (``sim.walker.Walker`` is one)."""

    g: NDArray[np.float64]  # the command the gait uses now, after its rate limiter

    @property
    def swing_leg(self) -> int:
        """The leg that lands next."""
        ...

    def feet(self) -> NDArray[np.float64]:
        """Poses (x, y, yaw) of both feet, shape (2, 3), ``cpg.LEGS`` order."""
        ...

    def step(self, command: ArrayLike) -> MeasuredStep:
        """Walk with ``command`` until the next foot lands; ``FellError`` if the robot falls."""
        ...


@dataclass
class Walk:
    """One closed-loop walk: what was planned and what the robot did."""

    target: tuple[float, float, float]
    target_leg: int
    planned: list[tuple[int, float, float, float]] = field(default_factory=list)  # leg, x, y, yaw
    walked: list[tuple[int, float, float, float]] = field(default_factory=list)
    first_plan: list[tuple[int, float, float, float]] = field(default_factory=list)
    final: tuple[float, float, float] | None = None  # the target foot's last landing
    fell: bool = False
    #: a walk onto a ball (``moving``): its hit is the target foot coming down on the ball
    ball: bool = False
    on_ball: bool = False  # the target foot came down on the ball
    touches: int = 0  # steps in which the robot touched the ball (onto a ball: before its last)
    obstacle_touches: int = 0  # steps in which the robot touched an obstacle

    @property
    def steps(self) -> int:
        return len(self.walked)

    @property
    def position_error(self) -> float:
        return (
            math.inf
            if self.final is None
            else math.hypot(self.final[0] - self.target[0], self.final[1] - self.target[1])
        )

    @property
    def yaw_error(self) -> float:
        return (
            math.inf
            if self.final is None
            else abs(float(wrap_angle(self.final[2] - self.target[2])))
        )

    @property
    def hit(self) -> bool:
        return self.on_ball if self.ball else is_hit(self.position_error, self.yaw_error)

    def describe(self) -> str:
        """One line: where the foot landed against the target, or the fall."""
        if self.fell:
            return f"the robot fell after {self.steps} steps"
        if self.ball:
            return (
                f"the {LEGS[self.target_leg]} foot {'came down on' if self.hit else 'missed'} "
                f"the ball after {self.steps} steps ({self.touches} touched it before)"
            )
        return (
            f"landed {100 * self.position_error:.2f} cm and {math.degrees(self.yaw_error):.2f} deg "
            f"from the target after {self.steps} steps ({'hit' if self.hit else 'miss'}: "
            f"{100 * HIT_POSITION:g} cm, {math.degrees(HIT_YAW):g} deg)"
        )


def is_hit(position_error: float, yaw_error: float, position: float = HIT_POSITION) -> bool:
    """Whether a final foot pose ``position_error`` [m] and ``yaw_error`` [rad] from the target
    counts as a hit: within ``position`` and ``HIT_YAW``."""
    return position_error <= position and yaw_error <= HIT_YAW


def walk_to(
    robot: SteppingRobot,
    planner: FootstepPlanner | None,
    target: ArrayLike,
    target_leg: int,
    max_steps: int = MAX_STEPS,
    moving: Callable[[], ArrayLike] | None = None,
    obstacles: Callable[[], NDArray[np.float64]] | None = None,
    onto_ball: bool = False,
) -> Walk:
    """Walk ``robot`` to put ``target_leg`` on ``target``: with ``planner``, re-planning after
    every measured footstep; with ``planner=None``, the naive proportional controller. A walk that
    has not finished after ``max_steps`` (as long as the planner's own longest plan) ends there,
    scored by the chosen foot's last landing.

    ``moving``, where given, says where the target is now, and is asked before every step after
    the first (a ball's target, ``plan.ball``); ``onto_ball``: the walk is onto a ball, and also
    ends when the target foot comes down on it.

    ``obstacles``, where given, says where the circles the stance keeps out of are now (n, 3:
    x, y, radius [m], ``route.inflate``), and is asked before every step: the planner and the
    naive controller alike walk the shortest path around them (``route``)."""
    feet = robot.feet()
    target = check_target(target, feet, target_leg)
    walk = Walk(tuple(float(v) for v in target), target_leg, ball=onto_ball)
    support = 1 - robot.swing_leg
    stopping = False
    partner = planner.partner_goal(target, target_leg) if planner is not None else None
    try:
        for _ in range(max_steps):
            if moving is not None and walk.walked:
                target = np.asarray(moving(), dtype=np.float64)
                walk.target = tuple(float(v) for v in target)
                partner = planner.partner_goal(target, target_leg) if planner is not None else None
            circles = None if obstacles is None else obstacles()
            if planner is not None:
                if not walk.first_plan:
                    plan = planner.plan(
                        feet, support, robot.g, target, target_leg, check=False, circles=circles
                    )
                    walk.first_plan = [(s.leg, *s.pose) for s in plan]
                # the plan's first step, without planning the rest again: the policy is stateless
                command, pose, final = planner.choose(
                    feet, support, robot.g, target, target_leg, partner, circles
                )
                walk.planned.append((1 - support, *pose.tolist()))
            else:
                partner = naive_partner(target, target_leg, feet)
                via = _via(feet, target, target_leg, partner, circles)
                command = (
                    naive_command(feet, target, target_leg, partner)
                    if via is None
                    else naive_toward(feet, via)
                )
                stopping = stopping or not command.any()
                command = np.zeros(3) if stopping else command
                final = stopping and float(np.abs(robot.g).max()) < STOPPED
            support_before = support
            landing = robot.step(command)
            feet[landing.leg] = landing.pose
            support = landing.leg
            walk.walked.append((landing.leg, *landing.pose.tolist()))
            if landing.leg == target_leg:
                walk.final = tuple(landing.pose.tolist())
                if walk.ball and landing.on_ball:
                    walk.on_ball = True
                    break
                if final and (planner is None or landing.leg == 1 - support_before):
                    break
            walk.touches += int(landing.touched_ball)
            walk.obstacle_touches += int(landing.touched_obstacle)
    except FellError:
        walk.fell = True
        walk.final = None
    return walk


def _via(
    feet: NDArray[np.float64],
    target: NDArray[np.float64],
    target_leg: int,
    partner: NDArray[np.float64],
    circles: NDArray[np.float64] | None,
) -> NDArray[np.float64] | None:
    """The next corner of the path around ``circles`` to the goal stance, or None where the
    goal stance is in sight (or there are none)."""
    if circles is None or not len(circles):
        return None
    goals = (target, partner) if target_leg == 0 else (partner, target)
    via = route(midpose(feet[0], feet[1]), midpose(*goals), circles)
    return via[0] if len(via) > 1 else None
