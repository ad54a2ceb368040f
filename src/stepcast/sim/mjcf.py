"""The MuJoCo model of an individual, generated as MJCF from ``RobotDimensions`` (DESIGN 4).

This module and ``ModelIndex`` are the one place that knows MuJoCo names. Each leg joint is two
hinges on the same axis: the actuated servo hinge ``{leg}_{joint}`` (the encoder reads it; its
``ref`` carries the joint zero offset) and, where the individual has backlash or elasticity, a
passive gear hinge ``{leg}_{joint}_gear`` whose fixed tendon is a dead-band spring: free within
+-backlash/2, then ``elasticity`` [N m/rad] beyond it.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from stepcast.errors import ModelNameError
from stepcast.gait.cpg import LEGS, OUTWARD_SIGN
from stepcast.gait.leg_interface import JOINT_NAMES
from stepcast.robot.dimensions import RobotDimensions
from stepcast.robot.individuals import Individual
from stepcast.robot.markers import MARKER_GROUPS, marker_labels
from stepcast.sim.ball import Ball, add_ball
from stepcast.sim.imported import imported_model
from stepcast.sim.names import GEAR_ARMATURE, GEAR_DAMPING, joint_name
from stepcast.sim.obstacles import add_obstacles

JOINT_AXES = {
    "hip_yaw": "0 0 1",
    "hip_roll": "1 0 0",
    "hip_pitch": "0 1 0",
    "knee": "0 1 0",
    "ankle_pitch": "0 1 0",
    "ankle_roll": "1 0 0",
}
#: Child body of each joint, in chain order.
LINKS = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot")


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def _has_gear(individual: Individual, index: int) -> bool:
    imp = individual.imperfections
    return imp.backlash[index] > 0.0 or math.isfinite(imp.elasticity[index])


def build_mjcf(individual: Individual, timestep: float = 0.002) -> str:
    """MJCF text of ``individual`` standing at the origin, ``timestep`` [s] physics step.

    Long on purpose: the robot's MJCF template, body by body, read top to bottom.
    """
    d = individual.dimensions
    imp = individual.imperfections
    ms = imp.mass_scale
    friction = imp.foot_friction if imp.foot_friction is not None else d.foot_friction
    tx, ty, tz = d.trunk_size
    trunk_mass = d.trunk_mass * ms * imp.trunk_mass_scale
    trunk_com = (imp.trunk_com_offset[0], imp.trunk_com_offset[1], tz / 2 + imp.trunk_com_offset[2])
    standing_height = (
        d.hip_drop
        + (d.thigh_length + d.shank_length) * (1 - individual.gait.halt_extension)
        + d.ankle_height
    )
    legs_xml = "\n".join(_leg_xml(individual, leg_index) for leg_index in range(2))
    head_z = tz + d.neck_length + d.head_radius
    arm_y = ty / 2 + 0.02
    markers = _markers_xml("hip")
    actuators, tendons = [], []
    for leg_index, leg in enumerate(LEGS):
        for j, joint in enumerate(JOINT_NAMES):
            i = 6 * leg_index + j
            name = joint_name(leg, joint)
            kp = d.servo_gain * imp.servo_gain_scale[i]
            actuators.append(
                f'<position name="{name}" joint="{name}" kp="{kp:.9g}" '
                f'forcerange="{_f(-d.servo_torque, d.servo_torque)}" forcelimited="true"/>'
            )
            if _has_gear(individual, i):
                half = imp.backlash[i] / 2
                stiffness = imp.elasticity[i] if math.isfinite(imp.elasticity[i]) else 1e4
                tendons.append(
                    f'<fixed name="{name}_play" stiffness="{stiffness:.9g}" '
                    f'springlength="{_f(-half, half)}"><joint joint="{name}_gear" coef="1"/></fixed>'
                )
    sensors = "\n".join(f'<touch name="{leg}_touch" site="{leg}_sole_zone"/>' for leg in LEGS)
    return f"""<mujoco model="stepcast-{individual.name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:.9g}" integrator="implicitfast"/>
  <size memory="2M"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1=".55 .7 .9" rgb2=".95 .97 1"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".82 .84 .86" rgb2=".72 .74 .77"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="shell" rgba=".2 .3 .5 1"/>
    <material name="link" rgba=".75 .75 .78 1"/>
    <material name="foot" rgba=".15 .15 .15 1"/>
    <material name="marker" rgba=".95 .95 .95 1" emission=".3"/>
  </asset>
  <default>
    <geom contype="2" conaffinity="1" condim="3"/>
    <site group="3"/>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true" diffuse=".8 .8 .8"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1"
          friction="{_f(friction, 0.005, 0.0001)}"/>
    <body name="trunk" pos="0 0 {standing_height:.9g}">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0.85 -0.7 0.2"
              xyaxes="0.6357 0.7719 0 -0.1396 0.1150 0.9835"/>
      <inertial pos="{_f(*trunk_com)}" mass="{trunk_mass:.9g}"
                diaginertia="{_f(*_box_inertia(trunk_mass, d.trunk_size))}"/>
      <geom name="trunk" type="box" pos="{_f(0, 0, tz / 2)}" size="{_f(tx / 2, ty / 2, tz / 2)}"
            material="shell" mass="0"/>
      <site name="imu" pos="0 0 {tz / 2:.9g}"/>
      {markers}
      <body name="head" pos="{_f(0, 0, head_z)}">
        <geom name="head" type="sphere" size="{d.head_radius:.9g}" material="shell"
              mass="{d.head_mass * ms:.9g}"/>
        {_markers_xml("head")}
      </body>
      <body name="left_arm" pos="{_f(0, arm_y, tz - 0.02)}">
        <geom name="left_arm" type="capsule" fromto="{_f(0, 0, 0, 0.02, 0.005, -d.arm_length)}"
              size="0.015" material="link" mass="{d.arm_mass * ms:.9g}"/>
      </body>
      <body name="right_arm" pos="{_f(0, -arm_y, tz - 0.02)}">
        <geom name="right_arm" type="capsule" fromto="{_f(0, 0, 0, 0.02, -0.005, -d.arm_length)}"
              size="0.015" material="link" mass="{d.arm_mass * ms:.9g}"/>
      </body>
{legs_xml}
    </body>
  </worldbody>
  <tendon>
    {chr(10).join(tendons)}
  </tendon>
  <actuator>
    {chr(10).join(actuators)}
  </actuator>
  <sensor>
    {sensors}
  </sensor>
