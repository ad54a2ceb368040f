"""Motion capture to footsteps, for simulated and real recordings alike (DESIGN 5.2).

Nothing here imports MuJoCo or the simulator: C3D files, marker groups, gap filling, step
detection and footsteps are plain array code.
"""

from stepcast.mocap.c3d import Recording, read_c3d, write_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.steps import StepDetector, extract_steps

__all__ = ["GroupMap", "Recording", "StepDetector", "extract_steps", "read_c3d", "write_c3d"]
