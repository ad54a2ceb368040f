"""A robot from its own MJCF file (the ROBOTIS OP3's, or any humanoid with two 6-joint legs).

The model is edited with ``mujoco.MjSpec`` into the shape stepcast's simulator knows (``mjcf``'s
names), so the session, the walker, the capture and the renderer run it unchanged:

- its leg joints are renamed ``{leg}_{joint}`` and their axes turned so that a positive angle is
  ``leg_interface``'s positive angle (the leg map's signs); their servos become ``{leg}_{joint}``;
- the trunk, the head and the two feet (the ankle roll links) are renamed ``trunk``, ``head``,
  ``{leg}_foot``; the sole gets a site and a touch zone, the links the capture's marker sites;
- a floor, a light and the tracking camera are added;
- mesh geoms whose files are missing are dropped (with one notice) and primitive visuals put in
  their place; only the feet collide then, which is all a walk needs;
- an individual's imperfections are applied to the model's own bodies and joints, as ``mjcf``
  applies them to stepcast's robots: joint zero offsets (``ref``), gear hinges with backlash and
  elasticity, servo gains, link lengths, hip spacing, masses, the trunk's centre of mass.

``skeleton_of`` reads the nominal model's kinematic tree (``robot.skeleton``) for the predictors.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from stepcast.errors import ModelNameError, RobotFileError
from stepcast.gait.cpg import LEGS, OUTWARD_SIGN
from stepcast.gait.leg_interface import JOINT_NAMES
from stepcast.robot.individuals import Individual
from stepcast.robot.leg_map import LegMap, MjcfSource, Servo, guess_leg_joints, servo_group
from stepcast.robot.markers import MARKER_GROUPS, marker_labels, placed_marker_positions
from stepcast.robot.skeleton import REP_AXES, LegChain, Skeleton
from stepcast.sim.ball import Ball, add_ball
from stepcast.sim.names import GEAR_ARMATURE, GEAR_DAMPING, joint_name
from stepcast.sim.obstacles import add_obstacles

log = logging.getLogger("stepcast")

_HINGE = mujoco.mjtJoint.mjJNT_HINGE
#: Where the head's markers go on a robot without a head body: above the trunk's origin [m].
HEADLESS_CENTER = np.array([0.0, 0.0, 0.15])


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


_NOT_FINITE = {"nan", "-nan", "+nan", "inf", "-inf", "+inf", "infinity", "-infinity", "+infinity"}


def _check_finite(path: Path) -> None:
    """Refuse an MJCF file with a NaN or an infinity in any attribute (MuJoCo accepts both)."""
    from xml.etree import ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return  # MuJoCo has parsed it; its own reading is the one that counts
    for element in root.iter():
        for attribute, value in element.attrib.items():
            if any(token.lower() in _NOT_FINITE for token in value.split()):
                name = element.get("name")
                where = f"<{element.tag}{f' name={name!r}' if name else ''}>"
                raise RobotFileError(
                    f"MJCF file {str(path)!r}: {where} {attribute}={value!r} is not finite; "
                    "valid: finite numbers"
                )


def read_spec(path: Path) -> tuple[mujoco.MjSpec, bool]:
    """The model file's spec, and whether its mesh geoms were dropped because their files are
    missing (with one notice)."""
    path = Path(path)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with its parser's message
        raise RobotFileError(f"MJCF file {str(path)!r} does not parse: {_one_line(exc)}") from None
    _check_finite(path)
    meshdir = path.parent / (spec.meshdir or "")
    missing = [m for m in spec.meshes if m.file and not (meshdir / m.file).is_file()]
    if missing:
        _notice_dropped(path, len(missing), meshdir)
        geoms = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH]
        for g in geoms:
            spec.delete(g)
        for m in list(spec.meshes):
            spec.delete(m)
    return spec, bool(missing)


_NOTICED: set[Path] = set()


def _notice_dropped(path: Path, missing: int, meshdir: Path) -> None:
    """One notice per model file and process."""
    if path.resolve() in _NOTICED:
        return
    _NOTICED.add(path.resolve())
    log.warning(
        "%s: %d mesh file(s) missing under %s; its mesh geoms are dropped and primitive visuals "
        "stand in for them (the physics needs none: the feet are boxes)",
        path.name,
        missing,
        meshdir,
    )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def compile_spec(spec: mujoco.MjSpec, path: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise RobotFileError(f"MJCF model {path!r} does not compile: {_one_line(exc)}") from None


@dataclass(frozen=True)
class _Legs:
    """The leg map resolved against one model: joint names and signs in ``JOINT_NAMES`` order,
    each leg's chain order (``LegChain.order``), trunk, head, and (once ``normalized_spec`` has
    measured them) the soles' length and width [m]."""

    joints: tuple[tuple[str, ...], tuple[str, ...]]
    signs: tuple[tuple[int, ...], tuple[int, ...]]
    order: tuple[tuple[int, ...], tuple[int, ...]]
    trunk: str
    head: str | None
    foot_size: tuple[float, float] = (0.0, 0.0)


def _joint_names(model: mujoco.MjModel) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) or "" for i in range(model.njnt)]


