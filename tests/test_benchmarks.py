"""The benchmark harness: every benchmark registered and runnable by name, and the README's
"Measured" table made from the results file alone."""

from __future__ import annotations

import json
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


def test_the_readme_table_comes_from_the_results_file(tmp_path):
    machine = {"cpu": "a CPU", "cores": 2, "memory_gib": 24.0}
    rows = [{"what": "speed of a thing", "figure": "3.2 x", "values": {"ratio": 3.2}}]
    results = {"benchmarks": {"thing": {"machine": machine, "rows": rows}}}
    (tmp_path / "results.json").write_text(json.dumps(results))
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- measured:start -->\nold\n<!-- measured:end -->\ntail\n")
    argv = ["--table", "--results", str(tmp_path / "results.json"), "--readme", str(readme)]
    assert _run(*argv).returncode == 0
    text = readme.read_text()
    assert "| speed of a thing | 3.2 x | `python benchmarks/run.py thing` |" in text
    assert "old" not in text and text.endswith("tail\n") and "a CPU, 2 cores" in text
