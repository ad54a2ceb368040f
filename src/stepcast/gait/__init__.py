"""The gait engine: leg interface, CPG and omnidirectional gait control (DESIGN 3). Pure functions."""

from stepcast.gait.control import (
    COMMAND_FIELDS,
    GaitConfig,
    exchange_leg_poses,
    halt_pose,
    joint_targets,
    leg_poses,
    limit_rate,
    validate_command,
)
from stepcast.gait.cpg import LEFT, LEGS, RIGHT, leg_phases, support_leg
from stepcast.gait.leg_interface import joints_to_leg, leg_to_joints

__all__ = [
    "COMMAND_FIELDS",
    "LEFT",
    "LEGS",
    "RIGHT",
    "GaitConfig",
    "exchange_leg_poses",
    "halt_pose",
    "joint_targets",
    "joints_to_leg",
    "leg_phases",
    "leg_poses",
    "leg_to_joints",
    "limit_rate",
    "support_leg",
    "validate_command",
]
