"""What both model builders (``sim.mjcf``, stepcast's own robots; ``sim.imported``, a robot's
own MJCF file) call the MuJoCo elements they make, and the constants they share."""

from __future__ import annotations

GEAR_ARMATURE = 0.002  # regularises the passive gear hinge [kg m^2]
GEAR_DAMPING = 0.3  # gear train friction [N m s/rad]


def joint_name(leg: str, joint: str) -> str:
    """The servo hinge of ``joint`` on ``leg`` (``"left"``, ``"right"``)."""
    return f"{leg}_{joint}"
