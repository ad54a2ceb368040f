"""Every robot spec ``--robot`` takes: stepcast's own, robot files, and imported MJCF robots.

``load_robot`` resolves ``ariane``, ``conny``, ``random:SEED`` and stepcast robot files through
``robot.individuals``; it adds the robots that need MuJoCo to load:

- ``op3``: the ROBOTIS OP3 as published (MuJoCo Menagerie), with the leg map and gait settings
  shipped in ``robot/op3.toml``; ``op3:worn`` an OP3 with worn gears and weaker servos;
  ``op3:random:SEED`` a drawn OP3 individual (the imperfections of ``random:SEED``);
- ``t1``: the Booster T1 as published (MuJoCo Menagerie), its servo scale and gait found by
  ``stepcast tune`` and shipped in ``robot/t1.toml``;
- ``path/to/model.xml``: any MJCF humanoid with two 6-joint legs (joints found by name);
- a robot TOML file with an ``[mjcf]`` table: a model file, its leg map, gait settings and
  imperfections (``docs/robot-file.md``).

The OP3's model file is not part of stepcast: it is found at ``$STEPCAST_OP3_MJCF``, in
``../shared/data/robotis-op3/`` beside the working directory or the checkout, or through the
``robot_descriptions`` package (``op3_mj_description``, which downloads Menagerie once).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import numpy as np

from stepcast.errors import InvalidConfigError, RobotFileError, UnknownRobotError, check_keys
from stepcast.gait.control import GaitConfig
from stepcast.robot.individuals import (
    Imperfections,
    Individual,
    _replace_checked,
    load_individual,
    read_robot_toml,
)
from stepcast.robot.leg_map import LegMap, MjcfSource, read_leg_map, read_servos
from stepcast.robot.skeleton import Skeleton
from stepcast.sim.imported import skeleton_of, source_of

OP3_FILE = Path(__file__).resolve().parents[1] / "robot" / "op3.toml"
OP3_HINT = (
    "the ROBOTIS OP3's MJCF model was not found: set STEPCAST_OP3_MJCF to its op3.xml (MuJoCo "
    "Menagerie's robotis_op3/op3.xml), put it in ../shared/data/robotis-op3/, or pip install "
    "robot_descriptions on a machine that is online"
)
T1_FILE = Path(__file__).resolve().parents[1] / "robot" / "t1.toml"
T1_HINT = (
    "the Booster T1's MJCF model was not found: set STEPCAST_T1_MJCF to its t1.xml (MuJoCo "
    "Menagerie's booster_t1/t1.xml), or put it in ../shared/data/booster-t1/"
)
#: The seed of ``op3:worn``'s imperfections, and how worn it is (conny's severity).
OP3_WORN = (1993, 1.2)


class ModelNotFoundError(RobotFileError):
    """A robot's model file is nowhere stepcast looks for it."""


#: Where ``shared/data/robotis-op3/op3.xml`` may lie: beside the working directory, beside the
#: checkout, in the checkout.
SHARED_FOLDERS = (
    Path("..") / "shared",
    Path(__file__).resolve().parents[4] / "shared",
    Path(__file__).resolve().parents[3] / "shared",
)


def _shared_model(variable: str, relative: str) -> Path | None:
    """A model file at ``$variable``, or at ``relative`` in one of ``SHARED_FOLDERS``."""
    candidates = [Path(os.environ[variable])] if os.environ.get(variable) else []
    candidates += [f / "data" / relative for f in SHARED_FOLDERS]
    return next((path.resolve() for path in candidates if path.is_file()), None)


def find_t1() -> Path:
    """The Booster T1's t1.xml, or ``ModelNotFoundError`` saying how to get it."""
    path = _shared_model("STEPCAST_T1_MJCF", "booster-t1/t1.xml")
    if path is None:
        raise ModelNotFoundError(T1_HINT)
    return path


def t1_available() -> bool:
    return _shared_model("STEPCAST_T1_MJCF", "booster-t1/t1.xml") is not None


