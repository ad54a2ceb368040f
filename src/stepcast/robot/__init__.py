"""The robots: nominal KidSize dimensions, marker layout, individuals and closed-form kinematics."""

from stepcast.robot.dimensions import NOMINAL, RobotDimensions
from stepcast.robot.individuals import Imperfections, Individual, load_individual
from stepcast.robot.kinematics import feet_forward_kinematics, leg_forward_kinematics

__all__ = [
    "NOMINAL",
    "Imperfections",
    "Individual",
    "RobotDimensions",
    "feet_forward_kinematics",
    "leg_forward_kinematics",
    "load_individual",
]
