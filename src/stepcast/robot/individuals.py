"""Robot individuals: the nominal robot plus the imperfections of one physical robot (DESIGN 4).

Only the simulator sees an individual's imperfections; the kinematic predictor knows the nominal
skeleton alone, so it is wrong in the ways the paper names. Named individuals have fixed seeds:
``ariane`` (well built) and ``conny`` (worn gears, weak servos, a heavy top: she stumbles), ``random:SEED``
draws a new one, and a TOML file describes a user's own robot (``docs/robot-file.md``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stepcast.errors import InvalidConfigError, RobotFileError, UnknownRobotError, check_keys
from stepcast.gait.control import GaitConfig
from stepcast.robot.dimensions import NOMINAL, RobotDimensions
from stepcast.robot.kinematics import body_plan_from_dict
from stepcast.robot.leg_map import MjcfSource
from stepcast.robot.skeleton import Skeleton

N_JOINTS = 12  # both legs, cpg.LEGS order, leg_interface.JOINT_NAMES order within a leg


_SHAPES = {
    N_JOINTS: "12 numbers (left leg, then right leg; hip yaw to ankle roll)",
    2: "2 numbers (left, right)",
    3: "3 numbers (x, y, z)",
}


def _vector(value: object, name: str, n: int = N_JOINTS) -> tuple[float, ...]:
    """One number for all entries, or a list of exactly ``n`` numbers; NaN is refused."""
    values = list(value) if isinstance(value, list | tuple) else [value]
    wrong_length = isinstance(value, list | tuple) and len(values) != n
    if wrong_length or any(
        isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v) for v in values
    ):
        got = f"a list of {len(values)}" if wrong_length else f"{value!r}"
        raise InvalidConfigError(
            f"imperfection {name}: need one number or a list of {_SHAPES[n]}; got {got}"
        )
    return tuple(float(v) for v in (values if len(values) == n else values * n))


@dataclass(frozen=True)
class Imperfections:
    """How one physical robot differs from its nominal CAD model.

    Per-joint fields have 12 entries (left leg, then right leg; hip yaw to ankle roll) or one value
    for all joints.
    """

    joint_offset: tuple[float, ...] = (0.0,) * N_JOINTS  # link angle minus servo angle [rad]
    backlash: tuple[float, ...] = (0.0,) * N_JOINTS  # full dead band of the gear train [rad]
    elasticity: tuple[float, ...] = (math.inf,) * N_JOINTS  # series gear stiffness [N m/rad]
    servo_gain_scale: tuple[float, ...] = (1.0,) * N_JOINTS  # multiplies the nominal gain [1]
    thigh_length_delta: tuple[float, float] = (0.0, 0.0)  # per leg, left then right [m]
    shank_length_delta: tuple[float, float] = (0.0, 0.0)  # per leg [m]
    hip_offset_delta: tuple[float, float] = (0.0, 0.0)  # per leg, outward positive [m]
    mass_scale: float = 1.0  # all link masses [1]
    trunk_mass_scale: float = 1.0  # trunk only, on top of mass_scale [1]
    trunk_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # trunk centre of mass [m]
    foot_friction: float | None = None  # overrides the nominal friction if set [1]

    def __post_init__(self) -> None:
        for name in ("joint_offset", "backlash", "elasticity", "servo_gain_scale"):
            object.__setattr__(self, name, _vector(getattr(self, name), name))
        checks = {
            "joint_offset": (-0.2, 0.2),
            "backlash": (0.0, 0.1),
            "elasticity": (10.0, math.inf),
            "servo_gain_scale": (0.2, 3.0),
        }
        for name, (low, high) in checks.items():
            for v in getattr(self, name):
                if not low <= v <= high:
                    raise InvalidConfigError(
                        f"imperfection {name} value {v!r} is out of range; valid: {low} to {high}"
                    )
        for name in ("thigh_length_delta", "shank_length_delta", "hip_offset_delta"):
            values = _vector(getattr(self, name), name, 2)
            if any(abs(v) > 0.03 for v in values):
                raise InvalidConfigError(f"imperfection {name}={values} exceeds 0.03 m")
            object.__setattr__(self, name, values)
        com = _vector(self.trunk_com_offset, "trunk_com_offset", 3)
        if any(abs(v) > 0.05 for v in com):
            raise InvalidConfigError(f"imperfection trunk_com_offset={com} exceeds 0.05 m")
        object.__setattr__(self, "trunk_com_offset", com)
        for name in ("mass_scale", "trunk_mass_scale"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.5 <= v <= 2.0:
                raise InvalidConfigError(
                    f"imperfection {name}={v!r} is out of range; valid: 0.5 to 2"
                )
        friction = self.foot_friction
        if friction is not None and (
            isinstance(friction, bool)
            or not isinstance(friction, int | float)
            or not 0.1 <= friction <= 3.0
        ):
            raise InvalidConfigError(
                f"imperfection foot_friction={self.foot_friction!r} is out of range; valid: 0.1 to 3"
            )

    @classmethod
    def sample(cls, rng: np.random.Generator, severity: float = 1.0) -> Imperfections:
        """Draw a plausible robot; ``severity`` scales every deviation (1 = a typical robot)."""
        s = severity
        return cls(
            joint_offset=tuple(rng.normal(0.0, np.deg2rad(0.8) * s, N_JOINTS)),
            backlash=tuple(np.deg2rad(rng.uniform(0.3, 0.8, N_JOINTS) * s)),
            elasticity=tuple(rng.uniform(250.0, 450.0, N_JOINTS) / max(s, 0.25)),
            servo_gain_scale=tuple(np.clip(rng.normal(1.0, 0.05 * s, N_JOINTS), 0.5, 1.5)),
            thigh_length_delta=tuple(rng.normal(0.0, 0.0015 * s, 2)),
            shank_length_delta=tuple(rng.normal(0.0, 0.0015 * s, 2)),
            hip_offset_delta=tuple(rng.normal(0.0, 0.001 * s, 2)),
            mass_scale=float(np.clip(rng.normal(1.0, 0.03 * s), 0.8, 1.2)),
            trunk_mass_scale=float(np.clip(rng.normal(1.0, 0.05 * s), 0.8, 1.3)),
            trunk_com_offset=tuple(rng.normal(0.0, 0.004 * s, 3)),
            foot_friction=float(np.clip(rng.normal(0.9, 0.1), 0.5, 1.3)),
        )

    def to_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Individual:
    """One physical robot: a name, its true dimensions, its imperfections and its gait config."""

    name: str
    #: the CAD model (an imported robot's skeleton); the true robot adds imperfections
    dimensions: RobotDimensions | Skeleton = NOMINAL
    imperfections: Imperfections = field(default_factory=Imperfections)
    gait: GaitConfig = field(default_factory=GaitConfig)
    #: an imported robot's MJCF model (``stepcast.sim.imported``); None for stepcast's own
    source: MjcfSource | None = None

    def to_dict(self) -> dict[str, object]:
        """Plain data (JSON-ready); ``from_dict`` reads it back."""
        data: dict[str, object] = {
            "name": self.name,
            "dimensions": self.dimensions.to_dict(),
            "imperfections": self.imperfections.to_dict(),
            "gait": self.gait.to_dict(),
        }
        if self.source is not None:
            data["source"] = self.source.to_dict()
        return data

    def with_feedback(self) -> Individual:
        """This individual walking with the shipped trunk-attitude feedback."""
        return dataclasses.replace(self, gait=self.gait.with_feedback())

    @classmethod
    def from_dict(cls, data: dict) -> Individual:
        """The individual that ``to_dict`` wrote (a session's metadata holds one)."""
        try:
            source = data.get("source")
            return cls(
                name=str(data["name"]),
                dimensions=body_plan_from_dict(data["dimensions"]),
                imperfections=Imperfections(**data["imperfections"]),
                gait=GaitConfig.from_dict(data["gait"]),
                source=None if source is None else MjcfSource.from_dict(source),
            )
        except (KeyError, TypeError, AttributeError) as exc:
            raise InvalidConfigError(
                f"not a robot description ({type(exc).__name__}: {exc})"
            ) from None


def _individual_from_seed(name: str, seed: int, severity: float, **overrides: object) -> Individual:
    imperfections = Imperfections.sample(np.random.default_rng(seed), severity)
    if overrides:
        imperfections = dataclasses.replace(imperfections, **overrides)
    return Individual(name=name, imperfections=imperfections)


def ariane() -> Individual:
    """The paper's better robot: small, typical imperfections."""
    return _individual_from_seed("ariane", seed=2010, severity=0.8)


def conny() -> Individual:
    """The paper's second robot: worn gears, weaker servos, a heavy and offset top, worn hip-roll
    bearings that let both legs sag 1 degree inward, and a left shank 3 mm short. Stumbles."""
    base = Imperfections.sample(np.random.default_rng(1988), 1.2)
    offsets = np.array(base.joint_offset)
    sag = np.deg2rad(1.0)
    offsets[1] -= sag  # left hip roll: inward is -
    offsets[7] += sag  # right hip roll: inward is +
    imperfections = dataclasses.replace(
        base,
        joint_offset=tuple(offsets),
        shank_length_delta=(base.shank_length_delta[0] - 0.003, base.shank_length_delta[1]),
        servo_gain_scale=(0.95,) * N_JOINTS,
        trunk_mass_scale=1.05,
        trunk_com_offset=(0.006, -0.004, 0.01),
        foot_friction=0.8,
    )
    return Individual(name="conny", imperfections=imperfections)


BUILT_IN = {"ariane": ariane, "conny": conny}


def load_individual(spec: str) -> Individual:
    """Resolve a robot spec: a built-in name, ``random:SEED``, or a path to a robot TOML file."""
    if spec in BUILT_IN:
        return BUILT_IN[spec]()
    if spec.startswith("random:"):
        seed_text = spec.removeprefix("random:")
        if not seed_text.isdigit():
            raise UnknownRobotError(f"robot {spec!r}: SEED must be a non-negative integer")
        return _individual_from_seed(spec, seed=int(seed_text), severity=1.0)
    path = Path(spec)
    if path.suffix == ".toml" or path.exists():
        return load_robot_file(path)
    raise UnknownRobotError(
        f"unknown robot {spec!r}; valid: {', '.join(BUILT_IN)}, random:SEED, or a robot .toml file"
    )


def read_robot_toml(path: Path) -> dict:
    """The tables of a robot TOML file; ``RobotFileError`` if it is missing or not TOML."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RobotFileError(f"robot file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise RobotFileError(
            f"robot {str(path)!r} is a folder; give a robot's name, a robot .toml file or an "
            "MJCF .xml file"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"robot file {str(path)!r} is not valid TOML: {exc}") from None


def load_robot_file(path: Path) -> Individual:
    """Read a robot TOML file (format in ``docs/robot-file.md``)."""
    data = read_robot_toml(path)
    check_keys(
        data,
        {"name", "dimensions", "imperfections", "gait"},
        f"robot file {str(path)!r}",
        RobotFileError,
    )
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str) or not name:
        raise RobotFileError(f"robot file {str(path)!r}: name must be a non-empty string")
    try:
        nominal = _replace_checked(NOMINAL, data.get("dimensions", {}), "dimensions")
        imperfections = _replace_checked(
            Imperfections(), data.get("imperfections", {}), "imperfections"
        )
        gait = _replace_checked(GaitConfig(), data.get("gait", {}), "gait")
    except InvalidConfigError as exc:
        raise RobotFileError(f"robot file {str(path)!r}: {exc}") from None
    return Individual(name=name, dimensions=nominal, imperfections=imperfections, gait=gait)


def _replace_checked(obj: object, values: object, section: str) -> object:
    if not isinstance(values, dict):
        raise InvalidConfigError(f"[{section}] must be a table")
    known = {f.name for f in dataclasses.fields(obj)}  # type: ignore[arg-type]
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidConfigError(
            f"[{section}] unknown field(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}"
        )
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return dataclasses.replace(obj, **converted)  # type: ignore[type-var]
    except TypeError as exc:
        raise InvalidConfigError(f"[{section}] {exc}") from None
