"""A log's first pass in a forked child, while this process prepares something else.

`mca replay` spends about as long loading numba and the cached kernel as it spends on the
first pass over a 10-minute 1 kHz log (docs/performance.md, "How `mca replay` uses the two
cores"); the two need nothing of each other. So, where it is safe, the pass runs in a child
forked from this process (every module already imported: it starts in milliseconds), writing
the spool file this process opened, while the `steps` run here. The child sends back what the
pass decided (the LogScan, the spool's state) and the warnings it raised, which are raised
again here, in order, as the pass would have raised them; an InputError is raised here as if
the pass had run here, as soon as a step ends after it.

What keeps the child from outliving or confusing the command:
- Ctrl-C and SIGTERM are blocked across the fork, so neither runs the command's handlers in
  the child; the child then takes them at their default (it ends), or keeps them ignored.
- It is killed when the command ends early (an error, an interrupt), and by the kernel when
  the command's process dies (PR_SET_PDEATHSIG); it keeps none of the command's other files
  open (the plot process's pipe, say).
- A child ended by Ctrl-C or SIGTERM hands that signal back to the command (which stops as it
  would have); a child that failed otherwise leaves the pass to the command, into a new spool.

Fork only where it is safe: on Linux, from a process with no other Python thread (a thread
could hold a lock the child then needs), with a spool file to share and a log that exists.
Everywhere else the pass runs here, then the steps: the same result, one after the other.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import select
import signal
import sys
import threading
import warnings
from typing import Callable, Sequence

from mca_cli.errors import InputError, MCAWarning

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_PR_SET_PDEATHSIG = 1   # prctl(2): the signal this process gets when its parent ends


def can_fork() -> bool:
    """Whether a child may be forked from this process now (see the module docstring)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork") and threading.active_count() == 1


def scan_beside(log, steps: Sequence[Callable[[], None]]):
    """log.scan() and each of `steps`, side by side where can_fork(); returns the scan."""
    if not (log.path.exists() and can_fork() and log.open_spool() is not None):
        return scan_beside_here(log, steps)
    read_fd, write_fd = os.pipe()
    parent = os.getpid()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        pid = os.fork()
    except OSError:   # no process to be had: the pass here
        pid = None
    finally:
        if os.getpid() == parent:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    if pid == 0:
        _child(log, read_fd, write_fd, parent, mask)   # never returns
    os.close(write_fd)
    if pid is None:
        os.close(read_fd)
        return scan_beside_here(log, steps)
    payload = None
    try:
        for step in steps:
            step()
            if payload is None and select.select([read_fd], [], [], 0)[0]:
                payload = _read_all(read_fd)   # the child is done: a refusal is raised at once
                if _refused(payload):
                    break
        if payload is None:
            payload = _read_all(read_fd)
    finally:
        os.close(read_fd)
        status = _reap(pid, kill=payload is None)
    return _result(log, payload, status)


def scan_beside_here(log, steps: Sequence[Callable[[], None]]):
    """The pass here, then the steps."""
    scan = log.scan()
    for step in steps:
        step()
    return scan


def _child(log, read_fd: int, write_fd: int, parent: int, mask) -> None:
    status = 1
    try:
        os.close(read_fd)
        _end_with_parent(parent)
        for sig in STOP_SIGNALS:   # the command's handlers are not the child's; an ignored one stays so
            if signal.getsignal(sig) is not signal.SIG_IGN:
                signal.signal(sig, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        _close_others(keep={0, 1, 2, write_fd, log.spool_fileno()})
        with warnings.catch_warnings(record=True) as caught:   # the command's filters decide, as here
            try:
                out = ("scan", log.scan(), log.spool_state(), _recorded(caught))
            except InputError as err:
                out = ("error", err, None, _recorded(caught))
        data = pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL)
        view = memoryview(data)
        while view:
            view = view[os.write(write_fd, view):]
        status = 0
    except BaseException:   # anything else: the command runs the pass itself
        status = 1
    finally:
        os._exit(status)


def _end_with_parent(parent: int) -> None:
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:   # it ended before the request took hold
        os._exit(1)


def _close_others(keep: set[int]) -> None:
    for name in os.listdir("/proc/self/fd"):
        fd = int(name)
        if fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _recorded(caught) -> list[tuple]:
    return [(w.message, w.category, w.filename, w.lineno) for w in caught]


def _read_all(fd: int) -> bytes:
    parts = []
    while True:
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return b"".join(parts)
        parts.append(chunk)


def _refused(payload: bytes) -> bool:
    try:
        return pickle.loads(payload)[0] == "error"
    except Exception:
        return False


def _reap(pid: int, kill: bool) -> int | None:
    """The child's wait status (None if it cannot be had: SIGCHLD ignored, it was reaped)."""
    if kill:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        return os.waitpid(pid, 0)[1]
    except ChildProcessError:
        return None


def _result(log, payload: bytes, status: int | None):
    try:
        kind, value, spool_state, caught = pickle.loads(payload)
    except Exception:   # the child ended without a result
        if status is not None and os.WIFSIGNALED(status) and os.WTERMSIG(status) in STOP_SIGNALS:
            signal.raise_signal(os.WTERMSIG(status))   # stopped: this process stops as it would have
        log.open_spool()   # else the pass here, into a new spool file (the child may have written the old)
        return log.scan()
    for message, category, filename, lineno in caught:
        with warnings.catch_warnings():
            if issubclass(category, MCAWarning):   # as io/log._warn raises them: every time
                warnings.simplefilter("always", MCAWarning)
            warnings.warn_explicit(message, category, filename, lineno)
    if kind == "error":
        raise value
    log.adopt_spool(spool_state)
    return value
