"""The time figures: actuators (replay), the paper's Figure 5 (compare), specific force (study)
and the per-actuator small multiples, each an overview of the whole drive above zoom panels
around its events (render/zoom.py), drawn from a FigureData (render/overview.py).

Rules every figure keeps (docs/plots.md): legends in a column right of the axes, never on the
data; zoom windows shaded and lettered on the overview, the letter and the events in each
zoom's title; noisy signals low-passed for display with the cutoff stated, the raw signal
faint; configurations that coincide drawn once and named together in the legend.

matplotlib is imported inside the functions only (render/mpl.py: `pyplot`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.conventions import G
from mca_cli.render.overview import FigureData, FigureStyle
from mca_cli.render.style import AXES_LEFT, AXES_RIGHT, FIGURE_WIDTH_IN
from mca_cli.render.mpl import ALGORITHM_COLOURS, COLOURS, pyplot

# zoom windows: a grey frame and a faint grey fill, so that a red violation span inside one stays red
WINDOW_EDGE, WINDOW_FILL = "0.35", "0.55"
# each event's line in its zoom: a colour and a dash of its own (none is a data line's), and a tag
EVENT_STYLES = {"first_violation": ("#e7298a", (0, (5, 2)), "1st violation"),
                "largest_excursion": ("0.1", (0, (6, 2, 1, 2)), "largest |e|"),
                "latch": ("#8c8c00", (0, (1, 1.2)), "latch"),      # a dark olive: its tag legible on white
                "lowered": ("#8c8c00", (0, (1, 1.2)), "lowered"),
                "given_back": ("#17becf", (0, (2, 1, 2, 3)), "given back"),
                "largest_cue_error": ("#7f7f7f", (0, (3, 1, 1, 1, 1, 1)), "largest cue error")}
LEGEND = {"fontsize": 8, "loc": "upper left", "bbox_to_anchor": (1.005, 1.0), "borderaxespad": 0.0}
NEAR_E = 0.02  # Figure 5: adaptive within this |Δe| of classical everywhere lies on it (≈ in the legend)
# one style per configuration, told apart by colour (Okabe-Ito: distinct also to colour-blind
# eyes), dash and a marker of its own, so that lines lying on each other still show which is which
CONFIG_STYLES = {"classical-default": {"color": "#D55E00", "ls": "-", "marker": "o"},
                 "classical-worst-case": {"color": "#E69F00", "ls": (0, (6, 3)), "marker": "s"},
                 "adaptive-fresh": {"color": "#0072B2", "ls": "-", "marker": "^"},
                 "adaptive-after-runin": {"color": "#009E73", "ls": (0, (1.5, 1.5)), "marker": "v"},
                 "optimal": {"color": ALGORITHM_COLOURS["optimal"], "ls": "-.", "marker": "D"}}
FALLBACK_STYLES = [{"color": "#56B4E9", "ls": (0, (4, 1, 1, 1)), "marker": "P"},
                   {"color": "#8c564b", "ls": "-", "marker": "X"}, {"color": "#999999", "ls": "--", "marker": "*"}]


# Titles at a fixed height: left to itself, matplotlib measures the bounding boxes of every
# axis at each draw to lift a title above top tick labels, which none of these figures has
# (the same pixels, ~0.04 s less a figure).
TITLE_Y = 1.0


def config_style(name: str, k: int) -> dict:
    """Plot keywords of configuration `name` (the k-th drawn): colour, dash and a sparse marker,
    each configuration's markers offset along the curve so that they do not sit on each other."""
    style = dict(CONFIG_STYLES.get(name, FALLBACK_STYLES[k % len(FALLBACK_STYLES)]))
    order = list(CONFIG_STYLES).index(name) if name in CONFIG_STYLES else len(CONFIG_STYLES) + k
    return {**style, "ms": 4.0, "mfc": "white", "markevery": (0.012 * (order % 5), 0.06)}


def save(fig, path: Path, style: FigureStyle, also_png: Path | None = None) -> None:
    """The figure at path (format from its suffix); also as PNG at also_png (for report.html
    when the chosen format is one a browser does not show)."""
    for p in (path, also_png):
        if p is None:
            continue
        fmt = Path(p).suffix.lstrip(".") or "png"
        # PNG: zlib level 1 instead of 6 encodes ~0.1 s faster (lossless either way)
        kw = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
        fig.savefig(p, dpi=style.dpi, format=fmt, **kw)


