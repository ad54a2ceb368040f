"""A ball in the MuJoCo world (issue 29): a tennis ball that rolls on the field, for a foot to
step on, and a KidSize soccer ball, to kick.

The tennis ball is the ITF's (Rules of Tennis, Appendix I): diameter 6.54-6.86 cm, mass
56.0-59.4 g; stepcast's is the middle of both. Its rubber core is a hollow shell; the wall
thickness (3.5 mm) and the rolling resistance on the field (a coefficient of 0.05, about a felt
ball on carpet) are assumptions, not measurements. Its inertia is a uniform spherical shell's,
I = 2/5 m (R^5 - r^5) / (R^3 - r^3).

The KidSize ball: the Humanoid League's laws ask for a FIFA size 1 ball ("FIFA Mini Ball" in the
2026 rules, Law 2). FIFA publishes no size-1 figures; makers sell them at 41-45 cm around, and
stepcast's is 43 cm (13.7 cm across) and 150 g, with a 5 mm wall: sizes and mass of a typical
mini ball, assumptions rather than a standard.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

#: The ball's body, free joint and geom: a name no robot's model uses for its own elements (a
#: model's ``ball`` joint, say), so that nothing of the model needs renaming.
NAME = "stepcast_ball"
PARKED = (50.0, 50.0)  # [m]: where a ball waits, out of every walk's way, until it is placed


@dataclass(frozen=True)
class Ball:
    diameter: float  # [m]
    mass: float  # [kg]
    wall: float  # [m]: shell thickness
    rolling_resistance: float  # rolling resistance coefficient on the field [1]
    rgba: tuple[float, float, float, float] = (0.8, 0.95, 0.2, 1.0)  # its colour

    @property
    def radius(self) -> float:
        return self.diameter / 2

    @property
    def inertia(self) -> float:
        """Moment of inertia about any axis through the centre [kg m^2]."""
        outer, inner = self.radius, self.radius - self.wall
        return 0.4 * self.mass * (outer**5 - inner**5) / (outer**3 - inner**3)


TENNIS_BALL = Ball(diameter=0.067, mass=0.0577, wall=0.0035, rolling_resistance=0.05)
KIDSIZE_BALL = Ball(0.137, 0.150, 0.005, 0.05, rgba=(1.0, 0.45, 0.1, 1.0))


def add_ball(spec: mujoco.MjSpec, ball: Ball) -> None:
    """Add ``ball`` to the world of ``spec``, resting on the floor at ``PARKED``: a free body that
    touches the floor and every part of the robot. MuJoCo's rolling friction is a length, the
    coefficient times the radius; the floor's own rolling friction is far smaller, and a contact
    takes the larger of its two geoms'."""
    body = spec.worldbody.add_body(name=NAME, pos=[*PARKED, ball.radius])
    body.add_freejoint(name=NAME)
    i = ball.inertia
    geom = body.add_geom(
        name=NAME,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[ball.radius, 0, 0],
        rgba=list(ball.rgba),
        condim=6,  # rolling friction acts only with 6 contact dimensions
        contype=1,
        conaffinity=1,
        friction=[0.6, 0.005, ball.rolling_resistance * ball.radius],
    )
    geom.mass = 0.0  # the body's inertia below is the shell's, not a solid sphere's
    body.mass = ball.mass
    body.ipos = [0.0, 0.0, 0.0]  # unset, the compiler puts the centre of mass elsewhere
    body.inertia = [i, i, i]
    body.explicitinertial = True
