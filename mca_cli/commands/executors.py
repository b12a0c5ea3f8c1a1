"""Where independent per-drive work runs: in this process, in a pool of local processes, or
on a Dask cluster (`--scheduler`). The task function is the same whichever runs it, so the
results are too.

An executor's `map(fn, calls, progress)` runs fn(*args) for every args tuple of `calls` and
returns the results in the order of `calls`; progress(done, total) is called as each task
completes, in whatever order they complete. `share(value)` stands for a value that many
tasks take (a drive every bisection step of `mca tune` replays): on a cluster it is sent
once and the tasks refer to it. dask is imported only when a scheduler is named
(mca_cli.commands.cluster), so `mca --help` and every local run stay free of it.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Sequence

from mca_cli.commands.common import Progress


class Inline:
    """One task after another in this process."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def share(self, value: Any) -> Any:
        """`value` as the tasks receive it (itself: they run here)."""
        return value

    def map(self, fn: Callable, calls: Iterable[Sequence], progress: Progress = None) -> list:
        """fn(*args) for every args of `calls`, one after another in this process; progress(done,
        total)."""
        calls = list(calls)
        results = []
        for args in calls:
            results.append(fn(*args))
            if progress:
                progress(len(results), len(calls))
        return results


class ProcessPool:
    """Up to `jobs` local processes; forked where the system can (they keep this process's
    compiled kernels), spawned elsewhere (each loads them once). kernel: the tasks run the
    compiled kernel, loaded here before the processes start (`loops_before_workers`)."""

    def __init__(self, jobs: int, kernel: bool = True):
        self.jobs, self.kernel = jobs, kernel
        self.pool: ProcessPoolExecutor | None = None

    def __enter__(self):
        if self.kernel:
            loops_before_workers()
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self.pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context(method),
                                        initializer=_worker_signals)
        return self

    def __exit__(self, exc_type, *exc) -> None:
        procs = list((getattr(self.pool, "_processes", None) or {}).values())   # shutdown forgets them
        if exc_type is not None and not issubclass(exc_type, Exception):
            self._end_workers(procs)   # Ctrl-C or SIGTERM: the command's stop
            return
        # on an error the tasks not yet started are dropped; running ones end first, unless
        # the command is stopped while it waits for them. The wait is polled: a blocking one
        # of this thread is not woken by a Ctrl-C that another of its threads received
        manager = getattr(self.pool, "_executor_manager_thread", None)
        try:
            self.pool.shutdown(wait=manager is None, cancel_futures=exc_type is not None)
            while manager is not None and manager.is_alive():
                manager.join(POLL_S)
        except BaseException:
            self._end_workers(procs)
            raise

    def _end_workers(self, procs: list) -> None:
        """The workers, which ignore SIGINT, ended here (each ends its plot process first:
        _worker_signals) and waited for, before the command discards what they were writing.
        Left to themselves, forked workers outlive the command: each holds the task queue's
        other end, so it never reads its end of file."""
        for proc in procs:
            proc.terminate()
        for proc in procs:
            # a forked worker can be stuck on a lock another thread of this process held when
            # it was forked: its SIGTERM handler then never runs, and SIGKILL ends it
            proc.join(WORKER_GRACE_S)
            if proc.is_alive():
                proc.kill()
                proc.join()
        self.pool.shutdown(wait=False, cancel_futures=True)

    def share(self, value: Any) -> Any:
        """`value` as the tasks receive it (pickled with each task)."""
        return value

    def map(self, fn: Callable, calls: Iterable[Sequence], progress: Progress = None) -> list:
        """fn(*args) for every args of `calls` in the pool's processes, the results in the order of
        `calls`; progress(done, total) as they finish."""
        futures = {self.pool.submit(fn, *args): i for i, args in enumerate(calls)}
        results: list = [None] * len(futures)
        pending, done = set(futures), 0
        while pending:   # polled, as the pool's shutdown (__exit__)
            finished, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for fut in finished:
                results[futures[fut]] = fut.result()
                done += 1
                if progress:
                    progress(done, len(futures))
        return results


WORKER_GRACE_S = 2.0   # a worker's time to end its plot processes once told to stop
POLL_S = 0.2           # how often the command's waits on its pool look for a Ctrl-C


def _worker_signals() -> None:
    """A pool process's signals: Ctrl-C reaches the whole process group, and the command stops
    the workers itself (ProcessPool.__exit__), so a worker ignores SIGINT; SIGTERM ends it
    after ending its plot processes. Forked, it had the command's handlers, which raised the
    command's stop inside the worker and printed its traceback."""
    import signal

    from mca_cli.render.plot_process import end_all   # here: no import in the handler

    def end_worker(signum, frame) -> None:
        """SIGTERM: the plot processes ended (a killed worker would leave them drawing into a
        folder the command discards), then the process, at once."""
        end_all()
        os._exit(128 + signum)

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, end_worker)


def loops_before_workers() -> None:
    """The compiled kernel and the report's loops loaded in this process (on a first command
    compiled, the kernel by its two compile processes) before a pool's processes start: a forked
    process keeps them and a spawned one loads them from the cache, where on a first run each
    would otherwise compile them, side by side with the others."""
    from mca_cli.analysis.report import compile_loops
    from mca_cli.core import engine

    engine.start_compiling()
    compile_loops()
    engine.kernel()


def open_executor(scheduler: str | None = None, jobs: int | None = 1, tasks: int | None = None,
                  security=None, insecure: bool = False, kernel: bool = True):
    """The executor for a command: a Dask cluster when `scheduler` is given (an address such
    as tcp://host:8786 or tls://host:8786, or "local" for a LocalCluster on this machine),
    else `jobs` local processes (None: one per core), inline when one process would do.
    `security`: a distributed.Security (default: the Dask configuration's); `insecure`: a plain
    tcp:// scheduler on another machine is accepted (cluster.check_address); kernel: the tasks
    run the compiled kernel (ProcessPool)."""
    if scheduler is not None:   # '' too: an empty address is refused, not a local run
        from mca_cli.commands.cluster import DaskExecutor

        return DaskExecutor(scheduler, security=security, insecure=insecure)
    jobs = max(1, jobs or os.cpu_count() or 1)
    if tasks is not None:
        jobs = min(jobs, tasks)
    return Inline() if jobs == 1 else ProcessPool(jobs, kernel)
