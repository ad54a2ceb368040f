"""Outputs that appear whole or not at all, and never at the cost of what stepcast did not write.

Every directory stepcast writes holds a marker, ``.stepcast-output.json``, listing the files and
folders it wrote. An existing output is replaced only when it is stepcast's own: everything in it
is listed by its marker (or by the marker of a folder inside it), or is a file stepcast signed;
anything else (a file, a folder, a link) raises ``OutputError`` and is left untouched. An empty
folder of the user's is used as it is, its mode and owner kept. Files are stepcast's own when
they carry its signature: Parquet schema metadata, a PNG/GIF/MP4 comment, or, for JSON (text
anyone can type), a ``signature`` field holding the SHA-256 of the rest of the document
(``written_by_stepcast``).

``claim_output`` is the check the CLI runs before any work: the path must be writable, an
existing output of stepcast's own is replaced only with ``force``, and the run takes the output's
lock (``.NAME.stepcast-lock`` beside it, an ``flock`` the kernel drops when the process ends, a
SIGKILL included), so that two runs never write one output; ``holding_claims`` releases them.
Temporary names carry the pid of their run, so that the next run on the output removes what a
dead one left.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from stepcast import interrupts
from stepcast.errors import OutputError

MARKER = ".stepcast-output.json"
#: The signature stepcast writes into its files' own metadata (Parquet, PNG, GIF, MP4).
SIGNATURE = "written by stepcast"


def _entries(directory: Path) -> tuple[list[str], list[str], list[str]]:
    """Files, folders and links under ``directory`` (relative paths), links not followed."""
    files, folders, links = [], [], []
    for root, dirs, names in os.walk(directory):
        here = Path(root).relative_to(directory)
        for name in dirs:
            (links if (Path(root) / name).is_symlink() else folders).append(str(here / name))
        for name in names:
            (links if (Path(root) / name).is_symlink() else files).append(str(here / name))
    return sorted(files), sorted(folders), sorted(links)


def _manifest(directory: Path) -> dict[str, list[str]]:
    files, folders, _ = _entries(directory)
    return {"files": files, "folders": folders}


def _listed(directory: Path) -> tuple[set[str], set[str]] | None:
    """The files and folders ``directory``'s marker lists (folders: also every listed file's
    parents, which markers before the folder list implied), or None without a readable one."""
    try:
        doc = json.loads((directory / MARKER).read_text(encoding="utf-8"))
        files = {str(f) for f in doc["files"]}
        folders = {str(f) for f in doc.get("folders", [])}
    except (OSError, ValueError, KeyError, TypeError):
        return None
    folders |= {str(parent) for f in files for parent in Path(f).parents if str(parent) != "."}
    return files | {MARKER}, folders


def _foreign_entries(directory: Path) -> list[str]:
    """What in ``directory`` stepcast did not write: everything no marker in it lists (a folder
    of stepcast's inside it answers for its own entries), unless it is a file stepcast signed;
    every link. Everything, when ``directory`` has no marker."""
    files, folders, links = _entries(directory)
    own_files: set[str] = set()
    own_folders: set[str] = set()
    for folder in ["", *folders]:
        listed = _listed(directory / folder)
        if listed is None:
            continue
        prefix = Path(folder)
        own_files |= {str(prefix / f) for f in listed[0]}
        own_folders |= {str(prefix / f) for f in listed[1]} | ({folder} if folder else set())
    foreign = [f for f in files if f not in own_files and not written_by_stepcast(directory / f)]
    foreign += [f"{d}/" for d in folders if d not in own_folders]
    return sorted(foreign + [f"{link} (a link)" for link in links])


def _make_parents(path: Path) -> list[Path]:
    """Create ``path``'s missing parents; returns those it made, innermost first."""
    made = [p for p in path.parents if not p.exists()][::-1]
    for parent in made:
        try:
            parent.mkdir()
        except FileExistsError:
            pass
    return made[::-1]


def _remove_made(made: list[Path]) -> None:
    """Remove the folders ``_make_parents`` made, where still empty (a failed run leaves none)."""
    for folder in made:
        try:
            folder.rmdir()
        except OSError:
            return


@contextmanager
def atomic_directory(target: Path) -> Iterator[Path]:
    """Yield an empty temporary directory that becomes ``target`` only if the block succeeds.

    On any exception (an interrupt included) the temporary directory, and any parent folder made
    for it, is removed and ``target`` left as it was. An existing ``target`` of stepcast's own is
    replaced; an empty folder that is not is used as it is (the output's entries moved into it,
    its mode and owner kept).

    Raises:
        OutputError: ``target`` holds files stepcast did not write, or is not a directory.
    """
    target = Path(os.path.abspath(target))  # "." has no name to put a temporary beside
    _check_replaceable_directory(target)
    made = _make_parents(target)
    tmp = None
    try:
        with interrupts.deferred():  # made and named whole, so that the cleanup below knows it
            tmp = Path(tempfile.mkdtemp(prefix=_temporary_prefix(target.name), suffix=".tmp",
                                        dir=target.parent))  # fmt: skip
            tmp.chmod(0o777 & ~_umask())  # mkdtemp makes it private; mkdir's would not be
        yield tmp
        marker = {"written_by": "stepcast", **_manifest(tmp)}
        (tmp / MARKER).write_text(json.dumps(marker, indent=1) + "\n", encoding="utf-8")
        with interrupts.deferred():  # the swap happens whole: an interrupt waits for it
            if target.is_dir() and not written_by_stepcast(target) and not any(target.iterdir()):
                for entry in sorted(tmp.iterdir(), key=lambda e: e.name == MARKER):  # marker last
                    entry.rename(target / entry.name)
                tmp.rmdir()
            elif target.exists():
                _check_replaceable_directory(target)  # again: it may have changed meanwhile
                old = target.with_name(f"{_temporary_prefix(target.name)}old.tmp")
                target.rename(old)
                tmp.rename(target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                tmp.rename(target)
    except BaseException:
        with interrupts.deferred():
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
            _remove_made(made)
        raise


def _temporary_prefix(name: str) -> str:
    """The start of a temporary's name beside the output ``name``: it carries this run's pid, so
    that a later run can tell a dead run's left-over (``remove_left_overs``)."""
    return f".{name}.{os.getpid()}-"


def remove_left_overs(path: Path) -> list[Path]:
    """Remove the temporaries of runs that are gone beside the output ``path`` (call it holding
    ``path``'s lock); returns what it removed."""
    path = Path(os.path.abspath(path))
    stem, suffix = (path.stem, path.suffix) if path.suffix else (path.name, "")
    pattern = re.compile(
        rf"^\.(?:{re.escape(path.name)}|{re.escape(stem)})\.(\d+)-.*\.tmp{re.escape(suffix)}$"
    )
    removed = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = pattern.match(entry.name)
        if match is None or interrupts.alive(int(match.group(1))):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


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
    target = Path(os.path.abspath(target))
    made = _make_parents(target)
    tmp = None
    try:
        with interrupts.deferred():  # made and named whole, so that the cleanup below knows it
            # keep the suffix last: some writers (ezc3d) append their own suffix to names without it
            fd, name = tempfile.mkstemp(
                prefix=_temporary_prefix(target.stem), suffix=f".tmp{target.suffix}",
                dir=target.parent,
            )  # fmt: skip
            os.close(fd)
            tmp = Path(name)
            tmp.chmod(0o666 & ~_umask())
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with interrupts.deferred():
            if tmp is not None:
                tmp.unlink(missing_ok=True)
            _remove_made(made)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


SIGNATURE_FIELD = "signature"  # of a JSON document stepcast wrote (``json_signature``)


def json_signature(doc: dict) -> str:
    """The signature of a JSON document: SHA-256 of ``SIGNATURE`` and the document without its
    ``SIGNATURE_FIELD``, key-sorted. Nobody types it by accident, as anyone can a format name."""
    rest = {k: v for k, v in doc.items() if k != SIGNATURE_FIELD}
    text = SIGNATURE + json.dumps(rest, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def write_json(path: Path, data: object) -> None:
    """Write ``data`` as indented, key-sorted JSON (the same data give the same bytes), atomically;
    a document (a dict) gets its ``SIGNATURE_FIELD``."""
    if isinstance(data, dict):
        data = {**data, SIGNATURE_FIELD: json_signature(data)}
    with atomic_file(Path(path)) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")


TOML_SIGNATURE = "# signature: "  # the last line of a TOML file stepcast wrote (``write_toml``)


def _toml_signature(body: str) -> str:
    return hashlib.sha256((SIGNATURE + body).encode("utf-8")).hexdigest()


def write_toml(path: Path, text: str) -> None:
    """Write a TOML document atomically, its last line a comment that signs it as stepcast's."""
    with atomic_file(Path(path)) as tmp:
        tmp.write_text(f"{text}{TOML_SIGNATURE}{_toml_signature(text)}\n", encoding="utf-8")


def written_by_stepcast(path: Path) -> bool:
    """Whether stepcast wrote ``path`` (a directory with its marker, or a file it signed)."""
    path = Path(path)
    if path.is_dir():
        return (path / MARKER).is_file()
    if not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            head = f.read(8)
        suffix = _kind(head) or path.suffix.lower()
        if suffix == ".parquet":
            import pyarrow.parquet as pq

            metadata = pq.read_schema(path).metadata or {}
            return metadata.get(b"stepcast") == SIGNATURE.encode()
        if suffix == ".toml":
            text = path.read_text(encoding="utf-8")
            body, _, last = text.rstrip("\n").rpartition("\n")
            return last == f"{TOML_SIGNATURE}{_toml_signature(body + chr(10))}"
        if suffix == ".json":
            doc = json.loads(path.read_text(encoding="utf-8"))
            return isinstance(doc, dict) and doc.get(SIGNATURE_FIELD) == json_signature(doc)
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


def _kind(head: bytes) -> str | None:
    """A file's kind from its first bytes (whatever its name), as a suffix."""
    if head.startswith(b"PAR1"):
        return ".parquet"
    if head.startswith(b"\x89PNG"):
        return ".png"
    if head.startswith(b"GIF8"):
        return ".gif"
    if head.lstrip()[:1] in (b"{", b"["):
        return ".json"
    return None


def claim_output(
    path: Path, kind: str, force: bool = False, inputs: Iterable[Path] = (), wait: bool = False
) -> Path:
    """Check, before any work, that stepcast may write the output ``path``, and take its lock.

    Args:
        kind: ``"directory"`` or ``"file"``.
        force: replace an earlier output of stepcast's own.
        inputs: the job's inputs, which an output must never be.
        wait: wait for another run writing ``path`` to end, rather than refuse.

    The lock is held until ``release_claims`` (``holding_claims``); the temporaries of dead runs
    beside ``path`` are removed once it is taken.

    Raises:
        OutputError: with one line saying what is wrong and what would be valid.
    """
    text = str(path)
    if not text.strip() or text != text.strip():
        raise OutputError(f"--out {text!r} is not a usable path; give a file or directory name")
    try:
        where = Path(os.path.abspath(path))
        if where.parent.is_dir():
            _lock(where, text, wait)
            remove_left_overs(where)
        return _claim(Path(path), text, kind, force, inputs)
    except OutputError:  # an OSError too, and already one line
        raise
    except OSError as exc:  # a name too long, a loop of links, no permission to look
        raise OutputError(f"--out {text!r} cannot be used: {exc.strerror or exc}") from None


_HELD: dict[Path, int] = {}  # the lock files this process holds, and their descriptors


def _lock(path: Path, text: str, wait: bool) -> None:
    """Take ``path``'s lock (``.NAME.stepcast-lock`` beside it), or refuse naming its holder."""
    lock = path.with_name(f".{path.name}.stepcast-lock")
    said = False
    while lock not in _HELD:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            if not wait:
                raise OutputError(
                    f"another stepcast run (pid {owner}) is writing {text!r}; wait for it to end, "
                    "or pass --wait"
                ) from None
            if not said:
                print(
                    f"stepcast: waiting for the run (pid {owner}) writing {text!r}", file=sys.stderr
                )
                said = True
            time.sleep(0.2)
            continue
        try:  # its last holder may have removed it between our open and our lock: take the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD[lock] = fd


def release_claims() -> None:
    """Release every output lock this process took (removing the lock files first)."""
    for lock, fd in list(_HELD.items()):
        try:
            lock.unlink()
        except OSError:
            pass
        os.close(fd)
        del _HELD[lock]


@contextmanager
def holding_claims() -> Iterator[None]:
    """The outputs claimed inside stay locked until the block ends (``cli.main``)."""
    try:
        yield
    finally:
        release_claims()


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
            if not empty and _inside(Path.cwd(), path):
                raise OutputError(
                    f"--out {text!r} is the folder you are in, or holds it; stepcast replaces an "
                    "output whole: give another path, or run from elsewhere"
                )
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


def lock_output(path: Path, wait: bool = False) -> None:
    """Take ``path``'s lock (as ``claim_output`` does) for an output with rules of its own (a
    study folder, resumed), and check that stepcast can write there."""
    where = Path(os.path.abspath(path))
    if where.is_dir():
        _probe(where, where)
    else:
        _check_writable(where)
    if where.parent.is_dir():
        _lock(where, str(path), wait)


def _probe(path: Path, folder: Path) -> None:
    try:
        probe = tempfile.mkdtemp(prefix=".stepcast-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(
            f"--out {str(path)!r} is not writable: cannot create anything in {str(folder)!r} "
            f"({exc.strerror or exc})"
        ) from None
    os.rmdir(probe)


def _check_writable(path: Path) -> None:
    """The nearest existing ancestor must be a directory in which stepcast can create entries."""
    parent = path.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"--out {str(path)!r}: {str(parent)!r} is not a directory")
    _probe(path, parent)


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
