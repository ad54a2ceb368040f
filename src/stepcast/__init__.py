"""stepcast: footstep prediction and planning for CPG-walking humanoid robots."""

import os
from importlib.metadata import PackageNotFoundError, version

# MuJoCo picks its OpenGL backend when it is first imported: render offscreen (OSMesa) unless the
# user chose a backend or has a display.
if not os.environ.get("MUJOCO_GL") and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ["MUJOCO_GL"] = "osmesa"

try:
    __version__ = version("stepcast")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

__all__ = ["__version__"]
