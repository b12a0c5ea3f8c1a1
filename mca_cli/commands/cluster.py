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
import ipaddress
import os
import socket
import struct
import time
from typing import Any, Callable, Iterable, Sequence

from mca_cli import __version__
from mca_cli.commands.common import Progress
from mca_cli.errors import InputError

try:
    from distributed import Client, LocalCluster, WorkerPlugin, wait
except ImportError:   # the [dask] extra is not installed: the executor says so when opened
    Client = LocalCluster = wait = None
    WorkerPlugin = object

# Bounded waits (docs/scaling.md): for the scheduler's first message, for a worker to join
# (and each worker to answer the version check), and between two checks for new workers
# while the tasks run. None of them can leave a run waiting for ever.
GREETING_S = 10.0
WORKER_WAIT_S = 60.0
POLL_S = 2.0
# A Dask scheduler greets a client with one message framed as (total length: uint64, frame
# count: uint64, ...): a handshake of a few hundred bytes. Anything else is another server,
# whose bytes Dask would read as a length and try to allocate (3 EiB for an SSH banner).
MAX_GREETING_BYTES = 1 << 26
MAX_GREETING_FRAMES = 1 << 10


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
        """Compile the kernels on `worker` (run by Dask when the worker joins)."""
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
    """The mca version of the process it runs in (asked of every worker on connecting)."""
    return __version__


def host_port(address: str) -> tuple[str, str, int | None]:
    """(scheme, host, port) of a Dask address: tcp://h:p, tls://h:p, h:p (tcp), [v6]:p."""
    scheme, _, rest = address.rpartition("://")
    rest = rest.split("/", 1)[0]
    if rest.startswith("["):
        host, _, port = rest[1:].partition("]")
        port = port.lstrip(":")
    else:
        host, _, port = rest.rpartition(":") if rest.count(":") == 1 else (rest, "", "")
    return scheme or "tcp", host, int(port) if port.isdigit() else None


