"""Ctrl-C and SIGTERM at chosen points of a job: it ends, its worker processes with it, and
nothing partial is left (no output, no temporary file, no Dask scratch folder). Each try runs
stepcast in its own process and signals it when a progress line or a first file appears."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pytest

#: A hang guard, not a timing: the promise (about 2 s) is measured in ``benchmarks``.
EXIT_DEADLINE = 30.0  # [s] from the signal to the process's exit
REACH_DEADLINE = 300.0  # [s] for the job to reach its point


@pytest.fixture(autouse=True)
def interrupts_not_ignored():
    """The jobs start as from an interactive shell, where Ctrl-C is not ignored: a test runner
    started in the background (``cmd &`` without job control, nohup) ignores SIGINT, and its
    children inherit that, so that stepcast rightly ignores SIGINT too and runs to the end."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _try(argv: list[str], tmp_path: Path, point: str, signum: int) -> None:
    """Run ``stepcast ARGV --out OUT``; when stderr says ``point`` (a progress line) or, for a
    ``point`` that starts with ``file:``, a file that matches its glob appears in the output's
    temporary folder, send ``signum``."""
    out, scratch = tmp_path / "work" / "out", tmp_path / "scratch"
    out.parent.mkdir()
    scratch.mkdir()
    process = subprocess.Popen(
        [sys.executable, "-m", "stepcast", *argv, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "STEPCAST_DEBUG": "", "TMPDIR": str(scratch)},
    )
    lines: list[str] = []
    reached = threading.Event()

    def read() -> None:
        for line in process.stderr:
            lines.append(line)
            if point in line:
                reached.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    waited = 0.0
    while not reached.is_set() and process.poll() is None and waited < REACH_DEADLINE:
        if point.startswith("file:") and list(out.parent.glob(f".{out.name}.*.tmp/{point[5:]}")):
            break
        reached.wait(0.02)
        waited += 0.02
    assert process.poll() is None, f"ended before {point!r}: {''.join(lines)}"
    children = psutil.Process(process.pid).children(recursive=True)
    process.send_signal(signum)
    code = process.wait(EXIT_DEADLINE)
    reader.join(5)
    err = "".join(lines)
    assert code == 128 + signum, err
    assert f"stopped by {signal.Signals(signum).name}" in err and "Traceback" not in err, err
    _, alive = psutil.wait_procs(children, timeout=5)
    assert not alive, f"processes left: {alive}"
    assert list(out.parent.iterdir()) == [], "partial output left"
    assert list(scratch.iterdir()) == [], "a temporary folder left"


REPRODUCE = ["reproduce", "--quick", "--workers", "2"]


@pytest.mark.parametrize(
    ("point", "signum"),
    [
        ("simulate: started", signal.SIGINT),  # the cluster has started
        ("file:sessions/ariane-1/session.json", signal.SIGTERM),  # the first session is written
        ("planning: started", signal.SIGINT),  # walkers and planners sent to the workers
    ],
)
def test_a_signal_stops_reproduce(tmp_path, point, signum):
    _try(REPRODUCE, tmp_path, point, signum)


@pytest.mark.parametrize(
    ("point", "signum"),
    [
        ("walking ariane: started", signal.SIGTERM),
        ("file:*c3d*", signal.SIGINT),  # the session's files being written
    ],
)
def test_a_signal_stops_a_walk(tmp_path, point, signum):
    _try(["walk", "--minutes", "2"], tmp_path, point, signum)


HOLD_CLUSTER = """
import os, time
from stepcast.engine import open_engine


def where(_):
    import tempfile
    return os.getpid(), tempfile.gettempdir()


if __name__ == "__main__":
    with open_engine(2) as engine:
        found = engine.map(where, [(0,), (1,)])
        print(" ".join(str(pid) for pid, _ in found), found[0][1], flush=True)
        time.sleep(60)
"""


def test_a_clusters_processes_end_with_a_killed_run_and_the_next_run_removes_its_scratch(
    tmp_path,
):
    """Issue 27: SIGKILL leaves nothing running (Dask's workers end with the process that
    started them); the scratch folder, which nothing could remove, goes with the next local
    cluster (its name carries the dead run's pid)."""
    import psutil

    from stepcast.engine import open_engine

    script = tmp_path / "hold.py"
    script.write_text(HOLD_CLUSTER)
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    run = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env
    )
    *pids, scratch = run.stdout.readline().split()  # the workers have run a task: a chosen point
    family = [p.pid for p in psutil.Process(run.pid).children(recursive=True)]
    assert {int(p) for p in pids} <= set(family)
    run.kill()
    run.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(psutil.pid_exists(p) for p in family):
        time.sleep(0.2)
    left = [p for p in family if psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"]
    assert not left
    assert Path(scratch).is_dir()  # SIGKILL: nothing ran to remove it
    os.environ["TMPDIR"], before = str(tmp_path), os.environ.get("TMPDIR")
    tempfile.tempdir = None
    try:
        with open_engine(2):
            pass
    finally:
        os.environ.pop("TMPDIR") if before is None else os.environ.update(TMPDIR=before)
        tempfile.tempdir = None
    assert not Path(scratch).exists()
