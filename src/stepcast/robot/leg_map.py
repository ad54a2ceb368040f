"""Which joints of a robot's MJCF model are its legs: the leg map of an imported robot.

A leg map names, per leg (``cpg.LEGS`` order), the six joints down the chain from the hip: the
hip's yaw, roll and pitch in the model's own order (yaw -> roll -> pitch on the OP3, pitch ->
roll -> yaw on the Booster T1; which is which comes from the axes), then knee, ankle pitch, ankle
roll; each joint's axis sign in that order (+1 where a positive angle of the model's joint is a
positive angle of ``leg_interface``, -1 where its axis points the other way), the trunk body, the
head body (for the head's markers) and the sole geoms. Signs, trunk, head and soles may be left out: ``stepcast.sim.imported`` then finds them
from the model (axes, tree, the foot's collision boxes). ``guess_leg_joints`` finds the joints of
common naming schemes (the ROBOTIS OP3's ``l_hip_yaw`` ... ``r_ank_roll``, ``left_knee``...).

In a robot TOML file (``docs/robot-file.md``)::

    [mjcf]
    file = "op3.xml"
    [mjcf.legs.left]
    joints = ["l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ank_pitch", "l_ank_roll"]
    signs = [-1, -1, 1, 1, -1, 1]
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from pathlib import Path

from stepcast.errors import InvalidConfigError, check_keys
from stepcast.gait.cpg import LEGS
from stepcast.gait.leg_interface import JOINT_NAMES

#: How each joint is spelt in the naming schemes ``guess_leg_joints`` knows (lower case).
_JOINT_PATTERNS = {
    "hip_yaw": r"hip_?(yaw|z)(?![a-z])",
    "hip_roll": r"hip_?(roll|x)(?![a-z])",
    "hip_pitch": r"hip_?(pitch|y)(?![a-z])",
    "knee": r"knee",
    "ankle_pitch": r"an(kle|k)_?(pitch|y)(?![a-z])",
    "ankle_roll": r"an(kle|k)_?(roll|x)(?![a-z])",
}
_SIDES = {"left": ("l", "left"), "right": ("r", "right")}


@dataclass(frozen=True)
class LegMap:
    """The legs of an MJCF robot; names are the model's own."""

    joints: tuple[tuple[str, ...], tuple[str, ...]]  # per leg, down the chain from the hip
    signs: tuple[tuple[int, ...], tuple[int, ...]] | None = None  # None: from the model's axes
    trunk: str | None = None  # None: the body the two legs hang from
    head: str | None = None  # None: the deepest body whose name has "head"; else the trunk
    sole_geoms: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())  # (): the foot's boxes

    def __post_init__(self) -> None:
        for leg, names in zip(LEGS, self.joints, strict=True):
            if len(names) != 6 or not all(isinstance(n, str) and n for n in names):
                raise InvalidConfigError(
                    f"leg map: the {leg} leg needs 6 joint names, from the hip down (the hip's "
                    f"yaw, roll and pitch in any order, then knee, ankle pitch, ankle roll); got "
                    f"{list(names)} ({len(names)})"
                )
        if self.signs is not None:
            for leg, signs in zip(LEGS, self.signs, strict=True):
                if len(signs) != 6 or any(s not in (1, -1) for s in signs):
                    raise InvalidConfigError(
                        f"leg map: the {leg} leg needs 6 axis signs, each 1 or -1; got {list(signs)}"
                    )

    def to_dict(self) -> dict[str, object]:
        return {
            "joints": [list(j) for j in self.joints],
            "signs": None if self.signs is None else [list(s) for s in self.signs],
            "trunk": self.trunk,
            "head": self.head,
            "sole_geoms": [list(g) for g in self.sole_geoms],
        }

    @classmethod
    def from_dict(cls, data: dict) -> LegMap:
        signs = data.get("signs")
        return cls(
            joints=tuple(tuple(j) for j in data["joints"]),  # type: ignore[arg-type]
            signs=None if signs is None else tuple(tuple(int(v) for v in s) for s in signs),  # type: ignore[arg-type]
            trunk=data.get("trunk"),
            head=data.get("head"),
            sole_geoms=tuple(tuple(g) for g in data.get("sole_geoms", ((), ()))),  # type: ignore[arg-type]
        )


