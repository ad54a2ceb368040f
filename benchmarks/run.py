"""Run the benchmarks, write their results with the machine's description, and make the README's
"Measured" table from the results file.

    python benchmarks/run.py [NAME ...] [--quick] [--out benchmarks/results.json]
    python benchmarks/run.py --list
    python benchmarks/run.py --table [--results benchmarks/results.json]

Without names, every benchmark runs (``--quick``: the fast ones, each in its small version). A
run merges its results into the results file: each benchmark's entry is replaced whole, with the
commit and the machine it was measured on. ``--table`` rewrites every block of the README and of
``docs/*.md`` between ``<!-- measured:start [NAME ...] -->`` and ``<!-- measured:end -->`` from the
results file alone: the named benchmarks' rows, or every benchmark's.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import re
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results.json"
START, END = "<!-- measured:start -->", "<!-- measured:end -->"
MODULES = (
    "speed",
    "throughput",
    "memory",
    "accuracy",
    "stability",
    "scale",
)


def machine() -> dict[str, object]:
    """What the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        memory = float("nan")
    import mujoco
    import numpy

    return {
        "cpu": cpu,
        "cores": len(os.sched_getaffinity(0))
        if hasattr(os, "sched_getaffinity")
        else os.cpu_count(),
        "memory_gib": round(memory, 1),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "mujoco": mujoco.__version__,
        "system": platform.platform(),
    }


def commit() -> str:
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True, text=True
        )
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def load() -> dict:
    sys.path.insert(0, str(HERE))
    from harness import BENCHMARKS

    for name in MODULES:
        importlib.import_module(name)
    return BENCHMARKS


def table(results: dict, names: list[str] | None = None) -> str:
    """A "Measured" table: every row of the ``names`` benchmarks (all by default), with how to
    run it, and the machines they were measured on."""
    chosen = sorted(results["benchmarks"]) if not names else names
    missing = [n for n in chosen if n not in results["benchmarks"]]
    if missing:
        raise SystemExit(f"no results of {', '.join(missing)} in the results file: run them first")
    lines = ["| what | figure | command |", "|---|---|---|"]
    for name in chosen:
        entry = results["benchmarks"][name]
        for row in entry["rows"]:
            lines.append(f"| {row['what']} | {row['figure']} | `python benchmarks/run.py {name}` |")
    on: dict[str, list[str]] = {}  # each machine's benchmarks
    for name in chosen:
        on.setdefault(
            json.dumps(results["benchmarks"][name]["machine"], sort_keys=True), []
        ).append(name)

    def described(machine: str, names: list[str]) -> str:
        m = json.loads(machine)
        text = f"{m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB"
        return text if len(on) == 1 else f"{text} ({', '.join(names)})"

    said = "; ".join(described(m, names) for m, names in sorted(on.items()))
    return "\n".join([f"Measured on {said} (`benchmarks/results.json`).", "", *lines])


#: the files whose Measured blocks ``--table`` writes: the README and every page of docs/
def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


_BLOCK = re.compile(r"<!-- measured:start ?([^>]*?) ?-->\n.*?<!-- measured:end -->", re.S)


def with_tables(text: str, results: dict) -> str:
    """``text`` with every block between ``<!-- measured:start [NAME ...] -->`` and
    ``<!-- measured:end -->`` made again from ``results`` (the named benchmarks, or all)."""

    def block(match: re.Match) -> str:
        names = match.group(1).split()
        head = f"<!-- measured:start{' ' + ' '.join(names) if names else ''} -->"
        return f"{head}\n{table(results, names)}\n{END}"

    return _BLOCK.sub(block, text)


def write_tables(results_path: Path, files: list[Path]) -> None:
    """Every Measured block of ``files`` from the results file alone, each file atomically."""
    results = json.loads(results_path.read_text(encoding="utf-8"))
    for path in files:
        text = path.read_text(encoding="utf-8")
        new = with_tables(text, results)
        if new != text:
            tmp = path.with_suffix(".md.tmp")
            tmp.write_text(new, encoding="utf-8")
            os.replace(tmp, path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    parser.add_argument("--quick", action="store_true", help="the fast ones, small versions")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results file to merge into")
    parser.add_argument("--list", action="store_true", help="list the benchmarks")
    parser.add_argument("--table", action="store_true", help="write the Measured blocks")
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.table:
        write_tables(args.results, pages())
        return
    benchmarks = load()
    if args.list:
        for b in benchmarks.values():
            print(f"{b.name:24s} {'(slow) ' if b.slow else ''}{(b.run.__doc__ or '').strip()}")
        return
    unknown = [n for n in args.names if n not in benchmarks]
    if unknown:
        raise SystemExit(f"unknown benchmark {unknown[0]!r}; valid: {', '.join(benchmarks)}")
    chosen = [benchmarks[n] for n in args.names] or [
        b for b in benchmarks.values() if not (args.quick and b.slow)
    ]
    about = {"machine": machine(), "commit": commit()}
    for b in chosen:
        print(f"== {b.name}", flush=True)
        start = time.perf_counter()
        rows = b.run(args.quick)
        for row in rows:
            print(f"  {row.what}: {row.figure}", flush=True)
        if not args.quick:  # a quick run checks that it runs: not a measurement to keep
            merge(args.out, b.name, {**about, "wall_s": round(time.perf_counter() - start, 1),
                                     "rows": [vars(r) for r in rows]})  # fmt: skip


def merge(path: Path, name: str, entry: dict) -> None:
    """Put benchmark ``name``'s ``entry`` into the results file ``path`` (atomically), in place of
    its earlier one; the other benchmarks' entries stay."""
    results = json.loads(path.read_text()) if path.exists() else {"benchmarks": {}}
    results["benchmarks"][name] = {"date": datetime.now(UTC).strftime("%Y-%m-%d"), **entry}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