def _depth(model: mujoco.MjModel, body: int) -> int:
    depth = 0
    while body > 0:
        body, depth = int(model.body_parentid[body]), depth + 1
    return depth


def resolve_legs(model: mujoco.MjModel, legs: LegMap | None, path: str) -> _Legs:
    """Check the leg map against the compiled model; fill in what it leaves out.

    A leg map lists each leg's joints down the chain, from the hip to the ankle roll; joints
    guessed by name are put in that order. Which hip joint is the yaw, the roll and the pitch
    comes from its axis.

    Long on purpose: one check per rule of a leg map, each with its own one-line error.
    """
    names = _joint_names(model)
    obj = mujoco.mjtObj
    if legs is None:
        guessed = guess_leg_joints([n for n in names if n])
        if guessed is None:
            raise RobotFileError(
                f"MJCF model {path!r} has no two 6-joint legs that stepcast recognises by name "
                f"(hip yaw/roll/pitch, knee, ankle pitch/roll per side); its joints are: "
                f"{', '.join(n for n in names if n) or 'none'}; name them in a leg map "
                "(docs/robot-file.md)"
            )
        depth = {
            n: _depth(model, int(model.jnt_bodyid[mujoco.mj_name2id(model, obj.mjOBJ_JOINT, n)]))
            for side in guessed
            for n in side
        }
        legs = LegMap(joints=tuple(tuple(sorted(side, key=depth.get)) for side in guessed))  # type: ignore[arg-type]
    ids = []
    for leg, joints in zip(LEGS, legs.joints, strict=True):
        row = []
        for joint in joints:
            j = mujoco.mj_name2id(model, obj.mjOBJ_JOINT, joint)
            if j < 0:
                raise ModelNameError(
                    f"the leg map's {leg} leg names joint {joint!r}, which MJCF model {path!r} "
                    f"lacks; its joints are: {', '.join(n for n in names if n)}"
                )
            if model.jnt_type[j] != _HINGE:
                raise RobotFileError(f"MJCF model {path!r}: leg joint {joint!r} is not a hinge")
            row.append(j)
        ids.append(row)
    bodies = [[int(model.jnt_bodyid[j]) for j in row] for row in ids]
    for leg, row, joints in zip(LEGS, ids, legs.joints, strict=True):
        for (upper, a), (lower, b) in itertools.pairwise(zip(joints, row, strict=True)):
            a_body, b_body = int(model.jnt_bodyid[a]), int(model.jnt_bodyid[b])
            # a body may carry two leg joints (MuJoCo turns them in the order they are listed)
            if not (_is_ancestor(model, a_body, b_body) and (a_body != b_body or a < b)):
                raise RobotFileError(
                    f"MJCF model {path!r}: the {leg} leg's joints are not one chain from hip to "
                    f"ankle in the order the leg map lists them ({', '.join(joints)}); list them "
                    "from the hip down"
                )
            between = [
                n for body in _path(model, a_body, b_body)[:-1] for n in _body_joints(model, body)
            ]
            if between:
                raise RobotFileError(
                    f"MJCF model {path!r}: joint {between[0]!r} lies between the {leg} leg's "
                    f"{upper!r} and {lower!r} but is not in the leg map; a leg is the six joints "
                    "from hip to ankle, none left out"
                )
    trunk_id = _trunk(model, legs.trunk, [row[0] for row in bodies], path)
    trunk = mujoco.mj_id2name(model, obj.mjOBJ_BODY, trunk_id)
    head = legs.head
    if head is None:
        heads = [
            b
            for b in range(1, model.nbody)
            if "head" in (mujoco.mj_id2name(model, obj.mjOBJ_BODY, b) or "").lower()
        ]
        if heads:
            head = mujoco.mj_id2name(model, obj.mjOBJ_BODY, heads[-1])
    elif mujoco.mj_name2id(model, obj.mjOBJ_BODY, head) < 0:
        raise ModelNameError(f"the leg map names head body {head!r}, which {path!r} lacks")
    order, signs = _axis_roles(model, ids, trunk_id)
    if legs.signs is not None and tuple(map(tuple, legs.signs)) != signs:
        i, k = next(
            (i, k)
            for i in range(2)
            for k in range(6)
            if legs.signs[i][k] != signs[i][k]
        )  # fmt: skip
        raise RobotFileError(
            f"the leg map gives the {LEGS[i]} leg's {JOINT_NAMES[order[i][k]]} "
            f"({legs.joints[i][k]!r}) the sign {legs.signs[i][k]:+d}, but its axis in {path!r} "
            f"points the other way (sign {signs[i][k]:+d}); fix the sign or leave the signs out"
        )
    # names and signs in JOINT_NAMES order; the chain's order kept beside them
    by_role = [sorted(range(6), key=lambda k, i=i: order[i][k]) for i in range(2)]
    return _Legs(
        joints=tuple(tuple(legs.joints[i][k] for k in by_role[i]) for i in range(2)),  # type: ignore[arg-type]
        signs=tuple(tuple(signs[i][k] for k in by_role[i]) for i in range(2)),  # type: ignore[arg-type]
        order=(order[0], order[1]),
        trunk=str(trunk),
        head=head,
    )


