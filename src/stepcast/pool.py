"""Worker processes that end when the job ends: on success, on an error, and on Ctrl-C or SIGTERM.

Workers start from a clean fork server (not from the parent, whose progress display runs a thread
that may hold a lock at the moment of a fork), ignore SIGINT (the parent decides what an interrupt
means), and are killed by the parent the moment its work fails or is interrupted, so that no
worker is left to hold a lock or a pipe the parent would wait on.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

#: Modules the fork server imports once, so that each worker starts with them loaded.
PRELOAD = ["stepcast.sim.session", "stepcast.report.planning"]
#: How long the parent waits for killed workers to be gone [s].
KILL_WAIT = 2.0


def _worker_signals() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _context() -> multiprocessing.context.BaseContext:
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)
    return context


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``workers`` processes, shut down on leaving the block.

    On an exception in the block (KeyboardInterrupt and SIGTERM included) the workers are killed
    at once, queued work is cancelled and the parent waits at most ``KILL_WAIT`` for them.
    """
    pool = ProcessPoolExecutor(
        max_workers=max(1, workers), mp_context=_context(), initializer=_worker_signals
    )
    try:
        yield pool
    except BaseException:
        _kill(pool)
        raise
    pool.shutdown(wait=True)


def _kill(pool: ProcessPoolExecutor) -> None:
    # Python 3.14 has pool.kill_workers(); before it, the processes are only reachable here
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(KILL_WAIT)
