"""stepcast: footstep prediction and planning for CPG-walking humanoid robots.

The main entry points, one per stage (imported on first use, so that ``import stepcast`` stays
light and the motion-capture stage never loads MuJoCo)::

    import stepcast

    robot = stepcast.load_individual("ariane")
    stepcast.walk_session(robot, minutes=1, seed=1, out="sessions/ariane-1")
    steps = stepcast.session_steps("sessions/ariane-1")
    model = stepcast.fit_predictor(steps, robot)
    p = model.predictor.footsteps([[0.5, 0.0, 0.2]], ["left"])  # (x, y, yaw) in the support foot

Layers, each importing only those below it: ``report`` > ``plan`` | ``sim`` > ``predict`` >
``mocap`` > ``robot`` > ``gait``; ``geometry``, ``step_transform``, ``errors`` and ``atomic`` serve
them all, and ``cli`` sits on top.
"""

import os
from importlib.metadata import PackageNotFoundError, version

from stepcast.lazy import exports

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

#: Public name -> the module that defines it.
_EXPORTS = {
    "GaitConfig": "stepcast.gait.control",
    "Individual": "stepcast.robot.individuals",
    "load_individual": "stepcast.robot.individuals",
    "load_robot": "stepcast.sim.robots",
    "simulate_session": "stepcast.sim.simulator",
    "walk_session": "stepcast.sim.session",
    "session_steps": "stepcast.sim.session",
    "Walker": "stepcast.sim.walker",
    "read_c3d": "stepcast.mocap.c3d",
    "GroupMap": "stepcast.mocap.groups",
    "StepDetector": "stepcast.mocap.steps",
    "extract_steps": "stepcast.mocap.steps",
    "recording_steps": "stepcast.mocap.steps",
    "KinematicPredictor": "stepcast.predict.kinematic",
    "LearnedPredictor": "stepcast.predict.linear",
    "fit_predictor": "stepcast.predict.fit",
    "load_model": "stepcast.predict.model_file",
    "FootstepModel": "stepcast.plan.footstep_model",
    "FootstepPlanner": "stepcast.plan.planner",
    "walk_to": "stepcast.plan.closed_loop",
    "reproduce": "stepcast.report.reproduce",
    "StepcastError": "stepcast.errors",
}

__all__ = ["__version__", *_EXPORTS]


__getattr__, __dir__ = exports(__name__, _EXPORTS)