def _path(model: mujoco.MjModel, a: int, b: int) -> list[int]:
    """The bodies below ``a`` down to ``b`` (``b`` last); ``a`` must be above ``b``."""
    path = []
    while b != a:
        path.append(b)
        b = int(model.body_parentid[b])
    return path[::-1]


def _body_joints(model: mujoco.MjModel, body: int) -> list[str]:
    first = int(model.body_jntadr[body])
    return [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
        for j in range(first, first + int(model.body_jntnum[body]))
    ] if first >= 0 else []  # fmt: skip


def _trunk(model: mujoco.MjModel, named: str | None, hips: list[int], path: str) -> int:
    """The trunk: the body the robot file names, else the body both legs hang from once the
    joints above them (a waist) are held: the lowest common ancestor of the two hips, and up
    from it past every body with a joint, to a child of the world."""
    if named is not None:
        trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, named)
        if trunk < 0 or not all(_is_ancestor(model, trunk, h) and trunk != h for h in hips):
            raise RobotFileError(
                f"MJCF model {path!r}: the leg map's trunk {named!r} is not a body both legs "
                "hang from"
            )
    else:
        trunk = int(model.body_parentid[hips[0]])
        while not _is_ancestor(model, trunk, hips[1]):
            trunk = int(model.body_parentid[trunk])
        while trunk > 0 and model.body_parentid[trunk] != 0 and any(
            model.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE
            for j in range(model.body_jntadr[trunk], model.body_jntadr[trunk] + model.body_jntnum[trunk])
        ):  # fmt: skip
            trunk = int(model.body_parentid[trunk])
        if trunk <= 0:
            raise RobotFileError(f"MJCF model {path!r}: no trunk body that both legs hang from")
    if model.body_parentid[trunk] != 0:
        raise RobotFileError(
            f"MJCF model {path!r}: the trunk "
            f"{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, trunk)!r} must be a child of "
            "the world (it carries the free joint)"
        )
    return trunk


def _is_ancestor(model: mujoco.MjModel, a: int, b: int) -> bool:
    """Whether body ``a`` is body ``b`` or above it."""
    while b > 0:
        if b == a:
            return True
        b = int(model.body_parentid[b])
    return a == b


def _axis_roles(
    model: mujoco.MjModel, ids: list[list[int]], trunk: int
) -> tuple[tuple[tuple[int, ...], ...], tuple[tuple[int, ...], ...]]:
    """Per leg, the ``JOINT_NAMES`` index of each joint down the chain (the hip's three by
    their axes: the trunk's z is the yaw, x the roll, y the pitch; then knee, ankle pitch, ankle
    roll) and its sign: +1 where its axis, in the trunk frame at the model's zero pose, points
    like ``REP_AXES``, -1 where it points the other way."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R_world_trunk = data.xmat[trunk].reshape(3, 3)
    orders, signs = [], []
    for leg, row in zip(LEGS, ids, strict=True):
        axes = [R_world_trunk.T @ data.xaxis[j] for j in row]
        hip = [int(np.argmax(np.abs(REP_AXES[:3] @ axis))) for axis in axes[:3]]
        if sorted(hip) != [0, 1, 2]:
            raise RobotFileError(
                f"the {leg} leg's hip joints ({', '.join(_joint_names(model)[j] for j in row[:3])}) "
                f"have axes {[np.round(a, 3).tolist() for a in axes[:3]]} in the trunk frame; "
                "stepcast needs one along each of the trunk's z (yaw), x (roll) and y (pitch)"
            )
        order = (*hip, 3, 4, 5)
        leg_signs = []
        for role, axis in zip(order, axes, strict=True):
            dot = float(axis @ REP_AXES[role])
            if abs(dot) < 0.9:
                raise RobotFileError(
                    f"the {leg} leg's {JOINT_NAMES[role]} axis points along "
                    f"{np.round(axis, 3).tolist()} in the trunk frame; stepcast's leg interface "
                    f"needs it along {REP_AXES[role].tolist()} (either way, within 25 deg)"
                )
            leg_signs.append(1 if dot > 0 else -1)
        orders.append(order)
        signs.append(tuple(leg_signs))
    return (orders[0], orders[1]), (signs[0], signs[1])


def _sole_box(spec: mujoco.MjSpec, body: mujoco.MjsBody, names: tuple[str, ...], path: str):
    """Sole centre (3,) in the foot body's frame, and the sole's length and width [m], from
    the foot's collision boxes (or the named geoms)."""
    if names:
        geoms = []
        for n in names:
            g = spec.geom(n)
            if g is None:
                raise ModelNameError(f"the leg map names sole geom {n!r}, which {path!r} lacks")
            geoms.append(g)
    else:
        geoms = [
            g
            for g in body.geoms
            if g.type == mujoco.mjtGeom.mjGEOM_BOX and (g.contype or g.conaffinity)
        ]
    if not geoms:
        raise RobotFileError(
            f"MJCF model {path!r}: foot body {body.name!r} has no collision box for a sole; name "
            "its sole geoms in the leg map"
        )
    corners = []
    for g in geoms:
        if g.type != mujoco.mjtGeom.mjGEOM_BOX:
            raise RobotFileError(f"MJCF model {path!r}: sole geom {g.name!r} is not a box")
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, np.asarray(g.quat, dtype=np.float64))
        half = np.asarray(g.size[:3])
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        corners.append(np.asarray(g.pos) + (signs * half) @ R.reshape(3, 3).T)
    c = np.concatenate(corners)
    low, high = c.min(axis=0), c.max(axis=0)
    centre = np.array([(low[0] + high[0]) / 2, (low[1] + high[1]) / 2, low[2]])
    return centre, float(high[0] - low[0]), float(high[1] - low[1]), geoms


