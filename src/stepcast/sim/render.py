"""Offscreen pictures and animations of a robot walking (MuJoCo renderer, OSMesa without a display).

Sessions store no full MuJoCo state; an animation re-simulates the session's first seconds from its
metadata, which gives the same motion because a session is deterministic in its seed (on the same
machine and build).
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import atomic_file
from stepcast.errors import RenderError
from stepcast.robot.individuals import Individual
from stepcast.sim.commands import CommandSchedule, random_commands
from stepcast.sim.session import METADATA
from stepcast.sim.simulator import SimulationConfig, simulate_session


def _frames(
    individual: Individual,
    commands: NDArray[np.float64],
    sim: SimulationConfig,
    every: int,
    size: tuple[int, int],
) -> list[NDArray[np.uint8]]:
    """Simulate ``commands`` and render every ``every``-th gait tick from the tracking camera."""
    width, height = size
    frames: list[NDArray[np.uint8]] = []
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
        frames.append(renderers[0].render().copy())

    try:
        simulate_session(individual, commands, sim, on_frame=grab, frame_every=every)
    finally:
        for renderer in renderers:
            renderer.close()
    return frames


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
    frames = _frames(individual, np.tile(np.asarray(command, float), (n, 1)), sim, n - 1, size)
    return _write_png(frames[-1], out)


def render_session(
    session: Path,
    out: Path,
    seconds: float = 10.0,
    fps: int = 25,
    size: tuple[int, int] = (480, 360),
) -> Path:
    """Write an animated GIF of the first ``seconds`` [s] of a recorded session."""
    meta_path = Path(session) / METADATA
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RenderError(
            f"{str(meta_path)!r} is not a readable session metadata file: {exc}"
        ) from None
    individual = Individual.from_dict(meta["robot"])
    sim = SimulationConfig(**meta["simulation"])
    commands, _ = random_commands(
        meta["minutes"] * 60.0,
        sim.gait_dt,
        np.random.default_rng(meta["seed"]),
        CommandSchedule(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in meta["schedule"].items()}
        ),
    )
    n = min(len(commands), round(seconds / sim.gait_dt))
    every = max(1, round(1.0 / (fps * sim.gait_dt)))
    frames = _frames(individual, commands[:n], sim, every, size)
    from PIL import Image  # Pillow comes with matplotlib

    images = [Image.fromarray(f) for f in frames]
    with atomic_file(Path(out)) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=round(1000 * every * sim.gait_dt),
            loop=0,
        )
    return Path(out)


def _write_png(frame: NDArray[np.uint8], out: Path) -> Path:
    from PIL import Image  # Pillow comes with matplotlib

    with atomic_file(Path(out)) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG")
    return Path(out)
