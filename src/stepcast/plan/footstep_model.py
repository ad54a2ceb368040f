"""A footstep predictor tabulated over a grid of commands: the planner's model of each foot's
reach, inverted within the box of commands that the gait's rate limiter allows at the next step."""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stepcast.errors import PlanningError
from stepcast.gait.control import GaitConfig
from stepcast.gait.cpg import LEFT, RIGHT
from stepcast.geometry import relative_pose, wrap_angle
from stepcast.predict.base import FOOTPRINT, Predictor, require_target

YAW_WEIGHT = 0.1  # [m/rad]: 1 rad of heading counts like 10 cm of position
#: Largest |g|_1 any controller here commands: the open-loop gait falls when several command
#: components are large at once; with 0.6 ariane fell in 1 of 50 planned walks, 1.0 in 9 of 100.
COMMAND_LIMIT = 0.6
#: The same with the gait's trunk-attitude feedback on (``GaitConfig.feedback``): chosen by
#: planned walks on targets of seed 3 (the report's are seed 1), both robots, caps 0.8-2.2
#: (``tools/planning_hits.py --feedback``, docs/planning.md).
FEEDBACK_COMMAND_LIMIT = 1.3


def limit_for(gait: GaitConfig) -> float:
    """The largest |g|_1 the planners command to a robot with this gait: never beyond its command
    envelope (``GaitConfig.feedback_command_l1_limit``), which would walk another command than
    the one planned."""
    limit = FEEDBACK_COMMAND_LIMIT if gait.feedback else COMMAND_LIMIT
    return min(limit, gait.feedback_command_l1_limit)


GRID = np.linspace(-1.0, 1.0, 41)  # command grid, spacing 0.05
SPACING = GRID[1] - GRID[0]
_SPACING = float(SPACING)
_GRID_LIST = GRID.tolist()
_FAR = 1e3  # [m]: a footstep no goal is near, for commands the planner must not use