def normalized_spec(source: MjcfSource) -> tuple[mujoco.MjSpec, _Legs]:
    """The model of ``source`` in stepcast's names and axis signs, with the floor, the sole
    sites and touch sensors, the marker sites and the camera; no imperfections yet.

    Long on purpose: one pass over the robot's own model in the order MuJoCo's spec needs it
    (names, axes, floor, sites, sensors, camera).
    """
    path = source.path
    spec, dropped = read_spec(Path(path))
    _free_added_names(spec)
    model = compile_spec(spec, path)
    legs = resolve_legs(model, source.legs, path)
    # servos: the model's own position actuator of each joint, else, on a leg, a new one
    actuators = {a.target: a for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    leg_joints = {j for side in legs.joints for j in side}
    held = _hold_posture(spec, model, actuators, source.keyframe, leg_joints, path)
    trunk = spec.body(legs.trunk)
    if not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in trunk.joints):
        trunk.add_freejoint()
    joints_renamed: dict[str, str] = {}
    feet = []
    for leg_index, leg in enumerate(LEGS):
        for joint, original, sign in zip(
            JOINT_NAMES, legs.joints[leg_index], legs.signs[leg_index], strict=True
        ):
            name = joint_name(leg, joint)
            j = spec.joint(original)
            j.name = name
            joints_renamed[original] = name
            if sign < 0:
                j.axis = -np.asarray(j.axis)
                j.ref = -j.ref
                j.range = [-j.range[1], -j.range[0]]
            act = actuators.get(original)
            if act is not None and _is_position_servo(act):
                act.name = name
                act.target = name
                act.ctrlrange = (
                    [-act.ctrlrange[1], -act.ctrlrange[0]] if sign < 0 else act.ctrlrange
                )
            else:
                if act is not None:
                    spec.delete(act)
                spec.add_actuator(
                    name=name,
                    target=name,
                    trntype=mujoco.mjtTrn.mjTRN_JOINT,
                    gainprm=[source.servo_gain] + [0.0] * 9,
                    biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                    biasprm=[0.0, -source.servo_gain, 0.0] + [0.0] * 7,
                    forcerange=[-source.servo_torque, source.servo_torque],
                    forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                )
        feet.append(spec.joint(joint_name(leg, "ankle_roll")).parent)
    _rename_references(spec, joints_renamed)
    _set_servos(spec, source.servos, held)
    soles = [
        _sole_box(spec, foot, source.legs.sole_geoms[i] if source.legs else (), path)
        for i, foot in enumerate(feet)
    ]
    scale = _trunk_height(model, trunk.name, feet, [sole[0] for sole in soles]) / CAMERA_HEIGHT
    head = spec.body(legs.head) if legs.head else None
    renamed = {trunk.name: "trunk"}
    if head is not None and head is not trunk:
        renamed[head.name] = "head"
    for leg, foot in zip(LEGS, feet, strict=True):
        renamed[foot.name] = f"{leg}_foot"
    _rename_bodies(spec, renamed, path)
    _add_world(spec)
    cam = trunk.add_camera(
        name="track",
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        pos=scale * np.array([0.85, -0.7, 0.2]),  # sim.mjcf's camera, for the robot's size
    )
    cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = [0.6357, 0.7719, 0, -0.1396, 0.1150, 0.9835]
    trunk.add_site(name="imu", group=3)
    head_center = np.asarray(head.ipos) if head is not None else HEADLESS_CENTER
    for leg_index, (leg, foot) in enumerate(zip(LEGS, feet, strict=True)):
        centre, length, width, geoms = soles[leg_index]
        for g in geoms:
            g.group = 0
            g.rgba = [0.15, 0.15, 0.15, 1.0]
        foot.add_site(name=f"{leg}_sole", pos=centre, size=[0.005, 0.005, 0.005], group=3)
        foot.add_site(
            name=f"{leg}_sole_zone",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=centre,
            size=[length / 2 + 0.01, width / 2 + 0.01, 0.012],
            group=3,
        )
        spec.add_sensor(
            name=f"{leg}_touch",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{leg}_sole_zone",
        )
    for group, (prefix, body_name, _) in MARKER_GROUPS.items():
        body = spec.body(body_name) if body_name != "head" or head is not None else trunk
        positions = placed_marker_positions(group, [s[0] for s in soles], head_center)
        for i, p in enumerate(positions):
            body.add_site(
                name=f"{prefix}{i + 1}",
                pos=p,
                size=[0.006, 0.006, 0.006],
                rgba=[0.95, 0.95, 0.95, 1.0],
                group=1,
            )
    if dropped:
        _add_visuals(spec, trunk, head)
    return spec, dataclasses.replace(legs, foot_size=soles[0][1:3])


