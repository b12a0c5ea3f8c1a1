"""`mca workspace`: the table every motion-platform vendor publishes, for any geometry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mca_cli.commands.common import Outcome
from mca_cli.commands.options import FigureStyle, check_plot_format
from mca_cli.core.map_derivation import TILT_RESERVE
from mca_cli.render.tables import cell, table

ROWS = (("surge", "mm", 1e3), ("sway", "mm", 1e3), ("heave", "mm", 1e3),
        ("roll", "deg", 180 / np.pi), ("pitch", "deg", 180 / np.pi), ("yaw", "deg", 180 / np.pi))


def workspace_mapping(ws, geometry) -> dict:
    """workspace.json: per DOF the reach both ways and the velocity, in mm, mm/s, deg, deg/s."""
    dofs = {}
    for d, (name, unit, k) in enumerate(ROWS):
        dofs[name] = {f"negative_{unit}": round(float(-k * ws.excursion_neg[d]), 3),
                      f"positive_{unit}": round(float(k * ws.excursion_pos[d]), 3),
                      f"velocity_{unit}ps": round(float(k * ws.velocity[d]), 3)}
    return {"geometry": geometry.name, "stroke_mm": round(1e3 * geometry.stroke_m, 3),
            "max_velocity_mps": geometry.max_velocity_mps, "dof": dofs,
            "held_tilt_deg": round(float(np.degrees(ws.held_tilt_rad)), 3),
            "held_tilt_stroke_reserve": ws.tilt_reserve}


def workspace_markdown(data: dict) -> str:
    """workspace.md: single-DOF excursions and velocities, the tilt held with the stroke reserve."""
    lines = [f"# Workspace of {data['geometry']}", "",
             f"Stroke {data['stroke_mm']:.0f} mm, actuator velocity limit {data['max_velocity_mps']:g} m/s. "
             "Each degree of freedom alone from the neutral pose, the others held at neutral; velocities at "
             "neutral with every actuator within its limit.", ""]
    rows = [[name, cell(data["dof"][name][f"negative_{unit}"], 1, unit=unit),
             "+" + cell(data["dof"][name][f"positive_{unit}"], 1, unit=unit),
             cell(data["dof"][name][f"velocity_{unit}ps"], 0, unit=f"{unit}/s")] for name, unit, _ in ROWS]
    lines += table(["DOF", "negative", "positive", "velocity"], rows, align=["l", "r", "r", "r"])
    lines += ["", f"Combined tilt held (roll and pitch both up to it) with {data['held_tilt_stroke_reserve']:.0%} "
              f"of every actuator's half-stroke in reserve: ±{data['held_tilt_deg']:.2f}°.", ""]
    return "\n".join(lines)


def workspace(out: str | Path, *, geometry: str | Path | None = None, plot_format: str = "png",
              style: FigureStyle = FigureStyle(), tilt_reserve: float = TILT_RESERVE) -> Outcome:
    """Write workspace.md, workspace.json and workspace.<plot_format> into `out` (the plot at
    style's dpi, its title before the automatic one); `Outcome.result` is workspace.json's content."""
    import mca_cli.config.defaults as defaults
    from mca_cli.config.geometry import load_geometry
    from mca_cli.core.workspace import workspace as compute
    from mca_cli.io.outputs import check_out_dir, staged_output

    out = check_out_dir(Path(out))
    suffix = check_plot_format(plot_format)
    geo = load_geometry(Path(geometry) if geometry is not None else defaults.geometry_path())
    ws = compute(geo, tilt_reserve=tilt_reserve)
    data = workspace_mapping(ws, geo)
    from mca_cli.render.workspace_plot import plot_workspace

    with staged_output(out) as stage:
        stage.path("workspace.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        stage.path("workspace.md").write_text(workspace_markdown(data), encoding="utf-8")
        plot_workspace(stage.path(f"workspace.{suffix}"), ws, title=style.titled(f"Workspace of {geo.name}"),
                       dpi=style.dpi)
    t = data["dof"]
    return Outcome(data, f"{geo.name}: surge {t['surge']['negative_mm']:.0f}/+{t['surge']['positive_mm']:.0f} mm, "
                         f"heave {t['heave']['negative_mm']:.0f}/+{t['heave']['positive_mm']:.0f} mm, "
                         f"yaw ±{t['yaw']['positive_deg']:.1f}°, held tilt ±{data['held_tilt_deg']:.1f}° -> {out}")
