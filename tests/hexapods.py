"""A family of random valid hexapods, and severe synthetic drives, for property tests.

Symmetric 6-6 Stewart platforms: base and platform joints in pairs on circles (pairs 120°
apart, each pair spread by its joint spread), the platform pairs turned 60° against the base
pairs, the neutral pose at mid-stroke. The ranges span compact rigs to full-size platforms:
strokes 0.1–1.0 m, base radii 0.4–1.6 m, platform radii 0.4–1.1 of the base, joint spreads
5–30°, legs 1.2–3 strokes at mid-stroke.
"""

from __future__ import annotations

import math

import numpy as np

from mca_cli.config.geometry import geometry_from_mapping
from mca_cli.conventions import G


def hexapod_mapping(rng: np.random.Generator, **fixed) -> dict:
    """A geometry YAML mapping drawn from the family (keys in `fixed` override the draw)."""
    p = dict(stroke=rng.uniform(0.1, 1.0), base_radius=rng.uniform(0.4, 1.6),
             platform_ratio=rng.uniform(0.4, 1.1), base_spread=rng.uniform(5, 30),
             platform_spread=rng.uniform(5, 30), leg_over_stroke=rng.uniform(1.2, 3.0),
             max_velocity=rng.uniform(0.3, 1.0), max_acceleration=rng.uniform(3.0, 10.0))
    p.update(fixed)
    rb, rp = p["base_radius"], p["base_radius"] * p["platform_ratio"]
    # leg pairs: base joint c − spread/2 links to platform joint c − 60° + spread/2, and
    # c + spread/2 to c + 60° − spread/2 (c = 0°, 120°, 240°), as in the shipped geometry
    sb, sp = p["base_spread"] / 2, p["platform_spread"] / 2
    base = [a % 360 for c in (0, 120, 240) for a in (c - sb, c + sb)]
    plat = [a % 360 for c in (0, 120, 240) for a in (c - 60 + sp, c + 60 - sp)]
    mid = p["leg_over_stroke"] * p["stroke"] + p["stroke"]
    bj = np.array([[rb * math.cos(math.radians(a)), rb * math.sin(math.radians(a))] for a in base])
    pj = np.array([[rp * math.cos(math.radians(a)), rp * math.sin(math.radians(a))] for a in plat])
    horiz = np.linalg.norm(pj - bj, axis=1)
    height = float(math.sqrt(max(mid ** 2 - float(np.mean(horiz ** 2)), (0.3 * mid) ** 2)))
    legs = np.sqrt(horiz ** 2 + height ** 2)
    lmid = float(np.mean(legs))
    return {"name": "random-hexapod",
            "base_joints": {"radius": rb, "angles_deg": [float(a) for a in base], "z": 0.0},
            "platform_joints": {"radius": rp, "angles_deg": [float(a) for a in plat], "z": 0.0},
            "neutral_height": height,
            "actuator": {"min_length": lmid - p["stroke"] / 2, "max_length": lmid + p["stroke"] / 2,
                         "max_velocity": p["max_velocity"], "max_acceleration": p["max_acceleration"]}}


def random_hexapod(rng: np.random.Generator, **fixed):
    """A validated Geometry from the family."""
    return geometry_from_mapping(hexapod_mapping(rng, **fixed), "random-hexapod")


