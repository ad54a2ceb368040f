"""Footstep planning with a footstep predictor: land a chosen foot on a target pose (DESIGN 7).

Poses are (x [m], y [m], yaw [rad]) of a foot's marker centroid in the world frame. The planner
works on any predictor (learned or kinematic) through ``FootstepModel``, a table of its footsteps
over a grid of commands: the table is each foot's reachable set, and it inverts the predictor
within the box of commands the gait's rate limiter allows at the next step.

The policy, step by step (legs alternate): if the stepping foot's goal (the target, or for the other
foot its place beside the target) can be reached within the box, or nearly (``approach``), place it
as near as the box allows; otherwise walk
toward the goal stance with a braking curve, g = sign(e) min(1, sqrt(2 dg |e| / S)) on each axis of
the stance error e, where dg is the largest command change per step and S the stance's advance per
step at |g| = 1, so that the robot arrives slowly enough to place its feet. A plan is this policy
run on the model; walking it in closed loop re-plans from every measured footstep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.cpg import LEFT, LEGS, RIGHT
from stepcast.errors import StepcastError
from stepcast.gait import GaitConfig
from stepcast.step_transform import relative_pose, rotate, wrap_angle

YAW_WEIGHT = 0.1  # [m/rad]: 1 rad of heading counts like 10 cm of position
#: Largest |g|_1 any controller here commands: the open-loop gait falls when several command
#: components are large at once; with 0.6 ariane fell in 1 of 50 planned walks, 1.0 in 9 of 100.
COMMAND_LIMIT = 0.6
GRID = np.linspace(-1.0, 1.0, 41)  # command grid, spacing 0.05
SPACING = GRID[1] - GRID[0]
_FAR = 1e3  # [m]: a footstep no goal is near, for commands the planner must not use


class PlanningError(StepcastError, ValueError):
    """A target the planner cannot or must not walk to."""


class FootstepModel:
    """A predictor tabulated over the command grid, per stepping leg: p = table[leg][i, j, k].

    Commands are kept within ``command_limit`` in the L1 norm, |g_sag| + |g_lat| + |g_turn|: the open
    loop gait falls when several components are large at once (``COMMAND_LIMIT``).
    """

    def __init__(self, predictor, gait: GaitConfig, command_limit: float = COMMAND_LIMIT) -> None:
        self.predictor = predictor
        self.gait = gait
        self.command_limit = command_limit
        g = np.stack(np.meshgrid(GRID, GRID, GRID, indexing="ij"), axis=-1).reshape(-1, 3)
        n = len(GRID)
        self.table = np.stack(
            [
                predictor.footsteps(g, np.full(len(g), leg)).reshape(n, n, n, 3)
                for leg in (LEFT, RIGHT)
            ]
        )
        #: the largest change of each command component from one step to the next
        self.max_change = gait.command_rate_limit / gait.step_frequency
        # yaw unwrapped along the grid, so that interpolation never straddles the +-pi seam
        self.unwrapped = self.table.copy()
        self.unwrapped[..., 2] = np.unwrap(
            np.unwrap(np.unwrap(self.unwrapped[..., 2], axis=1), axis=2), axis=3
        )
        self._outside = (
            np.abs(GRID)[:, None, None] + np.abs(GRID)[None, :, None] + np.abs(GRID)[None, None, :]
        ) > command_limit + 1e-9
        # grid offsets from one step's command to the next that the rate limiter always allows
        # (a table padded by those offsets, with far-away footsteps outside the grid and the limit)
        w = int(self.max_change / SPACING + 1e-9)
        self._pad = w
        self._padded_shape = (n + 2 * w,) * 3
        window = np.stack(np.meshgrid(*[np.arange(-w, w + 1)] * 3, indexing="ij"), -1)
        self._window_flat = np.ravel_multi_index(
            (window.reshape(-1, 3) + w).T, self._padded_shape
        ) - np.ravel_multi_index((w, w, w), self._padded_shape)
        padded = np.full((2, *self._padded_shape, 3), _FAR)
        inner = np.where(self._outside[None, ..., None], _FAR, self.table)
        padded[:, w : w + n, w : w + n, w : w + n] = inner
        self._padded = padded.reshape(2, -1, 3)
        halt = self.table[:, n // 2, n // 2, n // 2]  # (2, 3): footstep of each leg at g = 0
        self.halt = halt
        #: farthest any footstep lands from the support foot [m]: goals beyond need more steps
        self.reach = float(np.hypot(self.table[..., 0], self.table[..., 1]).max())
        # the stance's advance per step at |g| = 1 on each axis, averaged over both legs
        unit = [
            self.table[:, -1, n // 2, n // 2, 0],
            self.table[:, n // 2, -1, n // 2, 1],
            self.table[:, n // 2, n // 2, -1, 2],
        ]
        self.advance = np.array(
            [
                np.mean(unit[0] - halt[:, 0]),
                np.mean(np.abs(unit[1] - halt[:, 1])),
                np.mean(np.abs(unit[2] - halt[:, 2])),
            ]
        )

    def reachable(self, leg: int) -> NDArray[np.float64]:
        """Every footstep the leg can make, shape (41**3, 3), in the support foot's frame."""
        return self.table[leg].reshape(-1, 3)

    def _box(self, g_now: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Grid index ranges [lo, hi) per axis of the commands the next step can reach."""
        lo = np.clip(np.searchsorted(GRID, g_now - self.max_change - 1e-9), 0, len(GRID) - 1)
        hi = np.clip(
            np.searchsorted(GRID, g_now + self.max_change + 1e-9, side="right"), 1, len(GRID)
        )
        return lo, hi

    def best_command(
        self,
        goal: NDArray[np.float64],
        leg: int,
        g_now: NDArray[np.float64],
        refine_within: float = math.inf,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """The command within this step's box whose footstep lands nearest ``goal`` (support frame).

        Returns ``(g, predicted footstep, weighted error [m])``.
        """
        lo, hi = self._box(g_now)
        box = self.table[leg, lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        weights = np.array([1.0, 1.0, YAW_WEIGHT])
        diff = (box - goal) * weights
        diff[..., 2] = wrap_angle(box[..., 2] - goal[2]) * YAW_WEIGHT
        cost = np.einsum("...i,...i->...", diff, diff)
        cost[self._outside[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]] = np.inf
        if not np.isfinite(cost).any():  # the box lies outside the safe region: the nearest inside
            cost = (
                np.abs(GRID[lo[0] : hi[0], None, None])
                + np.abs(GRID[None, lo[1] : hi[1], None])
                + np.abs(GRID[None, None, lo[2] : hi[2]])
            )
        i, j, k = np.unravel_index(np.argmin(cost), cost.shape)
        index = (lo[0] + i, lo[1] + j, lo[2] + k)
        g = GRID[list(index)]
        if math.sqrt(cost[i, j, k]) > refine_within:  # far from placeable: the grid point will do
            return g, self.table[leg][index], math.sqrt(cost[i, j, k])
        # refine between grid points: two rounds of a 3x3x3 search on the trilinear interpolation
        # (exact for this piecewise-linear map: its kinks, at g = 0, lie on grid planes)
        low = np.maximum(g_now - self.max_change, -1.0)
        high = np.minimum(g_now + self.max_change, 1.0)
        for radius in (SPACING / 2, SPACING / 4):
            candidates = np.clip(g + radius * _OFFSETS, low, high)
            candidates = candidates[np.abs(candidates).sum(axis=1) <= self.command_limit + 1e-9]
            if not len(candidates):
                break
            p_all = self.interpolate(candidates, leg)
            d = (p_all - goal) * weights
            d[:, 2] = wrap_angle(p_all[:, 2] - goal[2]) * YAW_WEIGHT
            best = int(np.argmin((d * d).sum(axis=1)))
            g = candidates[best]
        p = self.interpolate(g[None], leg)[0]
        err = (p - goal) * weights
        err[2] = wrap_angle(p[2] - goal[2]) * YAW_WEIGHT
        return g, p, float(np.linalg.norm(err))

    def best_two_steps(
        self, goal: NDArray[np.float64], leg: int, g_now: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """Two steps looked at together: ``leg`` steps now, then the other leg (now the support
        foot) steps to ``goal``, given in the support foot's frame. Both commands on the grid, each
        within the box of the one before and within the command limit.

        Placing one foot after the other, greedily, lets the pair chase each other: each placement
        leaves the other foot's next step outside its box, and the robot shuffles about the target.

        Returns ``(g of the first step, its footstep, weighted error [m] of the second)``.
        """
        lo, hi = self._box(g_now)
        first = np.stack(
            np.meshgrid(*(np.arange(a, b) for a, b in zip(lo, hi, strict=True)), indexing="ij"), -1
        ).reshape(-1, 3)
        first = first[~self._outside[first[:, 0], first[:, 1], first[:, 2]]]
        if not len(first):
            return g_now.copy(), self.footstep(g_now, leg), math.inf
        p1 = self.table[leg][first[:, 0], first[:, 1], first[:, 2]]
        wanted = relative_pose(p1[:, :2], p1[:, 2], goal[:2], goal[2])  # goal from each landing
        flat = np.ravel_multi_index((first + self._pad).T, self._padded_shape)
        p2 = self._padded[1 - leg][flat[:, None] + self._window_flat[None]]  # (n, window, 3)
        d = p2 - wanted[:, None, :]
        d[..., 2] *= YAW_WEIGHT  # no wrap: footstep yaws are far from the seam, and so is the best
        cost = np.einsum("...i,...i->...", d, d)
        n, _ = np.unravel_index(np.argmin(cost), cost.shape)
        best = float(cost.min())
        return GRID[first[n]], p1[n], math.sqrt(best) if best < _FAR**2 else math.inf

    def interpolate(self, g: NDArray[np.float64], leg: int) -> NDArray[np.float64]:
        """Trilinear interpolation of the table at commands ``g`` (m, 3) -> footsteps (m, 3)."""
        u = np.clip((g + 1.0) / SPACING, 0.0, len(GRID) - 1 - 1e-9)
        i0 = u.astype(np.int64)
        f = u - i0
        cube = self.unwrapped[leg][
            i0[:, 0, None, None, None] + _CELL[0],
            i0[:, 1, None, None, None] + _CELL[1],
            i0[:, 2, None, None, None] + _CELL[2],
        ]  # (m, 2, 2, 2, 3)
        w = [np.stack([1.0 - f[:, axis], f[:, axis]], axis=1) for axis in range(3)]
        out = np.einsum("mi,mj,mk,mijkc->mc", w[0], w[1], w[2], cube)
        out[:, 2] = (out[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return out

    def footstep(self, g: NDArray[np.float64], leg: int) -> NDArray[np.float64]:
        """The tabulated footstep at one command, shape (3,): trilinear, in scalar code (per step)."""
        top = len(GRID) - 1 - 1e-9
        u = [min(max((float(v) + 1.0) / SPACING, 0.0), top) for v in g]
        i = [int(v) for v in u]
        f = [v - k for v, k in zip(u, i, strict=True)]
        cube = self.unwrapped[leg][i[0] : i[0] + 2, i[1] : i[1] + 2, i[2] : i[2] + 2]
        along_z = cube[:, :, 0] * (1 - f[2]) + cube[:, :, 1] * f[2]
        along_y = along_z[:, 0] * (1 - f[1]) + along_z[:, 1] * f[1]
        out = along_y[0] * (1 - f[0]) + along_y[1] * f[0]
        out[2] = (out[2] + math.pi) % (2 * math.pi) - math.pi
        return out


_OFFSETS = np.stack(
    np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij"), -1
).reshape(-1, 3)
_CELL = np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")  # index offsets of a grid cell's corners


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
    max_steps: int = 150


class FootstepPlanner:
    """Plans footsteps that put ``target_leg`` on a target pose, with a footstep model."""

    def __init__(self, model: FootstepModel, config: PlannerConfig | None = None) -> None:
        self.model = model
        self.config = config or PlannerConfig()

    def partner_goal(self, target: NDArray[np.float64], target_leg: int) -> NDArray[np.float64]:
        """Where the other foot stands beside the target foot: the halt stance."""
        halt = self.model.halt[target_leg]  # target foot in the frame of the other foot
        yaw = -halt[2]
        pos = -rotate(halt[:2], yaw)
        return _compose(target, np.array([pos[0], pos[1], yaw]))

    def choose(
        self,
        feet: NDArray[np.float64],
        support_leg: int,
        g_now: NDArray[np.float64],
        target: NDArray[np.float64],
        target_leg: int,
        partner: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
        """One step: the command, the predicted landing pose (world), whether it is the final one."""
        leg = 1 - support_leg
        support = feet[support_leg]
        partner = self.partner_goal(target, target_leg) if partner is None else partner
        goal = target if leg == target_leg else partner
        p_goal = _relative(support, goal)
        if math.hypot(p_goal[0], p_goal[1]) <= self.model.reach + self.config.approach:
            g, p, err = self.model.best_command(
                p_goal, leg, g_now, refine_within=2 * self.config.approach
            )
            if leg != target_leg and err <= 2 * self.config.approach:
                # the target foot steps next: place this one where that step can reach the target
                g2, p2, err2 = self.model.best_two_steps(_relative(support, target), leg, g_now)
                if err2 <= self.config.pair_tolerance:
                    return g2, _compose(support, p2), False
            if err <= self.config.approach:
                return g, _compose(support, p), leg == target_leg and self._placed(p, p_goal)
        # walk the stance toward the goal stance on a braking curve
        goals = (target, partner) if target_leg == LEFT else (partner, target)
        e = _relative(_stance2(feet[0], feet[1]), _stance2(*goals))
        change, limit = self.model.max_change, self.model.command_limit
        desired = [
            math.copysign(min(1.0, math.sqrt(2.0 * change * abs(v) / a)), v)
            for v, a in zip(e.tolist(), self.model.advance.tolist(), strict=True)
        ]
        norm = sum(abs(v) for v in desired)
        scale = limit / norm if norm > limit else 1.0
        now = g_now.tolist()
        g = [
            min(max(v * scale, max(n - change, -1.0)), min(n + change, 1.0))
            for v, n in zip(desired, now, strict=True)
        ]
        excess = sum(abs(v) for v in g) - limit
        if excess > 1e-12:  # the box's clamp left the L1 ball: shrink components toward zero,
            # each no further than its box allows, in proportion to how far it may shrink
            nearest = [
                0.0 if n - change <= 0.0 <= n + change else min(abs(n - change), abs(n + change))
                for n in now
            ]
            room = [abs(v) - m for v, m in zip(g, nearest, strict=True)]
            share = min(1.0, excess / sum(room)) if sum(room) > 0 else 0.0
            g = [math.copysign(abs(v) - share * r, v) for v, r in zip(g, room, strict=True)]
        g = np.array(g)
        return g, _compose(support, self.model.footstep(g, leg)), False

    def _placed(self, p: NDArray[np.float64], goal: NDArray[np.float64]) -> bool:
        """Whether a predicted footstep ``p`` puts the foot on ``goal`` (both support frame)."""
        miss = _relative(goal, p)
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
    ) -> list[PlannedStep]:
        """Footsteps from the current feet (poses (2, 3), ``cpg.LEGS`` order) to the target.

        ``check`` refuses a target under the robot's own feet; re-plans while walking skip it, since
        the other foot may pass near the target on the way.
        """
        feet = np.array(feet, dtype=np.float64)
        target = (
            check_target(target, feet, target_leg)
            if check
            else np.asarray(target, dtype=np.float64)
        )
        partner = self.partner_goal(target, target_leg)
        g = np.array(g_now, dtype=np.float64)
        steps: list[PlannedStep] = []
        for _ in range(self.config.max_steps):
            g, pose, final = self.choose(feet, support_leg, g, target, target_leg, partner)
            leg = 1 - support_leg
            feet[leg] = pose
            support_leg = leg
            steps.append(PlannedStep(leg, tuple(g.tolist()), tuple(pose.tolist()), final))
            if final:
                return steps
        return steps


def _relative(frame: NDArray[np.float64], pose: NDArray[np.float64]) -> NDArray[np.float64]:
    """``pose`` in the frame ``frame`` (both (x, y, yaw)), in scalar math: this runs every step."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    dx, dy = pose[0] - frame[0], pose[1] - frame[1]
    yaw = (pose[2] - frame[2] + math.pi) % (2 * math.pi) - math.pi
    return np.array([c * dx + s * dy, -s * dx + c * dy, yaw])


def _compose(frame: NDArray[np.float64], footstep: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = math.cos(frame[2]), math.sin(frame[2])
    yaw = (frame[2] + footstep[2] + math.pi) % (2 * math.pi) - math.pi
    return np.array(
        [
            frame[0] + c * footstep[0] - s * footstep[1],
            frame[1] + s * footstep[0] + c * footstep[1],
            yaw,
        ]
    )


def _stance2(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array(
        [
            0.5 * (a[0] + b[0]),
            0.5 * (a[1] + b[1]),
            math.atan2(math.sin(a[2]) + math.sin(b[2]), math.cos(a[2]) + math.cos(b[2])),
        ]
    )


def limit_command(g: NDArray[np.float64], limit: float) -> NDArray[np.float64]:
    """Scale ``g`` down into the L1 ball |g|_1 <= limit (direction kept)."""
    norm = float(np.abs(g).sum())
    return g * (limit / norm) if norm > limit else g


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
    if np.hypot(*(t[:2] - other[:2])) < 0.08:
        raise PlanningError(
            f"target ({t[0]:.3f}, {t[1]:.3f}) m is inside the robot's own footprint: the {LEGS[1 - target_leg]} "
            "foot stands there; valid targets are at least 8 cm from it"
        )
    return np.array([t[0], t[1], float(wrap_angle(t[2]))])


def naive_command(
    feet: NDArray[np.float64],
    target: NDArray[np.float64],
    target_leg: int,
    partner: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The naive controller: command proportional to the remaining stance error, stop when close;
    limited to the same ``COMMAND_LIMIT`` as the planner, so that both walk equally safely."""
    goals = (target, partner) if target_leg == LEFT else (partner, target)
    e = _relative(_stance2(feet[0], feet[1]), _stance2(*goals))
    if np.hypot(e[0], e[1]) < 0.02 and abs(e[2]) < math.radians(3):
        return np.zeros(3)
    return limit_command(np.clip(e / np.array([0.3, 0.1, 0.5]), -1.0, 1.0), COMMAND_LIMIT)
