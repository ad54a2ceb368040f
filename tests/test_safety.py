"""Nothing lost, nothing silently wrong: one test per problem a new user found (issue 10)."""

from __future__ import annotations

import json
import shutil
import tracemalloc

import numpy as np
import pandas as pd
import pytest

from stepcast.atomic import MARKER, claim_output
from stepcast.cli import main
from stepcast.errors import OutputError, PhysicsError
from stepcast.sim.session import C3D, GAIT_LOG, METADATA


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code: int, err: str) -> bool:
    lines = err.strip().splitlines()
    return code == 2 and len(lines) == 1 and lines[0].startswith("stepcast: error:")


@pytest.fixture(scope="module")
def fitted(ariane_session, tmp_path_factory):
    """The session's steps table and model file, made by the CLI."""
    folder = tmp_path_factory.mktemp("fitted")
    assert main(["steps", str(ariane_session), "--out", str(folder / "steps.parquet")]) == 0
    assert main(["fit", str(folder / "steps.parquet"), "--out", str(folder / "model.json")]) == 0
    return folder / "steps.parquet", folder / "model.json"


# 1. Data loss ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["walk", "--minutes", "0.05"],
        ["plan", "--target", "0.3,0,0", "--foot", "left"],
        ["reproduce", "--quick"],
    ],
)
def test_out_holding_other_files_is_refused_and_kept(tmp_path, capsys, argv):
    (tmp_path / "d" / "src").mkdir(parents=True)
    (tmp_path / "d" / "src" / "important.py").write_text("x")
    code, _, err = run(capsys, *argv, "--out", tmp_path / "d")
    assert one_line_error(code, err) and "did not write" in err
    assert (tmp_path / "d" / "src" / "important.py").read_text() == "x"
    code, _, err = run(capsys, *argv, "--out", tmp_path / "d", "--force")  # not even with force
    assert one_line_error(code, err)
    assert (tmp_path / "d" / "src" / "important.py").read_text() == "x"


def test_own_output_is_replaced_only_with_force_and_only_if_all_its_files_are_its_own(
    tmp_path, capsys
):
    out = tmp_path / "s"
    assert run(capsys, "walk", "--minutes", "0.05", "--out", out)[0] == 0
    assert (out / MARKER).is_file()
    code, _, err = run(capsys, "walk", "--minutes", "0.05", "--out", out)
    assert one_line_error(code, err) and "--force" in err
    assert run(capsys, "walk", "--minutes", "0.05", "--seed", "2", "--out", out, "--force")[0] == 0
    assert json.loads((out / METADATA).read_text())["seed"] == 2
    (out / "notes.txt").write_text("mine")  # the user adds a file: the folder is no longer ours
    code, _, err = run(capsys, "walk", "--minutes", "0.05", "--out", out, "--force")
    assert one_line_error(code, err) and "notes.txt" in err
    assert (out / "notes.txt").read_text() == "mine"


def test_file_outputs_never_overwrite_a_file_stepcast_did_not_write(fitted, tmp_path, capsys):
    steps, _ = fitted
    mine = tmp_path / "model.json"
    mine.write_text('{"mine": true}')
    code, _, err = run(capsys, "fit", steps, "--out", mine, "--force")
    assert one_line_error(code, err) and mine.read_text() == '{"mine": true}'
    code, _, err = run(capsys, "fit", steps, "--out", steps, "--force")  # an input, never
    assert one_line_error(code, err) and "input" in err
    assert pd.read_parquet(steps).shape[0] > 0


# 2. Corrupt data ------------------------------------------------------------------------------


def _flip_data_bits(path, n, rng):
    data = bytearray(path.read_bytes())
    start = (int.from_bytes(data[16:18], "little") - 1) * 512  # the data section
    for byte in rng.integers(start, len(data), n):
        data[byte] ^= 1 << int(rng.integers(0, 8))
    path.write_bytes(bytes(data))


