"""One writer per output, and `--force` that replaces only what stepcast wrote (issue 27): each
test is a row of the issue's table, tried as a new user would."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_safety import run  # the CLI through main, usage errors included

from stepcast.atomic import MARKER, claim_output, holding_claims, write_json, written_by_stepcast
from stepcast.cli import main
from stepcast.errors import OutputError


def one_line_error(code: int, err: str, said: str) -> bool:
    lines = err.strip().splitlines()
    return code == 2 and len(lines) == 1 and said in lines[0]


@pytest.fixture(scope="module")
def steps(ariane_session, tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs")
    assert main(["steps", str(ariane_session), "--out", str(folder / "steps.parquet")]) == 0
    return folder / "steps.parquet"


HOLD = """
import sys, time
from stepcast.atomic import claim_output, holding_claims
with holding_claims():
    claim_output(sys.argv[1], sys.argv[2])
    print("held", flush=True)
    time.sleep(float(sys.argv[3]))
"""


def _holder(path, kind, seconds):
    child = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(path), kind, str(seconds)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout.readline().strip() == "held"  # the lock is taken: a chosen point
    return child


def test_a_second_run_on_one_out_is_refused_or_waits(steps, tmp_path, capsys):
    out = tmp_path / "m.json"
    child = _holder(out, "file", 30)
    try:
        code, _, err = run(capsys, "fit", steps, "--out", out)
        said = f"stepcast: error: another stepcast run (pid {child.pid}) is writing '{out}'"
        assert one_line_error(code, err, said)
        assert not out.exists()
    finally:
        child.kill()
        child.wait()
    # a lock whose process is gone (SIGKILL: no cleanup ran) is taken over
    assert run(capsys, "fit", steps, "--out", out)[0] == 0
    child = _holder(tmp_path / "w.json", "file", 1.5)
    start = time.monotonic()
    code, _, err = run(capsys, "fit", steps, "--out", tmp_path / "w.json", "--wait")
    assert code == 0 and "waiting for the run" in err and time.monotonic() - start > 0.5
    child.wait()
    assert not list(tmp_path.glob(".*stepcast-lock"))  # released and removed


def test_force_never_removes_the_users_folder_or_link_inside(tmp_path, capsys):
    out = tmp_path / "o"
    assert run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", out)[0] == 0
    (out / "keep").mkdir()
    code, _, err = run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", out, "--force")
    assert one_line_error(code, err, "keep/") and (out / "keep").is_dir()
    (out / "keep").rmdir()
    (out / "link").symlink_to(tmp_path)
    code, _, err = run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", out, "--force")
    assert one_line_error(code, err, "link (a link)") and (out / "link").is_symlink()


def test_a_file_that_only_looks_like_stepcasts_is_never_overwritten(steps, tmp_path, capsys):
    fake = tmp_path / "fake.json"
    fake.write_text('{"format":"stepcast-mine","my":"data"}')
    code, _, err = run(capsys, "fit", steps, "--out", fake, "--force")
    assert one_line_error(code, err, "stepcast did not write it")
    assert fake.read_text() == '{"format":"stepcast-mine","my":"data"}'
    write_json(tmp_path / "ours.json", {"format": "x", "a": 1})
    assert written_by_stepcast(tmp_path / "ours.json")
    doc = json.loads((tmp_path / "ours.json").read_text())
    (tmp_path / "edited.json").write_text(json.dumps({**doc, "a": 2}))
    assert not written_by_stepcast(tmp_path / "edited.json")  # the signature is of the content


def test_a_model_file_without_a_suffix_is_stepcasts_to_replace(steps, tmp_path, capsys):
    assert run(capsys, "fit", steps, "--out", tmp_path / "m")[0] == 0
    code, _, err = run(capsys, "fit", steps, "--out", tmp_path / "m")
    assert one_line_error(code, err, "pass --force")
    assert run(capsys, "fit", steps, "--out", tmp_path / "m", "--force")[0] == 0


def test_an_empty_folder_of_the_users_is_used_as_it_is(tmp_path, capsys):
    folder = tmp_path / "d"
    folder.mkdir(mode=0o700)
    before = folder.stat()
    assert run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", folder)[0] == 0
    after = folder.stat()
    assert stat.S_IMODE(after.st_mode) == 0o700 and after.st_ino == before.st_ino
    assert (folder / MARKER).is_file() and written_by_stepcast(folder)


def test_out_dot(tmp_path, capsys, monkeypatch):
    """`--out .` works in an empty folder (used as it is); a folder the user is in is never
    replaced, not even with --force."""
    here = tmp_path / "e"
    here.mkdir()
    monkeypatch.chdir(here)
    assert run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", ".")[0] == 0
    assert (here / MARKER).is_file() and not [p for p in tmp_path.iterdir() if p != here]
    code, _, err = run(capsys, "walk", "--minutes", "0.05", "--no-c3d", "--out", ".", "--force")
    assert one_line_error(code, err, "is the folder you are in") and (here / MARKER).is_file()


def test_stepcasts_own_file_in_its_folder_is_replaced_with_force(tmp_path, capsys):
    session = tmp_path / "sess1"
    assert run(capsys, "walk", "--minutes", "0.05", "--out", session)[0] == 0
    assert run(capsys, "steps", session, "--out", session / "steps.parquet")[0] == 0
    assert run(capsys, "walk", "--minutes", "0.05", "--out", session, "--force")[0] == 0
    assert not (session / "steps.parquet").exists()


def test_a_refusal_leaves_no_folder_it_made(tmp_path, capsys):
    code, _, err = run(capsys, "walk", "--minutes", "1e-9", "--out", tmp_path / "np1/deeper/w")
    assert one_line_error(code, err, "minutes") and not (tmp_path / "np1").exists()


def test_a_dead_runs_temporaries_are_removed_and_a_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    gone = tmp_path / f".o.{dead.stdout.strip()}-abc.tmp"
    gone.mkdir()
    (gone / "half.parquet").write_bytes(b"x")
    live = tmp_path / f".o.{os.getpid()}-def.tmp"
    live.mkdir()
    users = tmp_path / ".o.notes.tmp"  # no pid: not a name stepcast makes
    users.write_text("mine")
    with holding_claims():
        claim_output(tmp_path / "o", "directory")
    assert not gone.exists() and live.is_dir() and users.read_text() == "mine"


def test_claim_output_refuses_in_process_too(tmp_path):
    with holding_claims():
        claim_output(tmp_path / "x", "directory")
        child = subprocess.run(
            [sys.executable, "-c", HOLD, str(tmp_path / "x"), "directory", "0"],
            capture_output=True, text=True,
        )  # fmt: skip
        assert child.returncode != 0 and "another stepcast run" in child.stderr
    with pytest.raises(OutputError, match="not a usable path"):
        claim_output(" x", "directory")


# one line, exit 2, nothing written: the inputs of issue 27's table ------------------------------

BIPED = Path(__file__).parent / "data" / "biped.xml"


@pytest.mark.parametrize("value", ["0 0 nan", "0 0 inf", "0 0 -Infinity"])
def test_a_number_that_is_not_finite_in_an_mjcf(tmp_path, capsys, monkeypatch, value):
    monkeypatch.chdir(tmp_path)
    model = tmp_path / "biped.xml"
    model.write_text(BIPED.read_text().replace('pos="0 0 0.4"', f'pos="{value}"', 1))
    code, _, err = run(capsys, "walk", "--robot", model, "--minutes", "0.05", "--out", "w")
    assert one_line_error(code, err, "<body name='pelvis'> pos=") and "not finite" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["biped.xml"]  # no MUJOCO_LOG.TXT


def test_a_folder_as_robot(tmp_path, capsys):
    (tmp_path / "some_folder").mkdir()
    code, _, err = run(capsys, "walk", "--robot", tmp_path / "some_folder", "--out", tmp_path / "w")
    assert one_line_error(code, err, "is a folder") and not (tmp_path / "w").exists()


def test_signs_on_one_leg_only(tmp_path, capsys):
    legs = "\n".join(
        f"[mjcf.legs.{leg}]\njoints = [{', '.join(repr(f'{leg}_{j}') for j in JOINTS)}]\n"
        + ("signs = [1, 1, 1, 1, 1, 1]\n" if leg == "left" else "")
        for leg in ("left", "right")
    ).replace("'", '"')
    robot = tmp_path / "half.toml"
    robot.write_text(f'[mjcf]\nfile = "{BIPED}"\n\n{legs}')
    code, _, err = run(
        capsys, "walk", "--robot", robot, "--minutes", "0.05", "--out", tmp_path / "w"
    )
    assert one_line_error(code, err, "[mjcf.legs.left] has signs but [mjcf.legs.right] has none")


JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")


def test_a_clock_offset_out_of_range_is_named(ariane_session, tmp_path, capsys):
    code, _, err = run(
        capsys, "steps", ariane_session / "session.c3d", "--gait-log",
        ariane_session / "session.gait.parquet", "--clock-offset", "1e300",
        "--out", tmp_path / "s.parquet",
    )  # fmt: skip
    assert code == 2 and "clock offset of at most 86400 s" in err and len(err.splitlines()) == 1


def test_no_drift_window_is_said_not_reported_as_nan():
    from stepcast.report.odometry import _no_nan, _summary

    empty = {"windows": 0, "position_mean_cm": float("nan"), "yaw_mean_deg": float("nan")}
    result = {"steps": 12, "drift": {"m (footprint)": {"2": empty}, "kinematic": {"2": empty}}}
    said = _summary(result, "m")
    assert "nan" not in said and "no window of 2 s" in said
    assert _no_nan(result)["drift"]["kinematic"]["2"]["position_mean_cm"] is None


@pytest.mark.parametrize(
    "argv, said",
    [
        (["population", "--robots", "random:1-2", "--out", "/proc/stepcast-test/pop"], "--out"),
        (["population", "--robots", "random:1-1000000000", "--out", "{tmp}/p"],
         "a study takes at most 100,000"),
        (["population", "--robots", "random:1-2", "--workers", "1000", "--out", "{tmp}/p"],
         "enough for at most"),
        (["render", "--seconds", "1e9", "--out", "{tmp}/r.png"], "at most 600 s"),
    ],
)  # fmt: skip
def test_limits_and_unwritable_studies_are_refused_up_front(tmp_path, capsys, argv, said):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, _, err = run(capsys, *argv)
    assert one_line_error(code, err, said) and not list(tmp_path.iterdir())


def test_a_study_whose_builds_all_fail_reports_each_and_exits_2(tmp_path, capsys):
    out = tmp_path / "pf"
    code, _, err = run(capsys, "population", "--robots", "random:1-2", "--minutes", "0.2",
                       "--workers", "1", "--out", out)  # fmt: skip
    assert code == 2 and "none of the 2 individuals could be evaluated" in err
    assert err.strip().splitlines()[-1].startswith("stepcast: error:")
    report = (out / "report.md").read_text()
    assert "| random:1 |" in report and "| random:2 |" in report
