"""The OMCT Bode figure: gain and phase of every test against frequency, runs overlaid.

matplotlib is imported inside the function only (the CLI starts without it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.analysis.omct import OmctRun, display_gain, linear_model_key, principal_phase_deg, washout_response
from mca_cli.render.mpl import ALGORITHM_COLOURS

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"]
TITLES = {
    "surge": "surge  f_x → f_x", "sway": "sway  f_y → f_y", "heave": "heave  f_z → f_z",
    "roll": "roll  p → p", "pitch": "pitch  q → q", "yaw": "yaw  r → r",
    "surge_to_pitch": "surge → pitch  f_x → θ", "sway_to_roll": "sway → roll  f_y → φ",
    "pitch_to_surge": "pitch → surge  q → f_x", "roll_to_sway": "roll → sway  p → f_y",
}
DIRECT = ("surge", "sway", "heave", "roll", "pitch", "yaw")
CROSS = ("surge_to_pitch", "sway_to_roll", "pitch_to_surge", "roll_to_sway")


# a run is drawn as nearly another (≈ in the legend) when every gain is within this share and
# every phase within this many degrees of it: closer than the figure can show
NEAR_GAIN, NEAR_PHASE_DEG = 0.01, 1.0


def _with_breaks(x: np.ndarray, phase_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, phase) with a NaN put between two neighbours more than 180° apart, so that a curve in
    (−180°, 180°] crossing ±180° is drawn as two pieces, not as a line across the panel."""
    p = np.asarray(phase_deg, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(p)) > 180.0) + 1
    return np.insert(np.asarray(x, dtype=float), jumps, np.nan), np.insert(p, jumps, np.nan)


def _model_curve(run: OmctRun, name: str, dense: np.ndarray):
    """The linearised washout on a dense grid: gain, and phase in (−180°, 180°]."""
    h = washout_response(run.washout, name, dense)
    return np.abs(h), principal_phase_deg(np.degrees(np.angle(h)))


def _difference(a: OmctRun, b: OmctRun) -> tuple[float, float] | None:
    """(largest relative gain difference, largest phase difference [deg]) of two runs over every
    test and frequency, or None when they do not hold the same tests."""
    if a.tests.keys() != b.tests.keys():
        return None
    dg, dp = 0.0, 0.0
    for n in a.tests:
        ga, gb = np.asarray(a.tests[n].gain), np.asarray(b.tests[n].gain)
        both = (ga > 0) & (gb > 0)
        if np.any((ga > 0) != (gb > 0)):
            return None
        if both.any():
            dg = max(dg, float(np.max(np.abs(ga[both] / gb[both] - 1.0))))
            d = (np.asarray(a.tests[n].phase_deg)[both] - np.asarray(b.tests[n].phase_deg)[both] + 180.0) % 360.0
            dp = max(dp, float(np.max(np.abs(d - 180.0))))
    return dg, dp


def legend_label(runs: list[OmctRun], k: int) -> str:
    """The run's label, saying so when it equals an earlier run ("=", within rounding: drawn over
    it) or nearly does ("≈", with how near: it hides that run)."""
    for j in range(k):
        diff = _difference(runs[k], runs[j])
        if diff is None:
            continue
        dg, dp = diff
        if dg <= 1e-9 and dp <= 1e-6:
            return f"{runs[k].label} (= {runs[j].label})"
        if dg <= NEAR_GAIN and dp <= NEAR_PHASE_DEG:
            return (f"{runs[k].label} (≈ {runs[j].label}: gain within {100 * dg:.2g} %,\n"
                    f"phase within {dp:.2g}°, drawn over it)")
    return runs[k].label