def is_loopback(host: str) -> bool:
    """This machine only: localhost or a loopback address (names are not resolved)."""
    if host.lower() in ("localhost", "localhost.localdomain", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_address(address: str, insecure: bool) -> None:
    """Refuse an address that is not one: a plain (unencrypted, unauthenticated) connection to
    another machine unless `insecure`: whoever can reach that scheduler can send code to run."""
    if not address.strip():
        raise InputError(repr(address), "--scheduler", "is empty (expected tcp://host:8786, tls://host:8786 or "
                         "local)")
    scheme, host, _ = host_port(address)
    if scheme != "tls" and not is_loopback(host) and not insecure:
        raise InputError(address, "--scheduler", f"a plain {scheme}:// connection to another machine: anyone "
                         "who can reach its scheduler can run code on its workers (expected tls:// with "
                         "certificates, docs/scaling.md, or --insecure on a network you trust)")


def check_greeting(address: str, timeout_s: float = GREETING_S) -> None:
    """Over plain TCP, the first bytes of the server at `address` are read and judged before
    Dask reads them: a server that is not a Dask scheduler (or sends nothing) is one line."""
    scheme, host, port = host_port(address)
    if scheme != "tcp" or port is None:
        return
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as err:   # refused, unreachable, or no answer within timeout_s
        raise InputError(address, "--scheduler", f"no Dask scheduler answered ({err.strerror or err or 'timed out'}) "
                         "(expected the address of a running scheduler, e.g. tcp://host:8786)") from None
    try:
        with sock:
            head = b""
            deadline = time.monotonic() + timeout_s
            while len(head) < 16 and time.monotonic() < deadline:
                sock.settimeout(max(deadline - time.monotonic(), 0.01))
                got = sock.recv(16 - len(head))
                if not got:
                    break
                head += got
    except TimeoutError:   # socket.timeout
        head = None
    except OSError as err:
        raise InputError(address, "--scheduler", f"no Dask scheduler answered ({err.strerror or err}) (expected "
                         "the address of a running scheduler, e.g. tcp://host:8786)") from None
    if not head:
        raise InputError(address, "--scheduler", f"the server there sent no Dask greeting within {timeout_s:g} s "
                         "(expected a Dask scheduler's address, e.g. tcp://host:8786)")
    if len(head) < 16 or not (0 < struct.unpack("<Q", head[:8])[0] <= MAX_GREETING_BYTES
                              and 0 < struct.unpack("<Q", head[8:])[0] <= MAX_GREETING_FRAMES):
        shown = head[:16].decode("ascii", "replace").translate({i: "?" for i in range(32)})
        raise InputError(address, "--scheduler", f"the server there is not a Dask scheduler (it sent {shown!r}; "
                         "expected the address of a Dask scheduler)")


class DaskExecutor:
    """Tasks on the cluster at `address` ("local": a LocalCluster of one single-threaded
    worker process per core, on 127.0.0.1)."""

    def __init__(self, address: str, security=None, insecure: bool = False):
        self.address = address
        self.security = security
        self.insecure = insecure
        self.cluster = None
        self.client = None
        self.checked: set[str] = set()   # workers that answered the version check

    def __enter__(self):
        if Client is None:
            raise InputError(None, "--scheduler", "needs dask.distributed (expected the [dask] extra: "
                             "pip install \"mca_cli[dask]\")")
        if self.address != "local":
            check_address(self.address, self.insecure)
        if self.address.startswith("tls://") and self.security is None:
            self.security = _configured_tls(self.address)
        try:
            if self.address != "local":
                check_greeting(self.address)
            if self.address == "local":
                self.cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None, security=self.security,
                                            protocol="tls" if self.security is not None else None)
                self.client = Client(self.cluster, security=self.security)
            else:
                self.client = Client(self.address, security=self.security)
        except InputError:   # check_greeting's own line (an InputError is a ValueError too)
            self.__exit__(None, None, None)
            raise
        except (OSError, TimeoutError, ValueError, MemoryError) as err:
            self.__exit__(None, None, None)
            raise InputError(self.address, "--scheduler", f"no Dask scheduler answered ({' '.join(str(err).split())}) "
                             "(expected the address of a running scheduler, e.g. tcp://host:8786)") from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        try:
            self._check_workers()
            try:
                self.client.register_plugin(WarmKernels())
            except Exception:   # a worker without mca that joined since the check: named in one line
                self._check_new_workers()
                raise
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _check_workers(self) -> None:
        """Every worker runs this version of mca (a task pickles functions by name); at least one
        joins within WORKER_WAIT_S."""
        try:
            self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except (TimeoutError, OSError):
            raise InputError(self.address, "--scheduler", f"no worker joined the scheduler within {WORKER_WAIT_S:g} s "
                             "(expected at least one running worker with mca installed)") from None
        self._check_new_workers()

    def _listed_workers(self) -> set:
        return set(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def _check_new_workers(self) -> None:
        """The version check on each worker not checked yet, each bounded by WORKER_WAIT_S: a worker
        without mca, with another version, or one that does not answer (a dead worker the
        scheduler still lists) is one line. A worker that leaves the scheduler while its check
        waits is no longer one of the run's (a worker that could not start: its check could
        never run) and is dropped."""
        workers = [w for w in self._listed_workers() if w not in self.checked]
        if not workers:
            return
        futures = {w: self.client.submit(worker_version, workers=[w], allow_other_workers=False, pure=False)
                   for w in workers}
        deadline = time.monotonic() + WORKER_WAIT_S
        while True:
            waiting = [f for f in futures.values() if not f.done()]
            if not waiting:
                break
            try:
                wait(waiting, timeout=min(POLL_S, max(0.01, deadline - time.monotonic())))
                continue
            except TimeoutError:
                pass
            gone = [w for w in futures if not futures[w].done() and w not in self._listed_workers()]
            self.client.cancel([futures.pop(w) for w in gone])
            late = [w for w, f in futures.items() if not f.done()]
            if late and time.monotonic() >= deadline:
                self.client.cancel(list(futures.values()))
                raise InputError(self.address, "--scheduler", f"worker {late[0]} did not answer within "
                                 f"{WORKER_WAIT_S:g} s (expected every worker the scheduler lists to be running)")
        for w, fut in futures.items():
            err = fut.exception()
            if err is not None:
                raise InputError(self.address, "--scheduler", f"worker {w} cannot run mca ({type(err).__name__}: "
                                 f"{' '.join(str(err).split())[:200]}) (expected mca_cli {__version__} installed on "
                                 "every worker)") from None
            if fut.result() != __version__:
                raise InputError(self.address, "--scheduler", f"worker {w} runs mca_cli {fut.result()} (expected "
                                 f"{__version__} on every worker, as here)")
            self.checked.add(w)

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
        """fn(*args) for every args of `calls` as cluster tasks, the results in the order of
        `calls`; progress(done, total) as they finish."""
        futures = [self.client.submit(fn, *args, pure=False) for args in calls]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list = [None] * len(futures)
        pending, done = set(futures), 0
        alone_since = None   # when the scheduler was last seen without a worker
        try:
            while pending:
                try:   # wakes every POLL_S to check the workers that joined meanwhile
                    finished, pending = wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    finished = set()
                for fut in finished:
                    if fut.status == "error":   # a worker without mca fails the tasks it is given:
                        self._check_new_workers()   # that worker named in one line, not its error
                    results[index[fut.key]] = fut.result()
                    done += 1
                    if progress:
                        progress(done, len(futures))
                if pending:
                    alone_since = self._watch_workers(alone_since)
        except BaseException:   # an error, or Ctrl-C: nothing more is started for this run
            self.client.cancel(futures)
            raise
        return results

    def _watch_workers(self, alone_since: float | None) -> float | None:
        """While tasks wait: workers that joined are checked; no worker for WORKER_WAIT_S ends
        the run with one line instead of a wait for ever."""
        if not self._listed_workers():
            now = time.monotonic()
            if alone_since is not None and now - alone_since > WORKER_WAIT_S:
                raise InputError(self.address, "--scheduler", f"no worker left on the scheduler for "
                                 f"{WORKER_WAIT_S:g} s (expected running workers until the tasks are done)")
            return alone_since if alone_since is not None else now
        self._check_new_workers()
        return None