def added_names() -> dict[str, set[str]]:
    """The names of the elements stepcast adds to a robot's model, per kind of element."""
    return {
        "site": {"imu", *(f"{leg}_sole{end}" for leg in LEGS for end in ("", "_zone"))}
        | set(marker_labels()),
        "camera": {"track"},
        "light": {"sun"},
        "geom": {"floor"},
        "texture": {"sky", "grid"},
        "material": {"grid"},
        "sensor": {f"{leg}_touch" for leg in LEGS},
    }


_OBJ = mujoco.mjtObj
#: Sensors name the element they read by its name and kind (``objtype``, ``reftype``).
_SENSOR_KINDS = {"site": _OBJ.mjOBJ_SITE, "camera": _OBJ.mjOBJ_CAMERA, "geom": _OBJ.mjOBJ_GEOM}


def _free_added_names(spec: mujoco.MjSpec) -> None:
    """Rename the model's own elements that carry a name stepcast gives what it adds (the T1's
    ``imu`` site, a ``track`` camera, a ``floor`` geom) to ``{name}_model``, and every
    reference to them: the model keeps them, under a name nobody else has."""
    for kind, names in added_names().items():
        taken = {e.name for e in getattr(spec, f"{kind}s")}
        for old in sorted(names & taken):
            new = f"{old}_model"
            while new in taken:
                new += "_"
            getattr(spec, kind)(old).name = new
            taken.add(new)
            for sensor in spec.sensors if kind in _SENSOR_KINDS else ():
                if sensor.objtype == _SENSOR_KINDS[kind] and sensor.objname == old:
                    sensor.objname = new
                if sensor.reftype == _SENSOR_KINDS[kind] and sensor.refname == old:
                    sensor.refname = new
            if kind == "geom":
                for pair in spec.pairs:
                    pair.geomname1 = new if pair.geomname1 == old else pair.geomname1
                    pair.geomname2 = new if pair.geomname2 == old else pair.geomname2
            if kind == "material":
                for item in [*spec.geoms, *spec.sites, *spec.skins, *spec.tendons]:
                    item.material = new if item.material == old else item.material
            if kind == "texture":
                for material in spec.materials:
                    material.textures = [new if t == old else t for t in material.textures]


#: Prefix of the numerics that say where a held joint starts (``hold_posture``).
HOLD = "stepcast_hold:"


def _hold_posture(
    spec: mujoco.MjSpec,
    model: mujoco.MjModel,
    actuators: dict[str, mujoco.MjsActuator],
    keyframe: str | None,
    legs: set[str],
    path: str,
) -> dict[str, float]:
    """Hold the joints that are not the legs' at the posture of ``keyframe`` (default ``home``
    where the model has it): their position servos' bias is set so that a set-point of 0 holds
    it (``actuators``: the model's, by joint), and a numeric ``stepcast_hold:{joint}`` says
    where each starts (``hold_posture``). Returns those joints' postures [rad or m]."""
    keys = [mujoco.mj_id2name(model, _OBJ.mjOBJ_KEY, k) for k in range(model.nkey)]
    if keyframe is not None and keyframe not in keys:
        raise RobotFileError(
            f"MJCF model {path!r} has no keyframe {keyframe!r}; its keyframes: "
            f"{', '.join(repr(k) for k in keys) or 'none'}"
        )
    name = keyframe or ("home" if "home" in keys else None)
    if name is None:
        return {}
    qpos = model.key_qpos[keys.index(name)]
    held = {}
    for j in range(model.njnt):
        joint = mujoco.mj_id2name(model, _OBJ.mjOBJ_JOINT, j)
        if joint in legs or model.jnt_type[j] not in (
            int(_HINGE),
            int(mujoco.mjtJoint.mjJNT_SLIDE),
        ):
            continue
        value = float(qpos[model.jnt_qposadr[j]])
        spec.add_numeric(name=f"{HOLD}{joint}", data=[value])
        held[joint] = value
        act = actuators.get(joint)
        if act is not None and _is_position_servo(act):
            act.biasprm = [act.gainprm[0] * value, *act.biasprm[1:]]
    return held


