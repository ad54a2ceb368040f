"""Offscreen pictures and animations of a robot walking (MuJoCo renderer, OSMesa without a display).

Sessions store no full MuJoCo state; an animation re-simulates the session's first seconds from its
metadata, which gives the same motion because a session is deterministic in its seed (on the same
machine and build).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import mujoco
import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import SIGNATURE, atomic_file
from stepcast.errors import RenderError
from stepcast.robot.individuals import Individual
from stepcast.sim.animation import GifStream, Mp4Stream
from stepcast.sim.commands import CommandSchedule, random_commands
from stepcast.sim.session import IMU_STREAM, METADATA
from stepcast.sim.simulator import SimulationConfig, simulate_session
from stepcast.sim.walker import Walker


def _frames(
    individual: Individual,
    commands: NDArray[np.float64],
    sim: SimulationConfig,
    every: int,
    size: tuple[int, int],
    sink: Callable[[NDArray[np.uint8]], None],
    progress: Callable[[int, int], None] | None = None,
    imu_rng: np.random.Generator | None = None,
) -> None:
    """Simulate ``commands`` and hand every ``every``-th gait tick, rendered from the tracking
    camera, to ``sink`` as it is rendered (nothing accumulates); ``imu_rng`` is the IMU's
    generator for a gait with feedback."""
    width, height = size
    renderers: list[mujoco.Renderer] = []

    def grab(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if not renderers:
            try:
                renderers.append(mujoco.Renderer(model, height=height, width=width))
            except Exception as exc:  # no GL backend: tell the user how to get one
                raise RenderError(
                    f"offscreen rendering failed ({exc}); install Debian's libosmesa6 and set "
                    "MUJOCO_GL=osmesa"
                ) from None
        renderers[0].update_scene(data, camera="track")
        sink(renderers[0].render())

    try:
        simulate_session(
            individual,
            commands,
            sim,
            progress=progress,
            on_frame=grab,
            frame_every=every,
            imu_rng=imu_rng,
        )
    finally:
        for renderer in renderers:
            renderer.close()


MAX_PICTURE_SECONDS = 600.0  # [s] walked before a picture: its commands are held in memory


def render_picture(
    individual: Individual,
    out: Path,
    command: tuple[float, float, float] = (0.6, 0.0, 0.0),
    seconds: float = 3.0,
    size: tuple[int, int] = (960, 720),
) -> Path:
    """Write a PNG of ``individual`` after walking ``seconds`` [s] with ``command``."""
    sim = SimulationConfig()
    n = max(1, round(seconds / sim.gait_dt))
    last: list[NDArray[np.uint8]] = []
    _frames(
        individual,
        np.tile(np.asarray(command, float), (n, 1)),
        sim,
        n - 1,
        size,
        lambda frame: last.__setitem__(slice(None), [frame.copy()]),
    )
    return _write_png(last[-1], out)


def render_session(
    session: Path,
    out: Path,
    seconds: float = 10.0,
    fps: float = 12.5,
    size: tuple[int, int] = (480, 360),
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Animate the first ``seconds`` [s] of a recorded session: a GIF, or an MP4 (H.264, with
    ffmpeg on the PATH) when ``out`` ends in ``.mp4``. Frames are encoded as they are rendered,
    so memory does not grow with ``seconds``."""
    meta_path = Path(session) / METADATA
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        individual = Individual.from_dict(meta["robot"])
        sim = SimulationConfig(**meta["simulation"])
        schedule = CommandSchedule(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in meta["schedule"].items()}
        )
        minutes, seed = float(meta["minutes"]), int(meta["seed"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise RenderError(
            f"{str(meta_path)!r} is not a readable stepcast session metadata file ({exc})"
        ) from None
    commands, _ = random_commands(
        min(minutes * 60.0, seconds + sim.gait_dt),
        sim.gait_dt,
        np.random.default_rng(seed),
        schedule,
    )
    n = min(len(commands), round(seconds / sim.gait_dt))
    every = max(1, round(1.0 / (fps * sim.gait_dt)))
    delay = every * sim.gait_dt  # [s] per frame
    imu = np.random.default_rng([seed, IMU_STREAM])  # the session's IMU: the same walk
    with atomic_file(Path(out)) as tmp:
        if Path(out).suffix.lower() == ".mp4":
            with Mp4Stream(tmp, size, 1.0 / delay) as stream:
                _frames(individual, commands[:n], sim, every, size, stream.add, progress, imu)
        else:
            with tmp.open("wb") as f, GifStream(f, size, delay) as stream:
                _frames(individual, commands[:n], sim, every, size, stream.add, progress, imu)
    return Path(out)


def _write_png(frame: NDArray[np.uint8], out: Path) -> Path:
    from PIL import Image  # Pillow comes with matplotlib
    from PIL.PngImagePlugin import PngInfo

    info = PngInfo()
    info.add_text("Software", SIGNATURE)
    with atomic_file(Path(out)) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG", pnginfo=info)
    return Path(out)


def render(
    out: Path,
    robot: str = "ariane",
    session: Path | None = None,
    seconds: float | None = None,
    command: tuple[float, float, float] = (0.6, 0.0, 0.0),
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """``stepcast render``: a session animated (``render_session``; ``out`` a GIF or MP4), or
    ``robot`` pictured walking (``render_picture``; ``out`` a PNG)."""
    from stepcast.sim.robots import load_robot
    from stepcast.sim.session import read_metadata

    suffix = Path(out).suffix.lower()
    if session is not None:
        if suffix not in (".gif", ".mp4"):
            raise RenderError(
                f"--out {str(out)!r}: a session is animated as GIF or MP4; name it *.gif or *.mp4"
            )
        read_metadata(session)  # before any progress: a missing session is one line
        return render_session(session, out, seconds=seconds or 10.0, progress=progress)
    if suffix != ".png":
        raise RenderError(
            f"--out {str(out)!r}: a picture is PNG; name it *.png (or animate a session with "
            "--session)"
        )
    if seconds is not None and seconds > MAX_PICTURE_SECONDS:
        raise RenderError(
            f"--seconds {seconds:g}: a picture is taken after at most {MAX_PICTURE_SECONDS:g} s "
            "of walking"
        )
    return render_picture(load_robot(robot), out, command=command, seconds=seconds or 3.0)


class WalkRecorder:
    """A GIF of a ``walker``'s closed-loop walk, written to ``gif`` (an open binary file) as the
    physics runs: a frame every 1 / ``fps`` s, from the tracking camera, or from a camera that
    looks down on ``view`` (x, y, radius [m]: the stretch of field to show) where given.

    ``with WalkRecorder(walker, f) as rec: ...walk...``; the walker's own contact watch still
    runs every physics step; ``rec.hold(seconds)`` repeats the last frame."""

    def __init__(
        self,
        walker: Walker,
        gif: BinaryIO,
        size: tuple[int, int] = (360, 270),
        fps: float = 12.5,
        view: tuple[float, float, float] | None = None,
    ) -> None:
        self.walker, self.fps = walker, fps
        model = walker.body.model
        self.every = round(1.0 / (fps * model.opt.timestep))  # physics steps per frame
        try:
            self.renderer = mujoco.Renderer(model, height=size[1], width=size[0])
        except Exception as exc:  # no GL backend: tell the user how to get one
            raise RenderError(
                f"offscreen rendering failed ({exc}); install Debian's libosmesa6 and set "
                "MUJOCO_GL=osmesa"
            ) from None
        self.camera: mujoco.MjvCamera | str = "track"
        if view is not None:
            camera = mujoco.MjvCamera()
            camera.lookat[:] = (view[0], view[1], 0.0)
            camera.distance = max(1.2, 2.4 * view[2])
            camera.elevation, camera.azimuth = -55.0, 90.0
            self.camera = camera
        self.stream = GifStream(gif, size, 1.0 / fps)
        self._watch, self._steps, self.frame = walker.body.watch, 0, None

    def _grab(self, data: mujoco.MjData) -> None:
        if self._watch is not None:
            self._watch(data)
        self._steps += 1
        if self._steps % self.every == 0:
            self.renderer.update_scene(data, camera=self.camera)
            self.frame = self.renderer.render()
            self.stream.add(self.frame)

    def hold(self, seconds: float) -> None:
        for _ in range(round(seconds * self.fps) if self.frame is not None else 0):
            self.stream.add(self.frame)

    def __enter__(self) -> WalkRecorder:
        self.stream.__enter__()
        self.walker.body.watch = self._grab
        return self

    def __exit__(self, *exc: object) -> None:
        self.walker.body.watch = self._watch
        self.renderer.close()
        self.stream.__exit__(*exc)
