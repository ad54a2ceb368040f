"""Animations written frame by frame, so that memory stays flat in their length.

``GifStream`` writes a GIF89a file itself (header, loop extension, one image per frame, each with
its own palette) and lets Pillow do what it does well, quantizing and LZW-compressing each frame:
Pillow's own multi-frame writer keeps every frame until the end. ``Mp4Stream`` pipes raw frames to
ffmpeg (H.264): the one on the PATH, or the one ``imageio-ffmpeg`` ships.
"""

from __future__ import annotations

import io
import shutil
import struct
import subprocess
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import SIGNATURE
from stepcast.errors import RenderError

#: Colours per GIF frame: fewer compress better; 64 keep the floor's checks and the robot's shading.
GIF_COLOURS = 64


def _sub_blocks(data: bytes) -> bytes:
    """GIF data sub-blocks: chunks of at most 255 bytes, each after its length, then a 0."""
    out = bytearray()
    for i in range(0, len(data), 255):
        chunk = data[i : i + 255]
        out += bytes([len(chunk)]) + chunk
    return bytes(out + b"\x00")


def _skip_sub_blocks(data: bytes, at: int) -> int:
    while data[at]:
        at += data[at] + 1
    return at + 1


def _image_block(gif: bytes) -> bytes:
    """The first image of a one-frame GIF as a self-contained block: its descriptor with a local
    colour table (the file's global one, moved) and its LZW data."""
    packed = gif[10]
    at = 13
    table = b""
    if packed & 0x80:
        size = 3 * 2 ** ((packed & 7) + 1)
        table, at = gif[at : at + size], at + size
    while gif[at] == 0x21:  # extensions Pillow may write before the image
        at = _skip_sub_blocks(gif, at + 2)
    if gif[at] != 0x2C:
        raise RenderError("Pillow wrote a GIF frame stepcast cannot read back")
    descriptor = bytearray(gif[at : at + 10])
    at += 10
    if descriptor[9] & 0x80:  # it has a local table already
        size = 3 * 2 ** ((descriptor[9] & 7) + 1)
        table, at = gif[at : at + size], at + size
    elif table:
        descriptor[9] = (descriptor[9] & 0x40) | 0x80 | (packed & 7)
    end = _skip_sub_blocks(gif, at + 1)  # after the LZW minimum code size byte
    return bytes(descriptor) + table + gif[at:end]


class GifStream:
    """An animated GIF written to ``f`` one frame at a time (loops forever)."""

    def __init__(self, f: BinaryIO, size: tuple[int, int], delay: float) -> None:
        width, height = size
        self.f = f
        self.size = size
        self.delay = max(1, round(100 * delay))  # GIF counts hundredths of a second
        f.write(b"GIF89a" + struct.pack("<HHBBB", width, height, 0, 0, 0))
        f.write(b"!\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00")  # loop forever
        f.write(b"!\xfe" + _sub_blocks(SIGNATURE.encode()))  # comment: who wrote the file

    def add(self, frame: NDArray[np.uint8]) -> None:
        from PIL import Image  # Pillow comes with matplotlib

        if frame.shape[1::-1] != self.size:
            raise RenderError(f"frame of shape {frame.shape} in a {self.size} animation")
        image = Image.fromarray(frame).quantize(
            GIF_COLOURS, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE
        )
        buffer = io.BytesIO()
        image.save(buffer, format="GIF")
        self.f.write(b"!\xf9\x04\x00" + struct.pack("<H", self.delay) + b"\x00\x00")
        self.f.write(_image_block(buffer.getvalue()))

    def __enter__(self) -> GifStream:
        return self

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self.f.write(b";")


def find_ffmpeg() -> str:
    """ffmpeg on the PATH, else the binary the ``imageio-ffmpeg`` package ships (in the test
    extra); a one-line error saying how to get one otherwise."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        raise RenderError(
            "MP4 needs ffmpeg: apt-get install ffmpeg, or pip install imageio-ffmpeg; or write a "
            ".gif"
        ) from None


class Mp4Stream:
    """An H.264 MP4 at ``path``, encoded by ffmpeg as frames arrive on its standard input."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        ffmpeg = find_ffmpeg()
        width, height = size
        if width % 2 or height % 2:
            raise RenderError(f"MP4 needs an even frame size; got {width}x{height}")
        self.size = size
        self.process = subprocess.Popen(
            [
                ffmpeg,
                "-nostdin",
                "-loglevel",
                "error",
                "-y",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-s",
                f"{width}x{height}",
                "-r",
                f"{fps:g}",
                "-i",
                "-",
                "-c:v",
                "libx264",
                "-pix_fmt",
                "yuv420p",
                "-metadata",
                f"comment={SIGNATURE}",
                "-f",
                "mp4",
                str(path),
            ],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )

    def add(self, frame: NDArray[np.uint8]) -> None:
        if frame.shape[1::-1] != self.size:
            raise RenderError(f"frame of shape {frame.shape} in a {self.size} animation")
        try:
            self.process.stdin.write(np.ascontiguousarray(frame[..., :3]).tobytes())
        except BrokenPipeError:
            raise RenderError(f"ffmpeg stopped: {self._stderr()}") from None

    def _stderr(self) -> str:
        self.process.wait()
        lines = self.process.stderr.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else "no message"

    def __enter__(self) -> Mp4Stream:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.process.stdin.close()
        except BrokenPipeError:
            pass
        if exc[0] is not None:
            self.process.kill()
            self.process.wait()
            return
        if self.process.wait() != 0:
            raise RenderError(f"ffmpeg failed (exit {self.process.returncode}): {self._stderr()}")
