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
  the command's process dies (PR_SET_PDEATHSIG); it closes the command's pipes and sockets
  (the plot process's input, say), whose other ends would wait on it.
- The inputs it records (the files read) are recorded here too: no output replaces them.
- A child ended by Ctrl-C or SIGTERM hands that signal back to the command where it stops the
  command (the CLI's handlers, KeyboardInterrupt); a child that failed otherwise leaves the pass
  to the command, into a new spool.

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
import stat
import sys
import threading
import warnings
from pathlib import Path
from typing import Callable, Sequence

from mca_cli.config.inputs import adopt_inputs, recorded_inputs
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
    try:
        read_fd, write_fd = os.pipe()
    except OSError:   # no descriptors to spare: the pass here
        return scan_beside_here(log, steps)
    parent = os.getpid()
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        pid = os.fork()
    except OSError:   # no process to be had: the pass here
        os.close(read_fd)
        os.close(write_fd)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        return scan_beside_here(log, steps)
    if pid == 0:
        _child(log, read_fd, write_fd, parent, mask)   # never returns
    payload = None
    try:   # entered before the stop signals are let through again: the child is always reaped
        os.close(write_fd)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for step in steps:
            step()
            if payload is None and _ready(read_fd):
                payload = _read_all(read_fd)   # the child is done: a refusal is raised at once
                if _refused(payload):
                    break
        if payload is None:
            payload = _read_all(read_fd)
    finally:
        try:
            os.close(read_fd)
        finally:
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
        _close_pipes(keep={0, 1, 2, write_fd, *_named_fds(log.path)})
        with warnings.catch_warnings(record=True) as caught:   # the command's filters decide, as here
            try:
                out = ("scan", log.scan(), log.spool_state(), _recorded(caught), recorded_inputs())
            except InputError as err:
                out = ("error", err, None, _recorded(caught), recorded_inputs())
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


def _close_pipes(keep: set[int]) -> None:
    """Close the command's pipes and sockets (the plot process's input, say), which would keep
    their other ends waiting on the child; files stay open (a log given as /dev/fd/N is one)."""
    for name in os.listdir("/proc/self/fd"):
        fd = int(name)
        if fd in keep:
            continue
        try:
            mode = os.fstat(fd).st_mode
            if stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
                os.close(fd)
        except OSError:   # the listing's own descriptor, closed since
            pass


def _named_fds(path) -> set[int]:
    """The descriptor a log path such as /dev/fd/5 or /proc/self/fd/5 names, if any."""
    parts = Path(path).parts
    return {int(parts[-1])} if len(parts) >= 3 and parts[-2] == "fd" and parts[-1].isdigit() else set()


def _recorded(caught) -> list[tuple]:
    return [(w.message, w.category, w.filename, w.lineno) for w in caught]


def _ready(fd: int) -> bool:
    poller = select.poll()   # not select.select: it refuses descriptors from 1024 on
    poller.register(fd, select.POLLIN | select.POLLHUP)
    return bool(poller.poll(0))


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
    """The child's wait status (None if it cannot be had: SIGCHLD ignored, it was reaped). A
    stop that arrives meanwhile ends the child, waits for it, and then goes on."""
    stop = None
    while True:
        if kill:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            status = os.waitpid(pid, 0)[1]
            break
        except ChildProcessError:
            status = None
            break
        except BaseException as err:
            stop, kill = err, True
    if stop is not None:
        raise stop
    return status


def _result(log, payload: bytes, status: int | None):
    try:
        kind, value, spool_state, caught, inputs = pickle.loads(payload)
    except Exception:   # the child ended without a result
        sig = os.WTERMSIG(status) if status is not None and os.WIFSIGNALED(status) else None
        if sig in STOP_SIGNALS and _stops_here(sig):
            signal.raise_signal(sig)   # stopped: this process stops as it would have
        log.open_spool()   # else the pass here, into a new spool file (the child may have written the old)
        return log.scan()
    adopt_inputs(inputs)   # the logs it read: no output of this run may replace them
    for message, category, filename, lineno in caught:
        _warn_again(message, category, filename, lineno)
    if kind == "error":
        raise value
    log.adopt_spool(spool_state)
    return value


def _stops_here(sig: int) -> bool:
    """Whether `sig` raised here stops this command as an exception (the CLI's handler, or
    Python's KeyboardInterrupt) rather than ending the process or doing nothing."""
    return callable(signal.getsignal(sig))   # SIG_DFL and SIG_IGN are not


def _warn_again(message, category, filename: str, lineno: int) -> None:
    """A warning of the child's pass raised here as the pass would have raised it: the
    MCAWarnings as io/log._warn does (every time), others at their own place, with their
    module's name and registry."""
    if issubclass(category, MCAWarning):
        with warnings.catch_warnings():
            warnings.simplefilter("always", MCAWarning)
            warnings.warn_explicit(message, category, filename, lineno)
        return
    module = next((m for m in list(sys.modules.values()) if getattr(m, "__file__", None) == filename), None)
    registry = vars(module).setdefault("__warningregistry__", {}) if module is not None else None
    warnings.warn_explicit(message, category, filename, lineno,
                           module=module.__name__ if module is not None else None, registry=registry)
