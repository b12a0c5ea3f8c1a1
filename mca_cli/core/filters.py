"""The washout filters' per-sample steps (docs/algorithm.md), for the kernel's loop.

Filters are continuous state-space systems in physical coordinates (position, velocity)
integrated with the trapezoidal rule — the bilinear (Tustin) transform of the transfer
function — so cut-offs may change between samples without a jump in the states.

Plain Python functions of scalars and tuples: the interpreted loop runs them as they are,
the compiled one has numba compile them where it calls them (kernel.build_kernel). A path's
states travel as one tuple, in the order of the kernel's state vector (kernel.S_*).
"""

from __future__ import annotations

import math

from mca_cli.conventions import G


def second_order(p0, v0, force_avg, w, zeta, h):
    """One trapezoidal step of p̈ = F − w²p − 2ζw ṗ, F averaged over the step."""
    den = 1.0 + 2.0 * h * zeta * w + h * h * w * w
    v1 = (v0 * (1.0 - 2.0 * h * zeta * w - h * h * w * w) - 2.0 * h * w * w * p0
          + 2.0 * h * force_avg) / den
    p1 = p0 + h * (v0 + v1)
    return p1, v1


def second_order_coeffs(w, zeta, h):
    """(A, B, C) of `second_order` written as v1 = A·v0 − B·p0 + C·F: its one division done
    once for as long as w stays (the loop recomputes them only when a factor changes)."""
    inv = 1.0 / (1.0 + 2.0 * h * zeta * w + h * h * w * w)
    return (1.0 - 2.0 * h * zeta * w - h * h * w * w) * inv, 2.0 * h * w * w * inv, 2.0 * h * inv


def soft_limit(u, inv_lim):
    """u/√(1+(u/L)²)·…: linear for small u, approaches ±L smoothly (input limiting);
    inv_lim = 1/L."""
    r = u * inv_lim
    return u / math.sqrt(1.0 + r * r)


def translation_step(p0, v0, q0, u_prev, u, qa, qb, wb, ca, cb, cc, kv, kp, h):
    """One step of an axis of the translational path for the limited input u (previous
    input u_prev); returns the new states (p, v, q) and the platform acceleration [m/s²].
    qa, qb: the first-order high-pass (1 − h·wb)/(1 + h·wb), 2h/(1 + h·wb); ca, cb, cc:
    `second_order_coeffs`; kv, kp: 2ζw, w²."""
    uavg = 0.5 * (u_prev + u)
    q1 = qa * q0 + qb * uavg
    v1 = ca * v0 - cb * p0 + cc * (uavg - 0.5 * wb * (q0 + q1))
    p1 = p0 + h * (v0 + v1)
    return p1, v1, q1, u - wb * q1 - kv * v1 - kp * p1


def tilt_step(y0, yd0, u_prev, u, roll, ww, ca, cb, cc, h, amax, step, prev):
    """One step of a tilt channel (pitch from f_x: roll False; roll from f_y: roll True);
    returns its low-pass states (y, ẏ) and the new, rate-limited tilt angle. ww: w²."""
    uavg = 0.5 * (u_prev + u)
    yd1 = ca * yd0 - cb * y0 + cc * (ww * uavg)
    y1 = y0 + h * (yd0 + yd1)
    ratio = min(max(y1 * (1.0 / G), -1.0), 1.0)
    target = math.asin(ratio) if roll else -math.asin(ratio)
    target = min(max(target, -amax), amax)
    return y1, yd1, prev + min(max(target - prev, -step), step)


def rotation_step(z0, zd0, u_prev, u, ca, cb, cc, kv, kp, h):
    """One step of an axis of the rotational high-pass; returns (z, ż) and the high-passed
    rate. kv, kp: 2ζw, w²."""
    uavg = 0.5 * (u_prev + u)
    zd1 = ca * zd0 - cb * z0 + cc * uavg
    z1 = z0 + h * (zd0 + zd1)
    return z1, zd1, u - kp * z1 - kv * zd1


# --- the coefficients of a path at given cut-offs (they change only with the filter factor)

def translation_coeffs(w, wb, zeta, h):
    """(wb, qa, qb, ca, cb, cc, kv, kp) of `translation_step` for the 2nd-order high-pass
    at w and the 1st-order one at wb [rad/s]."""
    ca, cb, cc = second_order_coeffs(w, zeta, h)
    return (wb, (1.0 - h * wb) / (1.0 + h * wb), 2.0 * h / (1.0 + h * wb), ca, cb, cc,
            2.0 * zeta * w, w * w)


def tilt_coeffs(w, zeta, h):
    """(ww, ca, cb, cc) of `tilt_step` for the low-pass at w [rad/s]."""
    ca, cb, cc = second_order_coeffs(w, zeta, h)
    return (w * w, ca, cb, cc)