def severe_drives(rate_hz: float = 100.0, seed: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Severe synthetic drives, other than the derivation's battery: {name: (accel, omega)}.

    Sustained 1.5 g cornering and braking, a 2 g slalom with yaw, kerbs over a corner, a spin-out,
    and a random racing sequence (corners and straights of random strength and length)."""
    rng = np.random.default_rng(seed)
    two_pi = 2 * math.pi

    def seconds(s):
        return np.arange(int(s * rate_hz)) / rate_hz

    out = {}
    t = seconds(40)
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    ramp = np.clip(t - 2, 0, 1)
    acc[:, 1] = 1.5 * G * ramp * (t < 22) - 1.5 * G * ramp * (t >= 22) * (t < 38)
    acc[:, 0] = -1.5 * G * ((t > 10) & (t < 16)) + 0.5 * G * ((t > 30) & (t < 35))
    om[:, 2] = acc[:, 1] / 30.0
    out["sustained 1.5 g cornering and braking"] = (acc, om)

    t = seconds(30)
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    env = np.clip(t / 3, 0, 1)
    acc[:, 1] = 2 * G * env * np.sin(two_pi * 0.4 * t)
    om[:, 2] = acc[:, 1] / 18.0
    om[:, 0] = -0.05 * acc[:, 1] / G
    out["2 g slalom"] = (acc, om)

    t = seconds(20)
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    acc[:, 1] = 1.2 * G * np.clip(t - 1, 0, 1)
    kerb = ((t % 2.5) < 0.5) & (t > 3)
    acc[:, 2] = 9.0 * np.sin(two_pi * 12 * t) * kerb + rng.normal(0, 1.0, t.size)
    om[:, 0] = 0.6 * np.sin(two_pi * 12 * t + 0.5) * kerb
    om[:, 2] = 0.4
    out["kerbs"] = (acc, om)

    t = seconds(15)
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    spin = (t > 3) & (t < 7)
    om[:, 2] = np.where(spin, 2.5 * np.sin(np.pi * (t - 3) / 4) + 0.5, 0.3)
    acc[:, 1] = np.where(spin, 1.0 * G * np.cos(np.pi * (t - 3) / 2), 0.8 * G * (t < 3))
    acc[:, 0] = np.where(spin, -0.9 * G, 0.0)
    out["spin"] = (acc, om)

    segments = []
    for _ in range(14):
        dur = rng.uniform(1.5, 6.0)
        segments.append((dur, rng.uniform(-1.75, 1.75), rng.uniform(-1.5, 0.6)))
    t = seconds(sum(s[0] for s in segments))
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    i = 0
    for dur, lat, lon in segments:
        n = int(dur * rate_hz)
        acc[i:i + n, 1] = lat * G
        acc[i:i + n, 0] = lon * G
        i += n
    # smooth the steps over 0.3 s (tyres and suspension do not step)
    k = np.ones(int(0.3 * rate_hz)) / int(0.3 * rate_hz)
    for a in range(2):
        acc[:, a] = np.convolve(acc[:, a], k, mode="same")
    om[:, 2] = acc[:, 1] / 35.0
    acc[:, 2] = rng.normal(0, 0.5, t.size)
    out["random racing sequence"] = (acc, om)
    return out


def leg_lengths_independent(geometry, poses: np.ndarray) -> np.ndarray:
    """Leg lengths (n, 6) [m] of poses (n, 6), written out here apart from the package's
    kinematics: R = Rz(ψ)·Ry(θ)·Rx(φ), l_i = r_IS + R·s_o,i − s_u,i."""
    poses = np.atleast_2d(poses)
    phi, th, psi = poses[:, 3], poses[:, 4], poses[:, 5]
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    r = np.stack([np.stack([cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf], -1),
                  np.stack([sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf], -1),
                  np.stack([-st, ct * sf, ct * cf], -1)], 1)
    centre = poses[:, :3] + np.array([0.0, 0.0, geometry.neutral_height_m])
    joints = np.einsum("nij,kj->nki", r, geometry.platform_joints_m) + centre[:, None, :]
    return np.linalg.norm(joints - geometry.base_joints_m[None], axis=2)


def chained_drive(rng, pieces, n_pieces: int = 6, rate_hz: float = 100.0):
    """Pieces in a random order, each cut at a random point of its first third, mirrored in a
    random set of axes (the rates turned as a reflection turns them), with 0-2 s of rest
    between them: the battery's and other severe manoeuvres meeting each other's stored motion in
    orders and phases the derivation never ran."""
    acc, om = [], []
    for i in rng.permutation(len(pieces))[:n_pieces]:
        a, o = pieces[i]
        start = int(rng.integers(0, len(a) // 3))
        sign = rng.choice([-1.0, 1.0], 3)
        acc.append(a[start:] * sign)
        om.append(o[start:] * sign * np.prod(sign))   # a reflection M turns rates by det(M)·M
        gap = np.zeros((int(rng.uniform(0.0, 2.0) * rate_hz), 3))
        acc.append(gap)
        om.append(gap)
    return np.concatenate(acc), np.concatenate(om)


def outside(geo, block, rate_hz):
    """(length, velocity) samples of a block outside the geometry's limits, from the pose: lengths
    by the independent IK, velocities by differences of those lengths."""
    lengths = leg_lengths_independent(geo, block.pose)
    n_len = int(np.count_nonzero(((lengths > geo.max_length_m) | (lengths < geo.min_length_m)).any(axis=1)))
    speed = np.abs(np.diff(lengths, axis=0)) * rate_hz
    n_vel = int(np.count_nonzero((speed > geo.max_velocity_mps).any(axis=1)))
    return n_len, n_vel


def two_sample_part(geo, block, rate_hz) -> int:
    """The samples at which some leg's speed (by `leg_lengths_independent`, between samples) is off
    the mean of its two neighbours by more than 2 % of max_velocity: an alternation from sample to
    sample (or a kink of the input's own)."""
    v = np.diff(leg_lengths_independent(geo, block.pose), axis=0) * rate_hz
    return int(np.count_nonzero(np.abs(v[1:-1] - 0.5 * (v[:-2] + v[2:])).max(axis=1) > 0.02 * geo.max_velocity_mps))


def unseen_drives(root) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{name: (acc, om)} at 100 Hz: drives other than the map derivation's battery, for checking a
    derived map's limits (the severe drives, two hard QSS laps of the repository root's race
    lines, two minutes of a held 2 g braking corner, two Monza laps in a row at 1.3 g)."""
    from tracklap import CarLimits, lap_drive   # sample_drives/, on the tests' path

    out = severe_drives(100.0, seed=7)
    for line, mu in (("Spielberg", 1.75), ("Monza", 1.0)):
        d = lap_drive(root / "sample_drives" / "racelines" / f"{line}.csv", CarLimits(mu=mu), 100.0)
        out[f"{line} {mu:g} g"] = (d.accel_mps2, d.omega_radps)
    n = 120 * 100  # inputs held at the soft limits for two minutes: braking in a 2 g corner
    acc = np.zeros((n, 3))
    acc[100:, 0], acc[100:, 1] = -2.0 * G, 2.0 * G
    out["held 2 g braking corner"] = (acc, np.zeros((n, 3)))
    # two hard laps in a row: the factor given back between them meets the second one
    d = lap_drive(root / "sample_drives" / "racelines" / "Monza.csv", CarLimits(mu=1.3), 100.0, laps=2)
    out["Monza 1.3 g, two laps"] = (d.accel_mps2, d.omega_radps)
    return out