def guess_leg_joints(joint_names: list[str]) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """The two legs' joints among ``joint_names`` by common naming schemes, in
    ``JOINT_NAMES`` order (the importer puts them in chain order), or None."""
    legs = []
    for leg in LEGS:
        found = []
        for joint in JOINT_NAMES:
            pattern = re.compile(_JOINT_PATTERNS[joint])
            hits = [
                n
                for n in joint_names
                if pattern.search(n.lower())
                and any(t in _SIDES[leg] for t in re.split(r"[_\W]+", n.lower()))
            ]
            if len(hits) != 1:
                return None
            found.append(hits[0])
        legs.append(tuple(found))
    return legs[0], legs[1]


def read_leg_map(table: object, where: str) -> LegMap | None:
    """The ``[mjcf.legs]`` table of a robot file (None where it has none)."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise InvalidConfigError(f"{where}: [mjcf.legs] must be a table")
    check_keys(table, {"left", "right", "trunk", "head"}, f"{where}: [mjcf.legs]")
    joints, signs, soles = [], [], []
    for leg in LEGS:
        entry = table.get(leg)
        if not isinstance(entry, dict) or "joints" not in entry:
            raise InvalidConfigError(
                f"{where}: [mjcf.legs.{leg}] needs joints = [6 names: {', '.join(JOINT_NAMES)}]"
            )
        inside = f"{where}: [mjcf.legs.{leg}]"
        check_keys(entry, {"joints", "signs", "sole_geoms"}, inside)
        joints.append(_listed(entry["joints"], f"{inside} joints", str))
        signs.append(_listed(entry["signs"], f"{inside} signs", int) if "signs" in entry else None)
        soles.append(_listed(entry.get("sole_geoms", []), f"{inside} sole_geoms", str))
    if (signs[0] is None) != (signs[1] is None):
        given, missing = ("left", "right") if signs[1] is None else ("right", "left")
        raise InvalidConfigError(
            f"{where}: [mjcf.legs.{given}] has signs but [mjcf.legs.{missing}] has none; give "
            "both legs' signs, or neither (then they come from the model's axes)"
        )
    for key in ("trunk", "head"):
        if key in table and not (isinstance(table[key], str) and table[key]):
            raise InvalidConfigError(
                f"{where}: [mjcf.legs] {key} = {table[key]!r}; valid: a body's name"
            )
    return LegMap(
        joints=(joints[0], joints[1]),
        signs=None if None in signs else (signs[0], signs[1]),  # type: ignore[arg-type]
        trunk=table.get("trunk"),
        head=table.get("head"),
        sole_geoms=(soles[0], soles[1]),
    )


def _listed(value: object, what: str, kind: type) -> tuple:
    """``value`` as a tuple, if it is a list of ``kind`` (names, or signs)."""
    if not isinstance(value, list) or not all(
        isinstance(v, kind) and not isinstance(v, bool) for v in value
    ):
        valid = "a list of names" if kind is str else "a list of 1 and -1"
        raise InvalidConfigError(f"{what} = {value!r}; valid: {valid}")
    return tuple(value)


#: The joint groups a robot file may give servo settings (``[mjcf.servos.GROUP]``): the legs'
#: hips (yaw, roll, pitch), knees, ankles (pitch, roll), and the joints held beside the legs
#: (arms, head, a waist).
SERVO_GROUPS = ("hip", "knee", "ankle", "held")


def servo_group(joint: str | None) -> str:
    """The group of a leg joint (``JOINT_NAMES``), or ``held`` for ``None`` (any other joint)."""
    if joint is None:
        return "held"
    return joint.split("_")[0]


@dataclass(frozen=True)
class Servo:
    """One joint group's position servos; ``None`` keeps the model's own value (its actuators as
    published, or stepcast's ``servo_gain`` and ``servo_torque`` where a leg joint has none)."""

    group: str  # one of SERVO_GROUPS
    kp: float | None = None  # stiffness [N m/rad]
    kv: float | None = None  # damping [N m s/rad]
    scale: float | None = None  # times the model's kp and kv [1] (instead of kp and kv)
    force: float | None = None  # force limit [N m], the servo's and the joint's

    def __post_init__(self) -> None:
        if self.group not in SERVO_GROUPS:
            raise InvalidConfigError(
                f"[mjcf.servos.{self.group}]: unknown joint group; valid: {', '.join(SERVO_GROUPS)}"
            )
        for name in ("kp", "kv", "scale", "force"):
            value = getattr(self, name)
            if value is None:
                continue
            if not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
                and (value >= 0 if name == "kv" else value > 0)
            ):
                valid = "a number >= 0" if name == "kv" else "a positive number"
                raise InvalidConfigError(
                    f"[mjcf.servos.{self.group}] {name} = {value!r}; valid: {valid}"
                )
            object.__setattr__(self, name, float(value))
        if self.scale is not None and (self.kp is not None or self.kv is not None):
            raise InvalidConfigError(
                f"[mjcf.servos.{self.group}]: give scale, or kp and kv, not both"
            )


