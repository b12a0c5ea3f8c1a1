"""The release of the latched factor (docs/algorithm.md, "Release: giving the factor back"):
how far the motion stored in the washout's filters can still move the legs.

Every drive starts from rest at the factors the map was calibrated for, and the filters are
linear: the pose from now on is the free response of the filters' present state plus the
response from rest to the inputs to come. So once the free response can add at most a small
slack to any leg's excursion and velocity, the platform is, for the map's guarantee, a platform
at rest plus that slack, and giving the factor back is covered as a fresh start is.

`stored_motion` bounds that free response from the state, with gains per state computed once
per washout (washout_bounds.stored_motion_gains): the sup of each state's free response, so
|free| ≤ Σ|x_j|·gain_j. A plain Python function of scalars and tuples, for the kernel's loop
(numba compiles it where it is called: kernel.build_kernel). `release_constants` packs the
numbers it needs, in numpy, once per engine.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mca_cli.conventions import G

N_GAINS = 22
N_CONST = N_GAINS + 8   # the gains, then ρ, 1/half stroke, 1/v_max, the two couplings, two slacks, cos(tilt limit)


def _free(g, o, x0, x1, x2, x3):
    """Σ |x_j|·g[o + j] over four states."""
    return g[o] * abs(x0) + g[o + 1] * abs(x1) + g[o + 2] * abs(x2) + g[o + 3] * abs(x3)


def _tilt_free(g, y, yd, u, angle, target, tilt):
    """(sup |angle|, sup |rate|) of a tilt channel's free response: the low-pass's free output
    bounds the target, the angle moves from where it is toward it at most at the rate limit;
    it follows the target's own rate unless it lags now. tilt: (angle limit, rate limit)."""
    y_sup = g[16] * abs(y) + g[17] * abs(yd) + g[18] * abs(u)
    yd_sup = g[19] * abs(y) + g[20] * abs(yd) + g[21] * abs(u)
    target_sup = min(tilt[0], math.asin(min(y_sup * (1.0 / G), 1.0)))
    rate = tilt[1] if abs(angle - target) > 1e-12 else min(tilt[1], yd_sup / (G * g[29]))
    return max(abs(angle), target_sup), rate


def stored_motion(ts, ks, rs, rel, tilt):
    """(Δe, Δv): how much the free response of the filters' state (the kernel's path tuples ts,
    ks, rs) can still add to any leg's normalised excursion and to its velocity / v_max.
    rel: `release_constants`; tilt: the tilt's (angle limit [rad], rate limit [rad/s])."""
    g = rel
    # translation: per axis sup |p|, sup |v|
    px = _free(g, 0, ts[0], ts[1], ts[2], ts[9])
    py = _free(g, 0, ts[3], ts[4], ts[5], ts[10])
    pz = _free(g, 0, ts[6], ts[7], ts[8], ts[11])
    vx = _free(g, 4, ts[0], ts[1], ts[2], ts[9])
    vy = _free(g, 4, ts[3], ts[4], ts[5], ts[10])
    vz = _free(g, 4, ts[6], ts[7], ts[8], ts[11])
    # rotation path: angles and rates (small angles: its Euler rates are its body rates)
    ang = (abs(rs[9]) + abs(rs[10]) + abs(rs[11]) + _free(g, 8, rs[0], rs[1], rs[6], rs[12])
           + _free(g, 8, rs[2], rs[3], rs[7], rs[13]) + _free(g, 8, rs[4], rs[5], rs[8], rs[14]))
    rate = (_free(g, 12, rs[0], rs[1], rs[6], rs[12]) + _free(g, 12, rs[2], rs[3], rs[7], rs[13])
            + _free(g, 12, rs[4], rs[5], rs[8], rs[14]))
    # tilt: pitch from f_x (target −asin), roll from f_y (+asin)
    tp = min(max(-math.asin(min(max(ks[0] * (1.0 / G), -1.0), 1.0)), -tilt[0]), tilt[0])
    tr = min(max(math.asin(min(max(ks[2] * (1.0 / G), -1.0), 1.0)), -tilt[0]), tilt[0])
    a0, r0 = _tilt_free(g, ks[0], ks[1], ks[4], ks[6], tp, tilt)
    a1, r1 = _tilt_free(g, ks[2], ks[3], ks[5], ks[7], tr, tilt)
    ang += a0 + a1
    rate += r0 + r1
    rho, inv_half, inv_vmax, k_turn, k_dir = g[22], g[23], g[24], g[25], g[26]
    # a joint moves by at most |Δr| + ρ·(|Δφ| + |Δθ| + |Δψ|), and a leg's length by no more
    joint = math.sqrt(px * px + py * py + pz * pz) + rho * ang
    speed = (math.sqrt(vx * vx + vy * vy + vz * vz) + rho * rate + k_turn * ang + k_dir * joint)
    return joint * inv_half, speed * inv_vmax


