"""Robots from their own MJCF files: the ROBOTIS OP3 and a made-up biped (tests/data/biped.xml)."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import mujoco
import numpy as np
import pytest

from stepcast.cli import main
from stepcast.errors import ModelNameError, RobotFileError
from stepcast.gait.cpg import LEGS
from stepcast.gait.leg_interface import JOINT_NAMES
from stepcast.robot.individuals import Individual
from stepcast.robot.kinematics import feet_forward_kinematics, solved_legs
from stepcast.robot.leg_map import guess_leg_joints
from stepcast.robot.skeleton import Skeleton
from stepcast.sim.imported import REP_AXES, normalized_spec
from stepcast.sim.mjcf import ModelIndex, joint_name, load_model
from stepcast.sim.robots import OP3_FILE, SHARED_FOLDERS, find_op3, load_robot, op3_available

BIPED = Path(__file__).parent / "data" / "biped.xml"
needs_op3 = pytest.mark.skipif(not op3_available(), reason="the OP3's op3.xml is not found")
#: The Booster T1's published model (MuJoCo Menagerie), hips pitch -> roll -> yaw, a waist
T1 = next(
    (
        f / "data" / "booster-t1" / "t1.xml"
        for f in SHARED_FOLDERS
        if (f / "data/booster-t1/t1.xml").is_file()
    ),
    None,
)
needs_t1 = pytest.mark.skipif(T1 is None, reason="the Booster T1's t1.xml is not found")


def robot(name: str) -> Individual:
    return load_robot({"biped": str(BIPED), "t1": str(T1)}.get(name, name))


@pytest.mark.parametrize(
    "name", ["biped", pytest.param("op3", marks=needs_op3), pytest.param("t1", marks=needs_t1)]
)
def test_skeleton_forward_kinematics_matches_mujoco_to_1e9(name, rng):
    individual = robot(name)
    assert isinstance(individual.dimensions, Skeleton)
    model = load_model(individual)
    index = ModelIndex.of(model)
    data = mujoco.MjData(model)
    joints = rng.uniform(-0.8, 0.8, (200, 2, 6))
    joints[..., 3] = rng.uniform(0.0, 2.0, (200, 2))  # knee
    p_fk, R_fk = feet_forward_kinematics(joints, individual.dimensions)
    for k in range(len(joints)):
        data.qpos[:] = model.qpos0
        data.qpos[:3] = rng.normal(0, 1, 3)  # FK is relative to the trunk: its pose must not matter
        quat = rng.normal(0, 1, 4)
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        data.qpos[index.servo_qpos] = joints[k].reshape(12)
        mujoco.mj_kinematics(model, data)
        R_trunk = data.xmat[index.trunk_body].reshape(3, 3)
        for leg in range(2):
            site = index.sole_sites[leg]
            p = R_trunk.T @ (data.site_xpos[site] - data.xpos[index.trunk_body])
            R = R_trunk.T @ data.site_xmat[site].reshape(3, 3)
            np.testing.assert_allclose(p_fk[k, leg], p, atol=1e-9)
            np.testing.assert_allclose(R_fk[k, leg], R, atol=1e-9)


@pytest.mark.parametrize(
    "name", ["biped", pytest.param("op3", marks=needs_op3), pytest.param("t1", marks=needs_t1)]
)
def test_leg_joints_turn_the_way_the_leg_interface_says(name):
    """After the import every leg joint's axis, in the trunk frame, is the REP-103 axis."""
    model = load_model(robot(name))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    R_world_trunk = data.xmat[trunk].reshape(3, 3)
    for leg in LEGS:
        for joint in JOINT_NAMES:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint_name(leg, joint))
            axis = R_world_trunk.T @ data.xaxis[j]
            np.testing.assert_allclose(
                axis, REP_AXES[JOINT_NAMES.index(joint)], atol=0.04
            )  # biped: a 2-deg plate


