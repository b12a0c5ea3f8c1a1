"""`mca map generate` and `mca map show`: a scale map derived from a geometry's limits, and a
map drawn as a surface (the paper's Figure 4)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from mca_cli.commands.common import Outcome, Progress
from mca_cli.commands.options import FigureStyle, SetupOptions, check_plot_format
from mca_cli.render.tune_report import tilt_left_alone


def generate(out: str | Path, *, setup: SetupOptions = SetupOptions(), a_stop: float | None = None,
             trigger: float | None = None, full: float | None = None, velocity_trigger: float | None = None,
             scale_floor: float | None = None, filter_floor: float | None = None,
             progress: Progress = None) -> Outcome:
    """Derive a map for setup's geometry and washout (default: the shipped ones), with its battery
    run in setup's mode (default: the washout's), and write it to `out`; `Outcome.result` is the
    ScaleMap. Any of trigger, full, velocity_trigger or scale_floor given: the plain
    stopping-distance rule with those settings instead (no mode). progress(done, total): the
    derivation's search, setting by setting."""
    import mca_cli.config.defaults as defaults
    from mca_cli.commands.maptools import EXPLICIT, write_generated_map
    from mca_cli.errors import InputError
    from mca_cli.config.geometry import load_geometry
    from mca_cli.config.washout import load_washout
    from mca_cli.core.map_lookup import trigger_excursion
    from mca_cli.io.outputs import check_out_file

    out = check_out_file(Path(out))
    if a_stop is not None and not 0.0 < a_stop < float("inf"):
        raise InputError(None, "--a-stop", f"expected a positive, finite deceleration [m/s²], got {a_stop!r}")
    setup = setup.only("map generate", "geometry", "washout", "mode")
    gp = setup.geometry if setup.geometry is not None else defaults.geometry_path()
    wp = setup.washout if setup.washout is not None else defaults.washout_path()
    geo, wash = load_geometry(gp), load_washout(wp)
    plain = {"trigger": trigger, "full": full, "velocity_trigger": velocity_trigger, "scale_floor": scale_floor}
    if setup.mode is not None and any(plain[k] is not None for k in EXPLICIT):
        raise InputError(None, "--mode", "the plain rule (--trigger, --full, --velocity-trigger, --scale-floor) "
                         "runs no battery, so it is derived for no mode; leave --mode out")
    if setup.mode is not None:   # the mode the battery runs in, and the map covers (docs/algorithm.md)
        wash = replace(wash, adaptive=replace(wash.adaptive, mode=setup.mode))
    check_out_file(out)   # again, now that the inputs are known: it must be none of them
    smap, derivation = write_generated_map(geo, gp, wash, wp, out, a_stop=a_stop, trigger=trigger, full=full,
                                           velocity_trigger=velocity_trigger, scale_floor=scale_floor,
                                           filter_floor=filter_floor, progress=progress)
    if derivation is None:
        return Outcome(smap, f"map '{smap.name}' ({smap.excursion.size}x{smap.velocity.size}), corridor |e| = "
                             f"{trigger_excursion(smap):.3f} at rest -> {out}")
    import warnings

    from mca_cli.errors import MCAWarning

    d = derivation.to_mapping()
    for line in derivation_warnings(smap, d):
        warnings.warn(MCAWarning(line), stacklevel=2)
    return Outcome(smap, generate_summary(smap.name, d, smap) + f" -> {out}")


def derivation_warnings(smap, d: dict) -> list[str]:
    """What a derived map's user should know though it was written: a map derived in release or
    latch mode, which the safety benchmark found less safe than restore's; a map that gives up more
    than the ordinary-driving bound, where no safe one gives up less (docs/algorithm.md)."""
    from mca_cli.core.ordinary_loss import ORDINARY_LOSS

    if smap.derived_mode != "restore":
        # measured (docs/algorithm.md, "Measured: the three modes"): the safety benchmark's maps
        # derived in release or latch mode left a limit on 1-3 of its 462 runs; the restore maps,
        # run in all three modes, on none
        return [f"a map derived in {smap.derived_mode} mode has left the stroke or max_velocity on hard drives of "
                "the safety benchmark where the map derived in restore mode kept every limit, in restore, release "
                "and latch mode alike; derive it with --mode restore (docs/algorithm.md)"]
    loss = d.get("ordinary_loss")
    if loss is not None and loss > ORDINARY_LOSS:
        return [f"on ordinary driving this map gives up {100 * loss:.1f} % of classical's specific-force cue: no "
                f"safe map for this platform and washout gives up at most {100 * ORDINARY_LOSS:g} % "
                "(docs/algorithm.md, the map derivation's step 6)"]
    return []


def generate_summary(name: str, d: dict, smap=None) -> str:
    """map generate's line: every |e|, |v|/v_max and factor with 3 decimals, the tilt in degrees
    with 2 (one format for each kind of number); with the map, the tilt's room above its path
    limits where it has some and the exit's reach where it reads it (docs/algorithm.md)."""
    from math import degrees

    tilt = f"tilt limit {d['tilt_angle_limit_deg']:.2f}°"
    if smap is not None and smap.tilt_angle_at_full_scale_rad is not None:
        tilt += f" at the floor, {degrees(smap.tilt_angle_at_full_scale_rad):.2f}° at a factor of 1"
    if smap is not None and smap.tilt_speed_budget is not None:
        tilt += (f", tilt rate {degrees(smap.tilt_rate_limit_radps):.2f}°/s and faster while the legs stay "
                 f"within |v|/v_max {smap.tilt_speed_budget:.3f}")
    reach = "; each leg's |e| or its exit's reach" if smap is not None and smap.exit_reach else ""
    if smap is not None and not smap.scale_tilt:
        tilt += tilt_left_alone(d.get("ordinary_loss"))
    return (f"map '{name}': {tilt}, scale floor {d['scale_floor']:.3f}, "
            f"trigger |e| {d['trigger']:.3f} (full {d['full']:.3f}{reach}), velocity trigger |v|/v_max "
            f"{d['velocity_trigger']:.3f}; worst case on the battery |e| {d['battery_max_excursion']:.3f}, "
            f"|v|/v_max {d['battery_max_velocity_ratio']:.3f}")


def show(map_file: str | Path | None = None, out: str | Path = "map.png", *,
         style: FigureStyle = FigureStyle()) -> Outcome:
    """Draw `map_file` (default: the shipped map) into the image `out`, whose suffix picks the
    format, at style's dpi, with its title above it; `Outcome.result` is the ScaleMap."""
    import mca_cli.config.defaults as defaults
    from mca_cli.config.scalemap import load_map
    from mca_cli.io.outputs import staged_file

    out = Path(out)
    check_plot_format(out.suffix or "(no suffix)", "--out")   # one matplotlib cannot write, or none: usage error
    smap = load_map(Path(map_file) if map_file is not None else defaults.map_path())
    from mca_cli.render.map_plot import plot_map

    with staged_file(out) as tmp:
        plot_map(tmp, smap, dpi=style.dpi, title=style.title)
    return Outcome(smap, f"{smap.name} -> {out}")
