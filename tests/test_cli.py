import json

import pandas as pd
import pytest

from stepcast.atomic import MARKER
from stepcast.cli import main
from stepcast.sim.session import C3D, GAIT_LOG, METADATA, TRUNK, TRUTH


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk") / "ariane-3"
    assert (
        main(["walk", "--robot", "ariane", "--minutes", "0.25", "--seed", "3", "--out", str(out)])
        == 0
    )
    return out


def test_walk_writes_a_complete_session(session_dir):
    assert sorted(p.name for p in session_dir.iterdir()) == sorted(
        [GAIT_LOG, TRUTH, TRUNK, METADATA, C3D, MARKER]
    )
    log = pd.read_parquet(session_dir / GAIT_LOG)
    assert len(log) == 1500
    assert {"time", "sagittal", "lateral", "turn", "phase", "support", "valid"} <= set(log.columns)
    assert log[["sagittal", "lateral", "turn"]].abs().max().max() <= 1.0
    truth = pd.read_parquet(session_dir / TRUTH)
    assert set(truth["leg"]) == {"left", "right"}
    meta = json.loads((session_dir / METADATA).read_text())
    assert meta["robot"]["name"] == "ariane" and meta["seed"] == 3
    assert meta["summary"]["steps"] == len(truth)
    assert "mujoco" in meta["versions"]


def test_same_seed_gives_identical_files(session_dir, tmp_path):
    again = tmp_path / "again"
    assert (
        main(["walk", "--robot", "ariane", "--minutes", "0.25", "--seed", "3", "--out", str(again)])
        == 0
    )
    for name in (GAIT_LOG, TRUTH, TRUNK, METADATA, C3D):
        assert (again / name).read_bytes() == (session_dir / name).read_bytes(), name


def test_walk_with_feedback_logs_its_terms_and_the_same_commands(session_dir, tmp_path):
    """--feedback walks the same commands and capture noise as the open loop, with the gait's
    feedback gains in the metadata and every feedback term in the gait log; steps read them."""
    from stepcast.gait.control import GaitConfig
    from stepcast.gait.feedback import TERMS
    from stepcast.mocap.steps import FEEDBACK_STEP_COLUMNS

    out = tmp_path / "fb"
    argv = ["walk", "--robot", "ariane", "--minutes", "0.25", "--seed", "3", "--out", str(out)]
    assert main([*argv, "--feedback"]) == 0
    log, open_log = pd.read_parquet(out / GAIT_LOG), pd.read_parquet(session_dir / GAIT_LOG)
    assert set(TERMS) <= set(log.columns) and not set(TERMS) & set(open_log.columns)
    cols = ["target_sagittal", "target_lateral", "target_turn"]
    pd.testing.assert_frame_equal(log[cols], open_log[cols])
    assert not log["cmd_left_ankle_pitch"].equals(open_log["cmd_left_ankle_pitch"])
    gait = json.loads((out / METADATA).read_text())["robot"]["gait"]
    assert GaitConfig.from_dict(gait) == GaitConfig().with_feedback()
    steps = tmp_path / "steps.parquet"
    assert main(["steps", str(out), "--out", str(steps)]) == 0
    table = pd.read_parquet(steps)
    assert set(FEEDBACK_STEP_COLUMNS) <= set(table.columns)
    assert table["fb_foot_pitch"].abs().max() > 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--minutes", "-1"], "--minutes: '-1' must be a positive"),
        (["--minutes", "nan"], "must be a positive finite"),
        (["--robot", "bob"], "unknown robot 'bob'"),
        (["--seed", "x"], "non-negative integer"),
        (["--gait-rate", "300"], "whole multiple"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) if argv[0] in ("--minutes", "--seed") else _no_raise():
        code = main(["walk", *argv, "--out", str(out)])
        assert code == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "text, message",
    [
        ("[dimensions\nthigh_length = 0.1", "not valid TOML"),
        (
            "[gait]\nfeedback_timing = 50.0\n",
            "feedback_timing=50.0 is out of range; valid: -20.0 to 20.0",
        ),
    ],
)
def test_malformed_robot_file_exits_2(tmp_path, capsys, text, message):
    robot = tmp_path / "robot.toml"
    robot.write_text(text)
    out = tmp_path / "never"
    assert main(["walk", "--robot", str(robot), "--minutes", "0.1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("workers", ["0", "-2", "two"])
def test_reproduce_refuses_a_bad_number_of_workers(tmp_path, capsys, workers):
    with pytest.raises(SystemExit) as exit_:
        main(["reproduce", "--quick", "--workers", workers, "--out", str(tmp_path / "r")])
    assert exit_.value.code == 2
    assert "whole number from 1" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
