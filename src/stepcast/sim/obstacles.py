"""Other robots on the field (issue 29): obstacles for the walk to keep clear of.

An obstacle is a KidSize robot seen from above: a cylinder 20 cm across and 50 cm tall (the
ROBOTIS OP3, 51 cm tall, spans about 20 cm at the hips and the feet together; a stated size,
not a measured one), standing, or walking slowly to and fro along a line (``PATROL`` either
side of where it starts), as a robot does that marks a player. In MuJoCo each is a mocap
body: it moves as it is told, whatever touches it, and its geom touches every part of the robot
and the ball. A world has a fixed number of them, compiled in and parked out of the way until
they are placed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

RADIUS = 0.10  # [m]
HEIGHT = 0.50  # [m]
PREFIX = "stepcast_obstacle"  # body and geom names: PREFIX + index
PARKED = (-50.0, -50.0)  # [m]: where obstacle k waits, k metres further along y
#: the fastest an obstacle walks here [m/s] (a slow KidSize walk; ariane's is about 0.15 m/s)
MAX_SPEED = 0.05
PATROL = 0.2  # [m]: how far a walking obstacle goes either side of its start before it turns


@dataclass(frozen=True)
class Obstacle:
    """A robot standing at (x, y) [m] at the walk's start and walking at (vx, vy) [m/s], to and
    fro within ``PATROL`` of its start."""

    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0

    def at(self, t: float) -> tuple[float, float]:
        """Where it stands ``t`` [s] after the start."""
        speed = math.hypot(self.vx, self.vy)
        if speed == 0.0:
            return self.x, self.y
        # a triangle wave: out along (vx, vy) to PATROL, back through the start to -PATROL, ...
        u = (speed * t + PATROL) % (4 * PATROL)
        along = (u if u <= 2 * PATROL else 4 * PATROL - u) - PATROL
        return self.x + self.vx / speed * along, self.y + self.vy / speed * along

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.vx, self.vy)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise ValueError(
                f"an obstacle is four finite numbers x, y [m], vx, vy [m/s]; got {values}"
            )
        if math.hypot(self.vx, self.vy) > MAX_SPEED + 1e-12:
            raise ValueError(
                f"an obstacle walks at most {MAX_SPEED} m/s; got {math.hypot(self.vx, self.vy):.3f}"
            )


def add_obstacles(spec: mujoco.MjSpec, count: int) -> None:
    """Add ``count`` obstacles to the world of ``spec``, parked."""
    for k in range(count):
        body = spec.worldbody.add_body(
            name=f"{PREFIX}{k}", mocap=True, pos=[PARKED[0], PARKED[1] - k, HEIGHT / 2 + 1e-3]
        )
        body.add_geom(
            name=f"{PREFIX}{k}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[RADIUS, HEIGHT / 2, 0],
            rgba=[0.25, 0.35, 0.8, 1.0],
            contype=1,
            conaffinity=1,
        )
