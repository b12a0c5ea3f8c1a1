"""The Dask executor (`--scheduler ADDRESS`): the same tasks as a local run, on a
`dask.distributed` cluster. Imported only when a scheduler is named (the `[dask]` extra).

A task's arguments are pickled and sent to a worker with it: the loaded setup (geometry,
washout, map, latched factors) and the input profile travel with the task, so the workers
need the package installed, not the config files. Drive files and the output folder must be
on a file system every worker sees under the same path. A worker lost mid-run has its tasks
run again elsewhere by the scheduler; the tasks are written so that this is safe (see
batch.run_job). A `tls://` address uses the Dask configuration's certificates
(`distributed.comm.tls.*`), or the `security` given.
"""

from __future__ import annotations

import asyncio
import os
from typing import Any, Callable, Iterable, Sequence

from mca_cli import __version__
from mca_cli.commands.common import Progress
from mca_cli.errors import InputError

try:
    from distributed import Client, LocalCluster, WorkerPlugin, as_completed
except ImportError:   # the [dask] extra is not installed: the executor says so when opened
    Client = LocalCluster = as_completed = None
    WorkerPlugin = object


def warm_kernels() -> None:
    """Compile (or load from numba's cache) every compiled function a replay runs — the MCA
    kernel, the fidelity sums, the perception filters — on a 2-s drive at rest."""
    import numpy as np

    from mca_cli.analysis.report import replay_report
    from mca_cli.commands.pipeline import run
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.drive import Drive

    setup = load_setup()
    t = np.arange(int(2 * setup.washout.rate_hz)) / setup.washout.rate_hz
    still = np.zeros((t.size, 3))
    replay_report(run(setup, Drive(t, still, still, "warm-up"), adaptive=True), setup.geometry,
                  algorithm="adaptive", inputs={})


class WarmKernels(WorkerPlugin):
    """Set up on every worker, those joining later included: its numba kernels are compiled
    once, before its first task, off the worker's event loop."""

    name = "mca-warm-kernels"   # registered again by the next run: replaced, not doubled

    async def setup(self, worker) -> None:
        await asyncio.get_running_loop().run_in_executor(None, warm_kernels)


def _configured_tls(address: str):
    """The Dask configuration's TLS security (distributed.comm.tls.*: files, or env vars
    such as DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT), checked to hold what a client needs."""
    from distributed import Security

    sec = Security()
    missing = [key for key, value in (("ca-file", sec.tls_ca_file), ("client.cert", sec.tls_client_cert))
               if not value]
    if missing:
        raise InputError(address, "--scheduler", "a tls:// scheduler needs certificates (expected "
                         + " and ".join(f"distributed.comm.tls.{k}" for k in missing)
                         + " in the Dask configuration; docs/scaling.md)")
    return sec


def worker_version() -> str:
    return __version__


class DaskExecutor:
    """Tasks on the cluster at `address` ("local": a LocalCluster of one single-threaded
    worker process per core, on 127.0.0.1)."""

    def __init__(self, address: str, security=None):
        self.address = address
        self.security = security
        self.cluster = None
        self.client = None

    def __enter__(self):
        if Client is None:
            raise InputError(None, "--scheduler", "needs dask.distributed (expected the [dask] extra: "
                             "pip install \"mca_cli[dask]\")")
        if self.address.startswith("tls://") and self.security is None:
            self.security = _configured_tls(self.address)
        try:
            if self.address == "local":
                self.cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None, security=self.security,
                                            protocol="tls" if self.security is not None else None)
                self.client = Client(self.cluster, security=self.security)
            else:
                self.client = Client(self.address, security=self.security)
        except (OSError, TimeoutError, ValueError) as err:
            self.__exit__(None, None, None)
            raise InputError(self.address, "--scheduler", f"no Dask scheduler answered ({' '.join(str(err).split())}) "
                             "(expected the address of a running scheduler, e.g. tcp://host:8786)") from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        try:
            self._check_workers()
            self.client.register_plugin(WarmKernels())
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _check_workers(self) -> None:
        """Every worker runs this version of mca (a task pickles functions by name)."""
        try:
            versions = self.client.run(worker_version)
        except Exception as err:
            raise InputError(self.address, "--scheduler", f"a worker cannot run mca ({type(err).__name__}: "
                             f"{' '.join(str(err).split())}) (expected mca_cli {__version__} installed on "
                             "every worker)") from None
        other = {w: v for w, v in versions.items() if v != __version__}
        if other:
            w, v = next(iter(other.items()))
            raise InputError(self.address, "--scheduler", f"worker {w} runs mca_cli {v} (expected {__version__} "
                             "on every worker, as here)")

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def share(self, value: Any) -> Any:
        """The value sent to the cluster once; tasks given the future receive the value."""
        return self.client.scatter(value, hash=False)

    def map(self, fn: Callable, calls: Iterable[Sequence], progress: Progress = None) -> list:
        # pure=False: two equal calls are two tasks (no result is shared by key)
        futures = [self.client.submit(fn, *args, pure=False) for args in calls]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list = [None] * len(futures)
        try:
            for done, fut in enumerate(as_completed(futures), 1):
                results[index[fut.key]] = fut.result()
                if progress:
                    progress(done, len(futures))
        except BaseException:   # an error, or Ctrl-C: nothing more is started for this run
            self.client.cancel(futures)
            raise
        return results

