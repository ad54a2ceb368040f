"""Reading C3D files, and every kind of bad input a user can bring."""

import numpy as np
import pandas as pd
import pytest

from stepcast.cli import main
from stepcast.errors import RecordingError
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


def _ezc3d_points(path) -> np.ndarray:
    """Every frame as ezc3d reads it, (n_frames, n_points, 3) in the file's units."""
    import ezc3d

    return np.transpose(np.asarray(ezc3d.c3d(str(path))["data"]["points"])[:3], (2, 1, 0))


def _integer_c3d(path, rng) -> None:
    """A C3D file of 16-bit integer words (scale 0.1 mm), written by the ``c3d`` package, with a
    missing sample (a negative residual word)."""
    import warnings

    import c3d

    writer = c3d.Writer(point_rate=100.0, point_scale=0.1, point_units="mm  ")
    frames = []
    for i in range(40):
        points = np.zeros((3, 5))
        points[:, :3] = rng.uniform(-3000.0, 3000.0, (3, 3))
        points[:, 3] = 1.0 if i != 7 else -1.0
        frames.append((points, np.zeros((0, 0))))
    writer.add_frames(frames)
    writer.set_point_labels(["A", "B", "C"])
    with open(path, "wb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no analog data"
        writer.write(f)


def test_frames_are_read_as_ezc3d_reads_them_whole_or_in_pieces(
    human_c3d, ariane_session, tmp_path, rng
):
    """Issue 27: ezc3d reads the parameters, stepcast the frames (in pieces, for flat memory):
    the same samples as ezc3d's, in float files (a Vicon file with analog data, a stepcast
    session) and in integer ones (the ``c3d`` package's)."""
    from stepcast.mocap.c3d import UNITS, open_c3d

    _integer_c3d(tmp_path / "integer.c3d", rng)
    for path in (human_c3d, ariane_session / "session.c3d", tmp_path / "integer.c3d"):
        whole = read_c3d(path)
        theirs = _ezc3d_points(path) * UNITS[whole.units.lower()]
        np.testing.assert_array_equal(np.isnan(whole.points), np.isnan(theirs))
        np.testing.assert_allclose(whole.points, theirs, rtol=1e-12, atol=0, equal_nan=True)
        opened = open_c3d(path)
        piece = opened.frames(5, 17)
        assert piece.first_frame == whole.first_frame + 5
        np.testing.assert_array_equal(piece.points, whole.points[5:17])
    assert np.isnan(whole.points[7, 1]).all() and np.isfinite(whole.points[6]).all()


def test_dec_floats_convert_as_the_c3d_package_converts_them(rng):
    """DEC (VAX) files' floats: stepcast's conversion against the ``c3d`` package's."""
    from c3d.c3d import DEC_to_IEEE

    from stepcast.mocap.c3d import _dec_floats

    values = rng.uniform(-1e4, 1e4, 200).astype("<f4")
    ieee = (values * np.float32(4.0)).view("<u4")
    words = (ieee << 16) | (ieee >> 16)  # DEC: four times the value, 16-bit halves swapped
    np.testing.assert_array_equal(_dec_floats(words), values)
    assert [DEC_to_IEEE(int(w)) for w in words] == values.tolist()
