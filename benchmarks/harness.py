"""The benchmarks' one harness: each benchmark is a function registered with ``@benchmark``, run
by ``benchmarks/run.py``, which writes what they measured to ``benchmarks/results.json`` with
the machine's description, and makes the README's "Measured" table from that file.

A benchmark takes ``quick`` (a smaller version, for a check that it runs) and returns rows:
``Row(what, figure, values)``, where ``figure`` is the text the README shows and ``values`` the
numbers behind it. Timings are medians, and every speed is given beside a baseline measured in
the same run.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Row:
    what: str  # what was measured, as the README's first column says it
    figure: str  # the result, as the README's second column says it
    values: dict[str, object] = field(default_factory=dict)  # the numbers behind ``figure``


@dataclass(frozen=True)
class Benchmark:
    name: str
    command: str  # how a user runs it alone
    run: Callable[[bool], list[Row]]
    slow: bool  # minutes of work: left out of ``run.py --quick``


BENCHMARKS: dict[str, Benchmark] = {}


def benchmark(name: str, slow: bool = False) -> Callable:
    """Register ``run(quick: bool) -> list[Row]`` as the benchmark ``name``."""

    def register(run: Callable[[bool], list[Row]]) -> Callable[[bool], list[Row]]:
        BENCHMARKS[name] = Benchmark(name, f"python benchmarks/run.py {name}", run, slow)
        return run

    return register


def median_seconds(work: Callable[[], object], repeats: int) -> float:
    """The median wall time [s] of ``repeats`` calls of ``work``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