def read_servos(table: object, where: str) -> tuple[Servo, ...]:
    """The ``[mjcf.servos]`` tables of a robot file (none: the model's servos as published)."""
    if table is None:
        return ()
    if not isinstance(table, dict):
        raise InvalidConfigError(f"{where}: [mjcf.servos] must be a table of joint groups")
    servos = []
    for group, entry in table.items():
        if not isinstance(entry, dict):
            raise InvalidConfigError(
                f"{where}: [mjcf.servos] {group} must be a table (kp, kv, scale, force)"
            )
        check_keys(entry, {"kp", "kv", "scale", "force"}, f"{where}: [mjcf.servos.{group}]")
        servos.append(Servo(group=group, **entry))
    return tuple(servos)


@dataclass(frozen=True)
class MjcfSource:
    """Where an imported robot's model comes from, and what stepcast adds to it."""

    path: str  # the MJCF file, absolute
    sha256: str  # of the file's bytes, so that a session names the model it walked
    legs: LegMap | None = None  # None: guessed from the joint names
    servo_speed: float = 4.8  # servo no-load speed [rad/s] (the XM430-W350's 46 rpm)
    servo_gain: float = 21.1  # kp of a position servo stepcast adds where a joint has none
    servo_torque: float = 5.0  # its torque limit [N m]
    #: the model's keyframe whose posture holds the joints that are not the legs' (arms, head,
    #: waist); None: ``home`` where the model has one, else every such joint at 0
    keyframe: str | None = None
    servos: tuple[Servo, ...] = ()  # per joint group; none: the model's servos as published

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "servos", tuple(s if isinstance(s, Servo) else Servo(**s) for s in self.servos)
        )
        if self.keyframe is not None and not (isinstance(self.keyframe, str) and self.keyframe):
            raise InvalidConfigError(
                f"[mjcf] keyframe = {self.keyframe!r}; valid: the name of one of the model's keys"
            )
        for name in ("servo_speed", "servo_gain", "servo_torque"):
            value = getattr(self, name)
            if not (
                isinstance(value, int | float)
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0
            ):
                raise InvalidConfigError(f"[mjcf] {name} = {value!r}; valid: a positive number")
            object.__setattr__(self, name, float(value))

    def to_dict(self) -> dict[str, object]:
        return {
            "path": self.path,
            "sha256": self.sha256,
            "legs": None if self.legs is None else self.legs.to_dict(),
            "servo_speed": self.servo_speed,
            "servo_gain": self.servo_gain,
            "servo_torque": self.servo_torque,
            "keyframe": self.keyframe,
            "servos": [dataclasses.asdict(s) for s in self.servos],
        }

    @classmethod
    def from_dict(cls, data: dict) -> MjcfSource:
        legs = data.get("legs")
        return cls(
            path=str(data["path"]),
            sha256=str(data["sha256"]),
            legs=None if legs is None else LegMap.from_dict(legs),
            servo_speed=float(data.get("servo_speed", 4.8)),
            servo_gain=float(data.get("servo_gain", 21.1)),
            servo_torque=float(data.get("servo_torque", 5.0)),
            keyframe=data.get("keyframe"),
            servos=tuple(Servo(**s) for s in data.get("servos", ())),
        )

    @property
    def name(self) -> str:
        return Path(self.path).stem
