"""What both model builders (``sim.mjcf``, stepcast's own robots; ``sim.imported``, a robot's
own MJCF file) call the MuJoCo elements they make, the constants they share, and where MuJoCo's
warnings go."""

from __future__ import annotations

import mujoco

GEAR_ARMATURE = 0.002  # regularises the passive gear hinge [kg m^2]
GEAR_DAMPING = 0.3  # gear train friction [N m s/rad]


def joint_name(leg: str, joint: str) -> str:
    """The servo hinge of ``joint`` on ``leg`` (``"left"``, ``"right"``)."""
    return f"{leg}_{joint}"


#: MuJoCo's last warning: kept here instead of printed and appended to ``MUJOCO_LOG.TXT`` in the
#: working directory, which stepcast never writes (``tests/test_safety.py``)
LAST_WARNING: list[str] = []


def keep_warning(message: str) -> None:
    LAST_WARNING[:] = [message.strip()]


mujoco.set_mju_user_warning(keep_warning)  # on import, before any model is parsed