</mujoco>
"""


def _markers_xml(group: str) -> str:
    prefix, _, positions = MARKER_GROUPS[group]
    return "\n".join(
        f'<site name="{prefix}{i + 1}" pos="{_f(*p)}" size="0.006" material="marker" group="1"/>'
        for i, p in enumerate(positions)
    )


def _leg_xml(individual: Individual, leg_index: int) -> str:
    d: RobotDimensions = individual.dimensions
    imp = individual.imperfections
    ms = imp.mass_scale
    leg = LEGS[leg_index]
    s = OUTWARD_SIGN[leg_index]
    thigh = d.thigh_length + imp.thigh_length_delta[leg_index]
    shank = d.shank_length + imp.shank_length_delta[leg_index]
    hip_y = s * (d.hip_offset_y + imp.hip_offset_delta[leg_index])
    positions = [
        (0.0, hip_y, -d.hip_drop),
        (0, 0, 0),
        (0, 0, 0),
        (0, 0, -thigh),
        (0, 0, -shank),
        (0, 0, 0),
    ]
    masses = [
        d.hip_yaw_mass,
        d.hip_roll_mass,
        d.thigh_mass,
        d.shank_mass,
        d.ankle_mass,
        d.foot_mass,
    ]
    geoms = [
        '<geom type="box" pos="0 0 -0.01" size="0.02 0.02 0.01" material="link" mass="{m}"/>',
        '<geom type="box" pos="0 0 0" size="0.025 0.02 0.02" material="link" mass="{m}"/>',
        f'<geom type="capsule" fromto="0 0 0 0 0 {-thigh:.9g}" size="0.018" material="link" mass="{{m}}"/>',
        f'<geom type="capsule" fromto="0 0 0 0 0 {-shank:.9g}" size="0.016" material="link" mass="{{m}}"/>',
        '<geom type="box" pos="0 0 0" size="0.02 0.02 0.015" material="link" mass="{m}"/>',
        None,
    ]
    xml = ""
    closing = ""
    for j, joint in enumerate(JOINT_NAMES):
        i = 6 * leg_index + j
        name = joint_name(leg, joint)
        axis = JOINT_AXES[joint]
        body = f"{leg}_{LINKS[j]}"
        mass = masses[j] * ms
        lines = [f'<body name="{body}" pos="{_f(*positions[j])}">']
        lines.append(
            f'<joint name="{name}" axis="{axis}" ref="{-imp.joint_offset[i]:.9g}" '
            f'armature="{d.rotor_inertia:.9g}" damping="{d.joint_damping:.9g}"/>'
        )
        if _has_gear(individual, i):
            lines.append(
                f'<joint name="{name}_gear" axis="{axis}" armature="{GEAR_ARMATURE}" '
                f'damping="{GEAR_DAMPING}"/>'
            )
        if geoms[j] is not None:
            lines.append(geoms[j].format(m=f"{mass:.9g}"))
        else:
            lines.append(_foot_xml(d, leg, mass))
        xml += "\n".join(lines) + "\n"
        closing += "</body>\n"
    return xml + closing


def _foot_xml(d: RobotDimensions, leg: str, mass: float) -> str:
    t = d.foot_thickness
    sole_z = -d.ankle_height
    box = _f(d.foot_length / 2, d.foot_width / 2, t / 2)
    zone = _f(d.foot_length / 2 + 0.01, d.foot_width / 2 + 0.01, 0.012)
    group = "left_foot" if leg == "left" else "right_foot"
    return f"""<geom name="{leg}_foot" type="box" pos="{_f(d.foot_forward, 0, sole_z + t / 2)}"
      size="{box}" material="foot" mass="{mass:.9g}" contype="6" conaffinity="5"/>
