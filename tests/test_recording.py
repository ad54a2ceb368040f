"""Reading C3D files, and every kind of bad input a user can bring."""

import os
import signal

import numpy as np
import pandas as pd
import pytest

from stepcast.cli import main
from stepcast.errors import RecordingError
from stepcast.mocap import c3d as recording_module
from stepcast.mocap.c3d import read_c3d, write_c3d
from stepcast.mocap.groups import GroupMap
from stepcast.mocap.steps import extract_steps, pair_with_gait_log


@pytest.fixture
def good_c3d(tmp_path, rng):
    return write_c3d(tmp_path / "good.c3d", rng.uniform(-1, 1, (400, 13, 3)), rate=100.0)


def test_reads_a_real_vicon_file_without_modifying_it(human_c3d):
    before = human_c3d.read_bytes()
    rec = read_c3d(human_c3d)
    assert human_c3d.read_bytes() == before
    assert (
        rec.rate == 100.0 and rec.first_frame == 249 and rec.n_frames == 337 and rec.units == "mm"
    )
    assert "LASI" in rec.labels and "LHipAngles" in rec.computed
    strikes = [e for e in rec.events if e.label == "Foot Strike"]
    assert len(strikes) == 6
    assert rec.frame_of(2.89) == 41  # SOURCE.md: Right Foot Strike at 2.89 s is data index 41
    assert np.nanmax(np.abs(rec.points)) < 10.0  # converted to metres


def test_truncated_file(good_c3d, tmp_path):
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(good_c3d.read_bytes()[:-3000])
    with pytest.raises(RecordingError, match="truncated"):
        read_c3d(cut)


def test_wrong_header(good_c3d, tmp_path):
    data = bytearray(good_c3d.read_bytes())
    data[1] = 0x42
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match="not a C3D file"):
        read_c3d(bad)


def test_random_bytes(tmp_path, rng):
    path = tmp_path / "noise.c3d"
    path.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(RecordingError):
        read_c3d(path)


def test_tiny_and_missing_files(tmp_path):
    (tmp_path / "tiny.c3d").write_bytes(b"\x02\x50")
    with pytest.raises(RecordingError, match="too short"):
        read_c3d(tmp_path / "tiny.c3d")
    with pytest.raises(RecordingError, match="no such file"):
        read_c3d(tmp_path / "nope.c3d")


def test_c3d_with_no_points(tmp_path):
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["data"]["points"] = np.zeros((4, 0, 100))  # 100 frames of nothing
    path = tmp_path / "empty.c3d"
    c3d.write(str(path))
    with pytest.raises(RecordingError, match="no 3D points"):
        read_c3d(path)


def test_unknown_units(tmp_path, rng):
    import ezc3d

    path = write_c3d(tmp_path / "u.c3d", rng.uniform(-1, 1, (50, 13, 3)), rate=100.0)
    c3d = ezc3d.c3d(str(path))
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["furlong"]
    c3d.write(str(path))
    with pytest.raises(RecordingError, match="unknown POINT:UNITS 'furlong'; valid: mm, cm, m"):
        read_c3d(path)


def test_every_marker_of_a_group_missing(tmp_path, rng):
    labels = [f"M{i}" for i in range(13)]
    path = write_c3d(tmp_path / "m.c3d", rng.uniform(-1, 1, (50, 13, 3)), 100.0, labels=labels)
    with pytest.raises(
        RecordingError, match=r"group head needs label\(s\) HEAD1, HEAD2.*labels are: M0, M1"
    ):
        GroupMap.stepcast().resolve(read_c3d(path))


def test_nan_only_frames(tmp_path):
    path = write_c3d(tmp_path / "nan.c3d", np.full((200, 13, 3), np.nan), rate=100.0)
    rec = read_c3d(path)
    with pytest.raises(RecordingError, match="no frame has the hip and both feet visible"):
        extract_steps(rec, GroupMap.stepcast().resolve(rec))


