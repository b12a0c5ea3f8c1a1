"""Simulator geometry (docs/conventions.md): the hexapod's joints and actuator limits, validated once."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mca_cli.errors import InputError
from mca_cli.config.yamlio import Keys, read_yaml_mapping


@dataclass(frozen=True)
class Geometry:
    """A validated hexapod. Arrays are read-only.

    base_joints_m     : (6, 3) s_u,i in the base frame, relative to P0 [m]
    platform_joints_m : (6, 3) s_o,i in the platform frame, relative to the MRP [m]
    """

    name: str
    base_joints_m: np.ndarray
    platform_joints_m: np.ndarray
    neutral_height_m: float
    min_length_m: float
    max_length_m: float
    max_velocity_mps: float
    max_acceleration_mps2: float  # used by `mca map generate` (stopping distance)

    @property
    def stroke_m(self) -> float:
        """Actuator stroke [m]: max_length_m − min_length_m."""
        return self.max_length_m - self.min_length_m

    @property
    def mid_length_m(self) -> float:
        """Actuator length at mid-stroke [m]."""
        return 0.5 * (self.min_length_m + self.max_length_m)

    def neutral_leg_lengths_m(self) -> np.ndarray:
        """|l_i| in the neutral pose (R = I, r_IS = (0, 0, h0)): eq. 1 with nothing rotated."""
        r_is = np.array([0.0, 0.0, self.neutral_height_m])
        return np.linalg.norm(self.platform_joints_m + r_is - self.base_joints_m, axis=1)


def joints_from_circle(radius_m: float, angles_deg, z_m: float) -> np.ndarray:
    """Joints on a circle of radius_m [m] at angles_deg [deg] (from +x toward +y), height z_m [m] →
    (k, 3)."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(a.shape, z_m)], axis=1)


def _joints(keys: Keys, key: str) -> np.ndarray:
    value = keys.raw(key)
    if isinstance(value, dict):
        sec = keys.section(key)
        radius = sec.number("radius", positive=True)
        angles = sec.raw("angles_deg")
        if not isinstance(angles, list) or len(angles) != 6 or not all(
            isinstance(a, (int, float)) and not isinstance(a, bool) for a in angles
        ):
            raise sec.error("angles_deg", f"expected a list of 6 angles [deg], got {angles!r}")
        z = sec.number("z", 0.0)
        sec.reject_unknown()
        pts = joints_from_circle(radius, angles, z)
    elif isinstance(value, list):
        if len(value) != 6:
            raise keys.error(key, f"expected 6 joints, got {len(value)}")
        for i, row in enumerate(value):
            if not (isinstance(row, list) and len(row) == 3 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in row
            )):
                raise keys.error(f"{key}[{i}]", f"expected [x, y, z] in metres, got {row!r}")
        pts = np.asarray(value, dtype=float)
    else:
        raise keys.error(key, "expected a circle {radius, angles_deg, z} or a list of 6 [x, y, z] points")
    if not np.all(np.isfinite(pts)):
        raise keys.error(key, "expected finite coordinates")
    if np.min(np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2) + np.eye(6)) < 1e-6:
        raise keys.error(key, "two joints coincide (expected 6 distinct points)")
    pts.setflags(write=False)
    return pts


def geometry_from_mapping(data: dict, source: str) -> Geometry:
    """A Geometry from a geometry YAML's mapping (docs/conventions.md), validated; `source` names it
    in errors."""
    keys = Keys(data, source)
    name = keys.text("name", Path(source).stem)
    base = _joints(keys, "base_joints")
    plat = _joints(keys, "platform_joints")
    height = keys.number("neutral_height", positive=True)
    act = keys.section("actuator")
    lmin = act.number("min_length", positive=True)
    lmax = act.number("max_length", positive=True)
    vmax = act.number("max_velocity", positive=True)
    amax = act.number("max_acceleration", 5.0, positive=True)
    act.reject_unknown()
    keys.reject_unknown()
    if lmin >= lmax:
        raise InputError(source, "key 'actuator.min_length'",
                         f"expected min_length < max_length, got {lmin:g} >= {lmax:g}")
    geo = Geometry(name, base, plat, height, lmin, lmax, vmax, amax)
    legs = geo.neutral_leg_lengths_m()
    if np.any(plat[:, 2] + height <= base[:, 2]):
        raise InputError(source, "key 'neutral_height'",
                         "neutral pose unreachable: platform joints at or below the base joints")
    bad = np.flatnonzero((legs <= lmin) | (legs >= lmax))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            source, "key 'neutral_height'",
            f"neutral pose unreachable: leg {i + 1} is {legs[i]:.4f} m, expected within "
            f"min_length {lmin:g} and max_length {lmax:g} m",
        )
    return geo


def load_geometry(path: str | Path) -> Geometry:
    """The geometry YAML file at `path`, validated (docs/conventions.md); InputError if it is not
    valid."""
    return geometry_from_mapping(read_yaml_mapping(path), str(path))