def near_rest(ts, ks, rs, rel):
    """A necessary condition of `settled`, cheap enough to test every sample: the pose itself
    (one term of the free response, whose gains on p and on the angles are ≥ 1) moves the joints
    by no more than the excursion slack allows."""
    p = max(abs(ts[0]), abs(ts[3]), abs(ts[6]))
    ang = abs(rs[9]) + abs(rs[10]) + abs(rs[11]) + abs(ks[6]) + abs(ks[7])
    return (p + rel[22] * ang) * rel[23] <= rel[27]


def settled(ts, ks, rs, rel, tilt):
    """Whether the stored motion adds at most the slacks (rel[27], rel[28]) to every leg."""
    de, dv = stored_motion(ts, ks, rs, rel, tilt)
    return de <= rel[27] and dv <= rel[28]


@lru_cache(maxsize=64)
def _gains(washout, filter_floor: float) -> tuple:
    from mca_cli.core.washout_bounds import stored_motion_gains

    factors = np.linspace(min(filter_floor, 1.0), 1.0, 33)   # the largest gain over [floor, 1], sampled finely
    return tuple(stored_motion_gains(washout, factors).tolist())


MARGIN = 0.92   # what a map's battery must stay within (map_derivation.derive_map's default margin)


def slacks(smap) -> tuple[float, float]:
    """What the stored motion may add to a leg's |e| and |v|/v_max at a release: the room between
    the map's battery extremes and 1 − (1 − MARGIN)/2, so that a drive released from a settled
    state stays, in the battery's worst case, within half the map's margin of the limits (the
    other half stays for drives between the battery's cases). A map not derived is taken to
    use all of MARGIN."""
    top = 1.0 - 0.5 * (1.0 - MARGIN)
    e = MARGIN if smap.battery_max_excursion is None else smap.battery_max_excursion
    v = MARGIN if smap.battery_max_velocity is None else smap.battery_max_velocity
    return max(0.0, top - e), max(0.0, top - v)


def forced_speed_bounds(geometry, tilt_rad: float) -> tuple[float, float]:
    """(largest joint speed [m/s], largest angular speed [rad/s]) of the platform while no leg
    exceeds max_velocity: the twist is J⁻¹·v with |v_i| ≤ v_max (v_i = l̂_i·(ṙ + ω × R·s_o,i)),
    both convex in v, so their largest values are at the corners of that cube; evaluated at the
    neutral attitude and at the four corners of the held tilt (the Jacobian changes little over
    the small translations a release allows)."""
    from itertools import product

    from mca_cli.conventions import base_from_platform

    corners = np.array(list(product((-1.0, 1.0), repeat=6))) * geometry.max_velocity_mps
    joint = omega = 0.0
    for roll, pitch in ((0.0, 0.0),) + tuple(product((-tilt_rad, tilt_rad), repeat=2)):
        rotated = geometry.platform_joints_m @ base_from_platform(roll, pitch, 0.0)[0].T
        legs = rotated + np.array([0.0, 0.0, geometry.neutral_height_m]) - geometry.base_joints_m
        unit = legs / np.linalg.norm(legs, axis=1)[:, None]
        twist = np.linalg.solve(np.hstack([unit, np.cross(rotated, unit)]), corners.T).T   # (64, 6)
        w = twist[:, 3:]
        speeds = np.linalg.norm(twist[:, None, :3] + np.cross(w[:, None, :], rotated[None]), axis=2)
        joint, omega = max(joint, float(speeds.max())), max(omega, float(np.linalg.norm(w, axis=1).max()))
    return joint, omega


def release_constants(geometry, washout, smap) -> np.ndarray:
    """(N_CONST,) what `stored_motion` needs for this geometry, the washout as the adaptive MCA
    runs it (the map's path limits applied) and the map: the gains, ρ = the largest |s_o,i|,
    1/(stroke/2), 1/v_max, the couplings with the motion to come (`forced_speed_bounds`): a
    stored attitude turns the joints' lever arms, k_turn = ρ·(largest angular speed), and a
    stored displacement turns the legs' directions, k_dir = 2·(largest joint speed)/min_length;
    the slacks and cos(tilt limit)."""
    floor = float(np.min(smap.filter))
    rho = float(np.max(np.linalg.norm(geometry.platform_joints_m, axis=1)))
    joint_speed, turn = forced_speed_bounds(geometry, washout.tilt.angle_limit_rad)
    return np.array(_gains(washout, floor) + (
        rho, 2.0 / geometry.stroke_m, 1.0 / geometry.max_velocity_mps, rho * turn,
        2.0 * joint_speed / geometry.min_length_m, *slacks(smap),
        math.cos(washout.tilt.angle_limit_rad)))


STEPS = (_free, _tilt_free, stored_motion, near_rest, settled)
