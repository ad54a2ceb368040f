"""C3D files: reading any recording into plain arrays (DESIGN 5.2 step 1), and writing one.

ezc3d parses the header and the parameters; the frames are read here, in pieces where the caller
wants (``C3dFile.frames``): ezc3d cannot skip them, and would hold 65535 frames at once. ezc3d is
C++, so a malformed file must not be able to take the caller's process down: the header is checked
here first (magic byte, block pointers, processor type, the parameter section), and only then does
ezc3d parse it, in this process: no file of ``tests/test_fuzz.py`` that passes these checks takes
ezc3d down. ``open_c3d`` then checks that the data section holds the frames announced.
"""

from __future__ import annotations

import dataclasses
import math
import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from stepcast.atomic import atomic_file
from stepcast.errors import InvalidConfigError, RecordingError
from stepcast.robot.markers import MARKER_GROUPS, marker_labels

UNITS = {"mm": 0.001, "cm": 0.01, "m": 1.0}
#: POINT parameters that list computed (non-marker) points in real files.
COMPUTED_POINT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
#: C3D first frame (1-based) of stepcast's files: frame f is at t = (f - 1) / rate (Vicon's clock).
FIRST_FRAME = 2


@dataclass(frozen=True)
class Event:
    label: str  # e.g. "Foot Strike"
    context: str  # e.g. "Left"
    time: float  # seconds from the start of the capture [s]


class _Frames:
    """What a recording and an opened C3D file share: frame numbers against time."""

    rate: float
    first_frame: int

    def frame_of(self, time: float) -> int:
        """Data index of the frame nearest ``time`` [s]."""
        return round(time * self.rate) + 1 - self.first_frame


@dataclass(frozen=True)
class Recording(_Frames):
    """Marker trajectories of one capture, in SI units.

    ``points`` has shape (n_frames, n_labels, 3) in [m]; missing samples are NaN. Data index i is
    1-based frame ``first_frame + i``, at time ``(first_frame - 1 + i) / rate`` [s].
    """

    labels: tuple[str, ...]
    rate: float  # [Hz]
    first_frame: int  # 1-based
    points: NDArray[np.float64]
    units: str  # as stored in the file
    events: tuple[Event, ...] = ()
    computed: frozenset[str] = field(default_factory=frozenset)  # labels that are not markers
    source: str = ""

    @property
    def n_frames(self) -> int:
        return self.points.shape[0]

    @property
    def time(self) -> NDArray[np.float64]:
        return (self.first_frame - 1 + np.arange(self.n_frames)) / self.rate

    def frames(self, start: int = 0, stop: int | None = None) -> Recording:
        """Data indices ``start`` to ``stop`` (exclusive), like ``C3dFile.frames``."""
        start, stop, _ = slice(start, stop).indices(self.n_frames)
        return dataclasses.replace(
            self, first_frame=self.first_frame + start, points=self.points[start:stop]
        )


class _Header(NamedTuple):
    raw: bytes  # the 512-byte header block
    processor: int  # 84 Intel, 85 DEC, 86 MIPS
    n_points: int
    n_analog: int  # analog words per frame
    first: int  # 1-based frame numbers
    last: int
    scale: float  # negative: float data
    data_start: int  # 512-byte block of the first frame, 1-based