def _set_servos(spec: mujoco.MjSpec, servos: tuple[Servo, ...], held: dict[str, float]) -> None:
    """The robot file's servo settings per joint group (``[mjcf.servos]``) on the position
    servos of the normalized model: kp, kv (or both scaled), and the force limit, which is also
    the joint's own actuator force limit. A held joint's servo keeps holding its posture."""
    if not servos:
        return
    groups = {joint_name(leg, j): servo_group(j) for leg in LEGS for j in JOINT_NAMES}
    settings = {s.group: s for s in servos}
    for act in spec.actuators:
        servo = settings.get(groups.get(act.target, "held"))
        if servo is None or act.trntype != mujoco.mjtTrn.mjTRN_JOINT or not _is_position_servo(act):
            continue
        kp, kv = act.gainprm[0], -act.biasprm[2]
        if servo.scale is not None:
            kp, kv = kp * servo.scale, kv * servo.scale
        kp = servo.kp if servo.kp is not None else kp
        kv = servo.kv if servo.kv is not None else kv
        act.gainprm[0] = kp
        act.biasprm = [kp * held.get(act.target, 0.0), -kp, -kv, *act.biasprm[3:]]
        if servo.force is not None:
            act.forcerange = [-servo.force, servo.force]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint = spec.joint(act.target)
            joint.actfrcrange = [-servo.force, servo.force]
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE


def hold_posture(model: mujoco.MjModel, qpos: np.ndarray) -> None:
    """Set ``qpos``'s held joints to the posture ``_hold_posture`` recorded in ``model``."""
    for n in range(model.nnumeric):
        name = mujoco.mj_id2name(model, _OBJ.mjOBJ_NUMERIC, n)
        if name.startswith(HOLD):
            joint = mujoco.mj_name2id(model, _OBJ.mjOBJ_JOINT, name[len(HOLD) :])
            qpos[model.jnt_qposadr[joint]] = model.numeric_data[model.numeric_adr[n]]


#: The trunk's height above the soles that the tracking camera of stepcast's own robots frames
#: (ariane's, in its model's initial pose) [m]; an imported robot's camera is as far again as
#: its own trunk is higher.
CAMERA_HEIGHT = 0.32


