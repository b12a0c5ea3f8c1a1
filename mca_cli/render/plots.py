"""Plots: actuator traces, the paper's Figure 4 (map surface) and Figure 5 (comparison).

matplotlib is imported here only, inside the functions, so that the CLI starts fast. Any
format matplotlib writes is chosen by the file suffix.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np

from mca_cli.conventions import G

COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
MAX_POINTS = 4000  # per line; longer traces are drawn as a min/max envelope per bucket


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate (t, y) to at most ~max_points keeping each bucket's min and max, so peaks survive."""
    n = t.shape[0]
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    size = n // buckets
    m = buckets * size
    yb = y[:m].reshape(buckets, size)
    tb = t[:m].reshape(buckets, size)
    imin, imax = yb.argmin(axis=1), yb.argmax(axis=1)
    first = np.minimum(imin, imax)
    second = np.maximum(imin, imax)
    rows = np.arange(buckets)
    tt = np.stack([tb[rows, first], tb[rows, second]], axis=1).ravel()
    yy = np.stack([yb[rows, first], yb[rows, second]], axis=1).ravel()
    return np.append(tt, t[m:]), np.append(yy, y[m:])


def _save(fig, path: Path) -> None:
    fmt = Path(path).suffix.lstrip(".") or "png"
    # PNG: zlib level 1 instead of 6 encodes ~0.1 s faster (lossless either way; the file is
    # ~1.5x larger)
    kw = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    fig.savefig(path, dpi=120, format=fmt, **kw)


def _shade(ax, t, mask, colour, label):
    """Shade time spans where mask is true."""
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.15, lw=0, label=label if k == 0 else None)


def plot_actuators(path: Path, time_s, lengths_m, velocities_mps, geometry, *, title: str,
                   scale=None) -> None:
    """Six actuator lengths with their limits, velocities with ±max, and the factor if adaptive."""
    plt = _pyplot()
    rows = 3 if scale is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(11, 3.0 * rows + 1), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2, 1][:rows]})
    ax = axes[0]
    out_len = (lengths_m > geometry.max_length_m) | (lengths_m < geometry.min_length_m)
    _shade(ax, time_s, out_len.any(axis=1), "red", "outside stroke")
    for i in range(6):
        ax.plot(*envelope(time_s, lengths_m[:, i]), color=COLOURS[i], lw=0.9, label=f"l{i + 1}")
    for lim, txt in ((geometry.max_length_m, "max"), (geometry.min_length_m, "min")):
        ax.axhline(lim, color="k", lw=1.4)
        ax.annotate(f"{txt} {lim:.3f} m", (time_s[0], lim), xytext=(3, 3 if txt == "max" else -11),
                    textcoords="offset points", fontsize=8)
    ax.axhline(geometry.mid_length_m, color="grey", lw=0.6, ls=":")
    ax.set_ylabel("actuator length [m]")
    ax.set_title(title)
    # legends beside the axes, not on them: the peaks near the limits are what matters
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)

    ax = axes[1]
    out_vel = np.abs(velocities_mps) > geometry.max_velocity_mps
    _shade(ax, time_s, out_vel.any(axis=1), "red", "over max velocity")
    for i in range(6):
        ax.plot(*envelope(time_s, velocities_mps[:, i]), color=COLOURS[i], lw=0.8)
    for lim in (geometry.max_velocity_mps, -geometry.max_velocity_mps):
        ax.axhline(lim, color="k", lw=1.4)
    ax.set_ylabel("actuator velocity [m/s]")
    ax.grid(alpha=0.3)
    if out_vel.any():
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)
    if scale is not None:
        ax = axes[2]
        ax.plot(*envelope(time_s, scale), color="k", lw=1.2)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("scale factor [-]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    # fixed margins, not tight_layout: that draws the figure once more only to measure it
    # (~0.12 s of a short replay's ~1 s)
    fig.subplots_adjust(left=0.075, right=0.87, top=0.955, bottom=0.055 if rows == 3 else 0.07, hspace=0.07)
    _save(fig, path)
    plt.close(fig)


def plot_figure5(path: Path, time_s, exc_classical, exc_adaptive, scale_adaptive, filter_adaptive, *,
                 trigger: float, actuator: int, title: str, others: dict | None = None) -> None:
    """The paper's Figure 5: one actuator's normalised excursion, classical vs adaptive (and
    `others`: name → the same actuator's excursion, e.g. optimal)."""
    plt = _pyplot()
    fig, (ax, axf) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    ax.plot(*envelope(time_s, exc_classical), color="#d62728", lw=1.0, label="classical")
    ax.plot(*envelope(time_s, exc_adaptive), color="#1f77b4", lw=1.2, label="adaptive")
    for (name, exc), color in zip((others or {}).items(), ("#2ca02c", "#9467bd", "#8c564b")):
        ax.plot(*envelope(time_s, exc), color=color, lw=1.0, label=name)
    for sgn in (1, -1):
        ax.axhline(sgn * trigger, color="k", ls="--", lw=1.0, label="trigger corridor" if sgn > 0 else None)
        ax.axhline(sgn * 1.0, color="k", lw=1.6, label="stroke limit" if sgn > 0 else None)
    lim = max(1.15, float(np.nanmax(np.abs(np.concatenate([exc_classical, exc_adaptive,
                                                            *(others or {}).values()])))) * 1.05)
    ax.set_ylim(-lim, lim)
    ax.set_ylabel(f"actuator {actuator} excursion e [-]\n(±1 = stroke limit)")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8, ncol=4)
    ax.grid(alpha=0.3)
    axf.plot(*envelope(time_s, scale_adaptive), color="k", lw=1.3, label="scale factor")
    axf.plot(*envelope(time_s, filter_adaptive), color="#2ca02c", lw=1.0, ls="-.", label="filter factor")
    axf.set_ylim(0, 1.05)
    axf.set_ylabel("adaptive factor [-]")
    axf.set_xlabel("time [s]")
    axf.legend(loc="lower left", fontsize=8)
    axf.grid(alpha=0.3)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_map(path: Path, smap, *, velocity_scale_mps: float | None = None) -> None:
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
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_specific_force(path: Path, time_s, veh_f, sims: dict, *, title: str) -> None:
    """Vehicle vs simulator specific force per axis (x, y, and z − g) for several configs."""
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True)
    offsets = (0.0, 0.0, G)
    styles = ["#d62728", "#ff7f0e", "#1f77b4", "#2ca02c", "#9467bd"]
    for i, (ax, label) in enumerate(zip(axes, ("f_x", "f_y", "f_z − g"))):
        ax.plot(*envelope(time_s, veh_f[:, i] - offsets[i]), color="k", lw=1.6, label="vehicle")
        for k, (name, f) in enumerate(sims.items()):
            ax.plot(*envelope(time_s, f[:, i] - offsets[i]), color=styles[k % len(styles)], lw=0.9, label=name)
        ax.set_ylabel(f"{label} [m/s²]")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout(rect=(0.0, 0.0, 0.84, 1.0))   # the legend's column on the right
    _save(fig, path)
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
        try:
            payload = pickle.dumps((fn, str(path), args, kwargs), protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError):
            self.close()
            self._proc = None
            fn(path, *args, **kwargs)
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
        fn, path, args, kwargs = pickle.load(sys.stdin.buffer)
    except EOFError:  # the replay ended without a plot (an error): nothing to draw
        return
    fn(Path(path), *args, **kwargs)