def event_actuator(ev) -> int | None:
    """The actuator (1..6) a first-violation event is on (figuredata.violation_flags' code), else None."""
    if ev.key.endswith("violation") and ev.value >= 1:
        return int(ev.value) if ev.value < 10 else int(ev.value) - 10
    return None


def event_text(ev) -> str:
    """How a figure's caption names an event (largest |e|, a first violation and its actuator)."""
    if ev.key == "largest_excursion":
        return f"{ev.label.replace('largest excursion', 'largest |e|')} = {ev.value:.2f} at {ev.time_s:.1f} s"
    k = event_actuator(ev)
    if k is not None:
        return f"{ev.label}: l{k} {'stroke' if ev.value < 10 else 'velocity'} at {ev.time_s:.1f} s"
    if ev.key == "largest_cue_error":
        return f"largest cue error {ev.value:.2f} m/s² at {ev.time_s:.1f} s"
    return f"{ev.label} at {ev.time_s:.1f} s"


def _layout(plt, data: FigureData, over_ratios: list[float], zoom_ratios: list[float], *, width_in=FIGURE_WIDTH_IN,
            row_in=1.15, note_lines=0):
    """A figure with the overview rows across the full width and, when the data has zooms, one
    column per zoom below them. Returns (fig, overview axes, zoom axes [row][col])."""
    zooms = data.zooms
    ncols = max(1, len(zooms))
    ratios = list(over_ratios) + ([0.35] + list(zoom_ratios) if zooms else [])
    bottom_in = 0.5 + 0.16 * note_lines
    height = row_in * sum(ratios) + 0.6 + bottom_in
    fig = plt.figure(figsize=(width_in, height))
    gs = fig.add_gridspec(len(ratios), ncols, height_ratios=ratios, hspace=0.12, wspace=0.28,
                          left=AXES_LEFT, right=AXES_RIGHT, top=1.0 - 0.6 / height, bottom=bottom_in / height)
    over = []
    for i in range(len(over_ratios)):
        over.append(fig.add_subplot(gs[i, :], sharex=over[0] if over else None))
    for ax in over[:-1]:
        ax.tick_params(labelbottom=False)
    zaxes = []
    if zooms:
        for r in range(len(zoom_ratios)):
            row = []
            for c in range(ncols):
                row.append(fig.add_subplot(gs[len(over_ratios) + 1 + r, c],
                                           sharex=zaxes[0][c] if zaxes else None))
            zaxes.append(row)
        for row in zaxes[:-1]:
            for ax in row:
                ax.tick_params(labelbottom=False)
        for c, z in enumerate(zooms):
            zaxes[0][c].set_title(f"{z.letter}: " + "\n".join(event_text(e) for e in z.events), fontsize=8,
                                  loc="left", y=TITLE_Y)
            zaxes[-1][c].set_xlabel("time [s]")
            for row in zaxes:
                row[c].set_xlim(z.start_s, z.stop_s)
                row[c].grid(alpha=0.3)
                for k, e in enumerate(z.events):
                    _event_line(row[c], e, tag_row=k if row is zaxes[0] else None)
    over[-1].set_xlabel("time [s]")
    if data.time_s.size:
        over[0].set_xlim(data.time_s[0], data.time_s[-1])
    return fig, over, zaxes


def _event_line(ax, ev, tag_row: int | None) -> None:
    """An event's vertical line in its zoom, in the event's own colour and dash; with tag_row, its
    name written beside the line near the top, in the same colour (row k of the zoom's events one
    line lower, so that the names of close events do not cover each other)."""
    import matplotlib.transforms as mtransforms

    colour, dash, name = EVENT_STYLES.get(ev.key, ("0.35", ":", ev.label))
    ax.axvline(ev.time_s, color=colour, lw=1.5, ls=dash, zorder=1.5)
    if tag_row is not None:
        trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
        lo, hi = ax.get_xlim()
        # the name goes left of the line where the room to the right edge is less than its width
        # (7 pt characters are about 0.6 of their size wide)
        width_pt = ax.get_position().width * ax.figure.get_figwidth() * 72.0
        right = (hi - ev.time_s) / (hi - lo) * width_pt < 0.6 * 7.0 * (len(name) + 1)
        ax.text(ev.time_s, 0.985 - 0.085 * tag_row, f"{name} " if right else f" {name}", transform=trans,
                color=colour, fontsize=7, ha="right" if right else "left", va="top",
                bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 0.5}, zorder=5)


