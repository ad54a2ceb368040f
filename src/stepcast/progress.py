"""Progress of long work on stderr, the one implementation: a rich bar on a terminal, plain lines
in a log or a pipe. Library stages take a ``progress(done, total)`` callback and never print."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable


def log(line: str) -> None:
    print(f"stepcast: {line}", file=sys.stderr, flush=True)


class Progress:
    """``with Progress("walking") as p: work(progress=p.update)``. In a log: a line when the work
    first reports (so that a refusal before any work is the only line), every ``every`` s, and
    when it is done."""

    def __init__(self, description: str, every: float = 10.0) -> None:
        self.description, self.every, self.last, self.bar = description, every, -math.inf, None
        self.started = False

    def __enter__(self) -> Progress:
        self.start = time.monotonic()
        if sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import Progress as Bar

            self.bar = Bar(transient=True, console=Console(stderr=True))
            self.bar.__enter__()
            self.task = self.bar.add_task(self.description, total=None)
        return self

    def update(self, done: float, total: float) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=total)
            return
        now = time.monotonic()
        if not self.started:
            self.started, self.last = True, now
            log(f"{self.description}: started")
        elif now - self.last >= self.every and done < total:
            self.last = now
            log(f"{self.description}: {100 * done / max(total, 1):.0f}%")

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)
        if exc[0] is None:
            log(f"{self.description}: done in {time.monotonic() - self.start:.0f} s")


def stages() -> Callable[[str, object], None]:
    """A callback for work in stages (``reproduce``): each stage a ``Progress``, started at once;
    a state ``(done, total)`` reports how far a stage is."""
    running: dict[str, Progress] = {}

    def report(stage: str, state: object) -> None:
        if state == "start":
            running[stage] = Progress(stage).__enter__()
            running[stage].update(0, 1)
        elif isinstance(state, tuple):
            running[stage].update(*state)
        else:
            running.pop(stage).__exit__(None, None, None)

    return report