def _check_header(path: Path) -> _Header:
    """Reject files whose C3D header cannot be right, before any C++ sees them."""
    try:
        size = path.stat().st_size
        with path.open("rb") as f:
            header = f.read(512)
            if len(header) < 512:
                raise RecordingError(
                    f"{path}: {size} bytes is too short for a C3D file (header is 512)"
                )
            parameter_block = header[0]
            if header[1] != 0x50:
                raise RecordingError(
                    f"{path}: not a C3D file (byte 2 is {header[1]:#04x}, expected 0x50)"
                )
            if parameter_block < 2 or (parameter_block - 1) * 512 + 4 > size:
                raise RecordingError(
                    f"{path}: C3D header points to parameter block {parameter_block}, outside the file"
                )
            f.seek((parameter_block - 1) * 512)
            parameter_header = f.read(4)
            n_blocks = parameter_header[2] if len(parameter_header) == 4 else 0
            section = parameter_header + f.read(max(0, n_blocks * 512 - 4))
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror or exc}") from None
    processor = parameter_header[3]
    if processor not in (84, 85, 86):
        raise RecordingError(
            f"{path}: unknown C3D processor type {processor} (valid: 84 Intel, 85 DEC, 86 MIPS)"
        )
    endian = ">" if processor == 86 else "<"
    _check_parameters(path, section, n_blocks, endian)
    (n_points, n_analog, first, last, _gap) = struct.unpack(endian + "5H", header[2:12])
    if processor == 85:
        scale = float(_dec_floats(np.frombuffer(header[12:16], dtype="<u4"))[0])
    else:
        (scale,) = struct.unpack(endian + "f", header[12:16])
    (data_start,) = struct.unpack(endian + "H", header[16:18])
    if data_start < 2 or (data_start - 1) * 512 > size:
        raise RecordingError(
            f"{path}: C3D data section starts at block {data_start}, outside the file"
        )
    return _Header(header, processor, n_points, n_analog, first, last, scale, data_start)


def _check_parameters(path: Path, section: bytes, n_blocks: int, endian: str) -> None:
    """Walk the parameter section (C3D spec): every entry must lie inside it and be well formed."""
    if n_blocks < 1 or len(section) < n_blocks * 512:
        raise RecordingError(
            f"{path}: the parameter section announces {n_blocks} block(s) but the file ends first"
        )
    end = len(section)
    at = 4
    while at + 2 <= end:
        n_chars = abs(struct.unpack_from("b", section, at)[0])
        if n_chars == 0:
            return
        entry_id = struct.unpack_from("b", section, at + 1)[0]
        name = section[at + 2 : at + 2 + n_chars]
        if len(name) < n_chars or not all(32 < c < 127 for c in name):
            raise RecordingError(
                f"{path}: malformed C3D parameter name at byte {at} of the section"
            )
        offset_at = at + 2 + n_chars
        if offset_at + 2 > end:
            raise RecordingError(f"{path}: C3D parameter section overruns at byte {offset_at}")
        (offset,) = struct.unpack_from(endian + "h", section, offset_at)
        following = offset_at + offset if offset > 0 else end
        if offset < 0 or following > end:
            raise RecordingError(
                f"{path}: C3D parameter {name.decode()!r} points outside the parameter section"
            )
        if entry_id > 0:  # a parameter: type, dimensions, data must fit before the next entry
            body = offset_at + 2
            if body + 2 > following:
                raise RecordingError(f"{path}: C3D parameter {name.decode()!r} is cut short")
            kind, n_dims = struct.unpack_from("bB", section, body)
            if kind not in (-1, 1, 2, 4) or n_dims > 7 or body + 2 + n_dims > following:
                raise RecordingError(
                    f"{path}: C3D parameter {name.decode()!r} has a bad type or shape"
                )
            dims = section[body + 2 : body + 2 + n_dims]
            size = abs(kind) * math.prod(dims)
            if body + 2 + n_dims + size > following:
                raise RecordingError(
                    f"{path}: C3D parameter {name.decode()!r} holds more data than its entry has room for"
                )
        if offset == 0:
            return
        at = following


def _text(values: object) -> list[str]:
    return [str(v).strip() for v in np.atleast_1d(np.asarray(values, dtype=object)).ravel()]


def _dec_floats(words: NDArray[np.uint32]) -> NDArray[np.float32]:
    """DEC (VAX F) floats, read as little-endian 32-bit words, as IEEE floats: the 16-bit halves
    swapped and the exponent's bias 2 larger (the ``c3d`` package's ``DEC_to_IEEE``)."""
    return ((words << 16) | (words >> 16)).view("<f4") / np.float32(4.0)


