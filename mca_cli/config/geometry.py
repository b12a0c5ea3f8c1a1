"""Simulator geometry (docs/conventions.md): the hexapod's joints and actuator limits, validated once."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mca_cli.config.yamlio import Keys, read_config, shown
from mca_cli.errors import InputError, MCAWarning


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

    def neutral_excursions(self) -> np.ndarray:
        """Each leg's e at neutral: (|l_i| − mid-stroke) / half the stroke (0 at mid-stroke, ±1 at an end)."""
        return (self.neutral_leg_lengths_m() - self.mid_length_m) / (0.5 * self.stroke_m)


# Bounds of a geometry (docs/conventions.md). Beyond them no driving simulator is built, and
# the squares of the kinematics would overflow long before: joints and legs within 1 km,
# actuators at most 100 m/s and 1000 m/s² (100 g).
MAX_SIZE_M = 1000.0
MAX_VELOCITY_MPS = 100.0
MAX_ACCELERATION_MPS2 = 1000.0
# and at least 1 mm/s and 0.01 m/s²: a slower actuator moves no platform, and a stopping distance
# v²/(2a) of kilometres makes every predicted excursion of the map a nonsense
MIN_VELOCITY_MPS = 1e-3
MIN_ACCELERATION_MPS2 = 1e-2
# The leg Jacobian at neutral (d|l|/dt from the platform's twist, rotations scaled by the
# platform joints' radius): its condition number κ is how much more leg force, and leg
# accuracy, the platform's weakest direction needs than its strongest. Built hexapods have κ
# of 1.5–25 (the shipped one 1.8; tests/hexapods.py spans compact rigs to full-size
# platforms). Above MAX_CONDITION a direction needs 50× the legs' strength: legs nearly in
# one plane (κ ≈ 1/sin θ for legs inclined θ to the base: θ < 1.2°), or parallel (κ = ∞).
MAX_CONDITION = 50.0