<site name="{leg}_sole" pos="{_f(d.foot_forward, 0, sole_z)}" size="0.005"/>
<site name="{leg}_sole_zone" type="box" pos="{_f(d.foot_forward, 0, sole_z)}" size="{zone}"/>
{_markers_xml(group)}"""


@dataclass(frozen=True)
class ModelIndex:
    """MuJoCo ids and addresses, resolved once from names before any loop."""

    servo_qpos: NDArray[np.int64]  # (12,) qpos address of each servo hinge
    servo_dof: NDArray[np.int64]  # (12,) dof address of each servo hinge
    gear_qpos: NDArray[np.int64]  # (12,) qpos address of each gear hinge, -1 where there is none
    actuators: NDArray[np.int64]  # (12,)
    trunk_body: int
    foot_bodies: NDArray[np.int64]  # (2,) cpg.LEGS order
    sole_sites: NDArray[np.int64]  # (2,)
    touch_adr: NDArray[np.int64]  # (2,) sensordata address of each foot's touch sensor
    marker_sites: NDArray[np.int64]  # (n_markers,) in robot.marker_labels() order

    @classmethod
    def of(cls, model: mujoco.MjModel) -> ModelIndex:
        """Resolve every name stepcast uses; a name the model lacks raises ``ModelNameError``."""
        obj = mujoco.mjtObj
        names = [joint_name(leg, joint) for leg in LEGS for joint in JOINT_NAMES]
        servo = np.array([model_id(model, obj.mjOBJ_JOINT, n) for n in names])
        # gear hinges exist only where the individual has backlash or elasticity
        gear = np.array([mujoco.mj_name2id(model, obj.mjOBJ_JOINT, n + "_gear") for n in names])
        sensors = [model_id(model, obj.mjOBJ_SENSOR, f"{leg}_touch") for leg in LEGS]
        return cls(
            servo_qpos=model.jnt_qposadr[servo].astype(np.int64),
            servo_dof=model.jnt_dofadr[servo].astype(np.int64),
            gear_qpos=np.where(gear >= 0, model.jnt_qposadr[np.maximum(gear, 0)], -1).astype(
                np.int64
            ),
            actuators=np.array([model_id(model, obj.mjOBJ_ACTUATOR, n) for n in names]),
            trunk_body=model_id(model, obj.mjOBJ_BODY, "trunk"),
            foot_bodies=np.array([model_id(model, obj.mjOBJ_BODY, f"{leg}_foot") for leg in LEGS]),
            sole_sites=np.array([model_id(model, obj.mjOBJ_SITE, f"{leg}_sole") for leg in LEGS]),
            touch_adr=model.sensor_adr[sensors].astype(np.int64),
            marker_sites=np.array([model_id(model, obj.mjOBJ_SITE, n) for n in marker_labels()]),
        )


def model_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of a named MuJoCo object; ``ModelNameError`` (with the names there are) if absent."""
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        count = {
            mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
            mujoco.mjtObj.mjOBJ_BODY: model.nbody,
            mujoco.mjtObj.mjOBJ_SITE: model.nsite,
            mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor,
            mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
        }.get(kind, 0)
        known = [mujoco.mj_id2name(model, kind, i) for i in range(count)]
        what = kind.name.removeprefix("mjOBJ_").lower()
        raise ModelNameError(
            f"the MuJoCo model has no {what} {name!r}; its {what}s are: "
            f"{', '.join(n for n in known if n) or 'none'}"
        )
    return int(index)


