"""`mca map generate`: a map from a geometry, written with what it was made from."""

from __future__ import annotations

from pathlib import Path

import yaml

from mca_cli.config.geometry import Geometry
from mca_cli.io.outputs import staged_file
from mca_cli.config.scalemap import ScaleMap, generate_map, map_to_mapping
from mca_cli.config.yamlio import file_sha256

# The shipped map's settings (maps/default.yaml was written with these).
DEFAULT_SETTINGS = {"trigger": 0.6, "full": 1.0, "velocity_trigger": 0.7, "scale_floor": 0.3, "filter_floor": 0.4}


def write_generated_map(geometry: Geometry, geometry_path: Path, out: Path, **settings) -> ScaleMap:
    opts = {k: (settings.get(k) if settings.get(k) is not None else v) for k, v in DEFAULT_SETTINGS.items()}
    smap = generate_map(geometry, a_stop_mps2=settings.get("a_stop"), **opts)
    data = map_to_mapping(smap, {"geometry": Path(geometry_path).name, "geometry_sha256": file_sha256(geometry_path),
                                 "a_stop_mps2": settings.get("a_stop") or geometry.max_acceleration_mps2, **opts})
    with staged_file(out) as tmp:
        tmp.write_text("# Adaptive scale map written by `mca map generate` (rows: excursion |e|, columns:\n"
                       "# velocity toward the nearer limit / max_velocity).\n"
                       + yaml.safe_dump(data, sort_keys=False, width=200, default_flow_style=None), encoding="utf-8")
    return smap
