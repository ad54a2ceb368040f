"""Footstep planning with a predictor, walked in closed loop (DESIGN 7). Never imports the simulator."""

from stepcast.plan.closed_loop import HIT_POSITION, HIT_YAW, SteppingRobot, Walk, walk_to
from stepcast.plan.footstep_model import FootstepModel
from stepcast.plan.planner import FootstepPlanner, PlannerConfig, check_target

__all__ = [
    "HIT_POSITION",
    "HIT_YAW",
    "FootstepModel",
    "FootstepPlanner",
    "PlannerConfig",
    "SteppingRobot",
    "Walk",
    "check_target",
    "walk_to",
]
