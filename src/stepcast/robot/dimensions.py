"""The nominal KidSize robot: dimensions, masses, servos and marker layout (DESIGN 4).

``RobotDimensions`` is the single source of truth: the MuJoCo model (``mjcf``), the closed-form
kinematics (``kinematics``) and the motion-capture marker layout (``markers``) are all built
from it. The nominal
instance is the "CAD" robot that the kinematic predictor knows; an individual (``individuals``) is a
perturbed copy of it plus imperfections that only the simulator sees.

Frames: the trunk frame sits at the pelvis, x forward, y left, z up. Each hip's three joint axes
(yaw, roll, pitch) intersect at the hip point; the ankle's two axes (pitch, roll) intersect at the
ankle point; the sole centre is ``ankle_height`` below the ankle point and ``foot_forward`` ahead.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from stepcast.errors import InvalidConfigError


@dataclass(frozen=True)
class RobotDimensions:
    """Dimensions [m], masses [kg] and servo properties of a KidSize humanoid."""

    thigh_length: float = 0.13  # hip point to knee axis [m]
    shank_length: float = 0.13  # knee axis to ankle point [m]
    hip_offset_y: float = 0.06  # lateral distance of each hip point from the trunk midline [m]
    hip_drop: float = 0.03  # hip points below the pelvis origin [m]
    ankle_height: float = 0.032  # ankle point above the sole [m]
    foot_length: float = 0.12  # [m]
    foot_width: float = 0.07  # [m]
    foot_thickness: float = 0.012  # [m]
    foot_forward: float = 0.01  # sole centre ahead of the ankle point [m]
    trunk_size: tuple[float, float, float] = (0.075, 0.12, 0.17)  # box depth, width, height [m]
    head_radius: float = 0.05  # [m]
    neck_length: float = 0.035  # gap between trunk top and head sphere [m]
    arm_length: float = 0.2  # [m]
    trunk_mass: float = 1.55  # [kg], includes electronics and battery
    head_mass: float = 0.25  # [kg]
    arm_mass: float = 0.15  # each [kg]
    hip_yaw_mass: float = 0.05  # [kg]
    hip_roll_mass: float = 0.1  # [kg]
    thigh_mass: float = 0.2  # [kg]
    shank_mass: float = 0.15  # [kg]
    ankle_mass: float = 0.08  # [kg]
    foot_mass: float = 0.12  # [kg]
    servo_gain: float = 80.0  # position servo proportional gain [N m/rad]
    servo_torque: float = 5.0  # servo torque limit [N m]
    servo_speed: float = 6.0  # servo no-load speed limit [rad/s]
    rotor_inertia: float = 0.01  # servo rotor inertia reflected through the gears [kg m^2]
    joint_damping: float = 0.6  # servo back-EMF and gear friction, viscous [N m s/rad]
    foot_friction: float = 1.0  # sliding friction coefficient of the sole [1]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low, high = RANGES[f.name]
            n = 3 if f.name == "trunk_size" else 1
            values = value if isinstance(value, tuple | list) else (value,)
            if n == 1 and isinstance(value, tuple | list):
                raise InvalidConfigError(
                    f"robot dimension {f.name}={value!r}: need one number from {low:g} to "
                    f"{high:g} {UNITS[f.name]}"
                )
            if n == 3 and (not isinstance(value, tuple | list) or len(value) != 3):
                raise InvalidConfigError(
                    f"robot dimension {f.name}={value!r}: need a list of 3 numbers (depth, "
                    f"width, height) from {low:g} to {high:g} {UNITS[f.name]}"
                )
            for v in values:
                if not (
                    isinstance(v, int | float)
                    and not isinstance(v, bool)
                    and math.isfinite(v)
                    and low <= v <= high
                ):
                    raise InvalidConfigError(
                        f"robot dimension {f.name}={value!r} is out of range; valid: "
                        f"{'numbers' if n > 1 else 'a number'} from {low:g} to {high:g} "
                        f"{UNITS[f.name]}"
                    )
            if n == 3:
                object.__setattr__(self, f.name, tuple(float(v) for v in values))
        if not 0.5 <= self.thigh_length / self.shank_length <= 2.0:
            raise InvalidConfigError(
                f"thigh_length/shank_length = {self.thigh_length / self.shank_length:.2f} is "
                "implausible; valid: 0.5 to 2"
            )

    @property
    def leg_length(self) -> float:
        """Hip point to sole with straight legs [m]."""
        return self.thigh_length + self.shank_length + self.ankle_height

    def sole_offset(self, leg: int) -> tuple[float, float, float]:
        """The sole centre in the foot body's frame (the ankle point's) [m]; the same for both legs."""
        return (self.foot_forward, 0.0, -self.ankle_height)

    @property
    def total_mass(self) -> float:
        legs = (
            self.hip_yaw_mass
            + self.hip_roll_mass
            + self.thigh_mass
            + self.shank_mass
            + self.ankle_mass
            + self.foot_mass
        )
        return self.trunk_mass + self.head_mass + 2 * self.arm_mass + 2 * legs

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


#: Valid range of each field: from a small KidSize robot to a small adult-size one; servo
#: properties cover hobby servos to industrial drives. Beyond them MuJoCo may go unstable.
RANGES: dict[str, tuple[float, float]] = {
    "thigh_length": (0.03, 0.6),
    "shank_length": (0.03, 0.6),
    "hip_offset_y": (0.01, 0.3),
    "hip_drop": (0.001, 0.2),
    "ankle_height": (0.005, 0.2),
    "foot_length": (0.03, 0.4),
    "foot_width": (0.02, 0.3),
    "foot_thickness": (0.002, 0.05),
    "foot_forward": (0.0001, 0.1),
    "trunk_size": (0.02, 1.0),
    "head_radius": (0.01, 0.3),
    "neck_length": (0.001, 0.2),
    "arm_length": (0.02, 1.0),
    "trunk_mass": (0.05, 50.0),
    "head_mass": (0.005, 10.0),
    "arm_mass": (0.005, 10.0),
    "hip_yaw_mass": (0.005, 10.0),
    "hip_roll_mass": (0.005, 10.0),
    "thigh_mass": (0.005, 10.0),
    "shank_mass": (0.005, 10.0),
    "ankle_mass": (0.005, 10.0),
    "foot_mass": (0.005, 10.0),
    "servo_gain": (1.0, 2000.0),
    "servo_torque": (0.1, 500.0),
    "servo_speed": (0.5, 50.0),
    "rotor_inertia": (1e-5, 1.0),
    "joint_damping": (0.001, 50.0),
    "foot_friction": (0.1, 3.0),
}
_UNIT_OF = {
    "mass": "kg",
    "gain": "N m/rad",
    "torque": "N m",
    "speed": "rad/s",
    "inertia": "kg m^2",
    "damping": "N m s/rad",
    "friction": "",
}
UNITS = {name: _UNIT_OF.get(name.rsplit("_", 1)[-1], "m") for name in RANGES}

NOMINAL = RobotDimensions()
