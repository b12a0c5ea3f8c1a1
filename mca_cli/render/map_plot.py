"""The paper's Figure 4: the scale map as a surface (`mca map show`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.render.mpl import pyplot, save_figure

FULL_TOL = 1e-9   # a node "at 1" within rounding


def corridor_curve(smap) -> tuple[np.ndarray, np.ndarray]:
    """The trigger corridor, one point per velocity column: where the factor's fall, continued
    linearly back from the column's first two nodes below 1, meets 1 — between the last node at
    1 and the first below it (the map's fall begins between its nodes; taking the node itself
    draws the grid's staircase). The axis start where the first node is already below 1, the
    axis end where no node is. Returns (excursion (m,), velocity (m,))."""
    ex = np.asarray(smap.excursion, dtype=float)
    out = np.empty(len(smap.velocity))
    for j in range(len(smap.velocity)):
        s = smap.scale[:, j]
        below = np.flatnonzero(s < 1.0 - FULL_TOL)
        if not below.size:
            out[j] = ex[-1]
            continue
        i = int(below[0])
        if i == 0:
            out[j] = ex[0]
            continue
        k = min(i + 1, len(ex) - 1)
        slope = (s[k] - s[i]) / (ex[k] - ex[i]) if k > i else 0.0
        start = ex[i] + (1.0 - s[i]) / slope if slope < 0 else ex[i - 1]
        out[j] = min(max(start, ex[i - 1]), ex[i])
    return out, np.asarray(smap.velocity, dtype=float)


def corridor_line(e_c: np.ndarray, v: np.ndarray, e0: float) -> tuple[np.ndarray, np.ndarray]:
    """The corridor as drawn through its columns' points (`corridor_curve`): where a column whose
    factor is below 1 from the axis start e0 on (beyond the velocity trigger) neighbours one whose
    factor falls at an excursion, the interpolated map is below 1 everywhere between them, so its
    edge runs along the latter column's velocity down to e0: a step, not a diagonal. Columns below
    1 from e0 on have no corridor (the axis is no edge of the region at 1): the line ends at the
    step, and separate stretches are parted by NaN."""
    pe, pv = [], []
    for j in range(len(v)):
        here, before = e_c[j] > e0, j > 0 and e_c[j - 1] > e0
        if here and j > 0 and not before:   # the edge steps up from e0 along this column's velocity
            if pe:
                pe.append(np.nan)
                pv.append(np.nan)
            pe.append(e0)
            pv.append(float(v[j]))
        if here:
            pe.append(float(e_c[j]))
            pv.append(float(v[j]))
        elif before:                         # and down to e0 along the last one's
            pe.append(e0)
            pv.append(float(v[j - 1]))
    return np.asarray(pe), np.asarray(pv)


def inner_columns(smap) -> np.ndarray:
    """The velocity columns strictly inside the velocity limit (|v/v_max| < 1): at the limit itself
    a map holds its floor, a wall that would hide the region that matters. All columns when
    fewer than two are inside."""
    inner = np.abs(np.asarray(smap.velocity)) < 1.0 - FULL_TOL
    return inner if inner.sum() >= 2 else np.ones_like(inner)


def _edge_note(smap, inner: np.ndarray) -> str | None:
    """What the views leave out: the factors at the velocity limit."""
    if inner.all():
        return None
    v_in = np.abs(np.asarray(smap.velocity)[inner]).max()

    def span(table):
        lo, hi = float(table[:, ~inner].min()), float(table[:, ~inner].max())
        return f"{lo:.2f}" if round(lo, 2) == round(hi, 2) else f"{lo:.2f}–{hi:.2f}"

    return (f"Shown: |v/v_max| ≤ {v_in:g}. At the velocity limit |v/v_max| = 1 the map holds scale "
            f"{span(smap.scale)}, filter factor {span(smap.filter)} (its floor).")


def _label_positions(smap, inner: np.ndarray, levels) -> list[tuple[float, float]]:
    """Where each filter-factor contour gets its label: on one velocity line (the inner column
    nearest to v/v_max = −0.5, moving away from the limit), at the excursion where the filter
    factor crosses the level there, so the labels stand in a row instead of crowding the edges."""
    cols = np.flatnonzero(inner)
    j = cols[np.argmin(np.abs(np.asarray(smap.velocity)[cols] + 0.5))]
    f, e = smap.filter[:, j], np.asarray(smap.excursion)
    out = []
    for level in levels:
        cross = np.flatnonzero((f[:-1] - level) * (f[1:] - level) <= 0)
        if cross.size:
            i = cross[0]
            t = 0.0 if f[i] == f[i + 1] else (f[i] - level) / (f[i] - f[i + 1])
            x = e[i] + t * (e[i + 1] - e[i])
            if e[0] + 0.03 * (e[-1] - e[0]) < x < e[-1] - 0.03 * (e[-1] - e[0]):   # a label fits
                out.append((x, float(smap.velocity[j])))
    return out


def plot_map(path: Path, smap, *, dpi: int = 120, title: str | None = None) -> None:
    """The paper's Figure 4: the scale factor as a surface over excursion and velocity (inside the
    velocity limit, inner_columns), with the trigger corridor (where the factor first falls below 1)
    marked; the top view with the filter factor's contours beside it."""
    plt = pyplot()
    inner = inner_columns(smap)
    vel = np.asarray(smap.velocity)[inner]
    scale, filt = smap.scale[:, inner], smap.filter[:, inner]
    note = _edge_note(smap, inner)
    if getattr(smap, "exit_reach", False):   # what the excursion axis is for such a map
        note = ((note + " ") if note else "") + ("Each leg is looked up at the larger of its |e| and its exit's "
                                                 "reach (docs/algorithm.md).")
    fig = plt.figure(figsize=(13, 5.6 if note else 5.4))
    e, v = np.meshgrid(smap.excursion, vel, indexing="ij")
    vlabel = "velocity toward limit v/v_max [-]"
    corridor_e, corridor_v = corridor_line(*(a[inner] for a in corridor_curve(smap)), float(smap.excursion[0]))

    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(e, v, scale, cmap="viridis", edgecolor="k", linewidth=0.2, alpha=0.85, vmin=0, vmax=1)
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
    cs = ax.contourf(e, v, scale, levels=np.linspace(0, 1, 11), cmap="viridis", vmin=0, vmax=1)
    fig.colorbar(cs, ax=ax, label="adaptive scale factor [-]")
    levels = np.linspace(0.1, 0.9, 9)
    cl = ax.contour(e, v, filt, levels=levels, colors="w", linewidths=0.7)
    ax.clabel(cl, fontsize=7, fmt="%.1f", inline_spacing=2, manual=_label_positions(smap, inner, cl.levels))
    ax.plot(corridor_e, corridor_v, color="red", lw=2.5, label="trigger corridor (factor < 1 outside it)")
    ax.plot([], [], color="w", lw=0.7, label="filter factor contours")
    ax.set_xlabel("excursion |e| [-] (1 = stroke limit)")
    ax.set_ylabel(vlabel)
    # the legend below the axes: on them it covered contour labels
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, facecolor="0.7")
    ax.set_title("top view", fontsize=10)
    bottom = 0.05 if note else 0.0
    if note:
        fig.text(0.01, 0.012, note, fontsize=8, color="0.3", ha="left", va="bottom")
    fig.tight_layout(rect=(0, bottom, 1, 0.95 if title else 1.0))
    save_figure(fig, path, dpi)
    plt.close(fig)
