"""`mca map generate` and `mca map show`: a scale map derived from a geometry's limits, and a
map drawn as a surface (the paper's Figure 4)."""

from __future__ import annotations

from pathlib import Path

from mca_cli.commands.common import Outcome, figure_style, plot_format


def generate(out, *, geometry=None, washout=None, a_stop: float | None = None, trigger: float | None = None,
             full: float | None = None, velocity_trigger: float | None = None, scale_floor: float | None = None,
             filter_floor: float | None = None) -> Outcome:
    """Derive a map for `geometry` and `washout` (default: the shipped ones) and write it to
    `out`; `Outcome.result` is the ScaleMap. Any of trigger, full, velocity_trigger or
    scale_floor given: the plain stopping-distance rule with those settings instead."""
    import mca_cli.config.defaults as defaults
    from mca_cli.commands.maptools import write_generated_map
    from mca_cli.config.geometry import load_geometry
    from mca_cli.config.washout import load_washout
    from mca_cli.core.map_lookup import trigger_excursion
    from mca_cli.io.outputs import check_out_file

    out = check_out_file(Path(out))
    gp = Path(geometry) if geometry is not None else defaults.geometry_path()
    wp = Path(washout) if washout is not None else defaults.washout_path()
    geo, wash = load_geometry(gp), load_washout(wp)
    smap, derivation = write_generated_map(geo, gp, wash, wp, out, a_stop=a_stop, trigger=trigger, full=full,
                                           velocity_trigger=velocity_trigger, scale_floor=scale_floor,
                                           filter_floor=filter_floor)
    if derivation is None:
        return Outcome(smap, f"map '{smap.name}' ({smap.excursion.size}x{smap.velocity.size}), corridor |e| = "
                             f"{trigger_excursion(smap):.3f} at rest -> {out}")
    d = derivation.to_mapping()
    return Outcome(smap, f"map '{smap.name}': tilt limit {d['tilt_angle_limit_deg']:.2f}°, scale floor "
                         f"{d['scale_floor']:.3f}, trigger |e| {d['trigger']:g} (full {d['full']:g}), velocity "
                         f"trigger {d['velocity_trigger']:g}; worst case on the battery |e| "
                         f"{d['battery_max_excursion']:.3f}, |v|/v_max {d['battery_max_velocity_ratio']:.3f} -> {out}")


def show(map_file=None, out="map.png", *, dpi: int = 120, title: str | None = None) -> Outcome:
    """Draw `map_file` (default: the shipped map) into the image `out`, whose suffix picks the
    format, at `dpi`, with `title` above it; `Outcome.result` is the ScaleMap."""
    import mca_cli.config.defaults as defaults
    from mca_cli.config.scalemap import load_map
    from mca_cli.io.outputs import staged_file

    out = Path(out)
    plot_format(out.suffix or "(no suffix)", "--out")   # one matplotlib cannot write, or none, is a usage error
    style = figure_style(dpi, title)
    smap = load_map(Path(map_file) if map_file is not None else defaults.map_path())
    from mca_cli.render.map_plot import plot_map

    with staged_file(out) as tmp:
        plot_map(tmp, smap, dpi=style.dpi, title=style.title)
    return Outcome(smap, f"{smap.name} -> {out}")