@needs_op3
def test_the_shipped_op3_leg_map_is_what_the_importer_finds_by_itself():
    import tomllib

    from stepcast.robot.leg_map import MjcfSource
    from stepcast.sim.imported import file_sha256

    shipped = tomllib.loads(OP3_FILE.read_text())["mjcf"]["legs"]
    model = mujoco.MjModel.from_xml_string(
        normalized_spec(load_robot("op3").source)[0].to_xml()  # the names it was given
    )
    assert model.njnt == 21
    path = find_op3()
    bare = MjcfSource(path=str(path), sha256=file_sha256(path), legs=None)
    _, legs = normalized_spec(bare)
    assert [list(j) for j in legs.joints] == [shipped[leg]["joints"] for leg in LEGS]
    assert [list(s) for s in legs.signs] == [shipped[leg]["signs"] for leg in LEGS]
    assert legs.trunk == shipped["trunk"] and legs.head == shipped["head"]


@needs_op3
def test_op3_segments_and_soles_are_the_published_model():
    skeleton = load_robot("op3").dimensions
    assert skeleton.thigh_length == pytest.approx(0.11015, abs=1e-12)
    assert skeleton.shank_length == pytest.approx(0.11, abs=1e-12)
    # the two foot boxes of op3.xml: x 0.024 +- 0.0635, y from -0.0265 to 0.0515, bottom -0.0305
    np.testing.assert_allclose(skeleton.legs[0].sole_pos, [0.024, 0.0125, -0.0305], atol=1e-12)
    np.testing.assert_allclose(skeleton.legs[1].sole_pos, [0.024, -0.0125, -0.0305], atol=1e-12)
    assert (skeleton.foot_length, skeleton.foot_width) == pytest.approx((0.127, 0.078))


T1_LEGS = {
    leg: [
        f"{leg.title()}_{j}"
        for j in ("Hip_Pitch", "Hip_Roll", "Hip_Yaw", "Knee_Pitch", "Ankle_Pitch", "Ankle_Roll")
    ]
    for leg in LEGS
}


@needs_t1
def test_the_t1_loads_in_its_own_joint_order_with_its_waist_held():
    """Issue 28: the T1's hips go pitch -> roll -> yaw. Found by itself and from a leg map
    listing its joints in its own order, the legs are the same; the trunk is the body above the
    waist; the leg map in the closed form's order is refused, in one line."""
    from stepcast.robot.leg_map import LegMap
    from stepcast.sim.imported import source_of

    by_itself = normalized_spec(source_of(T1))[1]
    given = normalized_spec(
        source_of(T1, LegMap(joints=(tuple(T1_LEGS["left"]), tuple(T1_LEGS["right"]))))
    )[1]
    assert by_itself == given
    assert given.trunk == "Trunk" and given.order == ((2, 1, 0, 3, 4, 5),) * 2
    assert given.joints[0][:3] == ("Left_Hip_Yaw", "Left_Hip_Roll", "Left_Hip_Pitch")
    individual = robot("t1")
    assert solved_legs(individual.dimensions) == (0, 1)  # no closed form for this hip
    model = load_model(individual)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "Waist") >= 0  # held, not a leg
    interface_order = [T1_LEGS["left"][k] for k in (2, 1, 0, 3, 4, 5)]
    with pytest.raises(RobotFileError, match="not one chain from hip to ankle in the order"):
        normalized_spec(
            source_of(T1, LegMap(joints=(tuple(interface_order), tuple(T1_LEGS["right"]))))
        )


@needs_t1
def test_a_pure_leg_yaw_on_the_t1_yaws_the_sole_and_moves_nothing_else():
    """Through the T1's own chain the leg interface's yaw turns the sole about the vertical
    through the hip, at full turn and beyond; the closed form's joints tilt it (issue 28: 3.8 deg)."""
    from stepcast.gait.leg_interface import leg_to_joints
    from stepcast.geometry import rot_z
    from stepcast.robot.kinematics import joint_angles
    from stepcast.robot.skeleton import _zero_pose

    individual = robot("t1")
    dims = individual.dimensions
    pose = np.array([0.0, -0.05, 0.0, 0.0, -0.05, 0.1])  # bent knees, leaning: as it stands
    yaws = np.linspace(-0.5, 0.5, 11)
    poses = np.broadcast_to(pose, (11, 2, 6)).copy()
    poses[..., 2] = yaws[:, None]
    joints, unreachable = joint_angles(poses, individual.gait.thigh_shank_ratio, dims)
    assert not unreachable.any()
    p, R = feet_forward_kinematics(joints, dims)
    for leg in range(2):
        hip = _zero_pose(dims.legs[leg])[2][2]
        for k, yaw in enumerate(yaws):
            np.testing.assert_allclose(p[k, leg] - hip, rot_z(yaw) @ (p[5, leg] - hip), atol=1e-6)
            np.testing.assert_allclose(R[k, leg], rot_z(yaw) @ R[5, leg], atol=1e-6)
    _, R_cf = feet_forward_kinematics(leg_to_joints(poses, individual.gait.thigh_shank_ratio), dims)
    tilt = np.degrees(np.arccos(np.clip(R_cf[..., 2, 2], -1, 1)))
    assert tilt.max() > 1.0  # what the solver corrects