class DataGather:
    """Copies chosen elements of an ``MjData`` into one row with a single ``np.take``.

    MuJoCo allocates every array of ``mjData`` inside one buffer, so the elements that a
    recording needs each tick (of ``qpos``, ``xpos``, ``site_xmat``, ``sensordata``...) are
    offsets into one flat view of it: one call instead of one per array, which is most of what a
    tick costs besides ``mj_step``. The view lives as long as ``data``, which it keeps.
    """

    def __init__(self, data: mujoco.MjData, fields: list[tuple[str, NDArray[np.int64]]]) -> None:
        """``fields``: (name of an MjData array, flat element indices into it) in row order."""
        arrays = [np.asarray(getattr(data, name)) for name, _ in fields]
        base = min(a.ctypes.data for a in arrays)
        end = max(a.ctypes.data + a.nbytes for a in arrays)
        for (name, _), a in zip(fields, arrays, strict=True):
            if a.dtype != np.float64 or not a.flags.c_contiguous or (a.ctypes.data - base) % 8:
                raise ValueError(f"MjData.{name} is not a contiguous float64 array in the buffer")
        pointer = ctypes.cast(base, ctypes.POINTER(ctypes.c_double))
        self._data = data  # the buffer's owner
        self._view = np.ctypeslib.as_array(pointer, shape=((end - base) // 8,))
        self.index = np.concatenate(
            [
                (a.ctypes.data - base) // 8 + np.asarray(i, dtype=np.int64)
                for (_, i), a in zip(fields, arrays, strict=True)
            ]
        )
        self.size = len(self.index)

    def __call__(self, out: NDArray[np.float64]) -> None:
        """Copy the elements into ``out`` (size,)."""
        np.take(self._view, self.index, out=out)


def matrix_quaternions(matrices: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternions (..., 4) of rotation matrices (..., 9), by ``mju_mat2Quat`` one at a time (so
    that they are MuJoCo's numbers, bit for bit)."""
    flat = np.ascontiguousarray(matrices).reshape(-1, 9)
    out = np.empty((len(flat), 4))
    for i in range(len(flat)):
        mujoco.mju_mat2Quat(out[i], flat[i])
    return out.reshape(*matrices.shape[:-1], 4)


def load_model(
    individual: Individual, timestep: float = 0.002, ball: Ball | None = None, obstacles: int = 0
) -> mujoco.MjModel:
    """Compile the MuJoCo model of ``individual`` (an imported robot's from its own MJCF file),
    with ``ball`` in its world where given (``ball.add_ball``) and ``obstacles`` parked
    obstacles (``obstacles.add_obstacles``)."""
    if individual.source is not None:
        return imported_model(individual, timestep, ball, obstacles)
    # compiled from a spec, with or without a ball: the same model arrays as from the XML string
    spec = mujoco.MjSpec.from_string(build_mjcf(individual, timestep))
    if ball is not None:
        add_ball(spec, ball)
    add_obstacles(spec, obstacles)
    return spec.compile()
