"""The one engine for parallel work: tasks on a Dask client (DESIGN 8).

Every parallel stage (sessions, step extraction, experiments, planned walks, population builds)
hands its work to an ``Engine`` as plain function calls with their arguments. By default the
engine is a ``LocalCluster`` of single-threaded worker processes on this machine; given a
scheduler's address it uses that cluster; with one local worker it runs the tasks here, one after
another, with no cluster at all (the same results: every task seeds itself).

Stopping: the engine is a context manager. On leaving it normally the cluster is shut down; on an
exception (Ctrl-C, SIGTERM raised as ``KeyboardInterrupt`` by the CLI, an error) the local
cluster's processes are killed at once, so that none outlives the job
(``tests/test_signals.py``), and Dask's scratch folder, a temporary folder of ours, is removed.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from stepcast.errors import StepcastError
from stepcast.interrupts import alive

#: environment of the local workers: one thread each for BLAS and OpenMP (the work is spread over
#: processes; on these small problems a thread pool cost 2.6 x the time of one thread)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


#: Dask's sampling of every worker's stack (every 10 ms) and of the GIL (every 1 ms, where
#: gilknocker is installed), off: the tasks here are long Python loops that hold the GIL
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.system-monitor.gil.enabled": False,
}


WORKER_MEMORY = 0.5  # [GiB] a worker's share: its imports, MuJoCo, a session's buffers
SCRATCH = "stepcast-dask-"  # the start of a local cluster's scratch folder's name in $TMPDIR


def max_local_workers() -> tuple[int, str]:
    """The most workers a local cluster here takes (two per core, as many as the memory
    holds), and the machine in words."""
    import psutil

    cores = available_cores()
    memory = psutil.virtual_memory().total / 2**30
    most = max(1, min(2 * cores, int(memory / WORKER_MEMORY)))
    return most, f"{cores} cores and {memory:.1f} GiB of memory"


def _remove_dead_scratch() -> None:
    """Remove the scratch folders of local clusters whose stepcast run is gone (a SIGKILL)."""
    import re

    pattern = re.compile(rf"^{SCRATCH}(\d+)-")
    try:
        entries = list(os.scandir(tempfile.gettempdir()))
    except OSError:
        return
    for entry in entries:
        match = pattern.match(entry.name)
        if match and entry.is_dir(follow_symlinks=False) and not alive(int(match.group(1))):
            shutil.rmtree(entry.path, ignore_errors=True)


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class Engine:
    """Runs tasks: on ``client`` (a ``dask.distributed.Client``), or here when it is None."""

    def __init__(self, client: Any | None = None, abort: Callable[[], None] | None = None) -> None:
        self.client = client
        #: what stops the workers at once when a task's wait is cut short (an interrupt, an
        #: error): before the exception reaches the caller's clean-up, whose temporary output
        #: the workers would otherwise go on writing into (``tests/test_signals.py``)
        self.abort = abort

    def share(self, value: object) -> object:
        """``value`` sent once to every worker (``Client.scatter``); pass what this returns as a
        task's argument in its place. Here, ``value`` itself."""
        if self.client is None:
            return value
        return self.client.scatter(value, broadcast=True, hash=False)

    def results_as_completed(
        self, work: Callable[..., object], jobs: Sequence[tuple]
    ) -> Iterator[tuple[int, Any]]:
        """``(i, work(*jobs[i]))`` for each job, as tasks, in the order they finish (here: in the
        jobs' order). A task's exception is raised here, the other tasks cancelled."""
        if self.client is None:
            for i, job in enumerate(jobs):
                yield i, work(*job)
            return
        from dask.distributed import as_completed

        futures = {self.client.submit(work, *job, pure=False): i for i, job in enumerate(jobs)}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        except BaseException:
            if self.abort is not None:
                self.abort()
            raise
        finally:  # an error, an interrupt, or a caller that stopped early
            self.client.cancel(list(futures))

    def map(
        self,
        work: Callable[..., object],
        jobs: Sequence[tuple],
        progress: Callable[[int, int], None] | None = None,
    ) -> list[Any]:
        """``[work(*job) for job in jobs]``, as tasks; ``progress(done, total)`` as they finish."""
        out: list[Any] = [None] * len(jobs)
        if progress is not None:
            progress(0, len(jobs))
        for done, (i, result) in enumerate(self.results_as_completed(work, jobs), start=1):
            out[i] = result
            if progress is not None:
                progress(done, len(jobs))
        return out