def find_op3() -> Path:
    """The OP3's op3.xml, or ``ModelNotFoundError`` saying how to get it."""
    path = _shared_model("STEPCAST_OP3_MJCF", "robotis-op3/op3.xml")
    if path is not None:
        return path
    try:
        from robot_descriptions import op3_mj_description  # type: ignore[import-not-found]

        return Path(op3_mj_description.MJCF_PATH)
    except Exception:  # not installed, or offline: the package fetches Menagerie on import
        pass
    raise ModelNotFoundError(OP3_HINT)


def op3_available() -> bool:
    try:
        find_op3()
    except ModelNotFoundError:
        return False
    return True


def load_robot(spec: str) -> Individual:
    """The individual a robot spec names (see the module's docstring)."""
    if spec == "op3" or spec.startswith("op3:"):
        return _op3(spec)
    if spec == "t1":
        data = read_robot_toml(T1_FILE)
        data["mjcf"]["file"] = str(find_t1())
        return robot_from_file(T1_FILE, data)
    path = Path(spec)
    if path.suffix.lower() == ".xml":  # a robot file of the model alone
        return robot_from_file(path, {"mjcf": {"file": str(path.resolve())}})
    if path.suffix == ".toml" and path.is_file():
        data = read_robot_toml(path)
        if "mjcf" in data:
            return robot_from_file(path, data)
    return load_individual(spec)


def _op3(spec: str) -> Individual:
    variant = spec.removeprefix("op3").removeprefix(":")
    if variant == "":
        imperfections = None
    elif variant == "worn":
        imperfections = Imperfections.sample(np.random.default_rng(OP3_WORN[0]), OP3_WORN[1])
    elif variant.startswith("random:") and variant.removeprefix("random:").isdigit():
        seed = int(variant.removeprefix("random:"))
        imperfections = Imperfections.sample(np.random.default_rng(seed), 1.0)
    else:
        raise UnknownRobotError(
            f"unknown robot {spec!r}; valid OP3s: op3, op3:worn, op3:random:SEED"
        )
    data = read_robot_toml(OP3_FILE)
    data["mjcf"]["file"] = str(find_op3())
    base = robot_from_file(OP3_FILE, data)
    if imperfections is None:
        return base
    return dataclasses.replace(base, name=spec, imperfections=imperfections)


_MJCF_KEYS = {"file", "legs", "servo_speed", "servo_gain", "servo_torque", "keyframe", "servos"}


def robot_from_file(path: Path, data: dict) -> Individual:
    """An imported robot from a robot file's tables (``[mjcf]``, ``[gait]``, ``[imperfections]``)."""
    where = f"robot file {str(path)!r}"
    check_keys(data, {"name", "mjcf", "imperfections", "gait"}, where, RobotFileError)
    table = data["mjcf"]
    if not isinstance(table, dict) or not isinstance(table.get("file"), str) or not table["file"]:
        raise RobotFileError(f'{where}: [mjcf] needs file = "path/to/model.xml"')
    check_keys(table, _MJCF_KEYS, f"{where}: [mjcf]", RobotFileError)
    try:
        legs = read_leg_map(table.get("legs"), where)
        keys = ("servo_speed", "servo_gain", "servo_torque", "keyframe")
        servo = {k: table[k] for k in keys if k in table}
        servo["servos"] = read_servos(table.get("servos"), where)
        model_path = Path(table["file"])
        if not model_path.is_absolute():
            model_path = Path(path).parent / model_path
        source = source_of(model_path, legs, **servo)
        skeleton = _skeleton(source)
        gait = _replace_checked(
            GaitConfig(thigh_shank_ratio=_ratio(skeleton)), data.get("gait", {}), "gait"
        )
        imperfections = _replace_checked(
            Imperfections(), data.get("imperfections", {}), "imperfections"
        )
    except InvalidConfigError as exc:
        raise RobotFileError(f"{where}: {exc}") from None
    name = data.get("name", Path(path).stem)
    return Individual(
        name=str(name), dimensions=skeleton, imperfections=imperfections, gait=gait, source=source
    )


def _ratio(skeleton: Skeleton) -> float:
    return round(skeleton.thigh_length / skeleton.shank_length, 9)


@functools.lru_cache(maxsize=16)
def _skeleton(source: MjcfSource) -> Skeleton:
    return skeleton_of(source)


__all__ = [
    "LegMap",
    "ModelNotFoundError",
    "find_op3",
    "find_t1",
    "load_robot",
    "op3_available",
    "t1_available",
]