def _mark_windows(over_axes, zooms) -> None:
    """Each zoom window framed and faintly shaded grey on every overview axis (grey under a red
    violation span stays red) and lettered above the first."""
    import matplotlib.transforms as mtransforms

    for k, ax in enumerate(over_axes):
        for z in zooms:
            ax.axvspan(z.start_s, z.stop_s, facecolor=WINDOW_FILL, alpha=0.12, lw=0, zorder=0.5,
                       label="zoom window" if (k == 0 and z is zooms[0]) else None)
            ax.axvspan(z.start_s, z.stop_s, fill=False, edgecolor=WINDOW_EDGE, lw=0.9, zorder=0.6)
    top = over_axes[0]
    trans = mtransforms.blended_transform_factory(top.transData, top.transAxes)
    for z in zooms:
        top.text(0.5 * (z.start_s + z.stop_s), 1.01, z.letter, transform=trans, ha="center", va="bottom",
                 fontsize=9, fontweight="bold")


def _shade(ax, t, mask, colour, label):
    """Shade the time spans where mask is true."""
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.15, lw=0, label=label if k == 0 else None)


def _limits(ax, lo, hi, unit, *, annotate=True, x0=None):
    for lim, txt in ((hi, "max"), (lo, "min")):
        ax.axhline(lim, color="k", lw=1.4)
        if annotate:   # next to its line on the side no trace within the limits reaches: above max, below min
            ax.annotate(f"{txt} {lim:.3g} {unit}", (0.0, lim), xycoords=("axes fraction", "data"),
                        xytext=(3, 2 if txt == "max" else -9), textcoords="offset points", fontsize=7,
                        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.7, "pad": 0.3})


def _ylim_with(ax, values: np.ndarray, lo: float, hi: float, pad=0.06):
    """y range holding the data and both limits (so a limit line is never off the panel)."""
    finite = values[np.isfinite(values)]
    vmin = min(lo, float(finite.min())) if finite.size else lo
    vmax = max(hi, float(finite.max())) if finite.size else hi
    span = vmax - vmin or 1.0
    ax.set_ylim(vmin - pad * span, vmax + pad * span)


def _note(fig, text: str, line: int = 0) -> None:
    """A line of explanation at the foot of the figure (line 0 the lowest)."""
    fig.text(0.075, (0.06 + 0.16 * line) / fig.get_figheight(), text, fontsize=7.5, color="0.3", ha="left",
             va="bottom")


# --- replay ---------------------------------------------------------------------------------

def plot_actuators(path: Path, data: FigureData, geometry, *, title: str, adaptive: bool,
                   style: FigureStyle = FigureStyle(), also_png: Path | None = None) -> None:
    """Six actuator lengths with their limits, velocities with ±max, the factor if adaptive;
    zoom panels of lengths and velocities. data columns: l1..l6, ldot1..ldot6, scale."""
    plt = pyplot()
    fig, over, zaxes = _layout(plt, data, [3, 2] + ([1] if adaptive else []), [2.2, 1.6])
    t, y = data.time_s, data.rows
    lengths, vel = y[:, :6], y[:, 6:12]
    lo, hi, vmax = geometry.min_length_m, geometry.max_length_m, geometry.max_velocity_mps

    def draw_lengths(ax, tt, ll, annotate):
        _shade(ax, tt, ((ll > hi) | (ll < lo)).any(axis=1), "red", "outside stroke")
        for i in range(6):
            ax.plot(tt, ll[:, i], color=COLOURS[i], lw=0.9, label=f"l{i + 1}")
        _limits(ax, lo, hi, "m", annotate=annotate)
        ax.axhline(geometry.mid_length_m, color="grey", lw=0.6, ls=":")
        _ylim_with(ax, ll, lo, hi)

    def draw_vel(ax, tt, vv):
        _shade(ax, tt, (np.abs(vv) > vmax).any(axis=1), "red", "over max velocity")
        for i in range(6):
            ax.plot(tt, vv[:, i], color=COLOURS[i], lw=0.8)
        _limits(ax, -vmax, vmax, "m/s", annotate=False)
        _ylim_with(ax, vv, -vmax, vmax)

    draw_lengths(over[0], t, lengths, True)
    over[0].set_ylabel("actuator length [m]")
    over[0].set_title(title, y=TITLE_Y, pad=16 if data.zooms else 6)
    draw_vel(over[1], t, vel)
    over[1].set_ylabel(f"velocity [m/s]\n(limit ±{vmax:.3g})")
    if adaptive:
        over[2].plot(t, y[:, 12], color="k", lw=1.2, label="scale factor")
        over[2].set_ylim(0, 1.05)
        over[2].set_ylabel("scale factor [-]")
    _mark_windows(over, data.zooms)
    for ax in over:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(**LEGEND)
    for c, z in enumerate(data.zooms):
        draw_lengths(zaxes[0][c], z.time_s, z.rows[:, :6], False)
        draw_vel(zaxes[1][c], z.time_s, z.rows[:, 6:12])
    if data.zooms:
        zaxes[0][0].set_ylabel("length [m]")
        zaxes[1][0].set_ylabel(f"velocity [m/s]\n(limit ±{vmax:.3g})")
    save(fig, path, style, also_png)
    plt.close(fig)


