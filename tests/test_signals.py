"""Ctrl-C and SIGTERM at random moments: the job ends, its workers with it, and nothing partial is
left (issue 10). Each try runs stepcast in its own process and signals it after a random delay."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from stepcast.atomic import MARKER

TRIES = 30
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Generous deadlines for a loaded 2-core machine; the pool itself kills workers at once.
EXIT_DEADLINE = 10.0  # [s] from the signal to the process's exit
WORKERS_GONE = 2.0  # [s] from the process's exit until none of its workers is left


@pytest.fixture(autouse=True)
def interrupts_not_ignored():
    """The jobs start as from an interactive shell, where Ctrl-C is not ignored: a test runner
    started in the background (``cmd &`` without job control, nohup) ignores SIGINT, and its
    children inherit that, so that stepcast rightly ignores SIGINT too and runs to the end."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def _processes_with(text: str) -> list[int]:
    found = []
    for pid in os.listdir("/proc"):
        try:
            if pid.isdigit() and text in Path(f"/proc/{pid}/cmdline").read_bytes().decode():
                found.append(int(pid))
        except OSError:
            continue
    return found


def _try(argv: list[str], out: Path, delay: float, signum: int) -> dict[str, object]:
    out.parent.mkdir(parents=True)
    process = subprocess.Popen(
        [sys.executable, "-m", "stepcast", *argv, "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # faulthandler: a hung job is sent SIGABRT, and its threads' stacks tell where it hangs
        env={**os.environ, "STEPCAST_DEBUG": "", "PYTHONFAULTHANDLER": "1"},
    )
    time.sleep(delay)
    process.send_signal(signum)
    try:
        code = process.wait(EXIT_DEADLINE)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGABRT)
        try:
            _, err = process.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            process.kill()
            err = "(no stack dump within 5 s of SIGABRT)"
        # the threads' stacks, without the list of extension modules that ends the dump
        stacks = err[err.find("Fatal Python error") :].split("\nExtension modules:")[0]
        return {"hung": True, "delay": delay, "stacks": stacks[:8000]}
    err = process.stderr.read()
    deadline = time.monotonic() + WORKERS_GONE
    while _processes_with(str(out)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return {
        "hung": False,
        "delay": delay,
        "code": code,
        "err": err,
        "orphans": _processes_with(str(out)),
        "entries": sorted(p.name for p in out.parent.iterdir()),
    }


def _check(result: dict[str, object], out: Path, signum: int, complete: str) -> None:
    assert not result["hung"], f"still running {EXIT_DEADLINE} s after the signal: {result}"
    assert not result["orphans"], f"workers left: {result}"
    assert "Traceback" not in result["err"], result
    if result["entries"] == [out.name]:  # it finished before the signal took effect: whole
        assert (out / complete).is_file() and (out / MARKER).is_file(), result
        return
    assert result["entries"] == [], f"partial output left behind: {result}"
    # 128 + N is what stepcast returns; -N (ended by the signal itself, when it lands as the
    # interpreter shuts down) tells a shell the same
    assert result["code"] in (128 + signum, -signum), result


@pytest.mark.slow
def test_signals_during_reproduce_quick(tmp_path):
    rng = np.random.default_rng(10)
    # a quick run takes about 55 s here with the OP3 rows; the tries stop it in its first 22 s
    # (simulate to planning), which keeps this test at about 4 minutes
    delays = rng.uniform(0.3, 22.0, TRIES)
    tries = [
        (["reproduce", "--quick"], tmp_path / f"try{i}" / "results", float(d), SIGNALS[i % 2])
        for i, d in enumerate(delays)
    ]
    with ThreadPoolExecutor(2) as threads:  # two at a time: a loaded machine, as users have
        results = list(threads.map(lambda t: _try(*t), tries))
    for (_, out, _, signum), result in zip(tries, results, strict=True):
        _check(result, out, signum, "report.html")


@pytest.mark.slow
def test_signals_during_a_session_write(tmp_path):
    rng = np.random.default_rng(11)
    delays = rng.uniform(0.3, 3.5, TRIES)  # 0.5 minutes: about 2.5 s of simulating and writing
    for i, delay in enumerate(delays):
        out = tmp_path / f"try{i}" / "session"
        signum = SIGNALS[i % 2]
        result = _try(["walk", "--minutes", "0.5"], out, float(delay), signum)
        _check(result, out, signum, "session.json")
