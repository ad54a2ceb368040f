"""Footstep planning with a footstep predictor: land a chosen foot on a target pose (DESIGN 7).

Poses are (x [m], y [m], yaw [rad]) of a foot's marker centroid in the world frame. The planner
works on any predictor (learned or kinematic) through ``FootstepModel``, a table of its footsteps
over a grid of commands: the table is each foot's reachable set, and it inverts the predictor
within the box of commands the gait's rate limiter allows at the next step.

The policy, step by step (legs alternate): if the stepping foot's goal (the target, or for the other
foot its place beside the target) can be reached within the box, or nearly (``approach``), place it
as near as the box allows; otherwise walk toward the goal stance with a braking curve,
g = sign(e) min(1, sqrt(2 dg |e| / S)) on each axis of the stance error e, where dg is the largest
command change per step and S the stance's advance per step at |g| = 1, so that the robot arrives
slowly enough to place its feet. A plan is this policy run on the model; walking it in closed loop
re-plans from every measured footstep.

Around obstacles (circles the stance's centre keeps out of, ``route``), the stance heads for the
next corner of the shortest path around them while the goal stance is out of sight, facing the
way it walks, at the braking curve's speed for the length of path left; from where the goal
stance is in sight, the policy is the one above.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import PlanningError
from stepcast.gait.cpg import LEFT, LEGS, RIGHT
from stepcast.geometry import Pose, compose, midpose, relative, rotate, wrap_angle
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.route import clear, fit, length_left, route

#: Steps after which a plan, or a walk, gives up (the planner's longest plans are about 100).
MAX_STEPS = 150
#: A target closer than this to the other foot lies under the robot's own footprint [m].
FOOTPRINT_RADIUS = 0.08
#: A via point of a path around obstacles is passed once the stance is this near it [m].
VIA_PASSED = 0.05
#: Around obstacles, the stance walks straight to the goal stance, facing the way it walks,
#: until this near it [m]; from there on the braking curve.
FACE_GOAL = 0.3


@dataclass(frozen=True)
class PlannedStep:
    leg: int
    command: tuple[float, float, float]
    pose: tuple[float, float, float]  # predicted world pose of the landing foot
    final: bool  # the target foot on its target


@dataclass(frozen=True)
class PlannerConfig:
    # a predicted footstep within both puts the foot on the target: the plan's final step
    # (chosen on tuning seed 11 for fewer steps at no loss of hits; was 4 mm weighted, 1 rad = 10 cm)
    place_tolerance: float = 0.008  # [m]
    place_yaw: float = math.radians(3.0)  # [rad]
    approach: float = 0.03  # within this weighted error [m] the foot goes to its best place
    pair_tolerance: float = 0.01  # [m]: the other foot goes where the target foot can then finish
    max_steps: int = MAX_STEPS


class FootstepPlanner:
    """Plans footsteps that put ``target_leg`` on a target pose, with a footstep model."""

    def __init__(self, model: FootstepModel, config: PlannerConfig | None = None) -> None:
        self.model = model
        self.config = config or PlannerConfig()
        self._advance = tuple(model.advance.tolist())  # the braking curve's, as floats

    def partner_goal(self, target: ArrayLike, target_leg: int) -> NDArray[np.float64]:
        """Where the other foot stands beside the target foot: the halt stance."""
        return np.array(self._partner(target, target_leg))

    def _partner(self, target: Sequence[float], target_leg: int) -> Pose:
        halt = self.model.halt[target_leg]  # target foot in the frame of the other foot
        yaw = -halt[2]
        pos = -rotate(halt[:2], yaw)
        return compose(target, (pos[0], pos[1], yaw))

    def choose(
        self,
        feet: NDArray[np.float64],
        support_leg: int,
        g_now: NDArray[np.float64],
        target: NDArray[np.float64],
        target_leg: int,
        partner: NDArray[np.float64] | None = None,
        circles: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
        """One step: the command, the predicted landing pose (world), whether it is the final one;
        around ``circles`` (n, 3: x, y, radius [m], ``route.inflate``) where given."""
        target = _floats(target)
        partner = self._partner(target, target_leg) if partner is None else _floats(partner)
        feet_now = (_floats(feet[0]), _floats(feet[1]))
        stance = _stance(target, partner, target_leg)
        around = circles is not None and len(circles) > 0
        if around:
            via = route(midpose(feet_now[0], feet_now[1]), stance, circles).tolist()
            if len(via) > 1:
                g, pose = self._via_step(feet_now, support_leg, via, _floats(g_now))
                return np.array(g), np.array(pose), False
        g, pose, final = self._choose(
            feet_now, support_leg, _floats(g_now), target, target_leg, partner, stance, around
        )
        return np.array(g), np.array(pose), final

    def _via_step(
        self, feet: Sequence[Pose], support_leg: int, via: list[list[float]], g_now: Pose
    ) -> tuple[Pose, Pose]:
        """A step toward the next corner ``via[0]`` of a path around obstacles (the goal stance
        out of sight): the command and the predicted landing pose (world)."""
        here = midpose(feet[0], feet[1])
        g = self._toward(here, via[0], length_left(here, via), g_now)
        return g, compose(feet[support_leg], self.model.footstep_tuple(g, 1 - support_leg))

    def _choose(
        self,
        feet: Sequence[Pose],
        support_leg: int,
        g_now: Pose,
        target: Pose,
        target_leg: int,
        partner: Pose,
        goal_stance: Pose,
        straight: bool = False,
    ) -> tuple[Pose, Pose, bool]:
        """``choose`` on tuples of floats: most steps of a plan brake toward the goal stance, and
        those run in scalar code (the box searches, near the goal, in numpy)."""
        leg = 1 - support_leg
        support = feet[support_leg]
        goal = target if leg == target_leg else partner
        p_goal = relative(support, goal)
        # the search's answer is used only within 2 * approach of the goal: skip it beyond
        if (
            math.hypot(p_goal[0], p_goal[1]) <= self.model.reach + self.config.approach
            and self.model.error_bound(p_goal, leg, g_now) <= 2 * self.config.approach
        ):
            g_array = np.array(g_now)
            g, p, err = self.model.best_command(
                np.array(p_goal), leg, g_array, refine_within=2 * self.config.approach
            )
            if leg != target_leg and err <= 2 * self.config.approach:
                # the target foot steps next: place this one where that step can reach the target
                g2, p2, err2 = self.model.best_two_steps(
                    np.array(relative(support, target)), leg, g_array
                )
                if err2 <= self.config.pair_tolerance:
                    return _floats(g2), compose(support, p2.tolist()), False
            if err <= self.config.approach:
                final = leg == target_leg and self._placed(p, p_goal)
                return _floats(g), compose(support, p.tolist()), final
        stance = midpose(feet[0], feet[1])
        e = relative(stance, goal_stance)
        if straight and math.hypot(e[0], e[1]) > FACE_GOAL:  # around obstacles: on the straight
            # line to the goal stance, facing the way it walks, until near it
            g = self._toward(stance, goal_stance, math.hypot(e[0], e[1]), g_now)
        else:
            g = self._braking_command(stance, goal_stance, g_now)
        return g, compose(support, self.model.footstep_tuple(g, leg)), False

    def _braking_command(self, stance: Pose, goal: Pose, g_now: Pose) -> Pose:
        """Walk the stance toward the goal stance on the braking curve, within the step's box of
        commands and the command limit (scalar code: it runs every step)."""
        ex, ey, eyaw = relative(stance, goal)
        ax, ay, ayaw = self._advance
        two_dg = 2.0 * self.model.max_change
        # one axis at a time, unrolled, and min and max as comparisons (the same answers on
        # numbers): this runs in most steps of a plan
        dx = math.copysign(_at_most(math.sqrt(two_dg * abs(ex) / ax), 1.0), ex)
        dy = math.copysign(_at_most(math.sqrt(two_dg * abs(ey) / ay), 1.0), ey)
        dyaw = math.copysign(_at_most(math.sqrt(two_dg * abs(eyaw) / ayaw), 1.0), eyaw)
        return self._limited(dx, dy, dyaw, g_now)

    def _toward(
        self,
        stance: Pose,
        point: Sequence[float],
        left: float,
        g_now: Pose,
        turn: float | None = None,
    ) -> Pose:
        """Walk the stance in a straight line toward ``point`` (x, y), at the braking curve's
        speed for the ``left`` [m] of path to the goal stance, turning by ``turn`` [rad] (to
        face ``point`` when None): how the stance keeps to a path around obstacles."""
        ex, ey, _ = relative(stance, (float(point[0]), float(point[1]), 0.0))
        bearing = math.atan2(ey, ex)
        turn = bearing if turn is None else turn
        ax, ay, ayaw = self._advance
        two_dg = 2.0 * self.model.max_change
        # per axis, the command over its advance: the stance's velocity along the bearing
        vx, vy = math.cos(bearing) / ax, math.sin(bearing) / ay
        most = max(abs(vx), abs(vy))  # the largest component's command per metre of advance
        speed = _at_most(math.sqrt(two_dg * left * most), 1.0)
        dyaw = math.copysign(_at_most(math.sqrt(two_dg * abs(turn) / ayaw), 1.0), turn)
        return self._limited(vx * speed / most, vy * speed / most, dyaw, g_now)

    def _limited(self, dx: float, dy: float, dyaw: float, g_now: Pose) -> Pose:
        """The wanted command (dx, dy, dyaw) within the step's box and the command limit."""
        change, limit = self.model.max_change, self.model.command_limit
        norm = abs(dx) + abs(dy) + abs(dyaw)
        scale = limit / norm if norm > limit else 1.0
        g = [_within(d * scale, n, change) for d, n in zip((dx, dy, dyaw), g_now, strict=True)]
        excess = abs(g[0]) + abs(g[1]) + abs(g[2]) - limit
        if excess > 1e-12:  # the box's clamp left the L1 ball: shrink components toward zero,
            # each no further than its box allows, in proportion to how far it may shrink
            nearest = [
                0.0 if n - change <= 0.0 <= n + change else min(abs(n - change), abs(n + change))
                for n in g_now
            ]
            room = [abs(v) - m for v, m in zip(g, nearest, strict=True)]
            share = min(1.0, excess / sum(room)) if sum(room) > 0 else 0.0
            g = [math.copysign(abs(v) - share * r, v) for v, r in zip(g, room, strict=True)]
        return (g[0], g[1], g[2])

    def _placed(self, p: Sequence[float], goal: Sequence[float]) -> bool:
        """Whether a predicted footstep ``p`` puts the foot on ``goal`` (both support frame)."""
        miss = relative(goal, p)
        return (
            math.hypot(miss[0], miss[1]) <= self.config.place_tolerance
            and abs(miss[2]) <= self.config.place_yaw
        )

    def plan(
        self,
        feet: ArrayLike,
        support_leg: int,
        g_now: ArrayLike,
        target: ArrayLike,
        target_leg: int,
        check: bool = True,
        must_arrive: bool = False,
        circles: NDArray[np.float64] | None = None,
    ) -> list[PlannedStep]:
        """Footsteps from the current feet (poses (2, 3), ``cpg.LEGS`` order) to the target,
        around ``circles`` (n, 3: x, y, radius [m], ``route.inflate``) where given.

        ``check`` refuses a target under the robot's own feet; re-plans while walking skip it, since
        the other foot may pass near the target on the way. ``must_arrive`` refuses a target the
        plan does not reach within ``config.max_steps``.

        Raises:
            PlanningError: the target is not a pose, lies under the other foot, or (with
                ``must_arrive``) is out of the model's reach in ``config.max_steps`` steps.
        """
        array = np.array(feet, dtype=np.float64)
        target = _floats(
            check_target(target, array, target_leg)
            if check
            else np.asarray(target, dtype=np.float64)
        )
        feet = [_floats(array[0]), _floats(array[1])]
        start = midpose(feet[0], feet[1])
        distance = math.hypot(target[0] - start[0], target[1] - start[1])
        steps_cap = self.config.max_steps
        if must_arrive and distance > steps_cap * self.model.reach:  # no plan can: do not try
            raise PlanningError(
                f"target {distance:.1f} m away is out of reach: {steps_cap} steps of at most "
                f"{100 * self.model.reach:.0f} cm cannot get there; give a nearer target"
            )
        partner = self._partner(target, target_leg)
        stance = _stance(target, partner, target_leg)
        g = _floats(np.asarray(g_now, dtype=np.float64))
        steps: list[PlannedStep] = []
        around = circles is not None and len(circles) > 0
        # the path's corners, computed once: a corner is dropped once passed, or once the next
        # is in sight (``choose``, re-planning from every footstep, finds the path anew)
        if around:
            circles = fit(circles, start, stance)  # as ``route`` shrinks them
        via = route(start, stance, circles).tolist() if around else [stance[:2]]
        circle_list = circles.tolist() if around else []
        for _ in range(self.config.max_steps):
            if len(via) > 1:
                here = midpose(feet[0], feet[1])
                while len(via) > 1 and (
                    math.hypot(via[0][0] - here[0], via[0][1] - here[1]) < VIA_PASSED
                    or clear(here, via[1], circle_list)
                ):
                    via = via[1:]
            if len(via) > 1:
                g, pose = self._via_step(feet, support_leg, via, g)
                final = False
            else:
                g, pose, final = self._choose(
                    feet, support_leg, g, target, target_leg, partner, stance, around
                )
            leg = 1 - support_leg
            feet[leg] = pose
            support_leg = leg
            steps.append(PlannedStep(leg, g, pose, final))
            if final:
                return steps
        if must_arrive:
            end = midpose(feet[0], feet[1])
            walked = math.hypot(end[0] - start[0], end[1] - start[1])
            raise PlanningError(
                f"target {distance:.2f} m away is out of reach: the model's plan does not arrive "
                f"within {steps_cap} steps (it gets {walked:.2f} m on the way); give a nearer target"
            )
        return steps