def plot_actuator_multiples(path: Path, data: FigureData, geometry, report, *, title: str,
                            style: FigureStyle = FigureStyle(), also_png: Path | None = None) -> None:
    """One row per actuator: its length against the stroke limits and its velocity against
    ±max, with its own numbers from the report (a ReplayReport; raw samples). data columns as
    plot_actuators."""
    plt = pyplot()
    fig, axes = plt.subplots(6, 2, figsize=(12, 12.5), sharex=True)
    t, y = data.time_s, data.rows
    lo, hi, vmax = geometry.min_length_m, geometry.max_length_m, geometry.max_velocity_mps
    vl, vv = report.violations.length.per_actuator, report.violations.velocity.per_actuator
    for i in range(6):
        axl, axv = axes[i]
        li, vi = y[:, i], y[:, 6 + i]
        _shade(axl, t, (li > hi) | (li < lo), "red", None)
        axl.plot(t, li, color=COLOURS[i], lw=0.9)
        _limits(axl, lo, hi, "m", annotate=(i == 0))
        axl.axhline(geometry.mid_length_m, color="grey", lw=0.6, ls=":")
        _ylim_with(axl, y[:, :6], lo, hi)   # one scale for all six: legs compare at a glance
        axl.set_ylabel(f"l{i + 1} [m]")
        axl.set_title(f"l{i + 1}: max |e| {report.max_excursion_per_actuator[i]:.2f}, {vl[i].samples} samples "
                      "outside the stroke", fontsize=8, loc="left")
        _shade(axv, t, np.abs(vi) > vmax, "red", None)
        axv.plot(t, vi, color=COLOURS[i], lw=0.8)
        _limits(axv, -vmax, vmax, "m/s", annotate=(i == 0))
        _ylim_with(axv, y[:, 6:12], -vmax, vmax)
        axv.set_ylabel(f"l̇{i + 1} [m/s]")
        axv.set_title(f"l̇{i + 1}: max |v| {float(np.nanmax(np.abs(vi))) if vi.size else 0.0:.2f} m/s, "
                      f"{vv[i].samples} samples over ±{vmax:.3g} m/s", fontsize=8, loc="left")
        for ax in (axl, axv):
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    if t.size:
        axes[0, 0].set_xlim(t[0], t[-1])
    fig.suptitle(f"{title}\nleft: length against the stroke limits; right: velocity against ±max; "
                 "red: outside a limit", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.985, top=0.93, bottom=0.05, hspace=0.32, wspace=0.18)
    save(fig, path, style, also_png)
    plt.close(fig)


# --- compare --------------------------------------------------------------------------------

