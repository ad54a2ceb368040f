"""Marker groups: which labels form the head, hip, left-foot and right-foot groups (DESIGN 5.2).

A group map is a small TOML file (``docs/motion-capture.md``); stepcast's own recordings need none.
Each oriented group names a forward axis: from the centroid of some of its markers to the centroid
of others, with an optional ``yaw_offset_deg``, the yaw of that axis in the body's own frame.

.. code-block:: toml

    [hip]
    markers = ["LASI", "RASI", "SACR"]
    forward = { from = ["SACR"], to = ["LASI", "RASI"] }
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stepcast.errors import RecordingError
from stepcast.mocap.c3d import Recording
from stepcast.robot.markers import MARKER_GROUPS

GROUP_NAMES: tuple[str, ...] = ("head", "hip", "left_foot", "right_foot")
REQUIRED: tuple[str, ...] = ("hip", "left_foot", "right_foot")
ORIENTED: tuple[str, ...] = ("hip", "left_foot", "right_foot")


@dataclass(frozen=True)
class MarkerGroup:
    """One rigid group of markers."""

    name: str
    labels: tuple[str, ...]
    forward_from: tuple[str, ...] = ()
    forward_to: tuple[str, ...] = ()
    yaw_offset: float = 0.0  # yaw of the from->to axis in the body's frame [rad]


@dataclass(frozen=True)
class GroupIndex:
    """A group resolved against one recording: column indices into ``Recording.points``."""

    name: str
    markers: np.ndarray  # (k,)
    forward_from: np.ndarray
    forward_to: np.ndarray
    yaw_offset: float


@dataclass(frozen=True)
class GroupMap:
    groups: dict[str, MarkerGroup]

    @classmethod
    def stepcast(cls) -> GroupMap:
        """The groups of stepcast's robots; axes from heel-side to toe-side markers."""
        axes = {"hip": ((0, 1), (2,)), "left_foot": ((0,), (1,)), "right_foot": ((0,), (1,))}
        groups = {}
        for name, (prefix, _, positions) in MARKER_GROUPS.items():
            labels = tuple(f"{prefix}{i + 1}" for i in range(len(positions)))
            if name in axes:
                src, dst = axes[name]
                p = np.asarray(positions)
                d = p[list(dst)].mean(axis=0) - p[list(src)].mean(axis=0)
                groups[name] = MarkerGroup(
                    name,
                    labels,
                    tuple(labels[i] for i in src),
                    tuple(labels[i] for i in dst),
                    yaw_offset=math.atan2(d[1], d[0]),
                )
            else:
                groups[name] = MarkerGroup(name, labels)
        return cls(groups)

    @classmethod
    def from_toml(cls, path: Path | str) -> GroupMap:
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise RecordingError(f"group map {str(path)!r} does not exist") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise RecordingError(f"group map {str(path)!r} is not valid TOML: {exc}") from None
        unknown = sorted(set(data) - set(GROUP_NAMES))
        if unknown:
            raise RecordingError(
                f"group map {str(path)!r}: unknown group(s) {', '.join(unknown)}; valid: "
                f"{', '.join(GROUP_NAMES)}"
            )
        groups = {}
        for name, table in data.items():
            where = f"group map {str(path)!r} [{name}]"
            if not isinstance(table, dict) or not _labels(table.get("markers")):
                raise RecordingError(f'{where}: needs markers = ["LABEL", ...]')
            labels = _labels(table["markers"])
            forward = table.get("forward", {})
            src, dst = _labels(forward.get("from", [])), _labels(forward.get("to", []))
            if name in ORIENTED and not (src and dst):
                raise RecordingError(f"{where}: needs forward = {{ from = [...], to = [...] }}")
            outside = sorted(set(src + dst) - set(labels))
            if outside:
                raise RecordingError(f"{where}: forward names {', '.join(outside)}, not in markers")
            offset = table.get("yaw_offset_deg", 0.0)
            if not isinstance(offset, int | float) or not math.isfinite(offset):
                raise RecordingError(f"{where}: yaw_offset_deg must be a number of degrees")
            groups[name] = MarkerGroup(name, labels, src, dst, math.radians(offset))
        missing = [g for g in REQUIRED if g not in groups]
        if missing:
            raise RecordingError(
                f"group map {str(path)!r} lacks group(s) {', '.join(missing)}; required: "
                f"{', '.join(REQUIRED)}"
            )
        return cls(groups)

    def resolve(self, recording: Recording) -> dict[str, GroupIndex]:
        """Column indices of every group in ``recording``; errors name what is missing."""
        where = {label: i for i, label in enumerate(recording.labels)}
        resolved = {}
        for name, group in self.groups.items():
            missing = [label for label in group.labels if label not in where]
            if missing:
                markers = [lbl for lbl in recording.labels if lbl not in recording.computed]
                raise RecordingError(
                    f"{recording.source}: group {name} needs label(s) {', '.join(missing)}, which the "
                    f"recording lacks; its marker labels are: {', '.join(markers)}"
                )
            computed = [label for label in group.labels if label in recording.computed]
            if computed:
                raise RecordingError(
                    f"{recording.source}: group {name} names computed point(s) {', '.join(computed)}, "
                    "not markers"
                )
            resolved[name] = GroupIndex(
                name,
                np.array([where[label] for label in group.labels]),
                np.array([where[label] for label in group.forward_from], dtype=np.int64),
                np.array([where[label] for label in group.forward_to], dtype=np.int64),
                group.yaw_offset,
            )
        return resolved


def _labels(value: object) -> tuple[str, ...]:
    if isinstance(value, list) and all(isinstance(v, str) and v for v in value):
        return tuple(value)
    return ()