def _quiet_dask() -> None:
    # a cluster shut down on an interrupt logs closed connections; they are expected
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def _children() -> set[int]:
    import psutil

    return {p.pid for p in psutil.Process().children(recursive=True)}


def _kill_children(before: set[int]) -> None:
    """Kill the processes this one started since ``before`` (the cluster's nannies and workers),
    and theirs: all stopped first (SIGSTOP), until no new one appears, then killed, so that none
    can start another or print meanwhile (a worker whose nanny died mid-spawn printed a
    traceback: ``tests/test_signals.py``); not multiprocessing's resource tracker, which, killed,
    prints tracebacks as it is started again."""
    import signal
    from multiprocessing import resource_tracker

    import psutil

    keep = before | {getattr(resource_tracker._resource_tracker, "_pid", None)}
    stopped: dict[int, psutil.Process] = {}
    while True:
        found = [p for p in psutil.Process().children(recursive=True) if p.pid not in keep]
        new = [p for p in found if p.pid not in stopped]
        if not new:
            break
        for process in new:
            stopped[process.pid] = process
            try:
                process.send_signal(signal.SIGSTOP)
            except psutil.NoSuchProcess:
                pass
    for process in stopped.values():
        try:
            process.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(list(stopped.values()), timeout=2.0)


def _stop(cluster: Any | None, before: set[int]) -> None:
    """Stop a local cluster at once: its nannies told not to start their workers again (a killed
    worker is restarted otherwise, and the new one, cut off as this process ends, printed a
    traceback: ``tests/test_signals.py``), then its processes killed."""
    for nanny in getattr(cluster, "workers", {}).values():
        if hasattr(nanny, "close_gracefully"):
            nanny.close_gracefully(reason="stepcast-interrupted")
    _kill_children(before)


@contextmanager
def open_engine(workers: int | None = None, scheduler: str | None = None) -> Iterator[Engine]:
    """An ``Engine``: of the running scheduler at ``scheduler`` (``tcp://host:8786``), else of a
    local cluster of ``workers`` single-threaded processes (default: every core); one local
    worker runs the tasks in this process.

    Raises:
        StepcastError: ``workers`` with ``scheduler``, or the scheduler cannot be reached.
    """
    if scheduler is not None and workers is not None:
        raise StepcastError("--workers sizes the local cluster; a --scheduler has its own workers")
    workers = available_cores() if workers is None else workers
    most, machine = max_local_workers()
    if scheduler is None and workers > most:
        raise StepcastError(
            f"--workers {workers}: this machine has {machine}, enough for at most {most} local "
            f"workers (two per core, {WORKER_MEMORY:g} GiB each); give --workers {most} or less, "
            "or --scheduler for a cluster"
        )
    if scheduler is None and workers <= 1:
        yield Engine(None)
        return
    import dask
    from dask.distributed import Client, LocalCluster

    _quiet_dask()
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise StepcastError(
                f"cannot reach the Dask scheduler at {scheduler!r} ({type(exc).__name__}); start "
                "one with 'dask scheduler' and give its address, e.g. tcp://host:8786 "
                "(docs/population.md)"
            ) from None
        try:
            yield Engine(client)
        finally:
            client.close()
        return
    _remove_dead_scratch()
    scratch = tempfile.mkdtemp(prefix=f"{SCRATCH}{os.getpid()}-")
    cluster = client = None
    before = _children()
    try:
        with dask.config.set({**QUIET_WORKERS, "temporary-directory": scratch}):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # any free port: clusters side by side never clash
                silence_logs=logging.CRITICAL,
                local_directory=scratch,
                # the workers' temporary files (a study's sessions) in the scratch, which goes
                env={**WORKER_ENV, "TMPDIR": scratch},
            )
        client = Client(cluster)
        yield Engine(client, abort=lambda: _stop(cluster, before))
        client.close()
        cluster.close()
    except BaseException:
        _stop(cluster, before)  # at once: a graceful close waits for running tasks
        raise
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
