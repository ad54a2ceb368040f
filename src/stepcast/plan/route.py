"""A path for the stance around obstacles (issue 29): the shortest path from the stance to the
goal stance that keeps clear of circles, on a visibility graph.

Each obstacle is a circle the stance's centre must stay out of: the obstacle's radius, and the
clearance its parts keep, and how far the feet reach from the stance's centre (``inflate``).
The graph's nodes are the start, the goal and the corners of a regular polygon drawn around
each circle; its edges, the straight lines between nodes that cut no circle. The path's corners
are the via points the walk heads for (``planner.FootstepPlanner`` with ``obstacles``).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

SIDES = 8  # the polygon drawn around each circle
#: a circle's polygon corners lie this far outside it, relative to its radius, beyond the
#: circumscribed polygon's: the polygon's own sides then clear the circle
_OUTSIDE = 1.0 / math.cos(math.pi / SIDES) + 1e-3


def inflate(obstacles: ArrayLike, radius: float, clearance: float, reach: float) -> NDArray:
    """Circles (n, 3) x, y, radius [m] the stance's centre keeps out of, for obstacles of
    ``radius`` at ``obstacles`` (n, 2), kept ``clearance`` from by feet that reach ``reach``
    from the stance's centre."""
    centres = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([centres, np.full(len(centres), radius + clearance + reach)])


