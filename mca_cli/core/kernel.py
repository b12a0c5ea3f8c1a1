"""The per-sample loop of the MCA: washout filters, kinematics and the high-level unit.

One source, two executions: `run` (= `build_kernel(identity)`) is the loop interpreted by
Python, `build_kernel(numba.njit)` the same code compiled; the tests hold the two to each
other (the compilation) and the compiled one to `reference.py`, a second implementation
written the straightforward way (the algorithm), which is also the benchmarks' baseline. The state is carried in an array, read into scalars at the start of a block and
written back at its end, so a drive processed in blocks gives exactly the result of one piece.

Filters are continuous state-space systems in physical coordinates (position, velocity)
integrated with the trapezoidal rule — the bilinear (Tustin) transform of the transfer
function — so cut-offs may change between samples without a jump in the states.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from mca_cli.conventions import G

# --- parameter vector layout -------------------------------------------------------------
P_DT = 0
P_T_SCALE = 1      # 3: translation input scale x, y, z
P_T_LIMIT = 4      # 3: soft limit of the scaled input [m/s²]
P_T_W = 7          # 2nd-order high-pass natural frequency [rad/s]
P_T_ZETA = 8
P_T_WB = 9         # 1st-order high-pass corner [rad/s] (0: off)
P_K_SCALE = 10     # 2: tilt input scale of f_x (pitch) and f_y (roll)
P_K_W = 12
P_K_ZETA = 13
P_K_RATE = 14      # tilt-rate limit [rad/s]
P_K_ANGLE = 15     # tilt-angle limit [rad]
P_R_SCALE = 16     # 3: rotation input scale roll, pitch, yaw rate
P_R_LIMIT = 19     # 3: soft limit of the scaled rate [rad/s]
P_R_W = 22
P_R_ZETA = 23
P_ADAPT = 24       # 1: high-level unit on
P_LATCH = 25       # 1: latch, 0: restore
P_SCALE_ON = 26    # 3: scale factor applies to translation, tilt, rotation
P_FILTER_ON = 29   # 3: filter factor applies to translation, rotation, tilt
P_RATE_DOWN = 32   # [1/s]
P_RATE_UP = 33     # [1/s]
P_H0 = 34          # neutral height [m]
P_LMID = 35        # mid-stroke length [m]
P_HALF = 36        # half stroke [m]
P_VMAX = 37        # [m/s]
P_SAFE_E = 38      # 3: the map's safe box |e| ≤ e_safe, v_lo ≤ v ≤ v_hi (see safe_box)
N_PARAMS = 41

# --- state vector layout -----------------------------------------------------------------
S_T = 0            # 9: translation (p, v, q) per axis
S_T_U = 9          # 3: previous limited input
S_K = 12           # 4: tilt low-pass (y, ẏ) per channel (0: pitch from f_x, 1: roll from f_y)
S_K_U = 16         # 2
S_K_ANGLE = 18     # 2: tilt angles (pitch, roll) after rate limiting [rad]
S_R = 20           # 6: rotation high-pass (z, ż) per axis
S_R_U = 26         # 3
S_R_ANGLE = 29     # 3: rotation-path Euler angles [rad]
S_R_RATE = 32      # 3: their previous rates
S_SCALE = 35       # applied scale factor
S_FILTER = 36      # applied filter factor
S_SCALE_TGT = 37   # latched / target scale factor
S_FILTER_TGT = 38
S_SCALE_BASE = 39  # the factors the run started from (restore returns to these)
S_FILTER_BASE = 40
N_STATE = 41


def identity(fn):
    return fn


class _NoScipy:
    """A meta-path finder that refuses scipy (see `import_numba`)."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ImportError("scipy is not imported with numba here")
        return None


def import_numba():
    """numba, imported without scipy: numba imports scipy.linalg (~0.13 s) only to offer
    np.dot and np.linalg inside compiled code, which none of mca's loops uses. scipy itself
    stays importable afterwards."""
    if "numba" in sys.modules or "scipy" in sys.modules:
        import numba

        return numba
    blocker = _NoScipy()
    sys.meta_path.insert(0, blocker)
    try:
        import numba
        import numba.np.arraymath  # noqa: F401  (where numba looks for scipy, at first compile)
    finally:
        sys.meta_path.remove(blocker)
    return numba


