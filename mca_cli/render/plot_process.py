"""The plot worker: a second Python process that draws figures while the replay runs."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

from mca_cli.render.mpl import pyplot


BEHIND_COMPILE_NICE = 10   # the plot process's niceness while the kernel compiles elsewhere


class PlotProcess:
    """A plot drawn by a second Python process, started before the replay it plots: matplotlib's
    import (~0.35 s) and the drawing (~0.4 s) then run on another core while this process
    replays. `draw(fn, path, *args, **kw)` sends it a plot function and its arguments;
    `wait()` returns once the file is written, or raises with the worker's error; `close()`
    ends it if it is still running (an error or an interrupt)."""

    def __init__(self, behind_compile: bool = False):
        root = str(Path(__file__).resolve().parents[2])
        # behind_compile: a first command, whose kernel a second process is compiling: this
        # one yields the cores to it (it has seconds to import matplotlib before the data comes)
        nice = f"import os; os.nice({BEHIND_COMPILE_NICE}); " if behind_compile else ""
        code = (f"{nice}import sys; sys.path.insert(0, {root!r}); "
                "from mca_cli.render.plot_process import _serve; _serve()")
        self._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        _LIVE.add(self)

    def yield_to_compile(self) -> None:
        """Run at BEHIND_COMPILE_NICE from now on: a kernel compile started after this process
        (a first command) needs the cores more than its import does."""
        try:
            os.setpriority(os.PRIO_PROCESS, self._proc.pid, min(os.nice(0) + BEHIND_COMPILE_NICE, 19))
        except (OSError, AttributeError):   # it has ended (its error comes with wait()), or no such call here
            pass

    def draw(self, fn, path: Path, *args, **kwargs) -> None:
        """fn(path, *args, **kwargs) in the worker; here, if fn cannot be sent (pickled by name)."""
        self.draw_many([(fn, path, args, kwargs)])

    def draw_many(self, jobs: list[tuple]) -> None:
        """Several figures, jobs of (fn, path, args, kwargs), drawn one after the other."""
        jobs = [(fn, str(path), tuple(args), dict(kwargs)) for fn, path, args, kwargs in jobs]
        try:
            payload = pickle.dumps(jobs, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError):
            self.close()
            self._proc = None
            _draw(jobs)
            return
        try:
            self._proc.stdin.write(payload)
            self._proc.stdin.close()
        except BrokenPipeError:
            pass  # the worker failed early; wait() reports why

    def wait(self) -> None:
        """Wait for the plot process to finish; RuntimeError with its last error line if it
        failed."""
        if self._proc is None:
            return
        err = self._proc.stderr.read().decode(errors="replace")
        if self._proc.wait() != 0:
            raise RuntimeError(f"plotting failed: {err.strip().splitlines()[-1] if err.strip() else self._proc.returncode}")

    def close(self) -> None:
        """Stop the plot process if it still runs (nothing is left behind)."""
        _LIVE.discard(self)
        if self._proc is None:
            return
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        for f in (self._proc.stdin, self._proc.stderr):
            if f is not None and not f.closed:
                f.close()


_LIVE: set = set()   # the plot processes of this process not yet closed


def end_all() -> None:
    """Close every plot process of this process (a pool worker being ended)."""
    for plotter in list(_LIVE):
        plotter.close()


@contextmanager
def plot_worker(plots: bool, behind_compile: bool = False, started: PlotProcess | None = None):
    """A PlotProcess for as long as the block runs (None without plots): `started`, or a new
    one. It writes into a staging folder: on any failure or interrupt it is ended here,
    before the folder is discarded."""
    if not plots:
        if started is not None:
            started.close()
        yield None
        return
    plotter = started if started is not None else PlotProcess(behind_compile=behind_compile)
    try:
        yield plotter
    finally:
        plotter.close()


def _serve() -> None:
    """The worker of PlotProcess: import matplotlib first, then draw what arrives on stdin."""
    pyplot()
    try:
        jobs = pickle.load(sys.stdin.buffer)
    except EOFError:  # the replay ended without a plot (an error): nothing to draw
        return
    _draw(jobs)
    # the figures are written and closed: leave without the interpreter's teardown with
    # matplotlib loaded (~0.15 s), which the replay would wait for
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _draw(jobs: list[tuple]) -> None:
    for fn, path, args, kwargs in jobs:
        fn(Path(path), *args, **kwargs)
