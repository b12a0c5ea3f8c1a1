"""The paper's Figure 4: the scale map as a surface (`mca map show`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.render.mpl import pyplot, save_figure


def plot_map(path: Path, smap, *, dpi: int = 120, title: str | None = None) -> None:
    """The paper's Figure 4: the scale factor as a surface over excursion and velocity,
    with the trigger corridor (where the factor first falls below 1) marked; the filter
    factor beside it."""
    plt = pyplot()
    from mca_cli.core.map_lookup import corridor_excursion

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
    save_figure(fig, path, dpi)
    plt.close(fig)