# The helpers are plain Python functions that numba also compiles where the compiled loop
# calls them (build_kernel registers them, so that importing this module needs no numba).
# They live at module level, not in a closure, so that numba's on-disk cache can reuse the
# compiled loop across processes: a closure over dispatchers gets a new cache key in every
# process and was recompiled (~2 s) each run.

def second_order(p0, v0, force_avg, w, zeta, h):
    """One trapezoidal step of p̈ = F − w²p − 2ζw ṗ, F averaged over the step."""
    den = 1.0 + 2.0 * h * zeta * w + h * h * w * w
    v1 = (v0 * (1.0 - 2.0 * h * zeta * w - h * h * w * w) - 2.0 * h * w * w * p0
          + 2.0 * h * force_avg) / den
    p1 = p0 + h * (v0 + v1)
    return p1, v1


def cell(axis, x, inv_step):
    """Index i and weight t of x in a strictly increasing axis, clamped to its ends.

    inv_step = (m − 1)/(axis[m−1] − axis[0]) only places the first guess.
    """
    m = axis.shape[0]
    if x <= axis[0]:
        return 0, 0.0
    if x >= axis[m - 1]:
        return m - 2, 1.0
    # Start from where x would sit on a uniform axis and walk to the cell with
    # axis[i] <= x < axis[i + 1]: the cell a scan from 0 finds, for any increasing axis,
    # in at most a step when the axis is uniform (generated maps are).
    i = int((x - axis[0]) * inv_step)
    if i > m - 2:
        i = m - 2
    while i > 0 and x < axis[i]:
        i -= 1
    while x >= axis[i + 1]:
        i += 1
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


def safe_box(excursion, velocity, scale, filt) -> tuple[float, float, float]:
    """(e_safe, v_lo, v_hi): the largest box [0, e_safe] × [v_lo, v_hi] of whole table cells
    (largest by area, e_safe and v_lo, v_hi axis points) whose every corner is exactly 1.0 in
    both tables, where the look-up returns 1.0 without interpolating. (−1, 1, −1), an empty
    box, when there is none. Computed once per map; most look-ups of ordinary driving fall
    in it."""
    ones = (np.asarray(scale) == 1.0) & (np.asarray(filt) == 1.0)
    best, box = 0.0, (-1.0, 1.0, -1.0)
    for a in range(1, ones.shape[0]):
        cols = ones[:a + 1].all(axis=0)
        b = 0
        while b < cols.size:
            if not cols[b]:
                b += 1
                continue
            c = b
            while c + 1 < cols.size and cols[c + 1]:
                c += 1
            area = excursion[a] * (velocity[c] - velocity[b])
            if c > b and area > best:
                best, box = area, (float(excursion[a]), float(velocity[b]), float(velocity[c]))
            b = c + 1
    return box


def bilinear(table, i, tx, j, ty):
    """Two linear steps, each a + t·(b − a), as ScaleMap.lookup: a plateau of the map (equal
    corners) gives its value exactly, with or without fused multiply-adds, so that equal
    factors tie (see the critical actuator)."""
    lo = table[i, j] + tx * (table[i + 1, j] - table[i, j])
    hi = table[i, j + 1] + tx * (table[i + 1, j + 1] - table[i, j + 1])
    return lo + ty * (hi - lo)


def soft_limit(u, inv_lim):
    """u/√(1+(u/L)²)·…: linear for small u, approaches ±L smoothly (input limiting);
    inv_lim = 1/L."""
    r = u * inv_lim
    return u / math.sqrt(1.0 + r * r)


def second_order_coeffs(w, zeta, h):
    """(A, B, C) of `second_order` written as v1 = A·v0 − B·p0 + C·F: its one division done
    once for as long as w stays (the loop recomputes them only when a factor changes)."""
    inv = 1.0 / (1.0 + 2.0 * h * zeta * w + h * h * w * w)
    return (1.0 - 2.0 * h * zeta * w - h * h * w * w) * inv, 2.0 * h * w * w * inv, 2.0 * h * inv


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


def rate_follow(cur, tgt, down, up):
    """The applied factor one step toward its target at a limited rate."""
    if tgt < cur:
        return max(tgt, cur - down)
    if tgt > cur:
        return min(tgt, cur + up)
    return cur