def _trunk_height(
    model: mujoco.MjModel, trunk: str, feet: list[mujoco.MjsBody], soles: list[np.ndarray]
) -> float:
    """The trunk's height above the mean of the sole centres (in the feet's frames) in the
    model's initial pose [m]."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    z = [
        data.xpos[i][2] + data.xmat[i].reshape(3, 3)[2] @ centre
        for i, centre in zip(
            [mujoco.mj_name2id(model, _OBJ.mjOBJ_BODY, foot.name) for foot in feet], soles,
            strict=True,
        )
    ]  # fmt: skip
    return float(data.xpos[mujoco.mj_name2id(model, _OBJ.mjOBJ_BODY, trunk)][2] - np.mean(z))


def _rename_bodies(spec: mujoco.MjSpec, renamed: dict[str, str], path: str) -> None:
    """Give bodies stepcast's names, and every reference to them (lights, cameras, contact
    exclusions, sensors, equalities) the new names."""
    taken = {b.name for b in spec.bodies} - set(renamed)
    clash = sorted(taken & set(renamed.values()))
    if clash:
        raise RobotFileError(
            f"MJCF model {path!r} has a body named {clash[0]!r} that is not the one stepcast "
            "gives that name; rename it"
        )
    for old, new in renamed.items():
        spec.body(old).name = new
    for item in [*spec.lights, *spec.cameras]:
        item.targetbody = renamed.get(item.targetbody, item.targetbody)
    for ex in spec.excludes:
        ex.bodyname1 = renamed.get(ex.bodyname1, ex.bodyname1)
        ex.bodyname2 = renamed.get(ex.bodyname2, ex.bodyname2)
    _rename_references(spec, renamed)


def _rename_references(spec: mujoco.MjSpec, renamed: dict[str, str]) -> None:
    """Point the sensors, equalities and actuators that name a renamed body or joint at its new
    name (a joint sensor, a joint coupling, a second actuator on a leg joint)."""
    for sensor in spec.sensors:
        sensor.objname = renamed.get(sensor.objname, sensor.objname)
        sensor.refname = renamed.get(sensor.refname, sensor.refname)
    for eq in spec.equalities:
        eq.name1 = renamed.get(eq.name1, eq.name1)
        eq.name2 = renamed.get(eq.name2, eq.name2)
    for act in spec.actuators:
        act.target = renamed.get(act.target, act.target)


def _is_position_servo(act: mujoco.MjsActuator) -> bool:
    return (
        act.biastype == mujoco.mjtBias.mjBIAS_AFFINE
        and act.gainprm[0] > 0
        and math.isclose(act.biasprm[1], -act.gainprm[0])
    )


def _add_world(spec: mujoco.MjSpec) -> None:
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    textures = (  # sim.mjcf's sky and floor
        ("sky", "SKYBOX", "GRADIENT", [0.55, 0.7, 0.9], [0.95, 0.97, 1.0]),
        ("grid", "2D", "CHECKER", [0.82, 0.84, 0.86], [0.72, 0.74, 0.77]),
    )
    for name, kind, builtin, rgb1, rgb2 in textures:
        spec.add_texture(
            name=name,
            type=getattr(mujoco.mjtTexture, f"mjTEXTURE_{kind}"),
            builtin=getattr(mujoco.mjtBuiltin, f"mjBUILTIN_{builtin}"),
            rgb1=rgb1,
            rgb2=rgb2,
            width=256,
            height=256,
        )
    grid = spec.add_material(name="grid", texrepeat=[8, 8], reflectance=0.05)
    grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.worldbody.add_light(
        name="sun",
        pos=[0, 0, 3],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.8, 0.8, 0.8],
    )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        material="grid",
    )


def _add_visuals(spec: mujoco.MjSpec, trunk: mujoco.MjsBody, head: mujoco.MjsBody | None) -> None:
    """Capsules from each body to its children, a box for the trunk, a sphere for the head:
    massless and collision-free, for the renderer only."""

    def visual(body: mujoco.MjsBody, **kw: object) -> None:
        body.add_geom(contype=0, conaffinity=0, mass=0, group=1, **kw)

    def walk(body: mujoco.MjsBody) -> None:
        for child in body.bodies:
            if body is not trunk and np.linalg.norm(child.pos) > 1e-4:
                visual(
                    body,
                    type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                    fromto=[0, 0, 0, *np.asarray(child.pos)],
                    size=[0.012, 0, 0],
                    rgba=[0.75, 0.75, 0.78, 1],
                )
            walk(child)

    walk(trunk)
    points = np.array([np.asarray(c.pos) for c in trunk.bodies if c is not head] or [[0, 0, 0]])
    low, high = points.min(axis=0) - 0.02, points.max(axis=0) + 0.02
    visual(
        trunk,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=(low + high) / 2,
        size=(high - low) / 2,
        rgba=[0.2, 0.3, 0.5, 1],
    )
    if head is not None:
        visual(
            head,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=np.asarray(head.ipos),
            size=[0.04, 0, 0],
            rgba=[0.2, 0.3, 0.5, 1],
        )


def apply_imperfections(spec: mujoco.MjSpec, individual: Individual) -> None:
    """The individual's imperfections on the normalized model (as ``mjcf`` builds them)."""
    imp = individual.imperfections
    friction = imp.foot_friction if imp.foot_friction is not None else 1.0
    floor = spec.geom("floor")
    floor.friction = [friction, 0.005, 0.0001]
    for body in spec.bodies:
        if body.name == "world":
            continue
        body.mass *= imp.mass_scale
        body.inertia = np.asarray(body.inertia) * imp.mass_scale
        body.fullinertia = np.asarray(body.fullinertia) * imp.mass_scale
    trunk = spec.body("trunk")
    trunk.mass *= imp.trunk_mass_scale
    trunk.inertia = np.asarray(trunk.inertia) * imp.trunk_mass_scale
    trunk.fullinertia = np.asarray(trunk.fullinertia) * imp.trunk_mass_scale
    trunk.ipos = np.asarray(trunk.ipos) + np.asarray(imp.trunk_com_offset)
    for leg_index, leg in enumerate(LEGS):
        s = OUTWARD_SIGN[leg_index]
        hip = spec.joint(joint_name(leg, "hip_yaw")).parent
        hip.pos = np.asarray(hip.pos) + np.array([0.0, s * imp.hip_offset_delta[leg_index], 0.0])
        for joint, delta in (
            ("knee", imp.thigh_length_delta[leg_index]),
            ("ankle_pitch", imp.shank_length_delta[leg_index]),
        ):
            body = spec.joint(joint_name(leg, joint)).parent
            pos = np.asarray(body.pos)
            body.pos = pos * (1.0 + delta / np.linalg.norm(pos))
        for j, joint in enumerate(JOINT_NAMES):
            i = 6 * leg_index + j
            name = joint_name(leg, joint)
            servo = spec.joint(name)
            servo.ref = servo.ref - imp.joint_offset[i]
            act = spec.actuator(name)
            kp = act.gainprm[0] * imp.servo_gain_scale[i]
            act.gainprm[0] = kp
            act.biasprm[1] = -kp
            if imp.backlash[i] > 0.0 or math.isfinite(imp.elasticity[i]):
                servo.parent.add_joint(
                    name=f"{name}_gear",
                    type=_HINGE,
                    axis=servo.axis,
                    pos=servo.pos,
                    armature=GEAR_ARMATURE,
                    damping=GEAR_DAMPING,
                )
                half = imp.backlash[i] / 2
                stiffness = imp.elasticity[i] if math.isfinite(imp.elasticity[i]) else 1e4
                tendon = spec.add_tendon(
                    name=f"{name}_play", stiffness=stiffness, springlength=[-half, half]
                )
                tendon.wrap_joint(f"{name}_gear", 1.0)


def imported_model(
    individual: Individual, timestep: float = 0.002, ball: Ball | None = None, obstacles: int = 0
) -> mujoco.MjModel:
    """The compiled MuJoCo model of an imported robot's individual, with ``ball`` where given
    and ``obstacles`` parked obstacles."""
    source = individual.source
    assert source is not None
    check_source(source)
    spec, _ = normalized_spec(source)
    apply_imperfections(spec, individual)
    spec.option.timestep = timestep
    if ball is not None:
        add_ball(spec, ball)
    add_obstacles(spec, obstacles)
    return compile_spec(spec, source.path)


