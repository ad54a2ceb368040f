"""Offscreen rendering (MuJoCo with OSMesa, which .ci/run installs)."""

import numpy as np
import pytest
from PIL import Image

from stepcast.cli import main
from stepcast.errors import RenderError
from stepcast.robot.individuals import ariane
from stepcast.sim.render import render_picture, render_session
from stepcast.sim.session import walk_session


def test_picture_shows_the_robot(tmp_path):
    out = render_picture(ariane(), tmp_path / "robot.png", seconds=0.5, size=(160, 120))
    image = np.asarray(Image.open(out))
    assert image.shape == (120, 160, 3)
    assert image.std() > 10  # not a blank frame: floor, sky and robot differ


def test_session_animation(tmp_path):
    session = tmp_path / "s"
    walk_session(ariane(), minutes=0.05, seed=2, out=session)
    gif = render_session(session, tmp_path / "walk.gif", seconds=1.0, fps=10, size=(96, 72))
    with Image.open(gif) as image:
        assert image.n_frames == 10


def test_render_cli_and_its_errors(tmp_path, capsys):
    assert main(["render", "--out", str(tmp_path / "r.png"), "--seconds", "0.2"]) == 0
    assert (tmp_path / "r.png").stat().st_size > 1000
    assert (
        main(["render", "--session", str(tmp_path / "missing"), "--out", str(tmp_path / "x.gif")])
        == 2
    )
    assert "not a readable session metadata" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()
    with pytest.raises(RenderError):
        render_session(tmp_path / "missing", tmp_path / "y.gif")


@pytest.mark.parametrize("source", ["path", "imageio-ffmpeg"])
def test_session_as_mp4_is_encoded_frame_by_frame(tmp_path, monkeypatch, source):
    import shutil as shell

    from stepcast.atomic import written_by_stepcast

    if source == "imageio-ffmpeg":  # as on a machine without ffmpeg installed
        monkeypatch.setattr("stepcast.sim.animation.shutil.which", lambda name: None)
    elif shell.which("ffmpeg") is None:
        pytest.skip("no ffmpeg on the PATH here; the imageio-ffmpeg case covers the encoder")
    session = tmp_path / "s"
    walk_session(ariane(), minutes=0.05, seed=2, out=session)
    mp4 = render_session(session, tmp_path / "walk.mp4", seconds=1.0, fps=10, size=(96, 72))
    data = mp4.read_bytes()
    assert data[4:8] == b"ftyp" and written_by_stepcast(mp4)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