@dataclass(frozen=True)
class _Layout:
    """Where a C3D file's frames lie and how their words read (C3D spec, data section)."""

    offset: int  # byte of the first frame
    dtype: str  # one word: "<f4", ">f4", "<i2", ">i2", or "dec" (DEC floats)
    scale: float  # coordinates per stored unit: 1 for floats, POINT:SCALE for integers
    words: int  # words per frame: 4 per point (x, y, z, residual), then the analog samples
    n_points: int

    @property
    def word_bytes(self) -> int:
        return 2 if self.dtype.endswith("i2") else 4


@dataclass(frozen=True)
class C3dFile(_Frames):
    """A C3D file opened for reading: its metadata, and its frames read on demand in pieces
    (``frames``), so that an hour of capture never has to be in memory at once."""

    labels: tuple[str, ...]
    rate: float  # [Hz]
    first_frame: int  # 1-based
    n_frames: int
    units: str
    events: tuple[Event, ...]
    computed: frozenset[str]
    source: str
    layout: _Layout

    def frames(self, start: int = 0, stop: int | None = None) -> Recording:
        """Data indices ``start`` to ``stop`` (exclusive) as a ``Recording`` in [m]."""
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        start = max(0, min(start, stop))
        layout, n = self.layout, stop - start
        raw = np.fromfile(
            self.source,
            dtype="<u4" if layout.dtype == "dec" else layout.dtype,
            count=n * layout.words,
            offset=layout.offset + start * layout.words * layout.word_bytes,
        )
        if raw.size < n * layout.words:
            raise RecordingError(f"{self.source}: the data section ends before frame {stop}")
        if layout.dtype == "dec":
            raw = _dec_floats(raw)
        block = raw.reshape(n, layout.words)[:, : 4 * layout.n_points].reshape(n, -1, 4)
        xyz = block[..., :3].astype(np.float64) * (layout.scale * UNITS[self.units.lower()])
        xyz[block[..., 3] < 0] = np.nan  # a negative residual word marks a missing sample
        return Recording(
            self.labels,
            self.rate,
            self.first_frame + start,
            xyz,
            self.units,
            self.events,
            self.computed,
            self.source,
        )


def _parameters(path: Path, header: _Header, layout: _Layout) -> dict:
    """ezc3d's parameters of ``path``, parsed from a copy that holds its first frames only (the
    header says one; ezc3d may read a second, and finds zeros): ezc3d cannot skip the data, and
    would hold up to 65535 frames of it."""
    import ezc3d

    with path.open("rb") as f:
        head = bytearray(f.read(layout.offset))
        data = f.read(2 * layout.words * layout.word_bytes)
    struct.pack_into("<2s", head, 8, header.raw[6:8])  # last frame = first frame
    data += b"\0" * (-len(data) % 512 + 512)
    with tempfile.TemporaryDirectory(prefix="stepcast-c3d-") as folder:
        copy = Path(folder) / "head.c3d"
        copy.write_bytes(bytes(head) + data)
        return ezc3d.c3d(str(copy), extract_forceplat_data=False)["parameters"]


def _metadata(parameters: dict) -> dict[str, object]:
    """ezc3d's parameters -> plain Python."""
    point = parameters.get("POINT", {})
    labels = _text(point["LABELS"]["value"]) if "LABELS" in point else []
    units = (
        _text(point["UNITS"]["value"])[0]
        if "UNITS" in point and len(point["UNITS"]["value"])
        else ""
    )
    computed = set()
    for key in COMPUTED_POINT_GROUPS:
        if key in point:
            computed.update(_text(point[key]["value"]))
    events = []
    if "EVENT" in parameters and "TIMES" in parameters["EVENT"]:
        ev = parameters["EVENT"]
        times = np.asarray(ev["TIMES"]["value"], dtype=np.float64)
        times = (
            times.reshape(2, -1, order="F") if times.ndim == 1 else times
        )  # flat: min, s, min, s
        seconds = 60.0 * times[0] + times[1]
        ev_labels = _text(ev["LABELS"]["value"]) if "LABELS" in ev else [""] * len(seconds)
        contexts = _text(ev["CONTEXTS"]["value"]) if "CONTEXTS" in ev else [""] * len(seconds)
        events = [
            (
                ev_labels[i] if i < len(ev_labels) else "",
                contexts[i] if i < len(contexts) else "",
                t,
            )
            for i, t in enumerate(seconds.tolist())
        ]
    return {
        "labels": labels,
        "rate": float(np.atleast_1d(point["RATE"]["value"])[0]) if "RATE" in point else 0.0,
        "units": units,
        "computed": sorted(computed),
        "events": events,
        "trial_frames": _trial_frames(parameters),
    }


