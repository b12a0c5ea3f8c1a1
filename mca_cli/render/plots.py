"""Plots: the paper's Figure 4 (map surface), the streamed envelope and the plot process.

The time figures (actuators, Figure 5, specific force) are in render/timeplots.py.

matplotlib is imported here only, inside the functions, so that the CLI starts fast. Any
format matplotlib writes is chosen by the file suffix.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np


COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
MAX_POINTS = 4000  # per line; longer traces are drawn as a min/max envelope per bucket


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path, dpi: int = 120) -> None:
    fmt = Path(path).suffix.lstrip(".") or "png"
    # PNG: zlib level 1 instead of 6 encodes ~0.1 s faster (lossless either way; the file is
    # ~1.5x larger)
    kw = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    fig.savefig(path, dpi=dpi, format=fmt, **kw)


def plot_map(path: Path, smap, *, dpi: int = 120, title: str | None = None) -> None:
    """The paper's Figure 4: the scale factor as a surface over excursion and velocity,
    with the trigger corridor (where the factor first falls below 1) marked; the filter
    factor beside it."""
    plt = _pyplot()
    from mca_cli.config.scalemap import corridor_excursion

    fig = plt.figure(figsize=(13, 5.4))
    e, v = np.meshgrid(smap.excursion, smap.velocity, indexing="ij")
    vlabel = "velocity toward limit v/v_max [-]"
    corridor_v = np.linspace(smap.velocity[0], smap.velocity[-1], 60)
    corridor_e = np.array([corridor_excursion(smap, x) for x in corridor_v])

    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(e, v, smap.scale, cmap="viridis", edgecolor="k", linewidth=0.2, alpha=0.85, vmin=0, vmax=1)
    ax.plot(corridor_e, corridor_v, np.ones_like(corridor_v) + 0.01, color="red", lw=2.5,
            label="trigger corridor", zorder=10)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_xlabel("excursion |e| [-]", labelpad=6)
    ax.set_ylabel(vlabel, labelpad=14)   # clear of the tick numbers at this view angle
    ax.set_zlabel("adaptive scale factor [-]")
    ax.set_zlim(0, 1.05)
    ax.view_init(elev=30, azim=-120)
    ax.set_title(f"adaptive scale factor — {smap.name}", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)

    ax = fig.add_subplot(1, 2, 2)
    cs = ax.contourf(e, v, smap.scale, levels=np.linspace(0, 1, 11), cmap="viridis", vmin=0, vmax=1)
    fig.colorbar(cs, ax=ax, label="adaptive scale factor [-]")
    cl = ax.contour(e, v, smap.filter, levels=np.linspace(0.1, 0.9, 9), colors="w", linewidths=0.7)
    ax.clabel(cl, fontsize=7, fmt="%.1f", inline_spacing=2)
    ax.plot(corridor_e, corridor_v, color="red", lw=2.5, label="trigger corridor (factor < 1 outside it)")
    ax.plot([], [], color="w", lw=0.7, label="filter factor contours")
    ax.set_xlabel("excursion |e| [-] (1 = stroke limit)")
    ax.set_ylabel(vlabel)
    # the legend below the axes: on them it covered contour labels
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, facecolor="0.7")
    ax.set_title("top view", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95) if title else None)
    _save(fig, path, dpi)
    plt.close(fig)


class EnvelopeSums:
    """A min/max envelope of several series built block by block, on one time axis, so a
    drive of any length is plotted from ~MAX_POINTS points per line without being held.

    Every `bucket` samples (from the drive's start) give two points: the bucket's first and
    last time, carrying each series' min and max in the order they occurred; peaks and limit
    crossings survive exactly, their time within a bucket. bucket = 1 keeps every sample.
    """

    def __init__(self, expected_samples: int, max_points: int = MAX_POINTS):
        self.bucket = max(1, -(-int(expected_samples) // (max_points // 2)))
        self.t: list[np.ndarray] = []
        self.y: list[np.ndarray] = []
        self._rest_t = np.empty(0)
        self._rest_y = None

    def add(self, time_s: np.ndarray, series: np.ndarray) -> None:
        """time_s (n,), series (n, m) of the next block."""
        if self.bucket == 1:
            self.t.append(np.array(time_s, dtype=float))
            self.y.append(np.array(series, dtype=float))
            return
        t = np.concatenate([self._rest_t, time_s])
        y = series if self._rest_y is None else np.concatenate([self._rest_y, series])
        full = (t.shape[0] // self.bucket) * self.bucket
        self._rest_t, self._rest_y = t[full:].copy(), y[full:].copy()
        if full:
            self._reduce(t[:full], y[:full])

    def _reduce(self, t: np.ndarray, y: np.ndarray) -> None:
        b = self.bucket
        k, m = t.shape[0] // b, y.shape[1]
        yb = y.reshape(k, b, m)
        imin, imax = yb.argmin(axis=1), yb.argmax(axis=1)
        lo, hi = yb.min(axis=1), yb.max(axis=1)
        first = np.where(imin <= imax, lo, hi)
        second = np.where(imin <= imax, hi, lo)
        tb = t.reshape(k, b)
        self.t.append(np.stack([tb[:, 0], tb[:, -1]], axis=1).ravel())
        self.y.append(np.stack([first, second], axis=1).reshape(2 * k, m))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(time (p,), series (p, m)) of the envelope so far, the partial last bucket included."""
        if self._rest_t.shape[0]:
            t, y = self._rest_t, self._rest_y
            self._rest_t, self._rest_y = np.empty(0), None
            b, self.bucket = self.bucket, t.shape[0]
            self._reduce(t, y)
            self.bucket = b
        if not self.t:
            return np.empty(0), np.empty((0, 0))
        return np.concatenate(self.t), np.concatenate(self.y)


class PlotProcess:
    """A plot drawn by a second Python process, started before the replay it plots: matplotlib's
    import (~0.35 s) and the drawing (~0.4 s) then run on another core while this process
    replays. `draw(fn, path, *args, **kw)` sends it a plot function and its arguments;
    `wait()` returns once the file is written, or raises with the worker's error; `close()`
    ends it if it is still running (an error or an interrupt)."""

    def __init__(self):
        root = str(Path(__file__).resolve().parents[2])
        code = f"import sys; sys.path.insert(0, {root!r}); from mca_cli.render.plots import _serve; _serve()"
        self._proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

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
        if self._proc is None:
            return
        err = self._proc.stderr.read().decode(errors="replace")
        if self._proc.wait() != 0:
            raise RuntimeError(f"plotting failed: {err.strip().splitlines()[-1] if err.strip() else self._proc.returncode}")

    def close(self) -> None:
        if self._proc is None:
            return
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        for f in (self._proc.stdin, self._proc.stderr):
            if f is not None and not f.closed:
                f.close()


def _serve() -> None:
    """The worker of PlotProcess: import matplotlib first, then draw what arrives on stdin."""
    _pyplot()
    try:
        jobs = pickle.load(sys.stdin.buffer)
    except EOFError:  # the replay ended without a plot (an error): nothing to draw
        return
    _draw(jobs)


def _draw(jobs: list[tuple]) -> None:
    for fn, path, args, kwargs in jobs:
        fn(Path(path), *args, **kwargs)
