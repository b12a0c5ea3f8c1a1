"""The MCA written the straightforward way: one sample at a time, with numpy and the
package's own vectorised building blocks (kinematics, attitude, the map's look-up).

It is a second implementation of the algorithm, independent of `kernel.py` in how it is
written — each washout filter is a continuous state-space system (A, B, C, D) stepped with
the trapezoidal rule by a linear solve, (I − hA)·x₁ = (I + hA)·x₀ + hB·(u₀ + u₁), where the
kernel has the same rule solved by hand axis by axis — so the tests hold the compiled kernel
to it (to 1e-9), and the benchmarks time it as the per-sample Python loop of issue 6.
Nothing here is tuned for speed; use the engine for real work.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from mca_cli.conventions import G, base_from_platform, body_rate_from_euler_rate
from mca_cli.core.engine import Block, empty_block
from mca_cli.config.geometry import Geometry
from mca_cli.core.exit_reach import EXIT_TIMES
from mca_cli.core.kinematics import normalised_excursion
from mca_cli.config.scalemap import ScaleMap
from mca_cli.core.map_lookup import TILT_LIMIT_LAG_S, limit_paths
from mca_cli.config.washout import WashoutConfig


def soft_limit(u, limit):
    """u/√(1 + (u/L)²): linear for small u, approaching ±L (input limiting)."""
    return u / np.sqrt(1.0 + (u / limit) ** 2)


def translation_filter(w, zeta, wb):
    """s/(s + w_b) · s²/(s² + 2ζws + w²) as (A, B, C, D), states (q, p, v): q of the
    first-order high-pass, p and v the platform position and velocity; output p̈."""
    a = np.array([[-wb, 0.0, 0.0],
                  [0.0, 0.0, 1.0],
                  [-wb, -w * w, -2.0 * zeta * w]])
    return a, np.array([1.0, 0.0, 1.0]), a[2], 1.0


def tilt_filter(w, zeta):
    """w²/(s² + 2ζws + w²), states (y, ẏ); output y."""
    return (np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]]), np.array([0.0, w * w]),
            np.array([1.0, 0.0]), 0.0)


def rotation_filter(w, zeta):
    """s²/(s² + 2ζws + w²), states (z, ż); output z̈."""
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
    return a, np.array([0.0, 1.0]), a[1], 1.0


def trapezoidal_step(system, x0, u0, u1, h):
    """x₁ of ẋ = Ax + Bu over one step for each row of x0 (one row per axis), and y₁."""
    a, b, c, d = system
    eye = np.eye(a.shape[0])
    rhs = (eye + h * a) @ x0.T + h * np.outer(b, u0 + u1)
    x1 = np.linalg.solve(eye - h * a, rhs).T
    return x1, x1 @ c + d * u1


def toward_limit(excursion, velocity_mps, max_velocity_mps):
    """Velocity toward the nearer stroke limit, normalised (negative: moving away)."""
    return np.where(excursion >= 0.0, 1.0, -1.0) * velocity_mps / max_velocity_mps


def critical_actuator(factor, excursion_abs, adaptive):
    """Adaptive: the actuator of the lowest factor, then of the largest |e|; classical: of the
    largest |e|. Compared on a 1e-12 grid, first on a tie (as kernel.py)."""
    grid_e = np.floor(excursion_abs * 1e12)
    if not adaptive:
        return int(np.argmax(grid_e))
    return int(np.lexsort((-grid_e, np.floor(factor * 1e12)))[0])


def rate_follow(current, target, step_down, step_up):
    if target < current:
        return max(target, current - step_down)
    return min(target, current + step_up)


def map_lookup(smap: ScaleMap, x, y) -> tuple[np.ndarray, np.ndarray]:
    """The map's (scale, filter) at |e| = x, velocity toward the limit y: bilinear, clamped to
    the axes' ends; written apart from the package's look-up (its own cell search)."""
    out = []
    for table in (smap.scale, smap.filter):
        vals = []
        for xe, yv in zip(np.atleast_1d(x), np.atleast_1d(y)):
            xa, ya = smap.excursion, smap.velocity
            xe, yv = min(max(xe, xa[0]), xa[-1]), min(max(yv, ya[0]), ya[-1])
            i = min(max(int(np.searchsorted(xa, xe, side="right")) - 1, 0), len(xa) - 2)
            j = min(max(int(np.searchsorted(ya, yv, side="right")) - 1, 0), len(ya) - 2)
            tx, ty = (xe - xa[i]) / (xa[i + 1] - xa[i]), (yv - ya[j]) / (ya[j + 1] - ya[j])
            lo = table[i, j] + tx * (table[i + 1, j] - table[i, j])      # a + t·(b − a): exact on a plateau
            hi = table[i, j + 1] + tx * (table[i + 1, j + 1] - table[i, j + 1])
            vals.append(lo + ty * (hi - lo))
        out.append(np.array(vals))
    return out[0], out[1]


def free_response_sup(system, horizon, h):
    """Per unit state (each of the system's states, then its previous input): the sup over the
    free response (zero input from the next sample on, the current sample included) of every
    state → (n_states + 1, n_states)."""
    a, b, c, d = system
    m = a.shape[0]
    x = np.vstack([np.eye(m), np.zeros((1, m))])
    u0 = np.concatenate([np.zeros(m), [1.0]])
    sup = np.abs(x)
    x, _ = trapezoidal_step(system, x, u0, np.zeros(m + 1), h)
    sup = np.maximum(sup, np.abs(x))
    # without input a step is linear in the state: its matrix is the step of each unit state
    step, _ = trapezoidal_step(system, np.eye(m), np.zeros(m), np.zeros(m), h)
    for _ in range(horizon):
        x = x @ step
        sup = np.maximum(sup, np.abs(x))
    return sup


def rotation_free_sup(system, horizon, h):
    """The rotation path's free |angle| and |rate| sup per unit z, ż, previous input, previous
    rate (the angle the trapezoidal integral of the rate, the rate C·x + D·u)."""
    a, b, c, d = system
    x = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    u_prev = np.array([0.0, 0.0, 1.0, 0.0])
    rate = np.array([0.0, 0.0, 0.0, 1.0])
    angle = np.zeros(4)
    sup_a, sup_r = np.zeros(4), np.abs(rate)
    for k in range(horizon):
        x, new_rate = trapezoidal_step(system, x, u_prev if k == 0 else np.zeros(4), np.zeros(4), h)
        angle = angle + h * (rate + new_rate)
        rate = new_rate
        sup_a, sup_r = np.maximum(sup_a, np.abs(angle)), np.maximum(sup_r, np.abs(rate))
    return sup_a, sup_r


def release_gains(washout: WashoutConfig, smap: ScaleMap):
    """The free-response gains of the release rule (docs/algorithm.md), from the state-space
    filters here, the largest over 33 filter factors from the map's floor to 1, as the rule says
    (five miss the largest velocity gain per unit q by 0.3 % on the shipped washout)."""
    tr, ti, ro, ad = washout.translation, washout.tilt, washout.rotation, washout.adaptive
    h = 0.5 / washout.rate_hz
    two_pi = 2.0 * math.pi
    horizon = int(60.0 * washout.rate_hz)
    gt = np.zeros((4, 2))   # rows p, v, q, previous input; columns sup |p|, sup |v|
    ga, gr, gk = np.zeros(4), np.zeros(4), np.zeros((3, 2))
    done = set()   # (path, factor) already taken: a path the filter factor does not divide, once
    for c in np.linspace(min(float(np.min(smap.filter)), 1.0), 1.0, 33):
        c_t = c if ad.filter_translation else 1.0
        c_r = c if ad.filter_rotation else 1.0
        c_k = c if ad.filter_tilt else 1.0
        if ("t", c_t) not in done:
            sup = free_response_sup(translation_filter(two_pi * tr.cutoff_hz / c_t, tr.damping,
                                                       two_pi * tr.first_order_cutoff_hz / c_t), horizon, h)
            # the filter's states are (q, p, v): reorder the rows to (p, v, q, input)
            gt = np.maximum(gt, sup[[1, 2, 0, 3]][:, 1:])
        if ("r", c_r) not in done:
            a, r = rotation_free_sup(rotation_filter(two_pi * ro.cutoff_hz / c_r, ro.damping), horizon, h)
            ga, gr = np.maximum(ga, a), np.maximum(gr, r)
        if ("k", c_k) not in done:
            gk = np.maximum(gk, free_response_sup(tilt_filter(two_pi * ti.cutoff_hz / c_k, ti.damping), horizon, h))
        done |= {("t", c_t), ("r", c_r), ("k", c_k)}
    return gt, ga, gr, gk


def twist_bounds(geometry, tilt_rad):
    """(largest joint speed, largest |ω|) while every leg is within max_velocity, written out
    here: v = J·(ṙ, ω) with rows (l̂_i, R·s_o,i × l̂_i); over the 64 corners of the cube of leg
    speeds, at the neutral attitude and the four corners of the tilt."""
    joint = omega = 0.0
    for roll in (0.0, -tilt_rad, tilt_rad):
        for pitch in ((0.0,) if roll == 0.0 else (-tilt_rad, tilt_rad)):
            rotated = geometry.platform_joints_m @ base_from_platform(roll, pitch, 0.0)[0].T
            legs = rotated + [0.0, 0.0, geometry.neutral_height_m] - geometry.base_joints_m
            unit = legs / np.linalg.norm(legs, axis=1)[:, None]
            jac_inv = np.linalg.inv(np.hstack([unit, np.cross(rotated, unit)]))
            for signs in np.ndindex(*(2,) * 6):
                twist = jac_inv @ ((2.0 * np.array(signs) - 1.0) * geometry.max_velocity_mps)
                speeds = np.linalg.norm(twist[:3] + np.cross(twist[3:], rotated), axis=1)
                joint, omega = max(joint, speeds.max()), max(omega, np.linalg.norm(twist[3:]))
    return joint, omega


def stored_motion_reference(geometry, washout, gains, twist, x_t, u_t, x_r, u_r, euler, euler_rate,
                            x_k, u_k, tilt, target):
    """(Δe, Δv) of the release rule: how far the free response of the filters' state can still
    move any leg (docs/algorithm.md), from this file's state arrays; twist: `twist_bounds`."""
    gt, ga, gr, gk = gains
    states_t = np.abs(np.column_stack([x_t[:, 1], x_t[:, 2], x_t[:, 0], u_t]))   # (3 axes, 4)
    pos, vel = states_t @ gt[:, 0], states_t @ gt[:, 1]
    states_r = np.abs(np.column_stack([x_r[:, 0], x_r[:, 1], u_r, euler_rate]))
    angle = np.abs(euler).sum() + (states_r @ ga).sum()
    rate = (states_r @ gr).sum()
    ti = washout.tilt
    for ch in range(2):
        st = np.abs([x_k[ch, 0], x_k[ch, 1], u_k[ch]])
        y_sup, yd_sup = st @ gk[:, 0], st @ gk[:, 1]
        angle += max(abs(tilt[ch]), min(ti.angle_limit_rad, math.asin(min(y_sup / G, 1.0))))
        lagging = abs(tilt[ch] - target[ch]) > 1e-12
        rate += ti.rate_limit_radps if lagging else min(ti.rate_limit_radps,
                                                         yd_sup / (G * math.cos(ti.angle_limit_rad)))
    rho = np.linalg.norm(geometry.platform_joints_m, axis=1).max()
    joint_speed, turn = twist
    joint = np.linalg.norm(pos) + rho * angle
    speed = np.linalg.norm(vel) + rho * rate + rho * turn * angle + 2.0 * joint_speed / geometry.min_length_m * joint
    return joint / (0.5 * geometry.stroke_m), speed / geometry.max_velocity_mps


def release_slacks(smap):
    """The room between the battery's extremes (0.92 for a map not derived) and 0.96."""
    e = 0.92 if smap.battery_max_excursion is None else smap.battery_max_excursion
    v = 0.92 if smap.battery_max_velocity is None else smap.battery_max_velocity
    return max(0.0, 0.96 - e), max(0.0, 0.96 - v)


def leg_speeds(geometry, position, velocity, attitude, attitude_rate):
    """d|l_i|/dt (6,) of one pose and its Euler rates, as the replay's kinematics computes them."""
    rot = base_from_platform(attitude[0], attitude[1], attitude[2])[0]
    body = body_rate_from_euler_rate(attitude[:1], attitude[1:2], np.asarray(attitude_rate)[None, :])[0]
    rotated = geometry.platform_joints_m @ rot.T
    legs = rotated + position + [0.0, 0.0, geometry.neutral_height_m] - geometry.base_joints_m
    return np.sum(legs * (velocity + np.cross(rot @ body, rotated)), axis=1) / np.linalg.norm(legs, axis=1)


def budget_share(geometry, position, velocity, euler, euler_rate, tilt, floor_tilt, full_tilt, dt, budget):
    """The share in [0, 1] of the tilt's change beyond the map's rate (floor_tilt, toward full_tilt)
    that keeps every leg's speed within budget: the speeds at the pose with the tilt where it was,
    the tilt's part of them linear in its rate (taken by differences of leg_speeds)."""
    attitude = euler + np.array([tilt[1], tilt[0], 0.0])

    def speeds(tilt_rate):
        return leg_speeds(geometry, position, velocity, attitude, euler_rate + np.array([tilt_rate[1], tilt_rate[0], 0.0]))

    at_floor = speeds((floor_tilt - tilt) / dt)
    rest = speeds((full_tilt - tilt) / dt) - at_floor
    if not np.any(full_tilt != floor_tilt):
        return 0.0
    room = np.where(rest > 0, budget - at_floor, np.where(rest < 0, budget + at_floor, np.inf))
    with np.errstate(divide="ignore"):
        share = np.where(rest != 0, room / np.abs(rest), np.inf)
    return float(np.clip(share.min(), 0.0, 1.0))


_EXIT_FLOWS: dict = {}


def _exit_flows(a: np.ndarray, c: float, w_radps: float) -> np.ndarray:
    """exp(A·t) at the times t = c·EXIT_TIMES/w, (N_EXIT, 3, 3), by scipy; kept per filter (the
    factor stays at one value for long stretches of a drive)."""
    from scipy.linalg import expm

    key = a.tobytes()
    if key not in _EXIT_FLOWS:
        if len(_EXIT_FLOWS) > 4096:
            _EXIT_FLOWS.clear()
        _EXIT_FLOWS[key] = expm(a[None, :, :] * (c * np.asarray(EXIT_TIMES) / w_radps)[:, None, None])
    return _EXIT_FLOWS[key]


def exit_reach(system, x_t, legs, lengths, geometry, w_radps) -> np.ndarray:
    """Each leg's e of the largest |e| now and over the free response of the translation states
    x_t (q, p, v per axis) with the input gone, with its sign: exp(A·t)·x at the times
    EXIT_TIMES/w of the factor-1 filter, at the filter factor c at t = c·EXIT_TIMES/w (w the
    cut-off at c = 1; faster for c < 1), by scipy in the filter's own time (the kernel scales the
    states instead); the legs' lengths with the MRP so moved and the attitude as it is."""
    a = system[0]
    c = w_radps / math.sqrt(-a[2, 1])   # the filter factor: the cut-off in use is w/c
    moved = np.einsum("kij,aj->kai", _exit_flows(a, c, w_radps), x_t)[:, :, 1] - x_t[:, 1]   # (time, axis)
    e = np.concatenate([normalised_excursion(lengths, geometry)[None, :],
                        normalised_excursion(np.linalg.norm(legs[None, :, :] + moved[:, None, :], axis=2), geometry)])
    return e[np.argmax(np.abs(e), axis=0), np.arange(e.shape[1])]   # the first of the largest, now first


def replay(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, accel_mps2, omega_radps, *,
           adaptive: bool, scale: float = 1.0, filter_factor: float = 1.0) -> tuple[Block, tuple[float, float]]:
    """A drive (accel (n, 3) without gravity, omega (n, 3)) through the MCA, sample by sample.
    Returns the engine's Block and the latched (scale, filter factor)."""
    accel_mps2 = np.asarray(accel_mps2, dtype=float)
    omega_radps = np.asarray(omega_radps, dtype=float)
    n = accel_mps2.shape[0]
    own_tilt_rate, own_tilt_angle = washout.tilt.rate_limit_radps, washout.tilt.angle_limit_rad
    if adaptive:  # the map's path limits act with the high-level unit
        washout = limit_paths(smap, washout)
    budget = None   # the tilt's speed budget [m/s], where the map's tilt rate is tighter than the washout's
    if adaptive and smap.tilt_speed_budget is not None and own_tilt_rate > washout.tilt.rate_limit_radps:
        budget = smap.tilt_speed_budget * geometry.max_velocity_mps
    tr, ti, ro, ad = washout.translation, washout.tilt, washout.rotation, washout.adaptive
    dt = 1.0 / washout.rate_hz
    h = 0.5 * dt
    two_pi = 2.0 * math.pi
    latch = ad.mode in ("latch", "release")
    release = adaptive and ad.mode == "release"
    gains = release_gains(washout, smap) if release else None
    top_angle = washout.tilt.angle_limit_rad   # at a factor of 1: the map's, at most the washout's own
    if adaptive and smap.tilt_angle_at_full_scale_rad is not None:
        top_angle = max(top_angle, min(own_tilt_angle, smap.tilt_angle_at_full_scale_rad))
    scale_floor = min(float(np.min(smap.scale)), 1.0 - 1e-6)   # a map that never lowers it: the top angle
    # the release's bounds take the fastest and largest tilt the run may have
    bound_washout = replace(washout, tilt=replace(washout.tilt, angle_limit_rad=top_angle,
                                                  rate_limit_radps=own_tilt_rate if budget else washout.tilt.rate_limit_radps))
    twist = twist_bounds(geometry, top_angle) if release else None
    slack_e, slack_v = release_slacks(smap)
    t_scale, t_limit = np.asarray(tr.scale), np.asarray(tr.limit_mps2)
    k_scale = np.asarray(ti.scale)
    r_scale, r_limit = np.asarray(ro.scale), np.asarray(ro.limit_radps)
    tilt_sign = np.array([-1.0, 1.0])            # pitch = −asin(f_x/g), roll = +asin(f_y/g)
    out = empty_block(n)

    x_t = np.zeros((3, 3))           # translation states (q, p, v) per axis x, y, z
    x_k = np.zeros((2, 2))           # tilt low-pass states per channel (pitch from f_x, roll from f_y)
    x_r = np.zeros((3, 2))           # rotation high-pass states per axis
    u_t, u_k, u_r = np.zeros(3), np.zeros(2), np.zeros(3)   # previous inputs
    tilt = np.zeros(2)               # tilt (pitch, roll) after angle and rate limits [rad]
    euler = np.zeros(3)              # rotation-path Euler angles [rad]
    euler_rate = np.zeros(3)         # their previous rates [rad/s]
    s, c = scale, filter_factor      # applied factors
    s_target, c_target = scale, filter_factor
    # The tilt angle limit grows with the applied factor through a first-order lag of time constant
    # TILT_LIMIT_LAG_S: dx/dt = (s − x)/τ, exact for s held over the sample.
    s_tilt, lag_share = scale, 1.0 - math.exp(-dt / TILT_LIMIT_LAG_S)

    for k in range(n):
        c_t = c if ad.filter_translation else 1.0
        c_k = c if ad.filter_tilt else 1.0
        c_r = c if ad.filter_rotation else 1.0
        s_t = s if ad.scale_translation else 1.0
        s_k = s if ad.scale_tilt and smap.scale_tilt else 1.0
        s_r = s if ad.scale_rotation else 1.0
        acc, om = accel_mps2[k], omega_radps[k]

        # Translational path: scaled, soft-limited acceleration through the high-passes.
        u = s_t * soft_limit(t_scale * acc, t_limit)
        system = translation_filter(two_pi * tr.cutoff_hz / c_t, tr.damping, two_pi * tr.first_order_cutoff_hz / c_t)
        x_t, platform_accel = trapezoidal_step(system, x_t, u_t, u, h)
        u_t = u
        position, velocity = x_t[:, 1], x_t[:, 2]

        # Rotational path: high-passed scaled body rates → Euler rates → angles.
        u = s_r * soft_limit(r_scale * om, r_limit)
        x_r, w_hp = trapezoidal_step(rotation_filter(two_pi * ro.cutoff_hz / c_r, ro.damping), x_r, u_r, u, h)
        u_r = u
        phi, theta = euler[0], euler[1]
        qs = w_hp[1] * math.sin(phi) + w_hp[2] * math.cos(phi)
        rate = np.array([w_hp[0] + qs * math.tan(theta),
                         w_hp[1] * math.cos(phi) - w_hp[2] * math.sin(phi),
                         qs / math.cos(theta)])
        euler = euler + h * (euler_rate + rate)
        euler_rate = rate

        # Tilt coordination: low-passed scaled f_x, f_y → pitch −asin(f_x/g), roll asin(f_y/g).
        u = s_k * k_scale * acc[:2]
        x_k, low = trapezoidal_step(tilt_filter(two_pi * ti.cutoff_hz / c_k, ti.damping), x_k, u_k, u, h)
        u_k = u
        target = np.arcsin(np.clip(low / G, -1.0, 1.0)) * tilt_sign
        angle_limit = ti.angle_limit_rad   # grows with the factor where the map lets it (docs/algorithm.md)
        if top_angle > angle_limit:
            s_tilt = s - (s - s_tilt) * (1.0 - lag_share)
            angle_limit += (top_angle - angle_limit) * min(max((s_tilt - scale_floor) / (1.0 - scale_floor), 0.0), 1.0)
        target = np.clip(target, -angle_limit, angle_limit)
        step = ti.rate_limit_radps * dt
        new_tilt = tilt + np.clip(target - tilt, -step, step)
        if budget is not None:
            full = tilt + np.clip(target - tilt, -own_tilt_rate * dt, own_tilt_rate * dt)
            new_tilt = new_tilt + budget_share(geometry, position, velocity, euler, rate, tilt, new_tilt, full,
                                               dt, budget) * (full - new_tilt)
        tilt_rate = (new_tilt - tilt) / dt
        tilt = new_tilt

        # Pose, the simulator's cues and the kinematics reference model (eq. 1–2).
        attitude = euler + np.array([tilt[1], tilt[0], 0.0])
        attitude_rate = rate + np.array([tilt_rate[1], tilt_rate[0], 0.0])
        rot = base_from_platform(attitude[0], attitude[1], attitude[2])[0]
        body_rate = body_rate_from_euler_rate(attitude[:1], attitude[1:2], attitude_rate[None, :])[0]
        rotated = geometry.platform_joints_m @ rot.T                  # R·s_o,i
        legs = rotated + position + [0.0, 0.0, geometry.neutral_height_m] - geometry.base_joints_m  # eq. 1
        lengths = np.linalg.norm(legs, axis=1)                            # eq. 2
        joint_velocity = velocity + np.cross(rot @ body_rate, rotated)
        ldot = np.sum(legs * joint_velocity, axis=1) / lengths
        e = normalised_excursion(lengths, geometry)

        out.pose[k, :3], out.pose[k, 3:] = position, attitude
        out.lengths_m[k] = lengths
        out.velocities_mps[k] = ldot
        out.sim_f_mps2[k] = rot.T @ (platform_accel + np.array([0.0, 0.0, G]))
        out.sim_w_radps[k] = body_rate
        out.scale[k] = s
        out.filter_factor[k] = c

        # The high-level unit: every actuator looked up in the map; the lowest factor wins.
        if not adaptive:
            out.critical[k] = critical_actuator(None, np.abs(e), False)
        else:
            looked_up = e   # the exit's reach where the map reads it (core/exit_reach.py), the velocity toward its side
            if smap.exit_reach:
                looked_up = exit_reach(system, x_t, legs, lengths, geometry, two_pi * tr.cutoff_hz)
            factor, filt = map_lookup(smap, np.abs(looked_up), toward_limit(looked_up, ldot, geometry.max_velocity_mps))
            out.critical[k] = critical_actuator(factor, np.abs(e), True)
            if release and (s_target < scale or c_target < filter_factor):
                de, dv = stored_motion_reference(geometry, bound_washout, gains, twist, x_t, u_t, x_r, u_r, euler,
                                                 euler_rate, x_k, u_k, tilt, target)
                if de <= slack_e and dv <= slack_v:   # settled: released to the start values
                    s_target, c_target = scale, filter_factor
            if latch:
                s_target, c_target = min(s_target, factor.min()), min(c_target, filt.min())
            else:
                s_target, c_target = min(scale, factor.min()), min(filter_factor, filt.min())
            s = rate_follow(s, s_target, ad.factor_rate_down_per_s * dt, ad.factor_rate_up_per_s * dt)
            c = rate_follow(c, c_target, ad.factor_rate_down_per_s * dt, ad.factor_rate_up_per_s * dt)
    return out, (float(s_target), float(c_target))