def _at_most(value: float, bound: float) -> float:
    """``min(bound, value)``, as a comparison (min(a, b) is b only if b < a)."""
    return value if value < bound else bound


def _within(value: float, now: float, change: float) -> float:
    """``value`` clamped to the rate limiter's box around ``now`` and to [-1, 1]:
    ``min(max(value, max(now - change, -1.0)), min(now + change, 1.0))``, as comparisons."""
    # each as the builtin decides it, to the sign of a zero: max(a, b) is b only if b > a
    low, high = now - change, now + change
    low = -1.0 if -1.0 > low else low
    high = 1.0 if 1.0 < high else high
    value = low if low > value else value
    return high if high < value else value


def _floats(values: ArrayLike) -> Pose:
    """Three numbers as a tuple of Python floats (the planner's scalar code is fastest on them)."""
    x, y, z = np.asarray(values, dtype=np.float64).tolist()
    return (x, y, z)


def _stance(target: Pose, partner: Pose, target_leg: int) -> Pose:
    """The goal stance: midway between the target and the partner foot's goal."""
    return midpose(target, partner) if target_leg == LEFT else midpose(partner, target)


def check_target(
    target: ArrayLike, feet: NDArray[np.float64], target_leg: int
) -> NDArray[np.float64]:
    """The target as a pose, or a one-line error for NaN or a target under the robot's own feet."""
    t = np.asarray(target, dtype=np.float64).reshape(-1)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise PlanningError(
            f"target must be three finite numbers x, y [m], heading [rad]; got {target!r}"
        )
    if target_leg not in (LEFT, RIGHT):
        raise PlanningError("the target foot must be left or right")
    other = feet[1 - target_leg]
    if np.hypot(*(t[:2] - other[:2])) < FOOTPRINT_RADIUS:
        raise PlanningError(
            f"target ({t[0]:.3f}, {t[1]:.3f}) m is inside the robot's own footprint: the "
            f"{LEGS[1 - target_leg]} foot stands there; valid targets are at least "
            f"{100 * FOOTPRINT_RADIUS:g} cm from it"
        )
    return np.array([t[0], t[1], float(wrap_angle(t[2]))])