def _trial_frames(parameters: dict) -> int | None:
    """Frame count from TRIAL:ACTUAL_START/END_FIELD (two 16-bit words each), if present."""
    trial = parameters.get("TRIAL", {})
    try:
        start, end = (
            np.asarray(trial[key]["value"], dtype=np.int64).ravel()
            for key in ("ACTUAL_START_FIELD", "ACTUAL_END_FIELD")
        )
    except (KeyError, TypeError, ValueError):
        return None
    if len(start) < 2 or len(end) < 2:
        return None
    first = int(start[0] & 0xFFFF) + 65536 * int(start[1])
    last = int(end[0] & 0xFFFF) + 65536 * int(end[1])
    return last - first + 1 if last >= first else None


def open_c3d(path: Path | str) -> C3dFile:
    """Open a C3D file: labels, rate, first frame, units (converted to m), events; its frames
    are read by ``C3dFile.frames``. Past frame 65535, which the header's 16 bits cannot count,
    TRIAL:ACTUAL_START/END_FIELD say how long the file is (as Vicon writes them).

    Raises:
        RecordingError: the file is missing, malformed, has no points, or unknown units.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    header = _check_header(path)
    endian = ">" if header.processor == 86 else "<"
    words = 4 * header.n_points + header.n_analog
    if header.processor == 85 and header.scale < 0:
        dtype = "dec"
    else:
        dtype = endian + ("f4" if header.scale < 0 else "i2")
    layout = _Layout(
        (header.data_start - 1) * 512,
        dtype,
        1.0 if header.scale < 0 else header.scale,
        words,
        header.n_points,
    )
    try:
        raw = _metadata(_parameters(path, header, layout))
    except Exception as exc:  # ezc3d's own, or numpy's on what it returned: the file is bad
        raise RecordingError(
            f"{path}: not a readable C3D file ({type(exc).__name__}: {exc})"
        ) from None
    labels: list[str] = raw["labels"]  # type: ignore[assignment]
    n_frames = max(0, header.last - header.first + 1)
    trial = raw["trial_frames"]
    if trial is not None and trial > n_frames:  # past frame 65535, which the header cannot count
        n_frames = trial  # type: ignore[assignment]
    if not labels or header.n_points == 0 or n_frames == 0:
        raise RecordingError(f"{path}: the file holds no 3D points")
    needed = layout.offset + n_frames * words * layout.word_bytes
    if path.stat().st_size < needed:
        raise RecordingError(
            f"{path}: truncated C3D file: {path.stat().st_size} bytes, but it announces "
            f"{n_frames} frames needing {needed}"
        )
    units = str(raw["units"])
    if units.lower() not in UNITS:
        raise RecordingError(f"{path}: unknown POINT:UNITS {units!r}; valid: {', '.join(UNITS)}")
    rate = float(raw["rate"])  # type: ignore[arg-type]
    if not (math.isfinite(rate) and rate > 0):
        raise RecordingError(f"{path}: POINT:RATE {rate!r} is not a positive frame rate")
    return C3dFile(
        labels=tuple(labels),
        rate=rate,
        first_frame=header.first,
        n_frames=n_frames,
        units=units,
        events=tuple(Event(*e) for e in raw["events"]),  # type: ignore[union-attr]
        computed=frozenset(raw["computed"]),  # type: ignore[arg-type]
        source=str(path),
        layout=layout,
    )


def read_c3d(path: Path | str) -> Recording:
    """A whole C3D file in memory (``open_c3d`` reads it in pieces)."""
    return open_c3d(path).frames()


def parameter_offsets(section: bytes, endian: str = "<") -> dict[tuple[str, str], tuple[int, int]]:
    """Where each parameter's data lies in a parameter section: ``{(GROUP, NAME): (type, byte
    offset)}``; type as in the C3D spec (-1 char, 1 byte, 2 int16, 4 float)."""
    groups: dict[int, str] = {}
    found: dict[tuple[int, str], tuple[int, int]] = {}
    at = 4
    while at + 2 <= len(section):
        n_chars = abs(struct.unpack_from("b", section, at)[0])
        if n_chars == 0:
            break
        entry_id = struct.unpack_from("b", section, at + 1)[0]
        name = section[at + 2 : at + 2 + n_chars].decode("ascii").upper()
        offset_at = at + 2 + n_chars
        (offset,) = struct.unpack_from(endian + "h", section, offset_at)
        if entry_id < 0:
            groups[-entry_id] = name
        else:
            kind, n_dims = struct.unpack_from("bB", section, offset_at + 2)
            found[(entry_id, name)] = (kind, offset_at + 4 + n_dims)
        if offset == 0:
            break
        at = offset_at + offset
    return {(groups.get(g, ""), name): where for (g, name), where in found.items()}


def _integer_parameter(c3d, group: str, name: str, words: list[int]) -> None:
    """Add a parameter of 16-bit integers, the C3D format's type for it (ezc3d's
    ``add_parameter`` makes every number a float); words above 32767 keep their bits."""
    from ezc3d import ezc3d as types  # the SWIG module holds the type codes

    c3d.add_parameter(group, name, [float(w) for w in words])
    parameter = c3d["parameters"][group][name]
    parameter["type"] = types.INT
    parameter["value"] = np.array([w - 65536 if w > 32767 else w for w in words], dtype=int)


class C3dStream:
    """A C3D file of marker trajectories written frame by frame (units mm, float data).

    The header and parameter section are ezc3d's for the same labels and rate, with the fields
    that count frames set for ``n_frames`` (header, POINT:FRAMES, TRIAL:ACTUAL_END_FIELD, ezc3d's
    ROTATION:DATA_START); the frames follow as they arrive. The bytes equal those ezc3d writes
    for the whole array at once (a test pins this), without ever holding the whole array.
    """

    def __init__(
        self,
        path: Path,
        n_frames: int,
        rate: float,
        labels: list[str] | None = None,
        descriptions: list[str] | None = None,
        first_frame: int = FIRST_FRAME,
    ) -> None:
        labels = labels if labels is not None else marker_labels()
        if descriptions is None:
            descriptions = [group for group, (_, _, pos) in MARKER_GROUPS.items() for _ in pos]
        if len(labels) != len(descriptions):
            raise InvalidConfigError(f"{len(labels)} labels need as many descriptions")
        if n_frames < 1:
            raise InvalidConfigError(f"a C3D file needs at least one frame; got {n_frames}")
        self.path = Path(path)
        self.n_frames, self.n_markers = n_frames, len(labels)
        self.written = 0
        header = self._header(labels, descriptions, rate, first_frame)
        self.f = self.path.open("wb")
        self.f.write(header)

    def _header(
        self, labels: list[str], descriptions: list[str], rate: float, first_frame: int
    ) -> bytes:
        import ezc3d

        c3d = ezc3d.c3d()
        c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = list(labels)
        c3d["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = list(descriptions)
        c3d.add_parameter("POINT", "UNITS", ["mm"])
        c3d["data"]["points"] = np.ones((4, self.n_markers, 1))
        c3d["header"]["points"]["first_frame"] = first_frame - 1  # ezc3d's header counts from 0
        # The header counts frames in 16 bits; like Vicon, say the true span in TRIAL (low and
        # high 16-bit words), which readers need past frame 65535.
        last_frame = first_frame + self.n_frames - 1
        for name in ("ACTUAL_START_FIELD", "ACTUAL_END_FIELD"):  # the end is patched below
            _integer_parameter(c3d, "TRIAL", name, [first_frame & 0xFFFF, first_frame >> 16])
        fd, name = tempfile.mkstemp(prefix=".c3d-header.", suffix=".tmp.c3d", dir=self.path.parent)
        os.close(fd)
        try:
            c3d.write(name)
            template = bytearray(Path(name).read_bytes())
        finally:
            os.unlink(name)
        data_start = struct.unpack_from("<H", template, 16)[0]
        header = template[: (data_start - 1) * 512]
        struct.pack_into("<H", header, 8, min(last_frame, 65535))
        section = bytes(header[512:])
        where = parameter_offsets(section)
        frame_bytes = 16 * self.n_markers
        patches = {
            ("POINT", "FRAMES"): [min(self.n_frames, 65535)],
            ("TRIAL", "ACTUAL_END_FIELD"): [last_frame & 0xFFFF, last_frame >> 16],
            ("ROTATION", "DATA_START"): [
                min(data_start + -(-self.n_frames * frame_bytes // 512), 32767)
            ],
        }
        for key, values in patches.items():
            if key not in where:
                continue
            kind, at = where[key]
            code = {2: "<H", 4: "<f"}[kind]
            for i, value in enumerate(values):
                struct.pack_into(code, header, 512 + at + i * struct.calcsize(code), value)
        return bytes(header)

    def add(self, markers: NDArray[np.float64]) -> None:
        """Append frames: shape (n, n_markers, 3) in [m]; NaN marks a missing sample."""
        n = len(markers)
        if markers.shape[1:] != (self.n_markers, 3) or self.written + n > self.n_frames:
            raise InvalidConfigError(
                f"frames of shape {markers.shape} after {self.written} of {self.n_frames} frames "
                f"of {self.n_markers} markers"
            )
        block = np.zeros((n, self.n_markers, 4), dtype="<f4")
        block[..., :3] = markers * 1000.0
        self.f.write(block.tobytes())
        self.written += n

    def close(self) -> None:
        """Pad the data to whole 512-byte blocks, as ezc3d does, and close the file."""
        try:
            if self.written != self.n_frames:
                raise InvalidConfigError(
                    f"C3D file announced {self.n_frames} frames but got {self.written}"
                )
            size = self.f.tell()
            self.f.write(b"\0" * (-size % 512))
        finally:
            self.f.close()

    def __enter__(self) -> C3dStream:
        return self

    def __exit__(self, *exc: object) -> None:
        if exc[0] is None:
            self.close()
        else:
            self.f.close()


def write_c3d(
    path: Path,
    markers: NDArray[np.float64],
    rate: float,
    labels: list[str] | None = None,
    descriptions: list[str] | None = None,
    first_frame: int = FIRST_FRAME,
) -> Path:
    """Write marker trajectories as a C3D file (units mm), atomically.

    Args:
        path: the file to write.
        markers: shape (n_frames, n_markers, 3) in [m]; NaN marks a missing sample.
        rate: frames per second [Hz].
        labels: one per marker; stepcast's robot labels by default.
        descriptions: one per marker (the body part); stepcast's groups by default.
        first_frame: 1-based number of the first frame.
    """
    n_frames, n_markers, _ = markers.shape
    if labels is not None and len(labels) != n_markers:
        raise InvalidConfigError(f"{n_markers} markers need as many labels and descriptions")
    with atomic_file(Path(path)) as tmp:
        with C3dStream(tmp, n_frames, rate, labels, descriptions, first_frame) as stream:
            if stream.n_markers != n_markers:
                raise InvalidConfigError(
                    f"{n_markers} markers need as many labels and descriptions"
                )
            stream.add(markers)
    return Path(path)
