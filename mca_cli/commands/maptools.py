"""`mca map generate`: a map derived for a geometry and a washout, written with what it was
made from (names and hashes) and the numbers of its derivation."""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

import yaml

from mca_cli.config.geometry import Geometry
from mca_cli.config.scalemap import SOURCE_HASHES, ScaleMap, generate_map, map_to_mapping
from mca_cli.config.washout import WashoutConfig
from mca_cli.config.yamlio import content_sha256, file_sha256
from mca_cli.errors import MCAWarning
from mca_cli.io.outputs import staged_file

# The plain stopping-distance rule's settings when some are given on the command line and
# others not (the rule of maps made before the derivation).
PLAIN_SETTINGS = {"trigger": 0.6, "full": 1.0, "velocity_trigger": 0.7, "scale_floor": 0.3, "filter_floor": 0.4}
EXPLICIT = ("trigger", "full", "velocity_trigger", "scale_floor")


def write_generated_map(geometry: Geometry, geometry_path: Path, washout: WashoutConfig, washout_path: Path,
                        out: Path, **settings):
    """Derive the map (core/map_derivation) — or, with any of EXPLICIT given, the plain rule with
    those settings — and write it to `out`. Returns (ScaleMap, Derivation or None)."""
    made = {"geometry": Path(geometry_path).name, "geometry_sha256": file_sha256(geometry_path),
            "geometry_content_sha256": content_sha256(geometry_path),
            "washout": Path(washout_path).name, "washout_sha256": file_sha256(washout_path),
            "washout_content_sha256": content_sha256(washout_path)}
    derivation = None
    if any(settings.get(k) is not None for k in EXPLICIT):
        opts = {k: (settings.get(k) if settings.get(k) is not None else v) for k, v in PLAIN_SETTINGS.items()}
        smap = generate_map(geometry, a_stop_mps2=settings.get("a_stop"), **opts)
        made |= {"a_stop_mps2": settings.get("a_stop") or geometry.max_acceleration_mps2, **opts}
        data = map_to_mapping(smap, made)
    else:
        from mca_cli.core.map_derivation import derive_map

        smap, derivation = derive_map(geometry, washout, a_stop_mps2=settings.get("a_stop"),
                                      filter_floor=settings.get("filter_floor") or 0.4,
                                      progress=settings.get("progress"))
        smap = _named(smap, geometry, washout)
        data = map_to_mapping(smap, made, derivation.to_mapping())
    smap = replace(smap, **{k: made[k] for k in SOURCE_HASHES})
    with staged_file(out) as tmp:
        tmp.write_text("# Adaptive scale map written by `mca map generate` (rows: excursion |e|, columns:\n"
                       "# velocity toward the nearer limit / max_velocity). docs/algorithm.md says how.\n"
                       + yaml.safe_dump(data, sort_keys=False, width=200, default_flow_style=None), encoding="utf-8")
    if derivation is not None and derivation.token:
        from mca_cli.core.map_derivation import TOKEN_FLOOR

        warnings.warn(MCAWarning(
            f"{geometry.name} can give only a token cue with {washout.name}: safety needs the scale factor "
            f"down to {derivation.scale_floor:.3f} (below {TOKEN_FLOOR:g}), the tilt limited to "
            f"{derivation.to_mapping()['tilt_angle_limit_deg']:.2f}°"), stacklevel=2)
    return smap, derivation


def _named(smap: ScaleMap, geometry: Geometry, washout: WashoutConfig) -> ScaleMap:
    from mca_cli.core.map_derivation import rule_of

    # a map derived in release or latch mode says so in its name (restore, the default, does not)
    mode = "" if washout.adaptive.mode == "restore" else f"-{washout.adaptive.mode}"
    return replace(smap, name=f"{geometry.name}-{washout.name}{mode}-derived", rule=rule_of(smap))