def test_bit_flips_in_the_c3d_data_never_give_implausible_footsteps(
    ariane_session, tmp_path, capsys
):
    rng = np.random.default_rng(1)
    broken = tmp_path / "broken"
    shutil.copytree(ariane_session, broken)
    (broken / MARKER).unlink()
    _flip_data_bits(broken / C3D, 100, rng)
    code, out, err = run(capsys, "steps", broken, "--out", tmp_path / "s.parquet")
    if code == 0:
        steps = pd.read_parquet(tmp_path / "s.parquet")
        q = steps[["q_sagittal", "q_lateral"]].to_numpy()
        assert np.isfinite(q).all() and np.hypot(*q.T).max() < 0.6  # KidSize legs: 2 x 0.29 m
        assert "implausible marker samples" in out
    else:
        assert one_line_error(code, err)


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d["axes"]["sagittal"].update(intercept=float("nan")),
        lambda d: d["axes"]["lateral"].update(coef=None),
        lambda d: d["axes"]["yaw"].update(coef=1e16),
        lambda d: d.update(feature="elbow"),
        lambda d: d["axes"].pop("yaw"),
        lambda d: d["configuration"].update(c=[1, 2, 3]),
    ],
)
def test_a_broken_model_file_is_refused_by_predict_and_plan(fitted, tmp_path, capsys, mutate):
    doc = json.loads(fitted[1].read_text())
    mutate(doc)
    model = tmp_path / "m.json"
    model.write_text(json.dumps(doc))  # NaN as JSON's NaN literal, as Python writes it
    code, _, err = run(capsys, "predict", "--model", model, "--command", "0.3,0,0", "--leg", "left")
    assert one_line_error(code, err), err
    argv = ["plan", "--model", model, "--target", "1,0,0", "--foot", "left"]
    code, _, err = run(capsys, *argv, "--out", tmp_path / "p")
    assert one_line_error(code, err) and not (tmp_path / "p").exists()


def test_fit_refuses_footsteps_no_leg_can_make(fitted, tmp_path, capsys):
    steps = pd.read_parquet(fitted[0])
    steps.loc[3, "q_sagittal"] = 2.65e18
    steps.to_parquet(tmp_path / "bad.parquet")
    code, _, err = run(capsys, "fit", tmp_path / "bad.parquet", "--out", tmp_path / "m.json")
    assert one_line_error(code, err) and "reach" in err and not (tmp_path / "m.json").exists()


# 4. Validation --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "toml, field",
    [
        ("[imperfections]\nbacklash = [0.01, 0.01, 0.01]", "backlash"),
        ("[imperfections]\njoint_offset = [0.0, 0.01]", "joint_offset"),
        ('[imperfections]\nelasticity = "stiff"', "elasticity"),
        ("[dimensions]\nservo_gain = 1e9", "servo_gain"),
        ("[dimensions]\ntrunk_size = [0.1, 0.1]", "trunk_size"),
        ("[gait]\nstep_frequency = true", "step_frequency"),
    ],
)
def test_robot_file_fields_are_checked_before_mujoco(tmp_path, capsys, monkeypatch, toml, field):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r.toml").write_text(toml + "\n")
    code, _, err = run(capsys, "walk", "--robot", "r.toml", "--minutes", "0.05", "--out", "o")
    assert one_line_error(code, err) and field in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.toml"]  # no MUJOCO_LOG.TXT either


@pytest.mark.parametrize("out", ["", "/proc/stepcast-test/x", " "])
def test_an_unwritable_out_fails_before_any_work(capsys, out):
    code, _, err = run(capsys, "walk", "--minutes", "600", "--out", out)  # 600 min: not run
    assert one_line_error(code, err) and "--out" in err


def test_mujoco_instability_is_an_error_and_writes_no_log(tmp_path, monkeypatch):
    from stepcast.robot.individuals import ariane
    from stepcast.sim.simulator import Body, SimulationConfig

    monkeypatch.chdir(tmp_path)
    body = Body(ariane(), SimulationConfig())
    body.data.qvel[:] = 1e30
    body.tick(body.setpoint)
    with pytest.raises(PhysicsError, match="unstable"):
        body.check_stable()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("damage", ["truncate gait log", "break metadata", "drop metadata key"])
