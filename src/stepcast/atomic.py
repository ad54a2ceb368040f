"""Outputs that appear whole or not at all, and never at the cost of what stepcast did not write.

Every directory stepcast writes holds a marker, ``.stepcast-output.json``, listing the files it
wrote. An existing output is replaced only when it is empty or stepcast's own (the marker is there
and the directory holds nothing the marker does not list); anything else raises ``OutputError``
and is left untouched. Files are stepcast's own when their format says so (Parquet schema
metadata, a JSON ``format`` field, a PNG/GIF comment; ``written_by_stepcast``).

``claim_output`` is the check the CLI runs before any work: the path must be writable, and an
existing output of stepcast's own is replaced only with ``force``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from stepcast import interrupts
from stepcast.errors import OutputError

MARKER = ".stepcast-output.json"
#: The signature stepcast writes into its files' own metadata (Parquet, PNG, GIF, MP4).
SIGNATURE = "written by stepcast"


def _manifest(directory: Path) -> list[str]:
    return sorted(str(p.relative_to(directory)) for p in directory.rglob("*") if not p.is_dir())


def _foreign_entries(directory: Path) -> list[str]:
    """What in ``directory`` stepcast did not write (everything, when it has no marker)."""
    entries = _manifest(directory)
    try:
        listed = json.loads((directory / MARKER).read_text(encoding="utf-8"))["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return entries
    own = set(listed) | {MARKER}
    return [e for e in entries if e not in own]


@contextmanager
def atomic_directory(target: Path) -> Iterator[Path]:
    """Yield an empty temporary directory that replaces ``target`` only if the block succeeds.

    On any exception (an interrupt included) the temporary directory is removed and ``target`` is
    left as it was. An existing ``target`` is replaced only if it is empty or stepcast's own.

    Raises:
        OutputError: ``target`` holds files stepcast did not write, or is not a directory.
    """
    target = Path(target)
    _check_replaceable_directory(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with interrupts.deferred():  # made and named whole, so that the cleanup below knows it
            tmp = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
            )
            tmp.chmod(0o777 & ~_umask())  # mkdtemp makes it private; mkdir's would not be
        yield tmp
        marker = {"written_by": "stepcast", "files": _manifest(tmp)}
        (tmp / MARKER).write_text(json.dumps(marker, indent=1) + "\n", encoding="utf-8")
        with interrupts.deferred():  # the swap happens whole: an interrupt waits for it
            if target.exists():
                _check_replaceable_directory(target)  # again: it may have changed meanwhile
                old = target.with_name(f".{target.name}.old-{os.getpid()}.tmp")
                target.rename(old)
                tmp.rename(target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                tmp.rename(target)
    except BaseException:
        if tmp is not None:
            with interrupts.deferred():
                shutil.rmtree(tmp, ignore_errors=True)
        raise


def _check_replaceable_directory(target: Path) -> None:
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise OutputError(f"{str(target)!r} exists and is not a directory; choose another path")
    if target.is_dir():
        foreign = _foreign_entries(target)
        if foreign:
            raise OutputError(
                f"{str(target)!r} holds files stepcast did not write ({foreign[0]!r}"
                f"{f' and {len(foreign) - 1} more' if len(foreign) > 1 else ''}); stepcast never "
                "deletes them: choose a new or empty directory"
            )


@contextmanager
def atomic_file(target: Path, mode: str = "wb") -> Iterator[Path]:
    """Yield a temporary path beside ``target``; it is renamed onto ``target`` on success."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with interrupts.deferred():  # made and named whole, so that the cleanup below knows it
            # keep the suffix last: some writers (ezc3d) append their own suffix to names without it
            fd, name = tempfile.mkstemp(
                prefix=f".{target.stem}.", suffix=f".tmp{target.suffix}", dir=target.parent
            )
            os.close(fd)
            tmp = Path(name)
            tmp.chmod(0o666 & ~_umask())
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        if tmp is not None:
            with interrupts.deferred():
                tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: Path, data: object) -> None:
    """Write ``data`` as indented, key-sorted JSON (the same data give the same bytes), atomically."""
    with atomic_file(Path(path)) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def written_by_stepcast(path: Path) -> bool:
    """Whether stepcast wrote ``path`` (a directory with its marker, or a file it signed)."""
    path = Path(path)
    if path.is_dir():
        return (path / MARKER).is_file()
    if not path.is_file():
        return False
    suffix = path.suffix.lower()
    try:
        if suffix == ".parquet":
            import pyarrow.parquet as pq

            metadata = pq.read_schema(path).metadata or {}
            return metadata.get(b"stepcast") == SIGNATURE.encode()
        if suffix == ".json":
            doc = json.loads(path.read_text(encoding="utf-8"))
            return isinstance(doc, dict) and str(doc.get("format", "")).startswith("stepcast-")
        if suffix in (".png", ".gif"):
            from PIL import Image

            with Image.open(path) as image:
                note = image.info.get("Software", image.info.get("comment", b""))
            return SIGNATURE in (note.decode() if isinstance(note, bytes) else str(note))
        if suffix == ".mp4":  # ffmpeg writes the comment into the moov atom, at the end
            with path.open("rb") as f:
                f.seek(max(0, path.stat().st_size - 65536))
                return SIGNATURE.encode() in f.read()
    except Exception:  # unreadable or not what its name says: not ours
        return False
    return False


