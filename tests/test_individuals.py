import dataclasses
import math

import numpy as np
import pytest

from stepcast.errors import InvalidConfigError, RobotFileError, UnknownRobotError
from stepcast.robot.individuals import Imperfections, ariane, conny, load_individual
from stepcast.sim.mjcf import build_mjcf, load_model


def test_named_individuals_are_fixed_and_differ():
    assert ariane() == ariane() and conny() == conny()
    assert ariane().imperfections != conny().imperfections
    # conny is the worse-built robot
    assert np.mean(conny().imperfections.backlash) > np.mean(ariane().imperfections.backlash)
    assert np.mean(conny().imperfections.servo_gain_scale) < np.mean(
        ariane().imperfections.servo_gain_scale
    )


def test_random_individuals_are_seeded():
    assert load_individual("random:7") == load_individual("random:7")
    assert load_individual("random:7").imperfections != load_individual("random:8").imperfections


def test_imperfections_change_the_model_not_the_cad():
    a = ariane()
    assert a.dimensions == conny().dimensions  # both believe the same CAD skeleton
    xml = build_mjcf(a)
    assert "_gear" in xml and "springlength" in xml
    model = load_model(a)
    assert model.ntendon == 12  # one dead-band spring per joint


def test_backlash_dead_band_and_elasticity_are_physical():
    imp = Imperfections(backlash=0.02, elasticity=300.0)
    assert imp.backlash == (0.02,) * 12 and imp.elasticity == (300.0,) * 12


@pytest.mark.parametrize(
    "field, value",
    [("backlash", -0.01), ("elasticity", 1.0), ("mass_scale", 5.0), ("joint_offset", 0.5)],
)
def test_imperfection_out_of_range_raises(field, value):
    with pytest.raises(InvalidConfigError, match=field):
        Imperfections(**{field: value})


def test_unknown_robot_lists_the_valid_ones():
    with pytest.raises(UnknownRobotError, match="valid: ariane, conny, random:SEED"):
        load_individual("bob")
    with pytest.raises(UnknownRobotError, match="SEED"):
        load_individual("random:x")


def test_robot_file_round_trip(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'name = "mine"\n[dimensions]\nthigh_length = 0.14\nshank_length = 0.14\n'
        "[imperfections]\nbacklash = 0.01\nelasticity = 400.0\n"
        "joint_offset = [0.01, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n[gait]\nstep_frequency = 3.0\n"
    )
    robot = load_individual(str(path))
    assert robot.name == "mine"
    assert robot.dimensions.thigh_length == 0.14
    assert robot.imperfections.joint_offset[0] == 0.01
    assert robot.gait.step_frequency == 3.0
    assert math.isinf(dataclasses.replace(robot.imperfections, elasticity=math.inf).elasticity[3])


@pytest.mark.parametrize(
    "text, match",
    [
        ("name = [", "not valid TOML"),
        ("[dimensions]\nthigh = 0.1\n", "unknown field"),
        ("[gait]\nstep_frequency = -1\n", "step_frequency"),
        ("colour = 'red'\n", "unknown key"),
        ("[dimensions]\nthigh_length = 'long'\n", "thigh_length"),
    ],
)
def test_malformed_robot_file_raises(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RobotFileError, match=match):
        load_individual(str(path))


def test_missing_robot_file_raises(tmp_path):
    with pytest.raises(RobotFileError, match="does not exist"):
        load_individual(str(tmp_path / "nope.toml"))