def test_guessing_needs_exactly_one_joint_per_name():
    names = [f"{s}_{j}" for s in ("l", "r") for j in ("hip_yaw", "hip_roll", "hip_pitch")]
    assert guess_leg_joints(names) is None
    names += [f"{s}_{j}" for s in ("l", "r") for j in ("knee", "ank_pitch", "ank_roll")]
    left, right = guess_leg_joints(names)
    assert left == ("l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ank_pitch", "l_ank_roll")
    assert right[0] == "r_hip_yaw"


@needs_op3
def test_worn_op3_carries_its_imperfections_into_the_model():
    worn = load_robot("op3:worn")
    nominal = load_model(load_robot("op3"))
    model = load_model(worn)
    imp = worn.imperfections
    index = ModelIndex.of(model)
    assert np.all(index.gear_qpos >= 0) and np.all(ModelIndex.of(nominal).gear_qpos == -1)
    names = [joint_name(leg, j) for leg in LEGS for j in JOINT_NAMES]
    for i, name in enumerate(names):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        n = mujoco.mj_name2id(nominal, mujoco.mjtObj.mjOBJ_JOINT, name)
        # the link angle is the servo's plus the offset: qpos0 (= ref) moves by minus the offset
        assert model.qpos0[model.jnt_qposadr[j]] == pytest.approx(
            nominal.qpos0[nominal.jnt_qposadr[n]] - imp.joint_offset[i], abs=1e-12
        )
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        assert model.actuator_gainprm[a, 0] == pytest.approx(21.1 * imp.servo_gain_scale[i])
    trunk = index.trunk_body
    assert model.body_mass[trunk] == pytest.approx(
        nominal.body_mass[trunk] * imp.mass_scale * imp.trunk_mass_scale
    )
    knee = model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "left_knee")]
    assert np.linalg.norm(model.body_pos[knee]) == pytest.approx(
        0.11015 + imp.thigh_length_delta[0]
    )


@pytest.mark.parametrize("name", ["biped", pytest.param("op3:worn", marks=needs_op3)])
def test_an_imported_individual_survives_its_own_metadata(name):
    individual = robot(name)
    again = Individual.from_dict(individual.to_dict())
    assert again == individual
    a, b = load_model(individual), load_model(again)
    assert a.nq == b.nq and np.array_equal(a.body_pos, b.body_pos)


def test_a_model_file_that_changed_is_refused(tmp_path):
    path = tmp_path / "biped.xml"
    path.write_text(BIPED.read_text())
    individual = load_robot(str(path))
    path.write_text(BIPED.read_text().replace('mass="1.5"', 'mass="1.6"'))
    with pytest.raises(RobotFileError, match="changed since this robot was made"):
        load_model(individual)


def test_missing_meshes_are_dropped_with_one_notice_and_visuals_stand_in(caplog, tmp_path):
    path = tmp_path / "biped.xml"
    path.write_text(BIPED.read_text())
    with caplog.at_level(logging.WARNING, logger="stepcast"):
        model = load_model(load_robot(str(path)))
        load_model(load_robot(str(path)))
    notices = [r for r in caplog.records if "mesh file(s) missing" in r.getMessage()]
    assert len(notices) == 1
    assert model.nmesh == 0
    visuals = (model.geom_contype == 0) & (model.geom_conaffinity == 0)
    assert visuals.sum() >= 12  # the legs' links, the trunk and the head
    # the explicit inertials alone: 1.5 + 0.2 + 2 x 0.71 kg, none from the visuals
    assert model.body_subtreemass[1] == pytest.approx(3.12, abs=1e-9)


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