def claim_output(path: Path, kind: str, force: bool = False, inputs: Iterable[Path] = ()) -> Path:
    """Check, before any work, that stepcast may write the output ``path``.

    Args:
        kind: ``"directory"`` or ``"file"``.
        force: replace an earlier output of stepcast's own.
        inputs: the job's inputs, which an output must never be.

    Raises:
        OutputError: with one line saying what is wrong and what would be valid.
    """
    text = str(path)
    if not text.strip() or text != text.strip():
        raise OutputError(f"--out {text!r} is not a usable path; give a file or directory name")
    try:
        return _claim(Path(path), text, kind, force, inputs)
    except OSError as exc:  # a name too long, a loop of links, no permission to look
        raise OutputError(f"--out {text!r} cannot be used: {exc.strerror or exc}") from None


def _claim(path: Path, text: str, kind: str, force: bool, inputs: Iterable[Path]) -> Path:
    for source in inputs:
        if Path(source).exists() and path.exists() and _same(path, Path(source)):
            raise OutputError(
                f"--out {text!r} is one of the inputs; stepcast never overwrites them"
            )
        if kind == "directory" and path.exists() and _inside(Path(source), path):
            raise OutputError(
                f"--out {text!r} holds the input {str(source)!r}; choose another path"
            )
    if path.exists() or path.is_symlink():
        if kind == "directory":
            _check_replaceable_directory(path)
            empty = not any(path.iterdir())
        else:
            if not path.is_file():
                raise OutputError(f"--out {text!r} exists and is not a file; choose another path")
            if not written_by_stepcast(path):
                raise OutputError(
                    f"--out {text!r} exists and stepcast did not write it; stepcast never "
                    "overwrites it: choose another name"
                )
            empty = False
        if not empty and not force:
            raise OutputError(
                f"--out {text!r} holds an earlier stepcast output; pass --force to replace it"
            )
    _check_writable(path)
    return path


def _same(a: Path, b: Path) -> bool:
    try:
        return a.samefile(b)
    except OSError:
        return False


def _inside(inner: Path, outer: Path) -> bool:
    try:
        inner.resolve().relative_to(outer.resolve())
    except (ValueError, OSError):
        return False
    return True


def _check_writable(path: Path) -> None:
    """The nearest existing ancestor must be a directory in which stepcast can create entries."""
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"--out {str(path)!r}: {str(parent)!r} is not a directory")
    try:
        probe = tempfile.mkdtemp(prefix=".stepcast-probe.", dir=parent)
    except OSError as exc:
        raise OutputError(
            f"--out {str(path)!r} is not writable: cannot create anything in {str(parent)!r} "
            f"({exc.strerror or exc})"
        ) from None
    os.rmdir(probe)


def write_table(frame, path: Path) -> Path:
    """Write a pandas table as Parquet, signed as stepcast's (schema metadata), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = signed_table(pa.Table.from_pandas(frame, preserve_index=False))
    with atomic_file(Path(path)) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def signed_table(table):
    """An Arrow table whose schema metadata says stepcast wrote it (``written_by_stepcast``)."""
    return table.replace_schema_metadata(
        {**(table.schema.metadata or {}), b"stepcast": SIGNATURE.encode()}
    )