def rotation_coeffs(w, zeta, h):
    """(ca, cb, cc, kv, kp) of `rotation_step` for the high-pass at w [rad/s]."""
    ca, cb, cc = second_order_coeffs(w, zeta, h)
    return (ca, cb, cc, 2.0 * zeta * w, w * w)


# --- one sample of each path ---------------------------------------------------------------

def translation_path(ts, a0, a1, a2, s_t, tin, tco, h):
    """Scaled, soft-limited specific force (gravity removed) through
    s²/(s²+2ζωs+ω²)·s/(s+ω_b), integrated twice, for the acceleration (a0, a1, a2).

    ts: (p, v, q) of x, y, z, then the three previous inputs; s_t: the scale factor;
    tin: input scales and 1/limits (x, y, z); tco: `translation_coeffs`. Returns the new
    ts and the platform acceleration (3) [m/s²]."""
    wb, qa, qb, ca, cb, cc, kv, kp = tco
    u0 = s_t * soft_limit(tin[0] * a0, tin[3])
    p0, v0, q0, ap0 = translation_step(ts[0], ts[1], ts[2], ts[9], u0, qa, qb, wb, ca, cb, cc, kv, kp, h)
    u1 = s_t * soft_limit(tin[1] * a1, tin[4])
    p1, v1, q1, ap1 = translation_step(ts[3], ts[4], ts[5], ts[10], u1, qa, qb, wb, ca, cb, cc, kv, kp, h)
    u2 = s_t * soft_limit(tin[2] * a2, tin[5])
    p2, v2, q2, ap2 = translation_step(ts[6], ts[7], ts[8], ts[11], u2, qa, qb, wb, ca, cb, cc, kv, kp, h)
    return (p0, v0, q0, p1, v1, q1, p2, v2, q2, u0, u1, u2), ap0, ap1, ap2


def tilt_path(ks, f0, f1, s_k, kin, kco, h, inv_dt):
    """Tilt coordination: low-passed scaled f_x, f_y → pitch = −asin(f_x/g),
    roll = asin(f_y/g), angle- then rate-limited.

    ks: (y, ẏ) of pitch then roll, their previous inputs, their angles (pitch, roll) [rad];
    kin: (scale of f_x, scale of f_y, angle limit, rate limit × dt); kco: `tilt_coeffs`.
    Returns the new ks and the two angles' rates (pitch, roll) [rad/s]."""
    ww, ca, cb, cc = kco
    u0 = kin[0] * s_k * f0
    y0, yd0, a0 = tilt_step(ks[0], ks[1], ks[4], u0, False, ww, ca, cb, cc, h, kin[2], kin[3], ks[6])
    u1 = kin[1] * s_k * f1
    y1, yd1, a1 = tilt_step(ks[2], ks[3], ks[5], u1, True, ww, ca, cb, cc, h, kin[2], kin[3], ks[7])
    return (y0, yd0, y1, yd1, u0, u1, a0, a1), (a0 - ks[6]) * inv_dt, (a1 - ks[7]) * inv_dt


def rotation_path(rs, w0, w1, w2, s_r, rin, rco, h):
    """High-passed scaled body rate (w0, w1, w2) → Euler rates → angles.

    rs: (z, ż) of the three axes, their previous inputs, the Euler angles (roll, pitch,
    yaw) [rad] and their previous rates; rin: input scales and 1/limits; rco:
    `rotation_coeffs`. Returns the new rs (its last three: this step's Euler rates)."""
    ca, cb, cc, kv, kp = rco
    u0 = s_r * soft_limit(rin[0] * w0, rin[3])
    z0, zd0, hp0 = rotation_step(rs[0], rs[1], rs[6], u0, ca, cb, cc, kv, kp, h)
    u1 = s_r * soft_limit(rin[1] * w1, rin[4])
    z1, zd1, hp1 = rotation_step(rs[2], rs[3], rs[7], u1, ca, cb, cc, kv, kp, h)
    u2 = s_r * soft_limit(rin[2] * w2, rin[5])
    z2, zd2, hp2 = rotation_step(rs[4], rs[5], rs[8], u2, ca, cb, cc, kv, kp, h)
    phr, thr = rs[9], rs[10]
    sp_, cp_ = math.sin(phr), math.cos(phr)
    ict = 1.0 / math.cos(thr)
    qs = hp1 * sp_ + hp2 * cp_
    er0 = hp0 + qs * math.sin(thr) * ict
    er1 = hp1 * cp_ - hp2 * sp_
    er2 = qs * ict
    return (z0, zd0, z1, zd1, z2, zd2, u0, u1, u2,
            phr + h * (rs[12] + er0), thr + h * (rs[13] + er1), rs[11] + h * (rs[14] + er2),
            er0, er1, er2)


STEPS = (second_order, second_order_coeffs, soft_limit, translation_step, tilt_step, rotation_step,
         translation_coeffs, tilt_coeffs, rotation_coeffs, translation_path, tilt_path, rotation_path)
