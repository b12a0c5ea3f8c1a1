"""A log's first pass in a forked child, while this process prepares something else.

`mca replay` spends about as long loading numba and the cached kernel as it spends on the
first pass over a 10-minute 1 kHz log (docs/performance.md, "End to end"); the two need
nothing of each other. So, where it is safe, the pass runs in a child forked from this
process (it has every module already imported, and costs a few milliseconds to start),
writing the spool file this process opened, while `meanwhile()` runs here. The child sends
back what the pass decided (the LogScan, the spool's state) and the warnings it raised, which
are raised again here in order; an InputError is raised here as if the pass had run here.

Fork only where it is safe and gains: on Linux, from a process with no other thread (a
thread could hold a lock the child then needs), and with a spool file to share. Everywhere
else the pass runs here, then `meanwhile()`: the same result, one after the other.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import warnings
from typing import Callable

from mca_cli.errors import InputError


def can_fork() -> bool:
    """Whether a child may be forked from this process now (see the module docstring)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def scan_beside(log, meanwhile: Callable[[], None]):
    """log.scan() and meanwhile(), side by side where can_fork(); returns the scan."""
    spool = log.open_spool()
    if spool is None or not can_fork():
        scan = log.scan()
        meanwhile()
        return scan
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:   # the child: the pass, its result down the pipe, and out without any cleanup
        os.close(read_fd)
        _child(log, write_fd)
    os.close(write_fd)
    try:
        meanwhile()
        with os.fdopen(read_fd, "rb") as fh:
            read_fd = None
            payload = fh.read()
    finally:
        if read_fd is not None:
            os.close(read_fd)
        _reap(pid, kill=read_fd is not None)
    return _result(log, payload)


def _child(log, write_fd: int) -> None:
    status = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)   # an interrupt ends the parent; it ends this too
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                out = ("scan", log.scan(), log.spool_state(), [w.message for w in caught])
            except InputError as err:
                out = ("error", err, None, [w.message for w in caught])
        data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
        with os.fdopen(write_fd, "wb") as fh:
            fh.write(data)
    except BaseException:   # anything else: the parent runs the pass itself
        status = 1
    finally:
        os._exit(status)


def _reap(pid: int, kill: bool) -> None:
    if kill:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    os.waitpid(pid, 0)


def _result(log, payload: bytes):
    try:
        kind, value, spool_state, caught = pickle.loads(payload)
    except Exception:   # the child failed outside the pass (nothing sent): run it here,
        log.open_spool()  # into a new spool file (the child may have written part of the old one)
        return log.scan()
    for message in caught:
        warnings.warn(message, stacklevel=3)
    if kind == "error":
        raise value
    log.adopt_spool(spool_state)
    return value
