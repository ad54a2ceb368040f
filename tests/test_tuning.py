"""``stepcast tune``: a gait for a robot from its model file alone (issue 28, item 4)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from stepcast.atomic import written_by_stepcast
from stepcast.cli import main
from stepcast.sim import tuning
from stepcast.sim.robots import OP3_FILE, find_op3, load_robot, op3_available

BIPED = Path(__file__).parent / "data" / "biped.xml"


@pytest.fixture
def quick(monkeypatch):
    """A tune small enough for a test: short measurements, two candidates a round."""
    monkeypatch.setattr(tuning, "MEASURED_SECONDS", 1.0)
    monkeypatch.setattr(tuning, "RANDOM_SECONDS", 3.0)
    monkeypatch.setattr(tuning, "DIRECTIONS", tuning.DIRECTIONS[:2])
    monkeypatch.setattr(tuning, "STAND_TRIES", tuning.STAND_TRIES[:2])
    return ["--population", "2", "--seeds", "101", "--workers", "1"]


def test_a_tune_writes_a_robot_file_every_command_takes_and_resumes_where_it_stopped(
    tmp_path, quick, capsys
):
    """Two rounds at once, and one round then the second in a new run from the journal: the
    same candidates, the same robot file; the file loads, with the best candidate's gait."""
    whole, halves = tmp_path / "whole.toml", tmp_path / "halves.toml"
    assert main(["tune", "--robot", str(BIPED), "--rounds", "2", *quick, "--out", str(whole)]) == 0
    err = capsys.readouterr().err
    assert "round 1/2" in err and "round 2/2" in err
    assert main(["tune", "--robot", str(BIPED), "--rounds", "1", *quick, "--out", str(halves)]) == 0
    args = ["tune", "--robot", str(BIPED), "--rounds", "2", *quick, "--out", str(halves), "--force"]
    assert main(args) == 0
    assert "round 1/2" not in capsys.readouterr().err  # the first round was in the journal
    assert whole.read_text() == halves.read_text()
    assert written_by_stepcast(whole)
    text = tomllib.loads(whole.read_text())
    robot = load_robot(str(whole))
    for name, value in text["gait"].items():
        assert getattr(robot.gait, name) == pytest.approx(value, abs=1e-6)
    assert "5 candidates" in whole.read_text()  # the start, then 2 rounds of 2
    other = ["tune", "--robot", str(BIPED), "--rounds", "2", *quick, "--seed", "2"]
    assert main([*other, "--out", str(whole), "--force"]) == 2  # its journal is another tune's
    assert "is the journal of another tune" in capsys.readouterr().err


def test_stepcasts_own_robots_are_not_tuned(tmp_path, capsys):
    out = tmp_path / "ariane.toml"
    assert main(["tune", "--robot", "ariane", "--workers", "1", "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "is for a robot from its model file" in err[0]
    assert not out.exists()


def test_a_robot_that_cannot_stand_is_refused_in_one_line(tmp_path, quick, capsys):
    weak = tmp_path / "weak.toml"
    weak.write_text(f'[mjcf]\nfile = "{BIPED}"\n[mjcf.servos.knee]\nkp = 0.05\n')
    out = tmp_path / "tuned.toml"
    code = main(["tune", "--robot", str(weak), "--rounds", "1", *quick, "--out", str(out)])
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert code == 2 and len(err) == 1
    assert "the robot falls in 2 of 2 standing tries" in err[0]
    assert not out.exists()


@pytest.mark.skipif(not op3_available(), reason="the OP3's op3.xml is not found")
def test_a_study_tunes_a_robot_without_a_gait_then_runs_the_pipeline_on_it(tmp_path, quick):
    """``stepcast study``: the OP3's model with its leg map but no gait is tuned first; the
    tuned robot file and the whole pipeline's report land in one folder."""
    from stepcast.engine import Engine
    from stepcast.report.reproduce import needs_gait, study

    bare = tmp_path / "op3-bare.toml"
    legs = OP3_FILE.read_text().split("[gait]")[0].replace('"op3.xml"', f'"{find_op3()}"')
    bare.write_text(legs.replace('name = "op3"', 'name = "op3-bare"'))
    assert needs_gait(str(bare)) and not needs_gait("op3") and needs_gait(str(find_op3()))
    out = tmp_path / "study"
    results = study(str(bare), out, minutes=0.6, targets=1, rounds=1, engine=Engine(), population=2)
    robot = load_robot(str(out / "robot.toml"))
    assert robot.name == "op3-bare" and robot.gait == results.gaits["op3-bare"]
    report = (out / "report.md").read_text()
    assert report.startswith("# stepcast: footstep prediction on op3-bare")
    assert "## Prediction error" in report and (out / "report.html").is_file()
