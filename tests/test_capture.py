import numpy as np
import pytest

from stepcast.errors import InvalidConfigError
from stepcast.mocap.c3d import FIRST_FRAME, read_c3d, write_c3d
from stepcast.robot.markers import marker_labels
from stepcast.sim.capture import CaptureConfig, capture_markers


def test_c3d_round_trip_within_float32(tmp_path, rng):
    markers = rng.uniform(-3.0, 3.0, (250, 13, 3))
    markers[10:14, 2] = np.nan
    path = write_c3d(tmp_path / "trial.c3d", markers, rate=200.0)
    rec = read_c3d(path)
    assert rec.labels == tuple(marker_labels())
    assert rec.rate == 200.0 and rec.units == "mm" and rec.first_frame == FIRST_FRAME
    # float32 millimetres: |x| <= 3000 mm has a spacing of 2.4e-4 mm
    np.testing.assert_allclose(rec.points, markers, atol=3e-7, equal_nan=True)
    assert np.isnan(rec.points[10:14, 2]).all() and not np.isnan(rec.points[:10]).any()


def test_frame_clock_matches_the_gait_log(tmp_path):
    rec = read_c3d(write_c3d(tmp_path / "t.c3d", np.zeros((5, 13, 3)), rate=100.0))
    # capture frame j is sampled at (j + 1) / rate, like gait-log row j
    np.testing.assert_allclose(rec.time, [0.01, 0.02, 0.03, 0.04, 0.05])
    assert rec.frame_of(0.03) == 2


def test_noise_and_occlusions_have_the_configured_size(rng):
    true = np.zeros((20000, 13, 3))
    config = CaptureConfig(noise=0.001, occlusion_rate=0.5, long_gap_rate=0.0)
    captured = capture_markers(true, 100.0, rng, config)
    seen = ~np.isnan(captured)
    assert np.nanstd(captured) == pytest.approx(0.001, rel=0.02)
    # expected missing share: rate * mean duration = 0.5 /s * 0.05 s = 2.5 % (overlaps lower it)
    assert 0.015 < 1 - seen.mean() < 0.03


def test_same_generator_same_capture():
    true = np.zeros((500, 13, 3))
    a = capture_markers(true, 100.0, np.random.default_rng(3), CaptureConfig())
    b = capture_markers(true, 100.0, np.random.default_rng(3), CaptureConfig())
    np.testing.assert_array_equal(a, b)


def test_capture_config_is_checked():
    with pytest.raises(InvalidConfigError, match="is it in metres"):
        CaptureConfig(noise=0.5)
    with pytest.raises(InvalidConfigError, match="occlusion_min"):
        CaptureConfig(occlusion_min=0.2, occlusion_max=0.1)


def test_recordings_past_frame_65535_read_whole(tmp_path):
    """The C3D header counts frames in 16 bits; TRIAL:ACTUAL_*_FIELD carries the true span."""
    n = 70_000
    markers = np.zeros((n, 13, 3))
    markers[:, 0, 0] = np.arange(n) * 1e-5  # [m], a ramp to check every frame's place
    markers[66_000:66_010, 1] = np.nan
    rec = read_c3d(write_c3d(tmp_path / "long.c3d", markers, rate=200.0))
    assert rec.n_frames == n
    np.testing.assert_allclose(rec.points[:, 0, 0], markers[:, 0, 0], atol=1e-7)
    assert np.isnan(rec.points[66_000:66_010, 1]).all() and not np.isnan(rec.points[:, 2]).any()