def test_gait_log_that_does_not_overlap_the_capture():
    steps = pd.DataFrame({"time": [1.0, 2.0], "leg": ["left", "right"]})
    log = pd.DataFrame(
        {
            "time": [10.0, 10.01, 10.02],
            "sagittal": 0.0,
            "lateral": 0.0,
            "turn": 0.0,
            "phase": 0.0,
            "support": "left",
        }
    )
    with pytest.raises(RecordingError, match="do not overlap in time"):
        pair_with_gait_log(steps, log, None)
    with pytest.raises(RecordingError, match="lacks column"):
        pair_with_gait_log(steps, log.drop(columns="phase"), None)


def test_corrupted_files_never_crash(good_c3d, tmp_path, rng):
    """Bytes flipped in the header and parameters: each file is read or refused with a
    RecordingError (unchecked, some of these made ezc3d segfault or run for 20 s)."""
    data = good_c3d.read_bytes()
    for trial in range(12):
        corrupt = bytearray(data)
        for at in rng.integers(0, 2048, 8):
            corrupt[at] = int(rng.integers(0, 256))
        path = tmp_path / f"c{trial}.c3d"
        path.write_bytes(bytes(corrupt))
        try:
            read_c3d(path)
        except RecordingError:
            pass


def test_cli_bad_c3d_exits_2_with_one_line_and_no_output(tmp_path, capsys, rng):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(rng.integers(0, 256, 2048, dtype=np.uint8).tobytes())
    out = tmp_path / "steps.parquet"
    assert main(["steps", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stepcast: error:") and len(err.strip().splitlines()) == 1
    assert not out.exists()


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_the_c3d_parser_dies_with_a_parent_that_is_killed(good_c3d, tmp_path):
    """A pool worker killed while its parser child runs must not leave the child behind (it
    blocked for ever on the pipe and held the worker's stderr open)."""
    import multiprocessing
    import time

    pid_file = tmp_path / "parser.pid"

    def slow_parse(path):  # the parser child's work: tell its pid, then take a minute
        pid_file.write_text(str(os.getpid()))
        time.sleep(60)

    def worker():  # a process that reads the file, as a pool's worker does
        recording_module._parse = slow_parse  # the parser child forked from here inherits it
        read_c3d(good_c3d)

    parent = multiprocessing.get_context("fork").Process(target=worker)
    parent.start()
    deadline = time.monotonic() + 10
    while not pid_file.exists() or not pid_file.read_text():
        assert time.monotonic() < deadline, "the parser child did not start"
        time.sleep(0.02)
    child = int(pid_file.read_text())
    assert _alive(child)
    os.kill(parent.pid, signal.SIGKILL)
    parent.join()
    deadline = time.monotonic() + 5  # the kernel kills it at once; 5 s for a loaded machine
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.02)
    alive = _alive(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    assert not alive, "the parser child outlived its killed parent"


def test_a_session_c3d_opens_in_another_reader_the_same(ariane_session):
    """Issue 27: every parameter with the type the C3D format gives it, so that a reader other
    than ezc3d (the ``c3d`` package, which reads TRIAL:ACTUAL_*_FIELD as 16-bit words) gets
    the same frames, labels, units and values."""
    import warnings

    import c3d

    from stepcast.mocap.c3d import read_c3d

    ours = read_c3d(ariane_session / "session.c3d")
    with (ariane_session / "session.c3d").open("rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no analog data": a capture of markers only
        reader = c3d.Reader(f)
        trial = reader.get("TRIAL")
        assert all(
            trial.get(n).bytes_per_element == 2 for n in ("ACTUAL_START_FIELD", "ACTUAL_END_FIELD")
        )
        assert (reader.first_frame, reader.last_frame) == (
            ours.first_frame, ours.first_frame + ours.n_frames - 1
        )  # fmt: skip
        assert reader.point_rate == ours.rate
        assert reader.get("POINT").get("UNITS").string_value.strip() == ours.units == "mm"
        assert tuple(label.strip() for label in reader.point_labels) == ours.labels
        frames = np.array([points for _, points, _ in reader.read_frames()])
    values = np.where(frames[..., 3:4] < 0, np.nan, frames[..., :3]) / 1000.0  # mm -> m
    np.testing.assert_array_equal(np.isnan(values), np.isnan(ours.points))
    np.testing.assert_allclose(values, ours.points, atol=1e-9, equal_nan=True)  # float32 both
