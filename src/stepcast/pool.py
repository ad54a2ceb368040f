"""Worker processes that end when the job ends: on success, on an error, and on Ctrl-C or SIGTERM.

Workers are forked all at once when the pool opens, with interrupts blocked, so that none can be
hit by Ctrl-C before it has set itself to ignore SIGINT (the parent decides what an interrupt
means; a worker interrupted in the middle of a queue operation is how a pool hangs). The parent
kills them the moment its work fails or is interrupted, so that no worker is left to hold a lock
or a pipe that the parent would wait on, and none prints anything.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, wait
from contextlib import contextmanager

#: How long the parent waits for killed workers to be gone [s].
KILL_WAIT = 2.0
INTERRUPTS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def _worker_start() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPTS)


def _ready() -> None:
    """A task that does nothing: submitting one per worker starts them all."""


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``workers`` processes, shut down on leaving the block.

    On an exception in the block (KeyboardInterrupt and SIGTERM included) the workers are killed
    at once, queued work is cancelled and the parent waits at most ``KILL_WAIT`` for them.
    """
    workers = max(1, workers)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPTS)
    try:
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("fork"),
            initializer=_worker_start,
        )
        started = [pool.submit(_ready) for _ in range(workers)]  # forks every worker now
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    try:
        wait(started)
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