def plot_bode(path: Path, runs: list[OmctRun], *, dpi: int = 120, title: str | None = None,
              also_png: Path | None = None) -> None:
    """Direct tests in the upper block, cross-coupling below; each test a gain panel over a
    phase panel; one colour per run; dashed: the linearised washout of that run's config;
    open markers: a limit or the adaptive unit acted at that frequency. title: put before the
    upper block's heading; also_png: the figure drawn there as PNG too (for report.html)."""
    from matplotlib.ticker import FuncFormatter

    from mca_cli.render.mpl import pyplot

    plt = pyplot()

    plain = FuncFormatter(lambda v, _: f"{v:g}")  # 0.1, 1, 10: faster to draw than mathtext

    fig = plt.figure(figsize=(19, 11.5))
    top, bottom = fig.subfigures(2, 1, hspace=0.04)
    blocks = ((top, DIRECT, "Direct: vehicle motion → the same simulator cue"),
              (bottom, CROSS, "Cross-coupling: tilt coordination and the gravity false cue"))
    freqs = np.asarray(runs[0].tests[next(iter(runs[0].tests))].frequency_radps)
    dense = np.logspace(np.log10(freqs[0]) - 0.1, np.log10(freqs[-1]) + 0.1, 300)
    legend_ax = None
    for sub, names, block_title in blocks:
        axes = sub.subplots(2, 6, sharex=True, gridspec_kw={"height_ratios": [1.15, 1.0]})
        sub.subplots_adjust(left=0.045, right=0.99, top=0.89, bottom=0.11, wspace=0.42, hspace=0.08)
        heading = f"{title} — {block_title}" if (title and sub is top) else block_title
        sub.suptitle(heading, fontsize=13, fontweight="bold", x=0.01, ha="left")
        for col in range(len(names), 6):
            axes[0, col].set_visible(False)
            axes[1, col].set_visible(False)
            legend_ax = axes[0, col] if legend_ax is None else legend_ax
        for col, name in enumerate(names):
            _plot_test(axes[0, col], axes[1, col], name, runs, freqs, dense, plain)
    _legend(legend_ax, runs)
    for p in (path, also_png):
        if p is not None:
            fig.savefig(p, dpi=dpi, format=Path(p).suffix.lstrip(".") or "png")
    plt.close(fig)


def run_colour(runs: list[OmctRun], k: int) -> str:
    """Run k's colour: its algorithm's where every run is of another algorithm (the same in every
    omct.png and as in Figure 5: classical was blue alone and red beside mpc), else the k-th
    (several washouts of one algorithm side by side)."""
    algorithms = [r.algorithm for r in runs]
    if len(set(algorithms)) == len(algorithms) and algorithms[k] in ALGORITHM_COLOURS:
        return ALGORITHM_COLOURS[algorithms[k]]
    return COLOURS[k % len(COLOURS)]


def _plot_test(ga, pa, name: str, runs: list[OmctRun], freqs, dense, plain) -> None:
    """One test's gain panel ga over its phase panel pa, every run."""
    unit, factor = display_gain(name)
    modelled, silent = set(), []
    for k, run in enumerate(runs):
        res = run.tests.get(name)
        if res is None:
            continue
        colour = run_colour(runs, k)
        gain = np.asarray(res.gain) * factor
        phase = np.asarray(res.phase_deg, dtype=float)
        hit = np.array([bool(a) for a in res.active_limits])
        if (res.linear_gain is not None and linear_model_key(run.washout) not in modelled
                and min(res.linear_gain) > 0):
            modelled.add(linear_model_key(run.washout))
            mg, mp = _model_curve(run, name, dense)
            ga.plot(dense, mg * factor, color=colour, lw=1.0, ls="--", alpha=0.8)
            pa.plot(*_with_breaks(dense, mp), color=colour, lw=1.0, ls="--", alpha=0.8)
        shown = gain > 0
        if not shown.any():
            silent.append(run.label)
        # earlier runs drawn wider, so that a run equal to a later one still shows
        lw, ms = max(1.0, 3.0 - 0.55 * k), max(3.0, 7.5 - 1.1 * k)
        ga.plot(freqs[shown], gain[shown], color=colour, lw=lw)
        pa.plot(*_with_breaks(freqs, phase), color=colour, lw=lw)
        for ax, y in ((ga, np.where(shown, gain, np.nan)), (pa, phase)):
            ax.plot(freqs[~hit], y[~hit], "o", color=colour, ms=ms)
            ax.plot(freqs[hit], y[hit], "o", mfc="white", mec=colour, ms=ms, mew=1.3)
    if silent:  # in the corner the other runs' curve leaves free
        drawn = [line.get_ydata() for line in ga.get_lines() if np.isfinite(line.get_ydata()).sum() > 1]
        rising = bool(drawn) and np.nanmean(drawn[-1][-3:]) > np.nanmean(drawn[-1][:3])
        ga.text(0.97, 0.04 if rising else 0.96, "no response:\n" + "\n".join(silent), transform=ga.transAxes,
                fontsize=7.5, color="0.35", ha="right", va="bottom" if rising else "top")
    _style_axes(ga, pa, name, unit, (dense[0], dense[-1]), plain)