def leg_jacobian_condition(geo: Geometry) -> float:
    """κ = σ_max/σ_min of the (6, 6) map from the platform's twist (v [m/s], ω·r_p [m/s]) to
    the legs' rates at neutral, row i = [l̂_i, (s_o,i × l̂_i)/r_p]; r_p is the RMS distance of
    the platform joints from the MRP. ∞ for a singular platform."""
    p = np.asarray(geo.platform_joints_m, dtype=float)
    legs = p + np.array([0.0, 0.0, geo.neutral_height_m]) - geo.base_joints_m
    unit = legs / np.linalg.norm(legs, axis=1)[:, None]
    radius = float(np.sqrt(np.mean(np.sum(p * p, axis=1)))) or 1.0
    sv = np.linalg.svd(np.hstack([unit, np.cross(p, unit) / radius]), compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > sv[0] * 1e-15 else float("inf")


def mid_stroke_height_m(base_joints_m: np.ndarray, platform_joints_m: np.ndarray, mid_length_m: float) -> float | None:
    """The neutral height that puts the legs at mid-stroke in the neutral pose (R = I): each leg
    is √(|d_xy,i|² + (d_z,i + h)²) with d_i = s_o,i − s_u,i, rising with h; the h where the
    longest leg is as far above mid_length_m as the shortest is below it (all at mid-stroke when
    the legs are alike). None when some leg's horizontal offset alone is longer than mid-stroke
    (no height brings it there)."""
    d = np.asarray(platform_joints_m, dtype=float) - np.asarray(base_joints_m, dtype=float)
    flat = np.hypot(d[:, 0], d[:, 1])
    if np.any(flat >= mid_length_m):
        return None

    def legs(h):
        return np.hypot(flat, d[:, 2] + h)

    # platform joints above the base ones: h from where the highest d_z + h is 0 upwards
    lo = float(np.max(-d[:, 2]))
    hi = lo + 2.0 * mid_length_m
    for _ in range(100):   # bisection: max + min of the legs rises with h
        mid = 0.5 * (lo + hi)
        ll = legs(mid)
        lo, hi = (mid, hi) if ll.max() + ll.min() < 2.0 * mid_length_m else (lo, mid)
    return 0.5 * (lo + hi)


def mid_stroke_advice(geo) -> str:
    """'; neutral_height H m puts the legs at mid-stroke' (or why no height does), for messages."""
    h = mid_stroke_height_m(geo.base_joints_m, geo.platform_joints_m, geo.mid_length_m)
    if h is None:
        return ("; no neutral_height brings every leg to mid-stroke: a leg's horizontal reach alone exceeds "
                f"{geo.mid_length_m:g} m")
    return f"; neutral_height {h:.4f} m puts the legs at mid-stroke ({geo.mid_length_m:g} m)"


def joints_from_circle(radius_m: float, angles_deg, z_m: float) -> np.ndarray:
    """Joints on a circle of radius_m [m] at angles_deg [deg] (from +x toward +y), height z_m [m] →
    (k, 3)."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(a.shape, z_m)], axis=1)


def _joints(keys: Keys, key: str) -> np.ndarray:
    value = keys.raw(key)
    if isinstance(value, dict):
        sec = keys.section(key)
        radius = sec.number("radius", positive=True, hi=MAX_SIZE_M)
        angles = sec.raw("angles_deg")
        if not isinstance(angles, list) or len(angles) != 6 or not all(
            isinstance(a, (int, float)) and not isinstance(a, bool) for a in angles
        ):
            raise sec.error("angles_deg", f"expected a list of 6 angles [deg], got {shown(angles)}")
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
                raise keys.error(f"{key}[{i}]", f"expected [x, y, z] in metres, got {shown(row)}")
        pts = np.asarray(value, dtype=float)
    else:
        raise keys.error(key, "expected a circle {radius, angles_deg, z} or a list of 6 [x, y, z] points")
    if not np.all(np.abs(pts) <= MAX_SIZE_M):
        raise keys.error(key, f"expected finite coordinates within {MAX_SIZE_M:g} m of the origin")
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
    height = keys.number("neutral_height", positive=True, hi=MAX_SIZE_M)
    act = keys.section("actuator")
    lmin = act.number("min_length", positive=True, hi=MAX_SIZE_M)
    lmax = act.number("max_length", positive=True, hi=MAX_SIZE_M)
    vmax = act.number("max_velocity", positive=True, lo=MIN_VELOCITY_MPS, hi=MAX_VELOCITY_MPS)
    amax = act.number("max_acceleration", 5.0, positive=True, lo=MIN_ACCELERATION_MPS2, hi=MAX_ACCELERATION_MPS2)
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
            f"min_length {lmin:g} and max_length {lmax:g} m" + mid_stroke_advice(geo),
        )
    e = geo.neutral_excursions()
    if np.max(np.abs(e)) > OFF_MID_WARN:   # a working platform, but one side of its stroke mostly lost
        warnings.warn(MCAWarning(
            f"{source}: at neutral the legs are at e {e.min():+.2f} … {e.max():+.2f} of their half-stroke, more than "
            f"{OFF_MID_WARN:g} off mid-stroke (a typo in the lengths or neutral_height?)" + mid_stroke_advice(geo)),
            stacklevel=3)
    kappa = leg_jacobian_condition(geo)
    if not kappa <= MAX_CONDITION:
        raise InputError(source, None,
                         f"the platform cannot hold a pose: its leg Jacobian at neutral has condition number "
                         f"{kappa:.3g} (expected at most {MAX_CONDITION:g}; legs nearly in one plane or parallel, "
                         "docs/conventions.md)")
    return geo


OFF_MID_WARN = 0.5   # |e| of a neutral leg beyond which half its travel on one side is gone: warned


def load_geometry(path: str | Path) -> Geometry:
    """The geometry YAML file at `path`, validated (docs/conventions.md); InputError if it is not
    valid."""
    return geometry_from_mapping(read_config(path, "geometry"), str(path))
