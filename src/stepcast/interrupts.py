"""Holding Ctrl-C and SIGTERM off a block of code that must not be cut in two.

Blocking the signals in the calling thread (``pthread_sigmask``) is not enough on its own: the
kernel then hands a signal to another thread of the process (a BLAS or OpenMP thread, a pool's
helper thread), whose C handler marks it for Python, and Python runs the handler in the main
thread at its next line, inside the block. ``held`` therefore also swaps in, in the main thread, a
handler that only records the signal, and acts on it with the real handler when the block ends.
The mask stays blocked too, so that a process forked in the block (a worker) starts with the
signals blocked until it has set its own handlers.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

INTERRUPTS = frozenset({signal.SIGINT, signal.SIGTERM, signal.SIGHUP})


@contextmanager
def held() -> Iterator[None]:
    """Interrupts that arrive in the block take effect when it ends (the first of them)."""
    received: list[int] = []
    handlers = {}
    mask = None
    try:  # an interrupt while the handlers are swapped in: they are swapped back all the same
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
        if threading.current_thread() is threading.main_thread():
            for s in INTERRUPTS:
                handler = signal.getsignal(s)  # None: set outside Python; left alone
                if handler is not None:
                    handlers[s] = handler  # first, so that the swap back has it
                    signal.signal(s, lambda n, _frame: received.append(n))
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
        if mask is not None:  # a signal still pending is delivered here, to the real handler
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        if received:  # one that reached the recording handler: raise it again, for the real one
            signal.raise_signal(received[0])