def run(acc, om, prm, base, plat, map_e, map_v, map_s, map_f, st,
        pose, length, ldot, scale, ffac, crit, simf, simw):
    """Advance the MCA over one block.

    acc (n, 3) [m/s²] vehicle acceleration, gravity excluded; om (n, 3) [rad/s] body rates;
    prm (N_PARAMS,); base, plat (6, 3) [m] joints; map_* the scale map; st (N_STATE,)
    carried state, updated in place. Outputs (n, ...) are written in place.
    """
    n = acc.shape[0]
    # Parameters are constant over a block: read once into scalars (flags as booleans) so
    # that the loop keeps them in registers; the per-axis temporaries are scalars too.
    dt = prm[P_DT]
    h = 0.5 * dt
    scale_t = prm[P_SCALE_ON] > 0.5
    scale_k = prm[P_SCALE_ON + 1] > 0.5
    scale_r = prm[P_SCALE_ON + 2] > 0.5
    filter_t = prm[P_FILTER_ON] > 0.5
    filter_r = prm[P_FILTER_ON + 1] > 0.5
    filter_k = prm[P_FILTER_ON + 2] > 0.5
    adapt = prm[P_ADAPT] > 0.5
    latch = prm[P_LATCH] > 0.5
    t_w0, t_wb0, t_zeta = prm[P_T_W], prm[P_T_WB], prm[P_T_ZETA]
    t_s0, t_s1, t_s2 = prm[P_T_SCALE], prm[P_T_SCALE + 1], prm[P_T_SCALE + 2]
    t_l0, t_l1, t_l2 = 1.0 / prm[P_T_LIMIT], 1.0 / prm[P_T_LIMIT + 1], 1.0 / prm[P_T_LIMIT + 2]
    k_w0, k_zeta = prm[P_K_W], prm[P_K_ZETA]
    k_s0, k_s1 = prm[P_K_SCALE], prm[P_K_SCALE + 1]
    k_amax = prm[P_K_ANGLE]
    k_step = prm[P_K_RATE] * dt
    r_w0, r_zeta = prm[P_R_W], prm[P_R_ZETA]
    r_s0, r_s1, r_s2 = prm[P_R_SCALE], prm[P_R_SCALE + 1], prm[P_R_SCALE + 2]
    r_l0, r_l1, r_l2 = 1.0 / prm[P_R_LIMIT], 1.0 / prm[P_R_LIMIT + 1], 1.0 / prm[P_R_LIMIT + 2]
    h0, lmid, inv_half, inv_vmax = prm[P_H0], prm[P_LMID], 1.0 / prm[P_HALF], 1.0 / prm[P_VMAX]
    inv_dt = 1.0 / dt
    inv_e = (map_e.shape[0] - 1) / (map_e[map_e.shape[0] - 1] - map_e[0])
    inv_v = (map_v.shape[0] - 1) / (map_v[map_v.shape[0] - 1] - map_v[0])
    down = prm[P_RATE_DOWN] * dt
    up = prm[P_RATE_UP] * dt
    safe_e, safe_vlo, safe_vhi = prm[P_SAFE_E], prm[P_SAFE_E + 1], prm[P_SAFE_E + 2]
    # The carried state, read into scalars for the block and written back at its end: the
    # loop keeps it in registers instead of loading and storing the array every sample.
    tp0, tv0, tq0 = st[S_T], st[S_T + 1], st[S_T + 2]
    tp1, tv1, tq1 = st[S_T + 3], st[S_T + 4], st[S_T + 5]
    tp2, tv2, tq2 = st[S_T + 6], st[S_T + 7], st[S_T + 8]
    tu0, tu1, tu2 = st[S_T_U], st[S_T_U + 1], st[S_T_U + 2]
    ky0, kyd0, ky1, kyd1 = st[S_K], st[S_K + 1], st[S_K + 2], st[S_K + 3]
    ku0, ku1 = st[S_K_U], st[S_K_U + 1]
    ka0, ka1 = st[S_K_ANGLE], st[S_K_ANGLE + 1]
    rz0, rzd0, rz1, rzd1, rz2, rzd2 = (st[S_R], st[S_R + 1], st[S_R + 2], st[S_R + 3], st[S_R + 4],
                                       st[S_R + 5])
    ru0, ru1, ru2 = st[S_R_U], st[S_R_U + 1], st[S_R_U + 2]
    phr, thr, psr = st[S_R_ANGLE], st[S_R_ANGLE + 1], st[S_R_ANGLE + 2]
    rr0, rr1, rr2 = st[S_R_RATE], st[S_R_RATE + 1], st[S_R_RATE + 2]
    s, c = st[S_SCALE], st[S_FILTER]
    s_tgt, c_tgt = st[S_SCALE_TGT], st[S_FILTER_TGT]
    s_base, c_base = st[S_SCALE_BASE], st[S_FILTER_BASE]
    # The filters' coefficients, which change only with the filter factor c: computed
    # before the first sample and again only after c has changed.
    c_coef = -1.0
    t_wb, t_qa, t_qb, t_ca, t_cb, t_cc, t_kv, t_kp = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    k_ww, k_ca, k_cb, k_cc = 0.0, 0.0, 0.0, 0.0
    r_ca, r_cb, r_cc, r_kv, r_kp = 0.0, 0.0, 0.0, 0.0, 0.0
    for k in range(n):
        if c != c_coef:
            c_coef = c
            w = t_w0 / (c if filter_t else 1.0)
            t_wb = t_wb0 / (c if filter_t else 1.0)
            t_qa = (1.0 - h * t_wb) / (1.0 + h * t_wb)
            t_qb = 2.0 * h / (1.0 + h * t_wb)
            t_ca, t_cb, t_cc = second_order_coeffs(w, t_zeta, h)
            t_kv, t_kp = 2.0 * t_zeta * w, w * w
            w = k_w0 / (c if filter_k else 1.0)
            k_ww = w * w
            k_ca, k_cb, k_cc = second_order_coeffs(w, k_zeta, h)
            w = r_w0 / (c if filter_r else 1.0)
            r_ca, r_cb, r_cc = second_order_coeffs(w, r_zeta, h)
            r_kv, r_kp = 2.0 * r_zeta * w, w * w
        s_t = s if scale_t else 1.0
        s_k = s if scale_k else 1.0
        s_r = s if scale_r else 1.0

        # Translational path: scaled, soft-limited specific force (gravity removed) through
        # s²/(s²+2ζωs+ω²)·s/(s+ω_b), integrated twice.
        u = s_t * soft_limit(t_s0 * acc[k, 0], t_l0)
        tp0, tv0, tq0, ap0 = translation_step(tp0, tv0, tq0, tu0, u, t_qa, t_qb, t_wb, t_ca, t_cb,
                                                    t_cc, t_kv, t_kp, h)
        tu0 = u
        u = s_t * soft_limit(t_s1 * acc[k, 1], t_l1)
        tp1, tv1, tq1, ap1 = translation_step(tp1, tv1, tq1, tu1, u, t_qa, t_qb, t_wb, t_ca, t_cb,
                                                    t_cc, t_kv, t_kp, h)
        tu1 = u
        u = s_t * soft_limit(t_s2 * acc[k, 2], t_l2)
        tp2, tv2, tq2, ap2 = translation_step(tp2, tv2, tq2, tu2, u, t_qa, t_qb, t_wb, t_ca, t_cb,
                                                    t_cc, t_kv, t_kp, h)
        tu2 = u
        pos0, vel0, pos1, vel1, pos2, vel2 = tp0, tv0, tp1, tv1, tp2, tv2

        # Tilt coordination: low-passed scaled f_x, f_y → pitch = −asin(f_x/g),
        # roll = asin(f_y/g), angle- then rate-limited.
        u = k_s0 * s_k * acc[k, 0]
        prev = ka0
        ky0, kyd0, ka0 = tilt_step(ky0, kyd0, ku0, u, False, k_ww, k_ca, k_cb, k_cc, h, k_amax, k_step, prev)
        ku0 = u
        tilt_rate0 = (ka0 - prev) * inv_dt
        u = k_s1 * s_k * acc[k, 1]
        prev = ka1
        ky1, kyd1, ka1 = tilt_step(ky1, kyd1, ku1, u, True, k_ww, k_ca, k_cb, k_cc, h, k_amax, k_step, prev)
        ku1 = u
        tilt_rate1 = (ka1 - prev) * inv_dt

        # Rotational path: high-passed scaled body rate → Euler rates → angles.
        u = s_r * soft_limit(r_s0 * om[k, 0], r_l0)
        rz0, rzd0, w_hp0 = rotation_step(rz0, rzd0, ru0, u, r_ca, r_cb, r_cc, r_kv, r_kp, h)
        ru0 = u
        u = s_r * soft_limit(r_s1 * om[k, 1], r_l1)
        rz1, rzd1, w_hp1 = rotation_step(rz1, rzd1, ru1, u, r_ca, r_cb, r_cc, r_kv, r_kp, h)
        ru1 = u
        u = s_r * soft_limit(r_s2 * om[k, 2], r_l2)
        rz2, rzd2, w_hp2 = rotation_step(rz2, rzd2, ru2, u, r_ca, r_cb, r_cc, r_kv, r_kp, h)
        ru2 = u
        sp_, cp_ = math.sin(phr), math.cos(phr)
        ict = 1.0 / math.cos(thr)
        qs = w_hp1 * sp_ + w_hp2 * cp_
        er0 = w_hp0 + qs * math.sin(thr) * ict
        er1 = w_hp1 * cp_ - w_hp2 * sp_
        er2 = qs * ict
        phr += h * (rr0 + er0)
        thr += h * (rr1 + er1)
        psr += h * (rr2 + er2)
        rr0, rr1, rr2 = er0, er1, er2

        # Pose = translation + rotation + tilt; simulator cues from it.
        roll = phr + ka1
        pitch = thr + ka0
        yaw = psr
        droll = er0 + tilt_rate1
        dpitch = er1 + tilt_rate0
        dyaw = er2
        pose[k, 0] = pos0
        pose[k, 1] = pos1
        pose[k, 2] = pos2
        pose[k, 3] = roll
        pose[k, 4] = pitch
        pose[k, 5] = yaw
        cf, sf = math.cos(roll), math.sin(roll)
        ct, stt = math.cos(pitch), math.sin(pitch)
        cps, sps = math.cos(yaw), math.sin(yaw)
        r00 = cps * ct
        r01 = cps * stt * sf - sps * cf
        r02 = cps * stt * cf + sps * sf
        r10 = sps * ct
        r11 = sps * stt * sf + cps * cf
        r12 = sps * stt * cf - cps * sf
        r20 = -stt
        r21 = ct * sf
        r22 = ct * cf
        wb0 = droll - stt * dyaw
        wb1 = cf * dpitch + sf * ct * dyaw
        wb2 = -sf * dpitch + cf * ct * dyaw
        simw[k, 0] = wb0
        simw[k, 1] = wb1
        simw[k, 2] = wb2
        fz = ap2 + G
        simf[k, 0] = r00 * ap0 + r10 * ap1 + r20 * fz
        simf[k, 1] = r01 * ap0 + r11 * ap1 + r21 * fz
        simf[k, 2] = r02 * ap0 + r12 * ap1 + r22 * fz
        wx = r00 * wb0 + r01 * wb1 + r02 * wb2
        wy = r10 * wb0 + r11 * wb1 + r12 * wb2
        wz = r20 * wb0 + r21 * wb1 + r22 * wb2

        # Kinematics reference model (eq. 1–2) and the high-level unit.
        fmin = 2.0
        ffmin = 2.0
        fqmin = 2e12
        emax = -1.0
        ic = 0
        for i in range(6):
            px, py, pz = plat[i, 0], plat[i, 1], plat[i, 2]
            rs0 = r00 * px + r01 * py + r02 * pz
            rs1 = r10 * px + r11 * py + r12 * pz
            rs2 = r20 * px + r21 * py + r22 * pz
            leg0 = rs0 + pos0 - base[i, 0]
            leg1 = rs1 + pos1 - base[i, 1]
            leg2 = rs2 + pos2 + h0 - base[i, 2]
            li = math.sqrt(leg0 * leg0 + leg1 * leg1 + leg2 * leg2)
            jv0 = vel0 + wy * rs2 - wz * rs1
            jv1 = vel1 + wz * rs0 - wx * rs2
            jv2 = vel2 + wx * rs1 - wy * rs0
            ld = (leg0 * jv0 + leg1 * jv1 + leg2 * jv2) / li
            length[k, i] = li
            ldot[k, i] = ld
            e = (li - lmid) * inv_half
            ae = abs(e)
            aq = math.floor(ae * 1e12)
            f = 2.0
            ff = 2.0
            if adapt:
                # The critical actuator is the one of the lowest factor, then of the largest
                # excursion, both compared on a 1e-12 grid: legs within that of each other
                # (symmetric poses, a plateau of the map) tie, and a tie goes to the first
                # leg, whatever the rounding of the last bits (fused multiply-adds or not).
                # Classical: the largest excursion, on the same grid.
                toward = ld * inv_vmax if e >= 0.0 else -ld * inv_vmax
                if ae <= safe_e and toward >= safe_vlo and toward <= safe_vhi:
                    f = 1.0   # inside the map's safe box: every corner is 1.0
                    ff = 1.0
                    fq = 1e12
                else:
                    ie, te = cell(map_e, ae, inv_e)
                    iv, tv = cell(map_v, toward, inv_v)
                    f = bilinear(map_s, ie, te, iv, tv)
                    ff = bilinear(map_f, ie, te, iv, tv)
                    fq = math.floor(f * 1e12)
                better = (fq < fqmin) | ((fq == fqmin) & (aq > emax))
            else:
                fq = f
                better = aq > emax
            # The critical actuator flips often between near-equal ones: selects, not
            # branches, keep mispredicted jumps out of the loop.
            fmin = min(fmin, f)
            ffmin = min(ffmin, ff)
            fqmin = fq if better else fqmin
            emax = aq if better else emax
            ic = i if better else ic
        scale[k] = s
        ffac[k] = c
        crit[k] = ic

        if adapt:
            # Latch keeps the lowest factor reached (min, not product); restore follows
            # the map back up to the factors the run started from.
            # Branches, not min(): the factors seldom change, so the processor runs on into
            # the next sample while this one's look-ups finish, instead of waiting for them.
            if latch:
                if fmin < s_tgt:
                    s_tgt = fmin
                if ffmin < c_tgt:
                    c_tgt = ffmin
            else:
                s_tgt = min(s_base, fmin)
                c_tgt = min(c_base, ffmin)
            # The applied factors follow their targets at a limited rate, so that a drop
            # does not itself put a step into the simulator's specific force.
            s = rate_follow(s, s_tgt, down, up)
            c = rate_follow(c, c_tgt, down, up)

    st[S_T], st[S_T + 1], st[S_T + 2] = tp0, tv0, tq0
    st[S_T + 3], st[S_T + 4], st[S_T + 5] = tp1, tv1, tq1
    st[S_T + 6], st[S_T + 7], st[S_T + 8] = tp2, tv2, tq2
    st[S_T_U], st[S_T_U + 1], st[S_T_U + 2] = tu0, tu1, tu2
    st[S_K], st[S_K + 1], st[S_K + 2], st[S_K + 3] = ky0, kyd0, ky1, kyd1
    st[S_K_U], st[S_K_U + 1] = ku0, ku1
    st[S_K_ANGLE], st[S_K_ANGLE + 1] = ka0, ka1
    st[S_R], st[S_R + 1], st[S_R + 2], st[S_R + 3], st[S_R + 4], st[S_R + 5] = rz0, rzd0, rz1, rzd1, rz2, rzd2
    st[S_R_U], st[S_R_U + 1], st[S_R_U + 2] = ru0, ru1, ru2
    st[S_R_ANGLE], st[S_R_ANGLE + 1], st[S_R_ANGLE + 2] = phr, thr, psr
    st[S_R_RATE], st[S_R_RATE + 1], st[S_R_RATE + 2] = rr0, rr1, rr2
    st[S_SCALE], st[S_FILTER] = s, c
    st[S_SCALE_TGT], st[S_FILTER_TGT] = s_tgt, c_tgt


HELPERS = (second_order, second_order_coeffs, cell, bilinear, soft_limit, translation_step, tilt_step, rotation_step, rate_follow)


def build_kernel(jit):
    """The MCA loop compiled with `jit` (identity for plain Python)."""
    if jit is not identity:
        from numba.extending import register_jitable

        for fn in HELPERS:
            register_jitable(fn)
    return jit(run)


run_plain = run