def test_a_damaged_session_is_one_line(ariane_session, tmp_path, capsys, damage):
    broken = tmp_path / "broken"
    shutil.copytree(ariane_session, broken)
    if damage == "truncate gait log":
        data = (broken / GAIT_LOG).read_bytes()
        (broken / GAIT_LOG).write_bytes(data[: len(data) // 2])
    elif damage == "break metadata":
        (broken / METADATA).write_text('{"format": "stepcast-session/1", "robot": ')
    else:
        meta = json.loads((broken / METADATA).read_text())
        del meta["robot"]["gait"]
        (broken / METADATA).write_text(json.dumps(meta))
    code, _, err = run(capsys, "steps", broken, "--out", tmp_path / "s.parquet")
    assert one_line_error(code, err) and not (tmp_path / "s.parquet").exists()


# 5. Negative numbers --------------------------------------------------------------------------


def test_negative_values_work_without_an_equals_sign(fitted, tmp_path, capsys):
    code, out, _ = run(
        capsys, "predict", "--model", fitted[1], "--command", "-1,0,-0.5", "--leg", "left"
    )
    assert code == 0 and "x = -" in out
    code, out, err = run(
        capsys, "plan", "--target", "-0.3,0.05,0", "--foot", "right", "--out", tmp_path / "p"
    )
    assert code == 0, err
    assert json.loads((tmp_path / "p" / "plan.json").read_text())["target"]["x"] == -0.3


# 6. Memory that grows with the job ------------------------------------------------------------


def _peak(work) -> int:
    tracemalloc.start()
    try:
        work()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_session_memory_does_not_grow_with_its_length(tmp_path, monkeypatch):
    """Walking a session, and reading its steps back (issue 27: 3.17 GB at 60 minutes)."""
    from stepcast.mocap import steps
    from stepcast.robot.individuals import ariane
    from stepcast.sim.session import session_steps, walk_session

    short = _peak(lambda: walk_session(ariane(), 1.0, 1, tmp_path / "a"))
    long = _peak(lambda: walk_session(ariane(), 3.0, 1, tmp_path / "b"))
    # main held the whole session: 3 minutes took about 3 times the memory of one
    assert long < 1.2 * short
    monkeypatch.setattr(steps, "CHUNK_FRAMES", 2_000)  # 20 s: 3 and 9 pieces
    short = _peak(lambda: session_steps(tmp_path / "a"))
    long = _peak(lambda: session_steps(tmp_path / "b"))
    # 3813a3e held the whole recording, several times over: 2.9 times the memory of one minute
    assert long < 1.2 * short


def test_animation_memory_does_not_grow_with_its_length(ariane_session, tmp_path):
    from stepcast.sim.render import render_session

    def render(seconds, name):
        return lambda: render_session(ariane_session, tmp_path / name, seconds, size=(160, 120))

    short, long = _peak(render(1.0, "a.gif")), _peak(render(4.0, "b.gif"))
    # main kept every frame: 37 more frames (12.5 a second) of 160 x 120 x 3 bytes are 2.1 MB
    assert long - short < 1_000_000


# 7. Smaller ones ------------------------------------------------------------------------------


def test_render_refuses_a_suffix_that_is_not_what_it_writes(ariane_session, tmp_path, capsys):
    code, _, err = run(capsys, "render", "--session", ariane_session, "--out", tmp_path / "b.png")
    assert one_line_error(code, err) and ".gif" in err and not (tmp_path / "b.png").exists()
    code, _, err = run(capsys, "render", "--out", tmp_path / "b.gif")
    assert one_line_error(code, err) and ".png" in err


def test_the_same_session_twice_is_refused(ariane_session, tmp_path, capsys):
    argv = ["steps", ariane_session, ariane_session / ".." / ariane_session.name]
    code, _, err = run(capsys, *argv, "--out", tmp_path / "s.parquet")
    assert one_line_error(code, err) and "twice" in err


def test_fit_refuses_a_robot_the_table_does_not_hold(fitted, tmp_path, capsys):
    code, _, err = run(capsys, "fit", fitted[0], "--robot", "conny", "--out", tmp_path / "m.json")
    assert one_line_error(code, err) and "ariane" in err


def test_plan_refuses_a_target_out_of_reach_before_walking(tmp_path, capsys):
    argv = ["plan", "--target", "100,0,0", "--foot", "left", "--out", tmp_path / "p"]
    code, _, err = run(capsys, *argv)
    assert one_line_error(code, err) and "out of reach" in err and not (tmp_path / "p").exists()


def test_no_steps_detected_is_an_error(ariane_session, tmp_path, capsys):
    argv = ["steps", ariane_session, "--lookback", "1e9", "--out", tmp_path / "s.parquet"]
    code, _, err = run(capsys, *argv)
    assert one_line_error(code, err) and not (tmp_path / "s.parquet").exists()


def test_progress_on_stderr_in_plain_lines_summary_on_stdout(tmp_path, capsys):
    code, out, err = run(capsys, "walk", "--minutes", "0.05", "--out", tmp_path / "s")
    assert code == 0
    assert out.count("\n") == 1 and "steps" in out  # the summary, one line, unwrapped
    assert "walking ariane: started" in err and "done" in err  # stderr is no terminal here


def test_claim_output_checks_before_work(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        claim_output(tmp_path / "file", "directory")
    with pytest.raises(OutputError, match="not a directory"):
        claim_output(tmp_path / "file" / "sub", "directory")
    assert claim_output(tmp_path / "new" / "deeper", "directory") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # the check creates nothing