def _legend(legend_ax, runs: list[OmctRun]) -> None:
    """The runs' legend and the reading note in the block's free panel."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=run_colour(runs, k), marker="o", ms=max(3.0, 7.5 - 1.1 * k),
                      lw=max(1.0, 3.0 - 0.55 * k), label=legend_label(runs, k)) for k in range(len(runs))]
    handles += [Line2D([], [], color="0.3", ls="--", lw=1.0,
                       label="dashed, in the run's colour: the linearised\nwashout of its config"),
                Line2D([], [], color="0.3", ls="", marker="o", mfc="white", mec="0.3", ms=5,
                       label="a limit bent the response (omct.json:\nactive_limits; soft limit: > 2 % gain)")]
    legend_ax.set_visible(True)
    legend_ax.axis("off")
    legend_ax.legend(handles=handles, loc="upper left", fontsize=9.5, frameon=False, borderaxespad=0.0)
    rates = {r.washout.rate_hz for r in runs}
    settles = {round(r.settle_s) for r in runs}
    timing = (f"MCA at {rates.pop():g} Hz; fit after {settles.pop():.0f} s, whole periods"
              if len(rates) == 1 and len(settles) == 1 else "MCA rate and settle time per run: omct.json")
    note = ("gain: output per input; phase: the output's lead,\nin (−180°, 180°] at every frequency\n"
            "p, q, r: roll, pitch, yaw rate; θ, φ: platform\npitch, roll angle (pitch > 0 nose down)\n" + timing)
    legend_ax.text(0.0, 0.3, note, transform=legend_ax.transAxes, fontsize=9, va="top", color="0.25")


def _style_axes(ga, pa, name, unit, xlim, plain):
    """Scales, labels, ticks and grid of one test's gain (ga) and phase (pa) panels, once
    their curves are drawn; plain: the tick label formatter."""
    from matplotlib.ticker import LogLocator, MultipleLocator, NullFormatter, NullLocator

    ga.set_xscale("log")
    ga.set_yscale("log")
    ga.set_title(TITLES[name], fontsize=10.5)
    ga.set_ylabel(f"gain [{unit}]", fontsize=9)
    pa.set_ylabel("phase [deg]", fontsize=9)
    pa.set_xlabel("ω [rad/s]", fontsize=9)
    lo, hi = pa.get_ylim()
    pa.set_ylim(max(lo, -190.0), min(hi, 190.0))
    pa.yaxis.set_major_locator(MultipleLocator(45.0 if hi - lo <= 200 else 90.0))
    shown_gains = [g for line in ga.get_lines() for g in line.get_ydata() if np.isfinite(g) and g > 0]
    wide = bool(shown_gains) and max(shown_gains) > 100.0 * min(shown_gains)
    ga.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0,) if wide else (1.0, 2.0, 5.0), numticks=8))
    ga.yaxis.set_minor_locator(NullLocator())
    # few tick objects: creating them is most of the drawing time of 20 log axes
    ga.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0), numticks=6))
    for ax in (ga, pa):
        ax.xaxis.set_major_formatter(plain)
        ax.xaxis.set_minor_formatter(NullFormatter())
    ga.yaxis.set_major_formatter(plain)
    ga.yaxis.set_minor_formatter(NullFormatter())
    for ax in (ga, pa):
        ax.grid(True, which="major", color="0.82", lw=0.7)
        ax.grid(True, which="minor", color="0.93", lw=0.5)
        ax.tick_params(labelsize=8.5)
    pa.set_xlim(*xlim)