NO_LEGS = """<mujoco><worldbody><body name="torso" pos="0 0 1"><freejoint/>
<geom type="box" size=".1 .1 .1"/><body name="arm"><joint name="shoulder"/>
<geom type="capsule" fromto="0 0 0 0 0 -.2" size=".02"/></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize(
    "case, message",
    [
        ("no legs", "has no two 6-joint legs.*its joints are: shoulder"),
        ("unknown joint", "names joint 'l_hip_yawn'.*its joints are: .*left_hip_yaw"),
        ("does not compile", "does not compile"),
        ("does not parse", "does not parse"),
        (
            "joint between",
            "joint 'left_thigh_twist' lies between the left leg's 'left_hip_pitch' "
            "and 'left_knee' but is not in the leg map",
        ),
    ],
)
def test_bad_model_files_give_one_line_exit_2_and_write_nothing(tmp_path, capsys, case, message):
    if case == "no legs":
        spec = str(_write(tmp_path, "noleg.xml", NO_LEGS))
    elif case == "unknown joint":
        joints = [f'"{joint_name("left", j)}"' for j in JOINT_NAMES]
        joints[0] = '"l_hip_yawn"'
        right = [f'"{joint_name("right", j)}"' for j in JOINT_NAMES]
        spec = str(
            _write(
                tmp_path,
                "robot.toml",
                f'[mjcf]\nfile = "{BIPED}"\n[mjcf.legs.left]\njoints = [{", ".join(joints)}]\n'
                f"[mjcf.legs.right]\njoints = [{', '.join(right)}]\n",
            )
        )
    elif case == "does not compile":
        text = BIPED.read_text().replace(
            'size="0.055 0.03 0.004"/>', 'size="0.055 0.03 0.004" material="none"/>'
        )
        spec = str(_write(tmp_path, "broken.xml", text))
    elif case == "joint between":  # a seventh joint in the left thigh
        text = BIPED.read_text().replace(
            '<body name="L_knee" pos="0 0 -0.08">',
            '<joint name="left_thigh_twist" axis="0 0 1"/><body name="L_knee" pos="0 0 -0.08">',
        )
        spec = str(_write(tmp_path, "seven.xml", text))
    else:
        spec = str(_write(tmp_path, "cut.xml", BIPED.read_text()[:500]))
    out = tmp_path / "out"
    code = main(["walk", "--robot", spec, "--minutes", "0.1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len([line for line in err if "error:" in line]) == 1, err
    assert any(__import__("re").search(message, line) for line in err), err
    assert not out.exists()


def test_a_leg_map_naming_a_joint_the_model_lacks_lists_the_models_joints():
    from stepcast.robot.leg_map import LegMap
    from stepcast.sim.imported import source_of

    joints = tuple(joint_name("left", j) for j in JOINT_NAMES)
    bad = LegMap(joints=(("nope", *joints[1:]), tuple(joint_name("right", j) for j in JOINT_NAMES)))
    with pytest.raises(ModelNameError, match=r"names joint 'nope'.*left_hip_yaw, left_hip_roll"):
        normalized_spec(source_of(BIPED, bad))


@needs_op3
def test_op3_walks_and_its_steps_are_detected_against_ground_truth(tmp_path):
    """The whole capture chain on the OP3: a session, its C3D, the detected steps and the truth."""
    from stepcast.sim.session import detection_report, session_steps

    out = tmp_path / "op3"
    assert (
        main(["walk", "--robot", "op3", "--minutes", "0.5", "--seed", "3", "--out", str(out)]) == 0
    )
    steps = session_steps(out)
    report = detection_report(out)
    assert len(steps) > 60  # 30 s at about 3.5 steps/s, less the settle
    # before a touch-down needed a quarter step in the air, the OP3's support foot scuffing off and
    # back counted as one, and recall read 0.87 here (docs/imported-robots.md)
    assert report["precision"] > 0.95 and report["recall_observable"] > 0.95, report
    usable = steps.dropna(subset=["true_q_sagittal"])
    # the footsteps from the C3D markers against the simulator's true footsteps: the capture's
    # noise (0.5 mm per marker) and the detection's timing, not the model's geometry
    err = np.hypot(
        usable["q_sagittal"] - usable["true_q_sagittal"],
        usable["q_lateral"] - usable["true_q_lateral"],
    )
    assert np.median(err) < 0.005


def test_op3_variants_and_a_missing_model_file(monkeypatch, tmp_path):
    from stepcast.errors import UnknownRobotError
    from stepcast.sim import robots

    with pytest.raises(UnknownRobotError, match="valid OP3s: op3, op3:worn, op3:random:SEED"):
        load_robot("op3:shiny")
    monkeypatch.setattr(robots, "SHARED_FOLDERS", ())
    monkeypatch.delenv("STEPCAST_OP3_MJCF", raising=False)
    monkeypatch.setitem(__import__("sys").modules, "robot_descriptions", None)
    with pytest.raises(robots.ModelNotFoundError, match="STEPCAST_OP3_MJCF"):
        load_robot("op3")
    assert not op3_available()


@needs_op3
def test_op3_random_individuals_differ_and_repeat():
    a, b = load_robot("op3:random:1"), load_robot("op3:random:2")
    assert a.imperfections != b.imperfections
    assert load_robot("op3:random:1") == a
    assert dataclasses.replace(a, imperfections=b.imperfections, name=b.name) == b


@needs_op3
def test_the_whole_pipeline_on_the_op3_from_the_command_line(tmp_path, capsys):
    """walk, steps, fit, predict, odometry, plan and render on the worn OP3."""
    import json

    s = tmp_path / "session"
    assert (
        main(["walk", "--robot", "op3:worn", "--minutes", "1", "--seed", "5", "--out", str(s)]) == 0
    )
    assert main(["steps", str(s), "--out", str(tmp_path / "steps.parquet")]) == 0
    foot = tmp_path / "foot.json"
    args = ["fit", str(tmp_path / "steps.parquet"), "--robot", "op3:worn"]
    assert main([*args, "--model", "hybrid", "--target", "footprint", "--out", str(foot)]) == 0
    doc = json.loads(foot.read_text())
    assert doc["configuration"]["dimensions"]["kind"] == "skeleton"  # the OP3's own tree
    capsys.readouterr()
    assert main(["predict", "--model", str(foot), "--command", "0.5,0,0.2", "--leg", "left"]) == 0
    assert capsys.readouterr().out.strip()
    assert main(["odometry", str(s), "--model", str(foot), "--out", str(tmp_path / "odo")]) == 0
    plan = tmp_path / "plan"
    target = ["--target", "0.5,0.1,0.3", "--foot", "right", "--out", str(plan)]
    assert main(["plan", "--robot", "op3:worn", "--model", str(foot), *target]) == 0
    assert any(plan.iterdir())
    assert main(["render", "--robot", "op3", "--out", str(tmp_path / "op3.png")]) == 0
    assert (tmp_path / "op3.png").stat().st_size > 10_000


def test_a_leg_map_sign_against_the_models_axis_is_refused():
    from stepcast.robot.leg_map import LegMap
    from stepcast.sim.imported import source_of

    joints = tuple(tuple(joint_name(leg, j) for j in JOINT_NAMES) for leg in LEGS)
    _, found = normalized_spec(source_of(BIPED, LegMap(joints=joints)))
    assert found.signs[0] == (-1, 1, -1, 1, 1, -1)  # tests/data/biped.xml's left leg
    wrong = ((1, *found.signs[0][1:]), found.signs[1])
    with pytest.raises(
        RobotFileError, match="left leg's hip_yaw \\('left_hip_yaw'\\) the sign \\+1, but its axis"
    ):
        normalized_spec(source_of(BIPED, LegMap(joints=joints, signs=wrong)))


def test_sensors_and_equalities_that_name_a_leg_joint_follow_its_new_name(tmp_path):
    """The import renames the leg joints; what referred to them by name still does."""
    text = BIPED.read_text().replace(
        "</actuator>",
        '</actuator>\n  <sensor><jointpos name="knee_angle" joint="left_knee"/></sensor>\n'
        '  <equality><joint joint1="left_hip_yaw" joint2="right_hip_yaw" active="false"/>'
        "</equality>",
    )
    # the made-up biped's joints already carry stepcast's names: rename them in the file
    text = text.replace('"left_', '"L').replace('"right_', '"R')
    path = tmp_path / "biped.xml"
    path.write_text(text)
    legs = ((f"L{j}" for j in JOINT_NAMES), (f"R{j}" for j in JOINT_NAMES))
    from stepcast.robot.leg_map import LegMap
    from stepcast.sim.imported import compile_spec, source_of

    source = source_of(path, LegMap(joints=tuple(tuple(leg) for leg in legs)))
    model = compile_spec(normalized_spec(source)[0], str(path))
    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "knee_angle")
    knee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "left_knee")
    assert model.sensor_objid[sensor] == knee
    assert model.eq_obj1id[0] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "left_hip_yaw")


_LEFT = [f'"{joint_name("left", j)}"' for j in JOINT_NAMES]
_RIGHT = [f'"{joint_name("right", j)}"' for j in JOINT_NAMES]


@pytest.mark.parametrize(
    "mjcf, message",
    [
        ("file = 5", r"\[mjcf\] needs file"),
        (
            'file = "{biped}"\nservo_speed = "fast"',
            r"servo_speed = 'fast'; valid: a positive number",
        ),
        ('file = "{biped}"\nservo_gain = -3', r"servo_gain = -3; valid: a positive number"),
        (
            'file = "{biped}"\n[mjcf.legs.left]\njoints = 5\n[mjcf.legs.right]\njoints = [{right}]',
            r"\[mjcf.legs.left\] joints = 5; valid: a list of names",
        ),
        (
            'file = "{biped}"\n[mjcf.legs.left]\njoints = [{left}]\nsign = [1]\n'
            "[mjcf.legs.right]\njoints = [{right}]",
            r"\[mjcf.legs.left\]: unknown key\(s\) sign; valid: joints, signs, sole_geoms",
        ),
        (
            'file = "{biped}"\n[mjcf.legs]\ntrunk = 3\n[mjcf.legs.left]\njoints = [{left}]\n'
            "[mjcf.legs.right]\njoints = [{right}]",
            r"trunk = 3; valid: a body's name",
        ),
        (
            'file = "{biped}"\n[mjcf.legs.left]\njoints = [{left5}]\n[mjcf.legs.right]\n'
            "joints = [{right}]",
            r"the left leg needs 6 joint names, from the hip down.*; got \[.*\] \(5\)",
        ),
        (
            'file = "{biped}"\n[mjcf.servos.elbow]\nkp = 3',
            r"\[mjcf.servos.elbow\]: unknown joint group; valid: hip, knee, ankle, held",
        ),
        ('file = "{biped}"\n[mjcf.servos.knee]\nkp = -3', r"\[mjcf.servos.knee\] kp = -3"),
        (
            'file = "{biped}"\n[mjcf.servos.hip]\nkp = 3\nscale = 2',
            r"\[mjcf.servos.hip\]: give scale, or kp and kv, not both",
        ),
    ],
)
def test_bad_values_in_a_robot_files_mjcf_table_are_one_line(tmp_path, capsys, mjcf, message):
    text = mjcf.format(
        biped=BIPED, left=", ".join(_LEFT), left5=", ".join(_LEFT[:5]), right=", ".join(_RIGHT)
    )
    robot = _write(tmp_path, "robot.toml", f"[mjcf]\n{text}\n")
    out = tmp_path / "out"
    code = main(["walk", "--robot", str(robot), "--minutes", "0.1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len([line for line in err if "error:" in line]) == 1, err
    assert __import__("re").search(message, err[-1]), err


def test_names_stepcast_adds_never_collide_with_the_models(tmp_path):
    """Issue 28: the model's own ``imu`` site (its gyro on it), a ``floor`` body, a ``track``
    camera and a ``grid`` material stay, renamed where stepcast adds its own; the robot walks."""
    from stepcast.sim.session import walk_session

    text = BIPED.read_text()
    text = text.replace(
        '<inertial pos="0 0 0.08" mass="1.5" diaginertia="0.006 0.005 0.003"/>',
        '<inertial pos="0 0 0.08" mass="1.5" diaginertia="0.006 0.005 0.003"/>'
        '<site name="imu" pos="0 0 0.1"/><camera name="track" pos="1 0 0"/>'
        '<geom type="sphere" size="0.01" pos="0 0 0.15" material="grid" contype="0" '
        'conaffinity="0" mass="0"/>',
    )
    text = text.replace(
        "<worldbody>",
        '<worldbody><body name="floor" pos="3 3 0"><geom type="box" size=".05 .05 .05"/></body>',
    )
    text = text.replace(
        "<asset>", '<asset><texture name="grid" type="2d" builtin="flat" width="8" height="8"/>'
        '<material name="grid" texture="grid" rgba="1 0 0 1"/>',
    )  # fmt: skip
    text = text.replace(
        "</actuator>", '</actuator><sensor><gyro name="my_gyro" site="imu"/></sensor>'
    )
    path = _write(tmp_path, "named.xml", text)
    model = load_model(load_robot(str(path)))
    names = {
        kind: {mujoco.mj_id2name(model, obj, i) for i in range(count)}
        for kind, obj, count in (
            ("site", mujoco.mjtObj.mjOBJ_SITE, model.nsite),
            ("camera", mujoco.mjtObj.mjOBJ_CAMERA, model.ncam),
            ("body", mujoco.mjtObj.mjOBJ_BODY, model.nbody),
            ("material", mujoco.mjtObj.mjOBJ_MATERIAL, model.nmat),
        )
    }
    assert {"imu", "imu_model"} <= names["site"] and {"track", "track_model"} <= names["camera"]
    assert "floor" in names["body"] and {"grid", "grid_model"} <= names["material"]
    gyro = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "my_gyro")
    assert model.sensor_objid[gyro] == mujoco.mj_name2id(
        model, mujoco.mjtObj.mjOBJ_SITE, "imu_model"
    )
    summary = walk_session(load_robot(str(path)), 0.05, 1, tmp_path / "walk")
    assert summary.simulated_seconds == pytest.approx(3.0)


def test_the_tracking_camera_frames_a_robot_of_any_size(tmp_path):
    """Issue 28: the render's camera is framed from the robot's size: the soles and the head of
    the biped, and of a copy three times as tall, lie well inside the picture (the camera had one
    place for every robot, and cut off the feet of a 1.2 m T1)."""
    import re

    def scaled(match: re.Match) -> str:
        numbers = " ".join(f"{3 * float(v):.9g}" for v in match.group(2).split())
        return f'{match.group(1)}="{numbers}"'

    tall = re.sub(r'\b(pos|fromto|size)="([^"]*)"', scaled, BIPED.read_text())
    for path in (BIPED, _write(tmp_path, "tall.xml", tall)):
        model = load_model(load_robot(str(path)))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)  # the camera tracks the subtree's centre of mass
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track")
        half = np.tan(np.radians(model.cam_fovy[cam]) / 2)  # vertical; the picture is 4:3
        points = [data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)]
                  for n in ("left_sole", "right_sole", "HEAD1")]  # fmt: skip
        for point in points:
            x, y, z = data.cam_xmat[cam].reshape(3, 3).T @ (point - data.cam_xpos[cam])
            assert z < 0 and abs(y / z) < 0.8 * half and abs(x / z) < 0.8 * half * 4 / 3, path


def _armed_biped(tmp_path: Path) -> Path:
    """The biped with an arm on a position servo, and two keyframes: ``home`` (arm 0.5 rad)
    and ``wave`` (arm -0.3 rad)."""
    text = (
        BIPED.read_text()
        .replace(
            '<body name="head_link" pos="0 0 0.2">',
            '<body name="arm" pos="0 0.08 0.15"><joint name="shoulder" axis="0 1 0"/>'
            '<geom type="capsule" fromto="0 0 0 0 0 -0.12" size="0.01" mass="0.05"/></body>'
            '<body name="head_link" pos="0 0 0.2">',
        )
        .replace("</actuator>", '<position name="shoulder" joint="shoulder" kp="5"/></actuator>')
    )
    model = mujoco.MjModel.from_xml_string(text.replace("no_such_shell.stl", "x.stl").replace(
        '<mesh name="shell" file="x.stl"/>', "").replace('<geom type="mesh" mesh="shell" '
        'contype="0" conaffinity="0"/>', ""))  # fmt: skip
    at = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "shoulder")]
    keys = []
    for name, angle in (("home", 0.5), ("wave", -0.3)):
        qpos = model.qpos0.copy()
        qpos[at] = angle
        keys.append(f'<key name="{name}" qpos="{" ".join(f"{v:.9g}" for v in qpos)}"/>')
    text = text.replace("</mujoco>", f"<keyframe>{''.join(keys)}</keyframe></mujoco>")
    return _write(tmp_path, "armed.xml", text)


def test_joints_beside_the_legs_are_held_at_the_models_keyframe(tmp_path, capsys):
    """Issue 28: the arms (the head, a waist) stand and stay at the model's ``home`` keyframe,
    or at the one the robot file names, not straight out at 0; a keyframe the model lacks is
    one line, exit 2."""
    from stepcast.sim.simulator import standing_pose

    model_file = _armed_biped(tmp_path)
    for keyframe, angle in ((None, 0.5), ("wave", -0.3)):
        line = "" if keyframe is None else f'keyframe = "{keyframe}"\n'
        robot = load_robot(
            str(_write(tmp_path, "r.toml", f'[mjcf]\nfile = "{model_file}"\n{line}'))
        )
        model = load_model(robot)
        data = mujoco.MjData(model)
        shoulder = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "shoulder")
        servo = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "shoulder")
        data.qpos[:] = standing_pose(robot, model, ModelIndex.of(model))
        assert data.qpos[model.jnt_qposadr[shoulder]] == pytest.approx(angle)
        mujoco.mj_forward(model, data)  # the walker never sets this servo: its set-point is 0
        assert data.actuator_force[servo] == pytest.approx(0.0, abs=1e-12)
        data.qpos[model.jnt_qposadr[shoulder]] = 0.0
        mujoco.mj_forward(model, data)  # at 0 it pulls back to the posture, kp 5 N m/rad
        assert data.actuator_force[servo] == pytest.approx(5.0 * angle)
    bad = _write(tmp_path, "bad.toml", f'[mjcf]\nfile = "{model_file}"\nkeyframe = "dance"\n')
    code = main(["walk", "--robot", str(bad), "--minutes", "0.01", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert (
        "no keyframe 'dance'" in err and "'home', 'wave'" in err and not (tmp_path / "b").exists()
    )


def test_a_robot_file_sets_servos_per_joint_group(tmp_path):
    """Issue 28: ``[mjcf.servos.GROUP]`` sets kp and kv, or scales the model's, and the force
    limit; groups left out keep the model's servos as published; a held joint's servo still
    holds its posture at its new gain."""
    armed = _armed_biped(tmp_path)
    robot_file = _write(
        tmp_path,
        "servos.toml",
        f'[mjcf]\nfile = "{armed}"\n'
        "[mjcf.servos.knee]\nkp = 50\nkv = 1.5\nforce = 4\n"
        "[mjcf.servos.held]\nscale = 2\n",
    )
    published = load_model(load_robot(str(armed)))
    model = load_model(load_robot(str(robot_file)))

    def servo(m, name):
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        j = m.actuator_trnid[a, 0]
        return (
            m.actuator_gainprm[a, 0],
            m.actuator_biasprm[a, :3],
            m.actuator_forcerange[a],
            m.jnt_actfrcrange[j],
        )

    kp, bias, force, joint_force = servo(model, "left_knee")
    assert kp == 50 and bias[1] == -50 and bias[2] == -1.5
    assert list(force) == [-4, 4] and list(joint_force) == [-4, 4]
    kp0, bias0, *_ = servo(published, "shoulder")
    kp, bias, *_ = servo(model, "shoulder")
    assert kp == 2 * kp0 and bias[2] == 2 * bias0[2]
    assert bias[0] / kp == pytest.approx(0.5, abs=1e-12)  # still holds home's 0.5 rad
    for name in ("left_hip_pitch", "right_ankle_roll"):  # not named: as published
        np.testing.assert_array_equal(servo(model, name)[1], servo(published, name)[1])


@needs_t1
def test_the_shipped_t1_is_its_published_model_with_the_tuned_gait_and_servo_scale():
    """``--robot t1``: robot/t1.toml (what ``stepcast tune`` wrote) on the published t1.xml."""
    import tomllib

    from stepcast.sim.robots import T1_FILE

    shipped = tomllib.loads(T1_FILE.read_text())
    t1 = load_robot("t1")
    assert t1.name == "t1" and Path(t1.source.path) == T1.resolve()
    for name, value in shipped["gait"].items():
        assert getattr(t1.gait, name) == value
    scales = {s.group: s.scale for s in t1.source.servos}
    assert scales == {g: shipped["mjcf"]["servos"][g]["scale"] for g in ("hip", "knee", "ankle")}
