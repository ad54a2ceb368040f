"""The benchmark harness: every benchmark registered and runnable by name, and the README's
"Measured" table made from the results file alone."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "benchmarks" / "run.py"


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN), *argv], capture_output=True, text=True)


def test_every_benchmark_is_listed_with_what_it_measures():
    listed = _run("--list")
    assert listed.returncode == 0, listed.stderr
    names = [line.split()[0] for line in listed.stdout.splitlines() if line and line[0] != " "]
    assert {"prediction_speed", "plan_speed", "stability", "reproduce", "peak_memory"} <= set(names)


def test_a_quick_run_writes_nothing_and_a_measurement_merges_its_entry(tmp_path):
    out = tmp_path / "results.json"
    assert _run("prediction_speed", "--quick", "--out", str(out)).returncode == 0
    assert not out.exists()  # a check that it runs, not a measurement
    sys.path.insert(0, str(RUN.parent))
    try:
        from run import machine, merge
    finally:
        sys.path.remove(str(RUN.parent))
    merge(out, "other", {"rows": []})
    entry = {"machine": machine(), "commit": "abc", "rows": [{"what": "w", "figure": "f"}]}
    merge(out, "thing", entry)
    merge(out, "thing", {**entry, "commit": "def"})  # replaced whole, the other one kept
    results = json.loads(out.read_text())["benchmarks"]
    assert set(results) == {"other", "thing"} and results["thing"]["commit"] == "def"
    assert results["thing"]["machine"]["cores"] >= 1 and results["thing"]["date"]


def _module():
    sys.path.insert(0, str(RUN.parent))
    try:
        import run
    finally:
        sys.path.remove(str(RUN.parent))
    return run


def test_measured_blocks_come_from_the_results_file():
    machine = {"cpu": "a CPU", "cores": 2, "memory_gib": 24.0}
    rows = [{"what": "speed of a thing", "figure": "3.2 x", "values": {"ratio": 3.2}}]
    other = [{"what": "size of another", "figure": "4 cm", "values": {"cm": 4}}]
    results = {
        "benchmarks": {
            "thing": {"machine": machine, "rows": rows},
            "another": {"machine": machine, "rows": other},
        }
    }
    text = (
        "# x\n<!-- measured:start -->\nold\n<!-- measured:end -->\nmiddle\n"
        "<!-- measured:start another -->\nold\n<!-- measured:end -->\ntail\n"
    )
    new = _module().with_tables(text, results)
    everything, only = new.split("middle")
    assert "| speed of a thing | 3.2 x | `python benchmarks/run.py thing` |" in everything
    assert "size of another" in everything and "a CPU, 2 cores" in everything
    assert "size of another" in only and "speed of a thing" not in only
    assert "old" not in new and new.endswith("tail\n")
    assert _module().with_tables(new, results) == new
    # measured on two machines: the line says which benchmark ran on which
    results["benchmarks"]["another"]["machine"] = {**machine, "cpu": "another CPU"}
    mixed = _module().with_tables(text, results)
    assert "a CPU, 2 cores, 24.0 GiB (thing); another CPU, 2 cores, 24.0 GiB (another)" in mixed


def _measured_sections(text: str) -> list[tuple[str, str]]:
    """(heading, body) of each section whose heading says Measured, generated blocks and code
    taken out."""
    text = re.sub(r"<!-- measured:start.*?<!-- measured:end -->", "", text, flags=re.S)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    out = []
    for part in re.split(r"^(#+ .*)$", text, flags=re.M)[1:]:
        if part.startswith("#"):
            out.append([part, ""])
        else:
            out[-1][1] = part
    return [(h, re.sub(r"`[^`]*`", "", b)) for h, b in out if "easured" in h]


def test_no_stale_number_in_the_readme_or_the_docs():
    """Issue 26: a measured figure in the README or docs/ is a generated block of
    benchmarks/results.json (the same text `python benchmarks/run.py --table` writes), and a
    section headed Measured holds no number outside one; the run's own figures are in the
    report, which is made from metrics.json."""
    run = _module()
    results = json.loads((ROOT / "benchmarks" / "results.json").read_text())
    for page in run.pages():
        text = page.read_text()
        assert run.with_tables(text, results) == text, f"{page.name}: run --table"
        for heading, body in _measured_sections(text):
            body = re.sub(r"\b(Table|Fig\.|eqs?\.|Sec\.|issue) \d+", "", body)  # names
            stray = re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?!\w)", body)  # not OP3
            assert not stray, (
                f"{page.name}, {heading!r}: numbers outside a generated block {stray[:5]}"
            )
