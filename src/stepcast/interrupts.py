"""How a run stops: Ctrl-C and SIGTERM (or SIGHUP) raise ``Interrupted``, a ``KeyboardInterrupt``,
in the main thread, so that every ``finally`` cleans up as for Ctrl-C.

Two small pieces on top of that, each with the test that shows what goes wrong without it:

- ``deferred``: a block that must not be cut in two (an output's final rename) takes the
  interrupt when it ends (``tests/test_atomic.py::test_an_interrupt_in_the_swap_keeps_the_output``).
- the resend: an interrupt raised inside a lookup that C code makes and whose error it clears is
  lost (NumPy looks up ``__array_ufunc__`` on an operand's class, and an ``enum`` metaclass's
  ``__getattr__`` raises there: scikit-learn's gradient boosting), and the job runs on; the first
  interrupt is sent again every ``RESEND_EVERY`` until the run ends, and ignored while the job is
  already stopping for it (``tests/test_interrupts.py``).

``alive`` tells whether the run of a pid is still there, however it ended (the left-overs of a
run that is gone are removed: ``atomic.remove_left_overs``, the engine's scratch folders).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: How often an interrupt is sent again until the job has acted on it [s].
RESEND_EVERY = 0.25


class Interrupted(KeyboardInterrupt):
    """The run was stopped by signal ``signum``."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _Run:
    """The signal state of one run."""

    def __init__(self) -> None:
        self.received: list[int] = []
        self.pending: list[int] = []
        self.deferring = 0
        self.ended = threading.Event()
        self.resender: threading.Thread | None = None

    def stopping(self) -> bool:
        """The job is already stopping for an interrupt: in an ``except`` or ``__exit__`` that
        handles one (a clean-up, which must not be cut short), or the run has ended."""
        if not self.received:
            return False
        return self.ended.is_set() or isinstance(sys.exc_info()[1], KeyboardInterrupt)

    def resend(self, signum: int) -> None:
        main = threading.main_thread().ident

        def again() -> None:
            while not self.ended.wait(RESEND_EVERY):
                signal.pthread_kill(main, signum)

        self.resender = threading.Thread(target=again, name="stepcast-resend", daemon=True)
        self.resender.start()

    def handle(self, signum: int, frame: object = None) -> None:
        if self.stopping():
            return
        if self.deferring:
            self.pending.append(signum)
            return
        if not self.received:
            self.resend(signum)
        self.received.append(signum)
        raise Interrupted(signum)

    def end(self) -> None:
        self.ended.set()
        if self.resender is not None:
            self.resender.join()


_run = _Run()


@contextmanager
def deferred() -> Iterator[None]:
    """Interrupts that arrive in the block take effect when it ends (in a run of ``handled``)."""
    run = _run
    run.deferring += 1
    try:
        yield
    finally:
        run.deferring -= 1
        if not run.deferring and run.pending:
            signum = run.pending[0]
            run.pending.clear()
            run.handle(signum)


@contextmanager
def handled() -> Iterator[list[int]]:
    """The handlers of one run, restored when it ends; yields the signals received."""
    global _run
    _run = _Run()
    previous = {s: signal.signal(s, _run.handle) for s in (signal.SIGTERM, signal.SIGHUP)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when ignored
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _run.handle)
    try:
        yield _run.received
    finally:
        _run.end()
        for s, handler in previous.items():
            signal.signal(s, handler)


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists (another user's counts: it may not be signalled)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