class FootstepModel:
    """A predictor tabulated over the command grid, per stepping leg: p = table[leg][i, j, k].

    Commands are kept within ``command_limit`` in the L1 norm, |g_sag| + |g_lat| + |g_turn|: the open
    loop gait falls when several components are large at once (``COMMAND_LIMIT``; with feedback
    ``FEEDBACK_COMMAND_LIMIT``).
    """

    def __init__(
        self, predictor: Predictor, gait: GaitConfig, command_limit: float | None = None
    ) -> None:
        require_target(predictor, FOOTPRINT, "the planner (it steps from where each foot landed)")
        self.predictor = predictor
        self.gait = gait
        #: the largest |g|_1 of a command (``limit_for`` the gait by default)
        command_limit = limit_for(gait) if command_limit is None else command_limit
        self.command_limit = command_limit
        n = len(GRID)
        #: interpolation needs no unwrapping of yaw along the grid: ``_fill`` keeps the footsteps'
        #: yaw far from the +-pi seam
        self.table = np.full((2, n, n, n, 3), np.nan)
        ahead = _ahead(command_limit)
        self._fill_legs(ahead)
        #: the largest change of each command component from one step to the next
        self.max_change = gait.command_rate_limit / gait.step_frequency
        self._outside = _outside(command_limit)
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
        # per leg and component, flat: one gather each in ``best_two_steps``
        self._padded = np.ascontiguousarray(padded.reshape(2, -1, 3).transpose(0, 2, 1))
        halt = self.table[:, n // 2, n // 2, n // 2]  # (2, 3): footstep of each leg at g = 0
        self.halt = halt
        #: farthest any footstep lands from the support foot [m]: goals beyond need more steps
        #: (over the footsteps evaluated ahead; the farthest lie at the grid's corners)
        known = self.table.reshape(2, -1, 3)[:, ahead]
        self.reach = float(np.max(np.hypot(known[..., 0], known[..., 1])))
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
        if not (self.advance > 0).all():  # the braking curve divides by it (tests/test_planner.py)
            axis = ("forward", "sideways", "turn")[int(np.argmin(self.advance > 0))]
            raise PlanningError(
                f"the model's footsteps do not advance {axis} with the command (per step at "
                f"|g| = 1: {np.round(self.advance, 4).tolist()} m, m, rad): the planner cannot steer "
                "this gait; tune it (stepcast tune) or fit the model on its own steps"
            )
        #: bounding boxes of the footsteps near a step's box of commands (``error_bound``)
        self._bounds: dict[tuple[int, ...], tuple[float, ...]] = {}

    def _fill(self, leg: int, flat: NDArray[np.int64]) -> None:
        """Evaluate the predictor at the grid commands ``flat`` (flat indices) not yet known."""
        table = self.table[leg].reshape(-1, 3)
        todo = flat[np.isnan(table[flat, 0])]
        if len(todo):
            table[todo] = self._footsteps(_GRID_POINTS[todo], np.full(len(todo), leg))

    def _fill_legs(self, flat: NDArray[np.int64]) -> None:
        """``_fill`` for both legs at once, in one call of the predictor (an empty table)."""
        g = _GRID_POINTS[flat]
        p = self._footsteps(np.concatenate([g, g]), np.repeat([LEFT, RIGHT], len(flat)))
        table = self.table.reshape(2, -1, 3)
        table[LEFT, flat], table[RIGHT, flat] = p[: len(flat)], p[len(flat) :]

    def _footsteps(self, g: NDArray[np.float64], leg: NDArray[np.int64]) -> NDArray[np.float64]:
        p = self.predictor.footsteps(g, leg)
        if np.abs(p[:, 2]).max(initial=0.0) >= 0.5 * math.pi:
            raise PlanningError(
                "the model predicts footsteps turning by 90 degrees or more; the planner's table "
                "cannot interpolate them"
            )
        return p

    def _known_cubes(self, leg: int, corner: NDArray[np.int64]) -> None:
        """The interpolation cells at grid indices ``corner`` (m, 3) known (``_fill``)."""
        n = len(GRID)
        cells = (corner[:, None, :] + _CORNERS[None]).reshape(-1, 3)
        self._fill(leg, np.unique(np.ravel_multi_index(np.minimum(cells, n - 1).T, (n, n, n))))

    def _box(self, g_now: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Grid index ranges [lo, hi) per axis of the commands the next step can reach."""
        n, change = len(GRID), self.max_change
        lo, hi = [], []
        for v in np.asarray(g_now, dtype=np.float64).reshape(3).tolist():  # searchsorted's, scalar
            lo.append(min(max(bisect.bisect_left(_GRID_LIST, v - change - 1e-9), 0), n - 1))
            hi.append(min(max(bisect.bisect_right(_GRID_LIST, v + change + 1e-9), 1), n))
        return np.array(lo), np.array(hi)

    def error_bound(self, goal: Sequence[float], leg: int, g_now: Sequence[float]) -> float:
        """A lower bound of ``best_command``'s weighted error for ``goal`` (support frame) at this
        step's box of commands, in scalar code: the planner skips the search where no footstep it
        could find is near enough to use.

        Every footstep that search can return, on the grid or interpolated between it, lies within
        the bounding box (x, y and yaw) of the tabulated footsteps from one grid point below the
        box to one above it (interpolation's cells; those within the command limit and three
        spacings beyond are all known, ``__init__``).
        """
        lo, hi = self._box(g_now)
        key = (leg, *lo.tolist(), *hi.tolist())
        bounds = self._bounds.get(key)
        if bounds is None:
            top = len(GRID)
            near = self.table[leg][
                max(lo[0] - 1, 0) : min(hi[0] + 1, top),
                max(lo[1] - 1, 0) : min(hi[1] + 1, top),
                max(lo[2] - 1, 0) : min(hi[2] + 1, top),
            ].reshape(-1, 3)
            near = near[~np.isnan(near[:, 0])]
            if self._outside[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]].all() or not len(near):
                bounds = ()  # the search's fallback (a box outside the limit): no bound
            else:
                bounds = (*near.min(axis=0).tolist(), *near.max(axis=0).tolist())
            self._bounds[key] = bounds
        if not bounds:
            return 0.0
        x_min, y_min, yaw_min, x_max, y_max, yaw_max = bounds
        dx = max(x_min - goal[0], goal[0] - x_max, 0.0)
        dy = max(y_min - goal[1], goal[1] - y_max, 0.0)
        if yaw_min <= goal[2] <= yaw_max:
            dyaw = 0.0
        else:  # yaws lie within +-90 degrees (``_fill``): the nearer end, around the circle
            dyaw = min(abs(wrap_angle(goal[2] - yaw_min)), abs(wrap_angle(goal[2] - yaw_max)))
        # less a margin for the rounding of interpolated footsteps
        return max(math.sqrt(dx * dx + dy * dy + (YAW_WEIGHT * dyaw) ** 2) - 1e-9, 0.0)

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
        box = (slice(lo[0], hi[0]), slice(lo[1], hi[1]), slice(lo[2], hi[2]))
        diff = self.table[leg][box] - goal
        diff[..., 2] = wrap_angle(diff[..., 2]) * YAW_WEIGHT
        cost = np.einsum("...i,...i->...", diff, diff)
        outside = self._outside[box]
        cost[outside] = np.inf
        if outside.all():  # the box lies outside the safe region: the nearest inside
            cost = (
                np.abs(GRID[lo[0] : hi[0], None, None])
                + np.abs(GRID[None, lo[1] : hi[1], None])
                + np.abs(GRID[None, None, lo[2] : hi[2]])
            )
        at = int(np.argmin(cost))
        best = float(cost.flat[at])
        ij, k = divmod(at, cost.shape[2])
        i, j = divmod(ij, cost.shape[1])
        index = (lo[0] + i, lo[1] + j, lo[2] + k)
        g = GRID[list(index)]
        if math.sqrt(best) > refine_within:  # far from placeable: the grid point will do
            if np.isnan(self.table[leg][index][0]):
                self._fill(leg, np.array([np.ravel_multi_index(index, self.table.shape[1:4])]))
            return g, self.table[leg][index], math.sqrt(best)
        # refine between grid points: two rounds of a 3x3x3 search on the trilinear interpolation
        # (exact for this piecewise-linear map: its kinks, at g = 0, lie on grid planes)
        low = np.maximum(g_now - self.max_change, -1.0)
        high = np.minimum(g_now + self.max_change, 1.0)
        for offsets in _REFINE:
            candidates = np.minimum(np.maximum(g + offsets, low), high)  # np.clip's
            candidates = candidates[np.abs(candidates).sum(axis=1) <= self.command_limit + 1e-9]
            if not len(candidates):
                break
            d = self.interpolate(candidates, leg) - goal
            d[:, 2] = wrap_angle(d[:, 2]) * YAW_WEIGHT
            g = candidates[int(np.argmin((d * d).sum(axis=1)))]
        weights = np.array([1.0, 1.0, YAW_WEIGHT])
        p = self.footstep(g, leg)
        err = (p - goal) * weights
        err[2] = wrap_angle(p[2] - goal[2]) * YAW_WEIGHT
        return g, p, float(np.linalg.norm(err))

    def best_two_steps(
        self,
        goal: NDArray[np.float64],
        leg: int,
        g_now: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
        """Two steps looked at together: ``leg`` steps now, then the other leg (now the support
        foot) steps to ``goal``, given in the support foot's frame. Both commands on the grid, each
        within the box of the one before and within the command limit.

        Placing one foot after the other, greedily, lets the pair chase each other: each placement
        leaves the other foot's next step outside its box, and the robot shuffles about the target.

        Returns ``(g of the first step, its footstep, weighted error [m] of the second)``.
        """
        lo, hi = self._box(g_now)
        first = lo + _box_offsets(tuple((hi - lo).tolist()))
        first = first[~self._outside[first[:, 0], first[:, 1], first[:, 2]]]
        if not len(first):
            return g_now.copy(), self.footstep(g_now, leg), math.inf
        p1 = self.table[leg][first[:, 0], first[:, 1], first[:, 2]]
        wanted = relative_pose(p1[:, :2], p1[:, 2], goal[:2], goal[2])  # goal from each landing
        flat = np.ravel_multi_index((first + self._pad).T, self._padded_shape)
        second = flat[:, None] + self._window_flat[None]  # (n, window): the other leg's commands
        x, y, yaw = self._padded[1 - leg]
        dx = x[second] - wanted[:, 0, None]
        dy = y[second] - wanted[:, 1, None]
        # no wrap: footstep yaws are far from the seam, and so is the best
        dyaw = (yaw[second] - wanted[:, 2, None]) * YAW_WEIGHT
        # the squared distance as numpy's einsum sums it here, (x^2 + yaw^2) + y^2 (tested)
        cost = (dx * dx + dyaw * dyaw) + dy * dy
        at = int(np.argmin(cost))
        best = float(cost.flat[at])
        n = at // cost.shape[1]
        return GRID[first[n]], p1[n], math.sqrt(best) if best < _FAR**2 else math.inf

    def interpolate(self, g: NDArray[np.float64], leg: int) -> NDArray[np.float64]:
        """Trilinear interpolation of the table at commands ``g`` (m, 3) -> footsteps (m, 3)."""
        n = len(GRID)
        u = np.minimum(np.maximum((g + 1.0) / SPACING, 0.0), n - 1 - 1e-9)  # np.clip's
        i0 = u.astype(np.int64)
        f = u - i0
        flat = (i0[:, 0] * n + i0[:, 1]) * n + i0[:, 2]
        table = self.table[leg].reshape(-1, 3)
        corners = table[flat[:, None] + _CORNERS_FLAT]  # (m, 8, 3), in C order of the cell
        if np.isnan(corners[..., 0]).any():  # a command the planner does not read ahead
            self._known_cubes(leg, i0)
            corners = table[flat[:, None] + _CORNERS_FLAT]
        w = np.empty((len(g), 3, 2))  # per axis, the weights of the cell's lower and upper side
        w[:, :, 0] = 1.0 - f
        w[:, :, 1] = f
        weights = (w[:, 0, :, None, None] * w[:, 1, None, :, None]) * w[:, 2, None, None, :]
        weights = weights.reshape(-1, 8)
        # the corners summed one after the other, in C order: ``footstep`` sums them so too
        out = weights[:, 0, None] * corners[:, 0]
        for c in range(1, 8):
            out += weights[:, c, None] * corners[:, c]
        out[:, 2] = wrap_angle(out[:, 2])
        return out

    def footstep(self, g: ArrayLike, leg: int) -> NDArray[np.float64]:
        """The tabulated footstep at one command ``g`` (3,): ``interpolate`` of one row."""
        return np.array(self.footstep_tuple(g, leg))

    def footstep_tuple(self, g: ArrayLike, leg: int) -> tuple[float, float, float]:
        """``footstep`` as a tuple of floats, in scalar code: ``interpolate``'s numbers, bit for
        bit (most steps of a plan call it once; tests/test_planner.py)."""
        n = len(GRID)
        top = n - 1 - 1e-9
        at, frac = [], []
        values = g if isinstance(g, tuple) else np.asarray(g, dtype=np.float64).reshape(3).tolist()
        for v in values:
            u = (v + 1.0) / _SPACING
            u = top if u > top else 0.0 if u < 0.0 else u  # ``interpolate``'s clip
            i = int(u)
            at.append(i)
            frac.append(u - i)
        table = self.table[leg].reshape(-1, 3)
        corners = table[((at[0] * n + at[1]) * n + at[2]) + _CORNERS_FLAT].tolist()
        if any(c[0] != c[0] for c in corners):  # NaN: a cell the planner does not read ahead
            x, y, yaw = self.interpolate(np.asarray(g, dtype=np.float64).reshape(1, 3), leg)[0]
            return (float(x), float(y), float(yaw))
        fx, fy, fz = frac
        wx0, wx1, wy0, wy1, wz0, wz1 = 1.0 - fx, fx, 1.0 - fy, fy, 1.0 - fz, fz
        # the corners in C order, each weight (wx * wy) * wz, summed one after the other
        weights = [
            (wx0 * wy0) * wz0, (wx0 * wy0) * wz1, (wx0 * wy1) * wz0, (wx0 * wy1) * wz1,
            (wx1 * wy0) * wz0, (wx1 * wy0) * wz1, (wx1 * wy1) * wz0, (wx1 * wy1) * wz1,
        ]  # fmt: skip
        (cx, cy, cyaw), w = corners[0], weights[0]
        x, y, yaw = w * cx, w * cy, w * cyaw
        for w, (cx, cy, cyaw) in zip(weights[1:], corners[1:], strict=True):
            x, y, yaw = x + w * cx, y + w * cy, yaw + w * cyaw
        return (x, y, wrap_angle(yaw))


_OFFSETS = np.stack(
    np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij"), -1
).reshape(-1, 3)
#: the two rounds of refinement's candidate offsets around the best command so far
_REFINE = [radius * _OFFSETS for radius in (SPACING / 2, SPACING / 4)]
_CELL = np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")  # index offsets of a grid cell's corners
_CORNERS = np.stack([c.ravel() for c in _CELL], axis=1)  # the same, (8, 3)
#: the same as flat offsets in a table of the grid's shape, in C order
_CORNERS_FLAT = (_CORNERS[:, 0] * len(GRID) + _CORNERS[:, 1]) * len(GRID) + _CORNERS[:, 2]


#: every command of the grid (n^3, 3), in the table's flat order
_GRID_POINTS = np.stack(np.meshgrid(GRID, GRID, GRID, indexing="ij"), axis=-1).reshape(-1, 3)
_GRID_POINTS.flags.writeable = False


@functools.cache
def _ahead(command_limit: float) -> NDArray[np.int64]:
    """The grid commands (flat indices) the planner reads ahead, where the predictor is evaluated
    when the table is built: the commands within the limit and one interpolation cell beyond,
    the grid's edges (the farthest footsteps, for ``reach``) and the axes' ends (``advance``).
    The rest, NaN, is filled when read (``_fill``); a footstep is the same number either way
    (the predictors work row by row)."""
    size = np.abs(_GRID_POINTS)
    at_one = np.isclose(size, 1.0).sum(axis=1)
    ahead = (
        (size.sum(axis=1) <= command_limit + 3 * SPACING + 1e-9)
        | (at_one >= 2)
        | ((at_one == 1) & (np.isclose(size, 0.0).sum(axis=1) == 2))
    )
    flat = np.flatnonzero(ahead)
    flat.flags.writeable = False
    return flat


@functools.cache
def _outside(command_limit: float) -> NDArray[np.bool_]:
    """The grid commands beyond the command limit, (n, n, n)."""
    a = np.abs(GRID)
    outside = (a[:, None, None] + a[None, :, None] + a[None, None, :]) > command_limit + 1e-9
    outside.flags.writeable = False
    return outside


@functools.cache
def _box_offsets(shape: tuple[int, int, int]) -> NDArray[np.int64]:
    """Index offsets (m, 3) of a box of grid points of ``shape``, in C order."""
    return np.stack(np.meshgrid(*(np.arange(k) for k in shape), indexing="ij"), -1).reshape(-1, 3)
