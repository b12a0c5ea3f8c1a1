"""The workspace datasheet as a figure: single-DOF reach both ways, and velocities."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.render.mpl import pyplot, save_figure


def plot_workspace(path: Path, ws, *, title: str, dpi: int = 120) -> None:
    """ws: core.workspace.Workspace. Translations in mm, rotations in degrees."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), gridspec_kw={"hspace": 0.45, "wspace": 0.3})
    names_t, names_r = ["surge x", "sway y", "heave z"], ["roll", "pitch", "yaw"]
    groups = ((axes[0, 0], names_t, -1e3 * ws.excursion_neg[:3], 1e3 * ws.excursion_pos[:3], "excursion [mm]"),
              (axes[0, 1], names_r, -np.degrees(ws.excursion_neg[3:]), np.degrees(ws.excursion_pos[3:]),
               "excursion [deg]"))
    for ax, names, neg, pos, label in groups:
        y = np.arange(3)
        ax.barh(y, pos, color="tab:blue", height=0.55)
        ax.barh(y, neg, color="tab:orange", height=0.55)
        for yi, a, b in zip(y, neg, pos):
            ax.text(b, yi, f" {b:.0f}" if label.endswith("[mm]") else f" {b:.1f}", va="center", fontsize=8)
            ax.text(a, yi, (f"{a:.0f} " if label.endswith("[mm]") else f"{a:.1f} "), va="center", ha="right",
                    fontsize=8)
        ax.set_yticks(y, names)
        ax.axvline(0, color="k", lw=0.8)
        lim = 1.3 * max(np.max(pos), np.max(-neg))
        ax.set_xlim(-lim, lim)
        ax.set_xlabel(label)
        ax.set_title("reach from neutral, one DOF at a time (− / +)", fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    tilt = np.degrees(ws.held_tilt_rad)
    # across the roll and pitch rows only (y 0 and 1): the held tilt is theirs, not yaw's
    axes[0, 1].vlines([tilt, -tilt], -0.45, 1.45, colors="tab:green", linestyles="--", lw=1)
    axes[0, 1].text(0.5, 1.0, f"dashed: roll and pitch together held with {ws.tilt_reserve:.0%} stroke reserve, "
                    f"±{tilt:.1f}°", transform=axes[0, 1].transAxes, ha="center", va="bottom", fontsize=8,
                    color="tab:green")
    axes[0, 1].set_title("reach from neutral, one DOF at a time (− / +)", fontsize=10, pad=14)
    for ax, names, v, label in ((axes[1, 0], names_t, 1e3 * ws.velocity[:3], "velocity [mm/s]"),
                                (axes[1, 1], names_r, np.degrees(ws.velocity[3:]), "velocity [deg/s]")):
        y = np.arange(3)
        ax.barh(y, v, color="tab:purple", height=0.55)
        for yi, b in zip(y, v):
            ax.text(b, yi, f" {b:.0f}", va="center", fontsize=8)
        ax.set_yticks(y, names)
        ax.set_xlim(0, 1.25 * np.max(v))
        ax.set_xlabel(label)
        ax.set_title("velocity at neutral, every actuator within its limit", fontsize=10)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.09, right=0.97, top=0.9, bottom=0.1)
    save_figure(fig, path, dpi)
    plt.close(fig)
