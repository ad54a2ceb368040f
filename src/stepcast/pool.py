"""Worker processes that end when the job ends: on success, on an error, and on Ctrl-C or SIGTERM.

Workers are forked all at once when the pool opens, with interrupts held (``interrupts.held``), so
that none can be hit by Ctrl-C before it has set itself to ignore SIGINT (the parent decides what an interrupt
means; a worker interrupted in the middle of a queue operation is how a pool hangs). The parent
kills them the moment its work fails or is interrupted, so that no worker is left to hold a lock
or a pipe that the parent would wait on, and none prints anything.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager

from stepcast import interrupts

#: How long the parent waits for killed workers to be gone [s].
KILL_WAIT = 2.0
#: How often the parent, waiting for results, looks whether a signal has come [s]. A signal the
#: kernel hands to another of its threads (a library's thread pool) does not wake a blocked wait:
#: the main thread raises it only when it next runs, so it waits in slices this long.
POLL = 0.1


def _worker_start() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, interrupts.INTERRUPTS)


def _ready() -> None:
    """A task that does nothing: submitting one per worker starts them all."""


@contextmanager
def worker_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A process pool of ``workers`` processes, shut down on leaving the block.

    On an exception in the block (KeyboardInterrupt and SIGTERM included) the workers are killed
    at once, queued work is cancelled and the parent waits at most ``KILL_WAIT`` for them.
    """
    workers = max(1, workers)
    pool = None
    try:
        # an interrupt held meanwhile takes effect as the block ends: within this ``try``, which
        # kills the workers already forked (cut short, the pool could lose track of one)
        with interrupts.held():
            pool = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=multiprocessing.get_context("fork"),
                initializer=_worker_start,
            )
            started = [pool.submit(_ready) for _ in range(workers)]  # forks every worker now
        results(started)
        yield pool
        # within the ``try`` too: an interrupt while the workers are told to stop (it waits for
        # them) would leave them behind
        pool.shutdown(wait=True)
    except BaseException:
        if pool is not None:
            _kill(pool)
        raise


def results(futures: Sequence[Future]) -> list[object]:
    """The results of ``futures`` in order, waiting in slices of ``POLL`` so that an interrupt is
    raised within one slice, whichever thread the kernel gave the signal to."""
    pending = set(futures)
    while pending:
        _, pending = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
    return [f.result() for f in futures]


def pool_map(pool: ProcessPoolExecutor, work: Callable, jobs: Iterable) -> list[object]:
    """``pool.map(work, jobs)`` as a list, interruptible like ``results``."""
    return results([pool.submit(work, job) for job in jobs])


def _kill(pool: ProcessPoolExecutor) -> None:
    # Python 3.14 has pool.kill_workers(); before it, the processes are only reachable here
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(KILL_WAIT)