def check_source(source: MjcfSource) -> None:
    """The model file must still be there and be the file the individual was made from."""
    path = Path(source.path)
    if not path.is_file():
        raise RobotFileError(f"MJCF file {source.path!r} does not exist")
    if file_sha256(path) != source.sha256:
        raise RobotFileError(
            f"MJCF file {source.path!r} changed since this robot was made from it (sha256 "
            f"{source.sha256[:16]}...); load the robot again"
        )


def skeleton_of(source: MjcfSource) -> Skeleton:
    """The nominal model's kinematic tree (``robot.skeleton``), read from the compiled model."""
    spec, legs = normalized_spec(source)
    model = compile_spec(spec, source.path)
    data = mujoco.MjData(model)
    hold_posture(model, data.qpos)  # a waist between the trunk and the hips: at its posture
    mujoco.mj_kinematics(model, data)
    obj = mujoco.mjtObj
    chains, lengths = [], []
    for leg, order in zip(LEGS, legs.order, strict=True):
        ids = [mujoco.mj_name2id(model, obj.mjOBJ_JOINT, joint_name(leg, j)) for j in JOINT_NAMES]
        down = [ids[role] for role in order]  # the joints down the chain
        previous = mujoco.mj_name2id(model, obj.mjOBJ_BODY, "trunk")
        body_pos, body_quat = [], []
        for k, j in enumerate(down):
            b = int(model.jnt_bodyid[j])
            if k and b == previous:  # a second joint in the same body: no frame between them
                pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
            else:
                pos, quat = _relative_frame(model, data.qpos, previous, b)
            body_pos.append(pos)
            body_quat.append(quat)
            previous = b
        sole = mujoco.mj_name2id(model, obj.mjOBJ_SITE, f"{leg}_sole")
        if model.site_bodyid[sole] != model.jnt_bodyid[down[-1]]:
            raise RobotFileError("the sole site must sit on the ankle roll body")
        chains.append(
            LegChain(
                body_pos=tuple(body_pos),
                body_quat=tuple(body_quat),
                joint_pos=tuple(tuple(model.jnt_pos[j]) for j in down),
                joint_axis=tuple(tuple(model.jnt_axis[j]) for j in down),
                sole_pos=tuple(model.site_pos[sole]),
                sole_quat=tuple(model.site_quat[sole]),
                order=order,
            )
        )
        anchors = data.xanchor[ids]
        thigh = float(np.linalg.norm(anchors[3] - anchors[2]))
        shank = float(np.linalg.norm(anchors[4] - anchors[3]))
        reach = float(np.linalg.norm(data.site_xpos[sole] - anchors[2]))
        lengths.append((thigh, shank, reach))
    head = mujoco.mj_name2id(model, obj.mjOBJ_BODY, "head")
    thigh, shank, reach = np.mean(lengths, axis=0)
    return Skeleton(
        legs=(chains[0], chains[1]),
        thigh_length=float(thigh),
        shank_length=float(shank),
        leg_length=float(reach),
        foot_length=legs.foot_size[0],
        foot_width=legs.foot_size[1],
        servo_speed=source.servo_speed,
        head_center=tuple(model.body_ipos[head]) if head >= 0 else tuple(HEADLESS_CENTER),
    )


def _relative_frame(model: mujoco.MjModel, qpos: np.ndarray, a: int, b: int):
    """Body ``b``'s frame in body ``a``'s, composed through the bodies between them; their
    joints (a waist's, held) at their angle in ``qpos``, ``b``'s own at its zero."""
    path = []
    while b != a:
        if b <= 0:
            raise RobotFileError("a leg joint's body does not hang from the previous one")
        path.append(b)
        b = int(model.body_parentid[b])
    pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    for i, body in enumerate(reversed(path)):
        moved = np.empty(3)
        mujoco.mju_rotVecQuat(moved, model.body_pos[body], quat)
        pos = pos + moved
        composed = np.empty(4)
        mujoco.mju_mulQuat(composed, quat, model.body_quat[body])
        quat = composed
        first = int(model.body_jntadr[body])
        for j in range(first, first + int(model.body_jntnum[body])) if i < len(path) - 1 else ():
            angle = float(qpos[model.jnt_qposadr[j]])
            if model.jnt_type[j] != _HINGE or angle == 0.0:
                continue
            anchor, turn = np.empty(3), np.empty(4)
            mujoco.mju_rotVecQuat(anchor, model.jnt_pos[j], quat)
            mujoco.mju_axisAngle2Quat(turn, model.jnt_axis[j], angle)
            mujoco.mju_mulQuat(composed, quat, turn)
            quat = composed.copy()
            back = np.empty(3)
            mujoco.mju_rotVecQuat(back, model.jnt_pos[j], quat)
            pos = pos + anchor - back
    return tuple(pos), tuple(quat)


def source_of(path: Path, legs: LegMap | None = None, **servo: object) -> MjcfSource:
    """The ``MjcfSource`` of a model file (its sha256 taken now)."""
    path = Path(path).resolve()
    if not path.is_file():
        raise RobotFileError(f"MJCF file {str(path)!r} does not exist")
    return MjcfSource(path=str(path), sha256=file_sha256(path), legs=legs, **servo)  # type: ignore[arg-type]