def blocked(a: ArrayLike, b: ArrayLike, circles: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether each segment from ``a`` (m, 2) to ``b`` (m, 2) cuts any of ``circles`` (n, 3)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if not len(circles):
        return np.zeros(len(a), dtype=bool)
    d = b - a  # (m, 2)
    length_sq = np.maximum((d * d).sum(axis=1), 1e-18)
    to_centre = circles[None, :, :2] - a[:, None, :]  # (m, n, 2)
    t = np.clip((to_centre * d[:, None, :]).sum(axis=2) / length_sq[:, None], 0.0, 1.0)
    nearest = a[:, None, :] + t[..., None] * d[:, None, :]
    gap = ((nearest - circles[None, :, :2]) ** 2).sum(axis=2)
    return (gap < circles[None, :, 2] ** 2).any(axis=1)


def clear(a: Sequence[float], b: Sequence[float], circles: list[list[float]]) -> bool:
    """Whether the segment from ``a`` to ``b`` (x, y) cuts none of ``circles`` (a list of
    [x, y, radius]): ``blocked`` of one segment, in scalar code (the planner asks every step)."""
    ax, ay = float(a[0]), float(a[1])
    dx, dy = float(b[0]) - ax, float(b[1]) - ay
    length_sq = max(dx * dx + dy * dy, 1e-18)
    for cx, cy, r in circles:
        t = ((cx - ax) * dx + (cy - ay) * dy) / length_sq
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        gx, gy = ax + t * dx - cx, ay + t * dy - cy
        if gx * gx + gy * gy < r * r:
            return False
    return True


def inside(points: ArrayLike, circles: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which of ``circles`` (n, 3) contain each of ``points`` (..., 2): shape (..., n)."""
    gap = np.asarray(points, dtype=np.float64)[..., None, :2] - circles[:, :2]
    return (gap * gap).sum(axis=-1) < circles[:, 2] ** 2


def fit(circles: ArrayLike, *points: ArrayLike) -> NDArray[np.float64]:
    """``circles`` (n, 3), each shrunk where needed to leave each of ``points`` (x, y) just
    outside it: a stance that starts in one walks out of it keeping what clearance it has, and
    one whose goal lies in one (an obstacle near the ball) keeps all the clearance the goal
    leaves."""
    out = np.array(circles, dtype=np.float64).reshape(-1, 3)
    for point in points:
        p = np.asarray(point, dtype=np.float64)[:2]
        gap = np.hypot(*(out[:, :2] - p).T)
        out[:, 2] = np.minimum(out[:, 2], 0.99 * gap)
    return out


_ANGLES = 2 * math.pi * np.arange(SIDES) / SIDES
_RING = np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES)]) * _OUTSIDE


def route(start: ArrayLike, goal: ArrayLike, circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """The via points (k, 2) from ``start`` to ``goal`` (x, y) around ``circles``, ending with the
    goal: just the goal where the line to it is clear, or where no path reaches it
    (``routes`` of one goal)."""
    return routes(start, np.asarray(goal, dtype=np.float64)[None, :2], circles)[0]


def routes(
    start: ArrayLike, goals: ArrayLike, circles: NDArray[np.float64]
) -> list[NDArray[np.float64]]:
    """``route`` from ``start`` to each of ``goals`` (k, 2) on one visibility graph (the
    forecast of several approaches, ``plan.kick``). Circles that hold the start or a goal
    shrink to leave them out (``fit``). Where no path around them reaches a goal (robots that
    close the way, for a moment), the route is the straight line to it: the walk goes on, and
    whatever it touches counts (a reproduce run stopped on one, tests/test_kick.py)."""
    start = np.asarray(start, dtype=np.float64)[:2]
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    circles = fit(circles, start, *goals)
    direct = ~blocked(np.broadcast_to(start, goals.shape), goals, circles)
    if direct.all():
        return [g[None].copy() for g in goals]
    corners = (circles[:, None, :2] + circles[:, None, 2:] * _RING[None]).reshape(-1, 2)
    corners = corners[~inside(corners, circles).any(axis=1)]
    nodes = np.vstack([start, corners])
    n = len(nodes)
    i, j = np.triu_indices(n, 1)
    free = ~blocked(nodes[i], nodes[j], circles)
    i, j = i[free], j[free]
    distance, previous = _shortest(n, i, j, np.hypot(*(nodes[i] - nodes[j]).T))
    # the last leg, from each node the goal can see: (k, n)
    k = len(goals)
    seen = ~blocked(np.repeat(goals, n, axis=0), np.tile(nodes, (k, 1)), circles).reshape(k, n)
    last = np.hypot(goals[:, None, 0] - nodes[None, :, 0], goals[:, None, 1] - nodes[None, :, 1])
    total = np.where(seen, distance[None] + last, np.inf)
    out = []
    for goal, costs in zip(goals, total, strict=True):
        at = int(np.argmin(costs))
        if not np.isfinite(costs[at]):
            out.append(goal[None].copy())
            continue
        path = [at]
        while path[-1] != 0:
            path.append(int(previous[path[-1]]))
        out.append(np.vstack([nodes[path[-2::-1]], goal]))
    return out


def _shortest(
    n: int, i: NDArray[np.int64], j: NDArray[np.int64], length: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Dijkstra's shortest paths from node 0 over the ``n`` nodes and the undirected edges
    ``i``-``j`` of ``length``: the distance to each node and its predecessor (-1 for none). A
    few dozen nodes and edges: quicker in Python than scipy's, whose checks of its input cost
    more than the search (``benchmarks/speed.py``)."""
    edges: list[list[tuple[float, int]]] = [[] for _ in range(n)]
    for a, b, w in zip(i.tolist(), j.tolist(), length.tolist(), strict=True):
        edges[a].append((w, b))
        edges[b].append((w, a))
    distance, previous = [math.inf] * n, [-1] * n
    distance[0] = 0.0
    queue = [(0.0, 0)]
    while queue:
        d, at = heapq.heappop(queue)
        if d > distance[at]:
            continue
        for w, to in edges[at]:
            if d + w < distance[to]:
                distance[to], previous[to] = d + w, at
                heapq.heappush(queue, (d + w, to))
    return np.array(distance), np.array(previous)


def length_left(here: Sequence[float], via: list[list[float]]) -> float:
    """The length of the path from ``here`` through ``via`` (a list of [x, y]) [m], leg by leg
    in scalar code (the planner asks every step it walks around obstacles); numpy's hypot, as
    the closed loop has always measured it."""
    points = [here, *via]
    return sum(float(np.hypot(b[0] - a[0], b[1] - a[1])) for a, b in itertools.pairwise(points))
