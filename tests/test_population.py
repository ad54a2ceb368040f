"""The population study (issue 16): the same numbers on a Dask cluster as in-process, resuming an
interrupted study, failures recorded, and bad input refused."""

from __future__ import annotations

import pandas as pd
import pytest

from stepcast.cli import main
from stepcast.errors import InvalidConfigError, OutputError, UnknownRobotError
from stepcast.report.population import (
    COMBINATIONS,
    StudyConfig,
    StudyFolder,
    parse_robots,
    run_study,
    study_individual,
)
from stepcast.sim.robots import load_robot

ROBOTS = "random:1-3"
MINUTES = 0.5


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    """The study run in this process, uninterrupted: the reference table."""
    folder = StudyFolder(tmp_path_factory.mktemp("ref") / "pop", _config()).open()
    return run_study(folder, None)


def _config() -> StudyConfig:
    return StudyConfig(parse_robots(ROBOTS), MINUTES, 1, "ariane")


def test_an_interrupted_study_resumes_to_the_same_table(in_process, tmp_path):
    folder = StudyFolder(tmp_path / "pop", _config()).open()
    seen = []

    def interrupt_after_the_first(done: int, total: int) -> None:
        seen.append(done)
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(folder, None, interrupt_after_the_first)
    assert folder.done() == {"random:1"}
    assert not (tmp_path / "pop" / "population.parquet").exists()
    resumed = []
    table = run_study(
        StudyFolder(tmp_path / "pop", _config()).open(), None, lambda d, t: resumed.append(d)
    )
    assert resumed[0] == 1  # the first individual was not simulated again
    pd.testing.assert_frame_equal(table, in_process)


def test_a_failed_individual_is_recorded_and_the_study_goes_on(tmp_path):
    result = study_individual("random:2", 0.02, 1, "ariane")  # about a second: too few steps
    assert len(result.rows) == 1 and result.rows[0]["error"]
    config = StudyConfig(("random:2",), 0.02, 1, "ariane")
    table = run_study(StudyFolder(tmp_path / "pop", config).open(), None)
    assert table["error"].notna().all()
    assert StudyFolder(tmp_path / "pop", config).done() == set()  # a re-run tries it again


def test_a_study_folder_is_only_resumed_with_the_same_settings(tmp_path):
    StudyFolder(tmp_path / "pop", _config()).open()
    other = StudyConfig(parse_robots("random:1-4"), MINUTES, 1, "ariane")
    with pytest.raises(OutputError, match="other settings"):
        StudyFolder(tmp_path / "pop", other).open()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("a user's file")
    with pytest.raises(OutputError, match="never deletes"):
        StudyFolder(tmp_path / "mine", _config()).open()
    assert (tmp_path / "mine" / "notes.txt").read_text() == "a user's file"


def test_robot_ranges():
    assert parse_robots("random:1-3") == ("random:1", "random:2", "random:3")
    assert parse_robots("random:7,random:2") == ("random:7", "random:2")
    for bad in ("random:5-2", "ariane", "random:x", "random:1-3,random:2"):
        with pytest.raises(InvalidConfigError):
            parse_robots(bad)
    with pytest.raises(UnknownRobotError, match="unknown base robot"):
        StudyConfig(("random:1",), 1.0, 1, "op4")


def test_an_op3_population_individual_walks_the_op3s_model_with_its_own_flaws():
    """``--base op3``: the individuals are the OP3 (its skeleton, model file and gait) with the
    imperfections of ``random:N``; their kinematic models are the OP3's tree."""
    from stepcast.report.population import population_individual
    from stepcast.robot.skeleton import Skeleton
    from stepcast.sim.robots import op3_available

    if not op3_available():
        pytest.skip("the OP3's op3.xml is not found")
    a = population_individual("random:4", "op3")
    assert a.name == "op3/random:4" and a.source is not None
    assert isinstance(a.dimensions, Skeleton)
    assert a.gait.step_frequency == load_robot("op3").gait.step_frequency
    assert a.imperfections == load_robot("random:4").imperfections


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--robots", "random:5-2"], "runs backwards"),
        (["--robots", "random:1", "--base", "nao"], "unknown base robot"),
        (["--robots", "random:1", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    out = tmp_path / "pop"
    assert main(["population", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()  # nothing written


def test_ctrl_c_on_a_cluster_then_a_rerun_gives_the_uninterrupted_table(in_process, tmp_path):
    """The CLI on a 2-process LocalCluster, SIGINT once the first individual is on disk: exit
    130 and no worker left; the re-run finishes the rest, to the in-process table bit for bit,
    and writes the report."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "pop"
    argv = [sys.executable, "-m", "stepcast", "population", "--robots", ROBOTS]
    argv += ["--minutes", str(MINUTES), "--out", str(out), "--workers", "2"]
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # not ignored in the child
    try:
        process = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 120
    while not list((out / "individuals").glob("*.parquet")) and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = _children(process.pid)  # the cluster's processes (and their resource tracker)
    assert workers
    process.send_signal(signal.SIGINT)
    code = process.wait(30)
    err = process.stderr.read()
    if code != 0:  # it may have finished the last individual before the signal
        assert code == 130 and "stopped by SIGINT" in err, err
        assert not (out / "population.parquet").exists()
    gone = time.monotonic() + 5
    while any(os.path.exists(f"/proc/{w}") for w in workers) and time.monotonic() < gone:
        time.sleep(0.05)
    assert not [w for w in workers if os.path.exists(f"/proc/{w}")], "workers left"
    assert subprocess.run(argv, capture_output=True).returncode == 0
    pd.testing.assert_frame_equal(pd.read_parquet(out / "population.parquet"), in_process)
    assert len(in_process) == 3 * len(COMBINATIONS) and in_process["error"].isna().all()
    for name in ("report.md", "report.html", "answers.json", "figures/distributions.png"):
        assert (out / name).is_file()
    assert "## Steps a new individual needs" in (out / "report.md").read_text()


def _children(pid: int) -> list[int]:
    import os

    found = []
    for p in os.listdir("/proc"):
        try:
            with open(f"/proc/{p}/stat") as f:
                parent = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if parent == pid:
            found.append(int(p))
    return found
