"""Streamed outputs equal what the whole arrays at once would give (issue 10: flat memory)."""

from __future__ import annotations

import io
import itertools

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from stepcast.mocap.c3d import FIRST_FRAME, C3dStream, read_c3d
from stepcast.robot.individuals import conny
from stepcast.robot.markers import MARKER_GROUPS, marker_labels
from stepcast.sim.animation import GifStream
from stepcast.sim.capture import CaptureConfig, CaptureStream, capture_markers
from stepcast.sim.commands import random_commands
from stepcast.sim.simulator import SimulationConfig, concatenate_records, session_chunks
from stepcast.sim.truth import touchdowns


def _ezc3d_whole(path, markers, rate):
    """The C3D file as ezc3d writes it from the whole array (stepcast's writer before streaming)."""
    import ezc3d

    from stepcast.mocap.c3d import _integer_parameter

    n_frames, n_markers, _ = markers.shape
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = marker_labels()
    c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [
        group for group, (_, _, pos) in MARKER_GROUPS.items() for _ in pos
    ]
    c3d.add_parameter("POINT", "UNITS", ["mm"])
    points = np.ones((4, n_markers, n_frames))
    points[:3] = np.transpose(markers, (2, 1, 0)) * 1000.0
    c3d["data"]["points"] = points
    c3d["header"]["points"]["first_frame"] = FIRST_FRAME - 1
    last = FIRST_FRAME + n_frames - 1
    # 16-bit integers, the format's type for them (ezc3d's add_parameter makes floats)
    _integer_parameter(
        c3d, "TRIAL", "ACTUAL_START_FIELD", [FIRST_FRAME & 0xFFFF, FIRST_FRAME >> 16]
    )
    _integer_parameter(c3d, "TRIAL", "ACTUAL_END_FIELD", [last & 0xFFFF, last >> 16])
    c3d.write(str(path))


@pytest.mark.parametrize("n_frames", [1, 7, 1000, 70000])
def test_c3d_stream_writes_the_bytes_ezc3d_writes_for_the_whole_array(tmp_path, rng, n_frames):
    markers = rng.normal(0.0, 0.5, (n_frames, len(marker_labels()), 3))
    markers[0, 3] = np.nan
    _ezc3d_whole(tmp_path / "whole.c3d", markers, 100.0)
    with C3dStream(tmp_path / "stream.c3d", n_frames, 100.0) as stream:
        for lo in range(0, n_frames, 333):  # in pieces that are not block-aligned
            stream.add(markers[lo : lo + 333])
    assert (tmp_path / "stream.c3d").read_bytes() == (tmp_path / "whole.c3d").read_bytes()
    if n_frames == 70000:  # past the 16-bit header: read back through TRIAL
        assert read_c3d(tmp_path / "stream.c3d").n_frames == n_frames


def test_c3d_stream_refuses_a_short_file(tmp_path, rng):
    stream = C3dStream(tmp_path / "s.c3d", 10, 100.0)
    stream.add(rng.normal(size=(4, len(marker_labels()), 3)))
    with pytest.raises(Exception, match="announced 10 frames but got 4"):
        stream.close()


def test_capture_in_pieces_draws_what_the_whole_capture_draws(rng):
    markers = rng.normal(size=(5000, 13, 3))
    config = CaptureConfig(long_gap_rate=0.05)
    whole = capture_markers(markers, 100.0, np.random.default_rng(3), config)
    stream = CaptureStream(5000, 13, 100.0, np.random.default_rng(3), config)
    pieces = np.concatenate([stream.capture(markers[lo : lo + 777]) for lo in range(0, 5000, 777)])
    np.testing.assert_array_equal(pieces, whole)
    assert np.isnan(whole).any()


def test_a_session_in_pieces_is_the_session_at_once():
    """Conny falls twice in these 2 minutes: falls, resets and settling cross the pieces'
    boundaries, and the gait is planned again after each."""
    sim = SimulationConfig()
    commands, _ = random_commands(120.0, sim.gait_dt, np.random.default_rng(1))
    whole = concatenate_records(session_chunks(conny(), commands, sim, chunk_seconds=1e9))
    small = list(session_chunks(conny(), commands, sim, chunk_seconds=3.3))
    pieces = concatenate_records(small)
    assert len(small) > 30 and len(whole.falls) >= 2
    for name, value in vars(whole).items():
        np.testing.assert_array_equal(getattr(pieces, name), value, err_msg=name)
    # and the true touch-downs, found piece by piece with the last contact carried over
    threshold = sim.contact_threshold * whole.body_weight
    at_once = touchdowns(
        whole.time,
        whole.contact_force,
        whole.sole_position,
        whole.sole_matrix,
        whole.valid,
        threshold,
    )
    last_contact = [-1, -1]
    start = 0
    parts = []
    for piece in small:
        parts.append(
            touchdowns(
                piece.time,
                piece.contact_force,
                piece.sole_position,
                piece.sole_matrix,
                piece.valid,
                threshold,
                start=start,
                last_contact=last_contact,
            )
        )
        start += len(piece.time)
    assert pd.concat(parts, ignore_index=True).equals(at_once)


def test_gif_stream_writes_each_frame_as_it_comes(rng):
    f = io.BytesIO()
    sizes = []
    with GifStream(f, (64, 48), 0.08) as gif:
        for _ in range(5):
            gif.add(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
            sizes.append(f.tell())
    assert all(b > a for a, b in itertools.pairwise(sizes))  # nothing is held back
    f.seek(0)
    with Image.open(f) as image:
        assert image.n_frames == 5 and image.info["duration"] == 80
        assert b"stepcast" in image.info["comment"]