def plot_figure5(path: Path, data: FigureData, *, trigger: float, actuator: int, title: str,
                 style: FigureStyle = FigureStyle(), also_png: Path | None = None) -> None:
    """The paper's Figure 5: one actuator's normalised excursion, classical vs adaptive, the
    trigger corridor dashed, the stroke limit solid; the adaptive factors below. data columns:
    e classical, e adaptive, scale, filter factor, (a violation code), then the e of each of
    data.extra['others'] (e.g. optimal). data.extra['identical']: classical and adaptive are the
    same on this drive (the factor never dropped)."""
    plt = pyplot()
    fig, over, zaxes = _layout(plt, data, [3, 1.3], [2.2])
    identical = bool(data.extra.get("identical"))
    others = data.extra.get("others") or []

    def draw(ax, tt, rows, labels):
        ax.plot(tt, rows[:, 0], color=ALGORITHM_COLOURS["classical"], lw=2.2 if identical else 1.0,
                label=("classical = adaptive\n(identical: the factor\nnever dropped)" if identical else "classical")
                if labels else None)
        if not identical:
            near = data.extra.get("max_abs_de")
            label = ("adaptive" if near is None or near > NEAR_E else
                     f"adaptive\n(≈ classical: |Δe| ≤ {near:.2g},\ndrawn over it)")
            ax.plot(tt, rows[:, 1], color=ALGORITHM_COLOURS["adaptive"], lw=1.2, label=label if labels else None)
        for k, name in enumerate(others):   # more algorithms (optimal: the fidelity bound)
            ax.plot(tt, rows[:, 5 + k], lw=1.1, label=name if labels else None, **config_style(name, k))
        for sgn in (1, -1):
            ax.axhline(sgn * trigger, color="k", ls="--", lw=1.0,
                       label=f"trigger corridor ±{trigger:.2f}" if (labels and sgn > 0) else None)
            ax.axhline(sgn * 1.0, color="k", lw=1.6, label="stroke limit ±1" if (labels and sgn > 0) else None)
        shown = rows[:, [0, 1] + [5 + k for k in range(len(others))]]
        lim = max(1.15, float(np.nanmax(np.abs(shown))) * 1.05 if rows.size else 1.15)
        ax.set_ylim(-lim, lim)

    ax = over[0]
    draw(ax, data.time_s, data.rows, True)
    ax.set_ylabel(f"actuator {actuator} excursion e [-]\n(±1 = stroke limit)")
    ax.set_title(title, y=TITLE_Y, pad=16 if data.zooms else 6)
    axf = over[1]
    same = np.array_equal(data.rows[:, 2], data.rows[:, 3])
    axf.plot(data.time_s, data.rows[:, 2], color="k", lw=1.3, label="scale factor\n= filter factor" if same
             else "scale factor")
    if not same:
        axf.plot(data.time_s, data.rows[:, 3], color="#2ca02c", lw=1.0, ls="-.", label="filter factor")
    axf.set_ylim(0, 1.05)
    axf.set_ylabel("adaptive factor [-]")
    _mark_windows(over, data.zooms)
    for a in over:
        a.grid(alpha=0.3)
        a.legend(**LEGEND)
    several = []
    for c, z in enumerate(data.zooms):
        draw(zaxes[0][c], z.time_s, z.rows, False)
        several.append(_draw_event_actuators(zaxes[0][c], z, actuator, data.extra.get("every_e_column"), identical))
    if data.zooms:   # a panel that holds another actuator's e too: its legend names them
        zaxes[0][0].set_ylabel("e [-]" if several[0] else f"actuator {actuator} e [-]")
    save(fig, path, style, also_png)
    plt.close(fig)


def _draw_event_actuators(ax, zoom, shown: int, first_col: int | None, identical: bool) -> bool:
    """In a Figure 5 zoom whose event is on another actuator than the one drawn: that actuator's
    e too (dashed, classical red, adaptive blue), named in a legend of the zoom; whether it did."""
    if first_col is None:
        return False
    extra = sorted({k for k in map(event_actuator, zoom.events) if k is not None and k != shown})
    if not extra:
        return False
    ax.plot([], [], color="0.3", lw=1.0, label=f"l{shown}: the solid lines (the figure's actuator)")
    for k in extra:
        ax.plot(zoom.time_s, zoom.rows[:, first_col + k - 1], color=ALGORITHM_COLOURS["classical"], lw=1.0, ls="--",
                label=f"l{k}, classical (the event's actuator)")
        if not identical:
            ax.plot(zoom.time_s, zoom.rows[:, first_col + 6 + k - 1], color=ALGORITHM_COLOURS["adaptive"], lw=1.0, ls="--",
                    label=f"l{k}, adaptive")
    drawn = zoom.rows[:, [first_col + k - 1 for k in extra] + [first_col + 5 + k for k in extra]]
    lim = max(abs(ax.get_ylim()[0]), float(np.nanmax(np.abs(drawn))) * 1.05 if drawn.size else 0.0)
    legend_below(ax, -lim, lim, fontsize=7)
    return True


def legend_below(ax, lo: float, hi: float, *, fontsize: float) -> None:
    """The axes' legend in its lower left corner, on a band added below lo: with the y range
    [lo, hi] alone it covered the curves there (a run at the −1 stroke limit). The band is the
    legend's height in points (its entries at matplotlib's default spacing and padding) over the
    axes' height."""
    entries = len(ax.get_legend_handles_labels()[1])
    legend_pt = fontsize * (1.5 * entries + 0.8)     # entry 1 em + spacing 0.5 em; padding 2 × 0.4 em
    axes_pt = ax.get_position().height * ax.figure.get_figheight() * 72.0
    band = min(0.5, legend_pt / axes_pt + 0.02)
    ticks = [y for y in ax.get_yticks() if lo - 1e-9 <= y <= hi + 1e-9]
    ax.set_ylim((lo - band * hi) / (1.0 - band), hi)   # lo then sits at the band's top
    ax.set_yticks(ticks)                               # none on the band: it holds no data
    ax.legend(fontsize=fontsize, loc="lower left", framealpha=0.85, borderaxespad=0.3)


# --- study ----------------------------------------------------------------------------------

def plot_specific_force(path: Path, data: FigureData, configs: list[str], *, title: str,
                        style: FigureStyle = FigureStyle(), also_png: Path | None = None) -> None:
    """Vehicle vs simulator specific force per axis (x, y, z − g) for several configurations.

    data columns: vehicle f x, y, z, then each configuration's f x, y, z (all low-passed
    copies appended). data.extra['groups']: configurations that coincide, drawn once and named
    together; data.extra['tolerance_mps2']: how close "coincide" is."""
    plt = pyplot()
    groups = data.extra.get("groups") or [[c] for c in configs]
    tol = data.extra.get("tolerance_mps2", 0.0)
    near = data.extra.get("near") or {}
    lp = data.lowpass
    notes = []
    if lp.on:
        notes.append("Simulator and vehicle " + lp.note() + " (raw: vehicle only).")
    if any(len(g) > 1 for g in groups):
        notes.append(f"Coincide: simulator specific force within {tol:g} m/s² on every sample and axis.")
    if near:
        notes.append(f"≈: closer than {data.extra.get('near_rms_mps2', 0.0):g} m/s² RMS over the drive (all axes), "
                     "so nearly on top of each other; the one marked ≈ is drawn above its partner.")
    fig, over, zaxes = _layout(plt, data, [2.2, 2.2, 1.6], [2.0, 2.0], note_lines=len(notes))
    offsets = (0.0, 0.0, G)
    styles = {}
    for k, g in enumerate(groups):
        styles[g[0]] = config_style(g[0], k)

    def draw(ax, tt, rows, axis, labels):
        raw_v = rows[:, axis] - offsets[axis]
        if lp.on:
            ax.plot(tt, raw_v, color="0.6", lw=0.5, alpha=0.45, label="vehicle, raw" if labels else None)
        ax.plot(tt, rows[:, data.col(axis)] - offsets[axis], color="k", lw=1.7,
                label=("vehicle, low-passed" if lp.on else "vehicle") if labels else None)
        for g in groups:
            j = 3 + 3 * configs.index(g[0]) + axis
            label = "\n= ".join(g) + ("\n(coincide)" if len(g) > 1 else "")
            if g[0] in near:
                other, rms, _ = near[g[0]]
                label += f"\n≈ {other}\n(RMS Δf {rms:.3f} m/s²)"
            # coinciding groups thick and below, single configurations thin above them, and the one
            # the legend says is nearly another's on top (its partner is under it)
            z = 2.3 if g[0] in near else (2.2 if len(g) == 1 else 2.1)
            ax.plot(tt, rows[:, data.col(j)] - offsets[axis], lw=1.3 if len(g) == 1 else 2.6,
                    zorder=z, label=label if labels else None, **styles[g[0]])
        if lp.on:   # the scale of the drawn, low-passed cues: the raw band may run off the panel
            drawn = [rows[:, data.col(axis)]] + [rows[:, data.col(3 + 3 * configs.index(g[0]) + axis)] for g in groups]
            _ylim_with(ax, np.concatenate(drawn) - offsets[axis], -1.0, 1.0, pad=0.15)

    for axis, (ax, name) in enumerate(zip(over, ("f_x", "f_y", "f_z − g"))):
        draw(ax, data.time_s, data.rows, axis, axis == 0)
        ax.set_ylabel(f"{name} [m/s²]")
        ax.grid(alpha=0.3)
    over[0].set_title(title, y=TITLE_Y, pad=16 if data.zooms else 6)
    _mark_windows(over, data.zooms)
    handles, labels = over[0].get_legend_handles_labels()
    over[0].legend(handles, labels, **LEGEND)
    for c, z in enumerate(data.zooms):
        for r in range(2):
            draw(zaxes[r][c], z.time_s, z.rows, r, False)
    if data.zooms:
        zaxes[0][0].set_ylabel("f_x [m/s²]")
        zaxes[1][0].set_ylabel("f_y [m/s²]")
    for k, text in enumerate(notes):
        _note(fig, text, line=len(notes) - 1 - k)
    save(fig, path, style, also_png)
    plt.close(fig)
