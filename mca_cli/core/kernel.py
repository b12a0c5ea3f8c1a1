"""The per-sample loop of the MCA: washout filters, kinematics and the high-level unit.

The loop composes one step function per stage, each in the module of its stage:
`filters.py` (the washout's three paths), `kinematics.py` (leg lengths and velocities of
the pose) and `high_level.py` (the map look-up, the critical actuator, the factors).

One source, two executions: `run` (= `build_kernel(identity)`) is the loop interpreted by
Python, `build_kernel` with numba's compile (core/engine.py) the same code compiled; the tests hold the two to each
other (the compilation) and the compiled one to `reference.py`, a second implementation
written the straightforward way (the algorithm), which is also the benchmarks' baseline.
The state is carried in an array, read into tuples of scalars at the start of a block and
written back at its end, so a drive processed in blocks gives exactly the result of one piece.
"""

from __future__ import annotations

import math

from mca_cli import conventions
from mca_cli.conventions import G, body_rate
from mca_cli.core import exit_reach, filters, high_level, kinematics, release
from mca_cli.core.exit_reach import N_EXIT, exit_look_up, exit_offsets
from mca_cli.core.filters import (rotation_coeffs, rotation_path, tilt_coeffs, tilt_path,
                                  translation_coeffs, translation_path)
from mca_cli.core.high_level import (NO_FACTORS, NO_LEG, SAFE_FACTORS, factor_update, in_safe_box,
                                     interpolate, leg_excursion, select_leg)
from mca_cli.core.kinematics import leg_speed_tilt_gains, leg_step, rotation_of
from mca_cli.core.release import near_rest, settled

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
P_RELEASE = 41     # 1: release the latched factors once the stored motion has settled
P_REL = 42         # release.N_CONST: release.release_constants
P_K_RATE_MAX = P_REL + release.N_CONST  # the washout's own tilt-rate limit [rad/s] (≥ P_K_RATE)
P_K_BUDGET = P_K_RATE_MAX + 1  # leg speed the tilt may fill beyond P_K_RATE [m/s] (0: off)
P_K_ANGLE_MAX = P_K_BUDGET + 1  # the tilt angle limit at a factor of 1 [rad] (0: P_K_ANGLE throughout)
P_K_FLOOR = P_K_ANGLE_MAX + 1  # the factor at and below which the tilt angle limit is P_K_ANGLE
P_EXIT = P_K_FLOOR + 1   # 1: the map's trigger reads the exit's reach (core/exit_reach.py)
P_EXIT_C = P_EXIT + 1    # 3·N_EXIT: exit_reach.exit_coefficients
P_K_LAG = P_EXIT_C + 3 * N_EXIT  # the share of the way to the applied factor that the factor the tilt
#                                angle limit grows with moves per sample (map_lookup.tilt_limit_lag_share)
N_PARAMS = P_K_LAG + 1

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
S_K_FACTOR = 41    # the factor the tilt angle limit grows with: the applied one, lagged (P_K_LAG)
# The lag: a tilt held at the grown limit moves as the factor does, the legs' speed with it, and
# the map's target with that at the next sample; without it the factor and the tilt alternate
# from sample to sample (docs/algorithm.md, "The tilt's angle above the held tilt").
N_STATE = 42


def identity(fn):
    """The loop not compiled: the plain Python kernel."""
    return fn


# The step functions are plain Python functions that numba also compiles where the compiled
# loop calls them (build_kernel registers them, so that importing this module needs no numba).
# They live at module level, not in a closure, so that numba's on-disk cache can reuse the
# compiled loop across processes: a closure over dispatchers gets a new cache key in every
# process and was recompiled (~2 s) each run.

def path_inputs(prm):
    """The three paths' input scales and 1/limits: translation (x, y, z scales, 1/limits),
    tilt (f_x, f_y scales, angle limit, rate limit × dt), rotation (as translation)."""
    tin = (prm[P_T_SCALE], prm[P_T_SCALE + 1], prm[P_T_SCALE + 2],
           1.0 / prm[P_T_LIMIT], 1.0 / prm[P_T_LIMIT + 1], 1.0 / prm[P_T_LIMIT + 2])
    kin = (prm[P_K_SCALE], prm[P_K_SCALE + 1], prm[P_K_ANGLE], prm[P_K_RATE] * prm[P_DT])
    rin = (prm[P_R_SCALE], prm[P_R_SCALE + 1], prm[P_R_SCALE + 2],
           1.0 / prm[P_R_LIMIT], 1.0 / prm[P_R_LIMIT + 1], 1.0 / prm[P_R_LIMIT + 2])
    return tin, kin, rin


def release_inputs(prm):
    """release.release_constants, read from the parameters into a tuple."""
    return (prm[P_REL], prm[P_REL + 1], prm[P_REL + 2], prm[P_REL + 3], prm[P_REL + 4], prm[P_REL + 5],
            prm[P_REL + 6], prm[P_REL + 7], prm[P_REL + 8], prm[P_REL + 9], prm[P_REL + 10], prm[P_REL + 11],
            prm[P_REL + 12], prm[P_REL + 13], prm[P_REL + 14], prm[P_REL + 15], prm[P_REL + 16],
            prm[P_REL + 17], prm[P_REL + 18], prm[P_REL + 19], prm[P_REL + 20], prm[P_REL + 21],
            prm[P_REL + 22], prm[P_REL + 23], prm[P_REL + 24], prm[P_REL + 25], prm[P_REL + 26],
            prm[P_REL + 27], prm[P_REL + 28], prm[P_REL + 29])


def path_coeffs(prm, c, h):
    """The three paths' filter coefficients at filter factor c, which divides the cut-offs
    of the paths it applies to."""
    ct = c if prm[P_FILTER_ON] > 0.5 else 1.0
    cr = c if prm[P_FILTER_ON + 1] > 0.5 else 1.0
    ck = c if prm[P_FILTER_ON + 2] > 0.5 else 1.0
    return (translation_coeffs(prm[P_T_W] / ct, prm[P_T_WB] / ct, prm[P_T_ZETA], h),
            tilt_coeffs(prm[P_K_W] / ck, prm[P_K_ZETA], h),
            rotation_coeffs(prm[P_R_W] / cr, prm[P_R_ZETA], h))


def load_state(st):
    """The carried state as the loop's tuples: translation (S_T…, 12), tilt (S_K…, 8),
    rotation (S_R…, 15), factors (S_SCALE…, 6). Read into tuples for the block and written back
    at its end (`store_state`): the loop keeps them in registers instead of loading and storing
    the array every sample."""
    ts = (st[S_T], st[S_T + 1], st[S_T + 2], st[S_T + 3], st[S_T + 4], st[S_T + 5], st[S_T + 6],
          st[S_T + 7], st[S_T + 8], st[S_T_U], st[S_T_U + 1], st[S_T_U + 2])
    ks = (st[S_K], st[S_K + 1], st[S_K + 2], st[S_K + 3], st[S_K_U], st[S_K_U + 1],
          st[S_K_ANGLE], st[S_K_ANGLE + 1])
    rs = (st[S_R], st[S_R + 1], st[S_R + 2], st[S_R + 3], st[S_R + 4], st[S_R + 5],
          st[S_R_U], st[S_R_U + 1], st[S_R_U + 2], st[S_R_ANGLE], st[S_R_ANGLE + 1],
          st[S_R_ANGLE + 2], st[S_R_RATE], st[S_R_RATE + 1], st[S_R_RATE + 2])
    fac = (st[S_SCALE], st[S_FILTER], st[S_SCALE_TGT], st[S_FILTER_TGT], st[S_SCALE_BASE],
           st[S_FILTER_BASE])
    return ts, ks, rs, fac


def store_state(st, ts, ks, rs, fac):
    """`load_state` backwards (the layout is contiguous per path)."""
    for i in range(12):
        st[S_T + i] = ts[i]
    for i in range(8):
        st[S_K + i] = ks[i]
    for i in range(15):
        st[S_R + i] = rs[i]
    for i in range(4):
        st[S_SCALE + i] = fac[i]


def tilt_within_budget(ts, rs, prev0, prev1, full0, full1, step, budget, inv_dt, plat, base, h0):
    """This sample's tilt angles (pitch, roll): the change toward full0, full1 (the washout's own
    rate limit) clipped to the map's rate limit (step [rad]), plus the largest share alpha in
    [0, 1] of the rest that keeps every leg's speed within budget [m/s], the speed of the other
    paths taken at this sample's pose with the tilt where it was (docs/algorithm.md, "The tilt's
    speed budget")."""
    d0 = min(max(full0 - prev0, -step), step)
    d1 = min(max(full1 - prev1, -step), step)
    x0, x1 = full0 - prev0 - d0, full1 - prev1 - d1
    if x0 == 0.0 and x1 == 0.0:
        return prev0 + d0, prev1 + d1
    roll, pitch = rs[9] + prev1, rs[10] + prev0
    cr, sr = math.cos(roll), math.sin(roll)
    rot = rotation_of(roll, pitch, rs[11])
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    wb0, wb1, wb2 = body_rate(cr, sr, math.cos(pitch), math.sin(pitch), rs[12], rs[13], rs[14])
    omega = (r00 * wb0 + r01 * wb1 + r02 * wb2, r10 * wb0 + r11 * wb1 + r12 * wb2,
             r20 * wb0 + r21 * wb1 + r22 * wb2)
    pos, vel = (ts[0], ts[3], ts[6]), (ts[1], ts[4], ts[7])
    alpha = 1.0
    for i in range(6):
        speed, gp, gr = leg_speed_tilt_gains(rot, pos, vel, omega, cr, sr, plat, base, h0, i)
        v = speed + (gp * d0 + gr * d1) * inv_dt      # with the tilt at the map's rate
        slope = (gp * x0 + gr * x1) * inv_dt          # what the rest of the change adds
        if slope > 0.0:
            alpha = min(alpha, (budget - v) / slope)
        elif slope < 0.0:
            alpha = min(alpha, (budget + v) / -slope)
    alpha = max(alpha, 0.0)
    return prev0 + d0 + alpha * x0, prev1 + d1 + alpha * x1


def tilt_room(prm, kin, dt):
    """The room the map gives the tilt above its path limits (docs/algorithm.md): the speed budget
    [m/s] beyond the map's rate limit (kin), up to the washout's own (kin_max), as far as the legs'
    speed allows (`tilt_within_budget`; 0: off); the angle limit growing with the factor, growth =
    (growth [rad], the held angle, the factor where it is held, 1/(1 − that)) (`grown_tilt_limits`;
    0 growth: off); and the tilt's (angle, rate) limits the release bounds its free motion with,
    the largest the run may have."""
    budget = prm[P_K_BUDGET]
    kin_max = (kin[0], kin[1], kin[2], prm[P_K_RATE_MAX] * dt)
    growth = (prm[P_K_ANGLE_MAX] - prm[P_K_ANGLE] if prm[P_K_ANGLE_MAX] > 0.0 else 0.0, prm[P_K_ANGLE],
              prm[P_K_FLOOR], 1.0 / (1.0 - prm[P_K_FLOOR]))   # P_K_FLOOR < 1: map_lookup.tilt_growth_floor
    tilt_limits = (prm[P_K_ANGLE_MAX] if growth[0] > 0.0 else prm[P_K_ANGLE],
                   prm[P_K_RATE_MAX] if budget > 0.0 else prm[P_K_RATE])
    return budget, kin_max, growth, tilt_limits


def grown_tilt_limits(kin, kin_max, s, growth):
    """The tilt path's inputs (`path_inputs`) with the angle limit grown with the factor s (the
    applied one, lagged: `run`): growth = (growth [rad], the held angle, the factor where it is
    held, 1/(1 − that))."""
    amax = growth[1] + growth[0] * min(max((s - growth[2]) * growth[3], 0.0), 1.0)
    return (kin[0], kin[1], amax, kin[3]), (kin_max[0], kin_max[1], amax, kin_max[3])


def tilt_with_budget(ks, ts, rs, f0, f1, s_k, kin, kin_max, kco, h, inv_dt, budget, plat, base, h0):
    """The tilt path's step of one sample (`filters.tilt_path`) with the rate beyond the map's
    (kin), up to kin_max's, within the legs' speed budget [m/s] (`tilt_within_budget`). Returns
    the new ks and the two angles' rates (pitch, roll) [rad/s]."""
    prev0, prev1 = ks[6], ks[7]
    ks = tilt_path(ks, f0, f1, s_k, kin_max, kco, h, inv_dt)[0]
    a0, a1 = tilt_within_budget(ts, rs, prev0, prev1, ks[6], ks[7], kin[3], budget, inv_dt, plat, base, h0)
    return (ks[0], ks[1], ks[2], ks[3], ks[4], ks[5], a0, a1), (a0 - prev0) * inv_dt, (a1 - prev1) * inv_dt


def cues(rot, roll, pitch, droll, dpitch, dyaw, ap0, ap1, ap2, simf, simw, k):
    """The simulator's cues of the pose into row k of simf, simw (platform frame): specific
    force from the platform acceleration ap [m/s²], angular rate from the Euler rates;
    returns the angular rate in the base frame. rot: `kinematics.rotation_of`."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    wb0, wb1, wb2 = body_rate(math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              droll, dpitch, dyaw)
    simw[k, 0] = wb0
    simw[k, 1] = wb1
    simw[k, 2] = wb2
    fz = ap2 + G
    simf[k, 0] = r00 * ap0 + r10 * ap1 + r20 * fz
    simf[k, 1] = r01 * ap0 + r11 * ap1 + r21 * fz
    simf[k, 2] = r02 * ap0 + r12 * ap1 + r22 * fz
    return (r00 * wb0 + r01 * wb1 + r02 * wb2, r10 * wb0 + r11 * wb1 + r12 * wb2,
            r20 * wb0 + r21 * wb1 + r22 * wb2)


def block_constants(prm, map_e, map_v):
    """The block's constants: parameters read once into scalars and tuples (flags as
    booleans), so that the loop keeps them in registers. Returns dt [s]; the flags (scale the
    translation, tilt, rotation input; adapt; latch; release; the exit's reach); the legs' (h0, l_mid, 1/half stroke,
    1/v_max); the map's look-up constants; the factor's fall and rise per sample."""
    dt = prm[P_DT]
    flags = (prm[P_SCALE_ON] > 0.5, prm[P_SCALE_ON + 1] > 0.5, prm[P_SCALE_ON + 2] > 0.5,
             prm[P_ADAPT] > 0.5, prm[P_LATCH] > 0.5, prm[P_RELEASE] > 0.5, prm[P_ADAPT] > 0.5 and prm[P_EXIT] > 0.5)
    legs = (prm[P_H0], prm[P_LMID], 1.0 / prm[P_HALF], 1.0 / prm[P_VMAX])
    lut = ((map_e.shape[0] - 1) / (map_e[map_e.shape[0] - 1] - map_e[0]),
           (map_v.shape[0] - 1) / (map_v[map_v.shape[0] - 1] - map_v[0]),
           prm[P_SAFE_E], prm[P_SAFE_E + 1], prm[P_SAFE_E + 2])
    return dt, flags, legs, lut, (prm[P_RATE_DOWN] * dt, prm[P_RATE_UP] * dt)


def run(acc, om, prm, base, plat, map_e, map_v, map_s, map_f, st,
        pose, length, ldot, scale, ffac, crit, simf, simw, offsets):
    """Advance the MCA over one block. acc (n, 3) [m/s²] vehicle acceleration, gravity
    excluded; om (n, 3) [rad/s] body rates; prm (N_PARAMS,); base, plat (6, 3) [m] joints;
    map_* the scale map; st (N_STATE,) carried state and the outputs (n, ...) written in place;
    offsets (N_EXIT, 3) room for the exit's free response (`exit_reach.exit_offsets`)."""
    n = acc.shape[0]
    dt, (scale_t, scale_k, scale_r, adapt, latch, free, exits), legs, lut, (down, up) = block_constants(prm, map_e, map_v)
    h0, lmid, inv_half, inv_vmax = legs
    h, inv_dt = 0.5 * dt, 1.0 / dt
    tin, kin, rin = path_inputs(prm)
    rel = release_inputs(prm)
    budget, kin_max, growth, tilt_limits = tilt_room(prm, kin, dt)
    reach = 0.0   # a bound of what the exit adds to any leg's |e| (exit_reach.exit_offsets)
    ts, ks, rs, fac = load_state(st)
    # The filters' coefficients change only with the filter factor c: recomputed when it has.
    c_coef = fac[1]
    tco, kco, rco = path_coeffs(prm, c_coef, h)
    grows, lag, s_tilt = growth[0] > 0.0, prm[P_K_LAG], st[S_K_FACTOR]
    for k in range(n):
        s, c = fac[0], fac[1]
        if c != c_coef:
            c_coef = c
            tco, kco, rco = path_coeffs(prm, c, h)
        ts, ap0, ap1, ap2 = translation_path(ts, acc[k, 0], acc[k, 1], acc[k, 2],
                                             s if scale_t else 1.0, tin, tco, h)
        rs = rotation_path(rs, om[k, 0], om[k, 1], om[k, 2], s if scale_r else 1.0, rin, rco, h)
        kin_s, kin_max_s = kin, kin_max
        if grows:
            s_tilt += lag * (s - s_tilt)
            kin_s, kin_max_s = grown_tilt_limits(kin, kin_max, s_tilt, growth)
        if budget > 0.0:
            ks, tilt_rate0, tilt_rate1 = tilt_with_budget(ks, ts, rs, acc[k, 0], acc[k, 1], s if scale_k else 1.0,
                                                          kin_s, kin_max_s, kco, h, inv_dt, budget, plat, base, h0)
        else:
            ks, tilt_rate0, tilt_rate1 = tilt_path(ks, acc[k, 0], acc[k, 1], s if scale_k else 1.0,
                                                   kin_s, kco, h, inv_dt)

        # Pose = translation + rotation + tilt; simulator cues from it.
        roll, pitch, yaw = rs[9] + ks[7], rs[10] + ks[6], rs[11]
        pose[k, 0], pose[k, 1], pose[k, 2] = ts[0], ts[3], ts[6]
        pose[k, 3], pose[k, 4], pose[k, 5] = roll, pitch, yaw
        rot = rotation_of(roll, pitch, yaw)
        omega = cues(rot, roll, pitch, rs[12] + tilt_rate1, rs[13] + tilt_rate0, rs[14],
                     ap0, ap1, ap2, simf, simw, k)

        # Kinematics reference model (eq. 1–2) and the high-level unit.
        pos, vel = (ts[0], ts[3], ts[6]), (ts[1], ts[4], ts[7])
        if exits:
            reach = exit_offsets(prm, P_EXIT_C, ts, c if prm[P_FILTER_ON] > 0.5 else 1.0, offsets) * inv_half
        sel = NO_LEG
        for i in range(6):
            li, ld = leg_step(rot, pos, vel, omega, plat, base, h0, i)
            length[k, i] = li
            ldot[k, i] = ld
            ae, toward = leg_excursion(li, ld, lmid, inv_half, inv_vmax)
            ae_map, toward_map = ae, toward   # the map reads the exit's reach where it could matter
            if exits:
                ae_map, toward_map = exit_look_up(rot, pos, plat, base, h0, i, offsets, reach, ae, toward, ld,
                                                  lmid, inv_half, inv_vmax, lut)
            # The look-up called here, not from a step function: numba passes the map's
            # arrays on to a call in a branch only with reference counting (2× the time).
            if not adapt:
                fac_i = NO_FACTORS
            elif in_safe_box(ae_map, toward_map, lut):
                fac_i = SAFE_FACTORS
            else:
                fac_i = interpolate(ae_map, toward_map, map_e, map_v, map_s, map_f, lut[0], lut[1])
            sel = select_leg(sel, i, ae, fac_i, adapt)
        scale[k], ffac[k], crit[k] = s, c, sel[4]
        if adapt:
            # Release: the latched factors go back to where the run started once the stored motion
            # can add only the slack to any leg (docs/algorithm.md); checked while one is held below.
            if (free and (fac[2] < fac[4] or fac[3] < fac[5]) and near_rest(ts, ks, rs, rel)
                    and settled(ts, ks, rs, rel, tilt_limits)):
                fac = (fac[0], fac[1], fac[4], fac[5], fac[4], fac[5])
            fac = factor_update(fac, sel[0], sel[1], latch, down, up)
    store_state(st, ts, ks, rs, fac)
    st[S_K_FACTOR] = s_tilt


HELPERS = (conventions.STEPS + filters.STEPS + kinematics.STEPS + high_level.STEPS + release.STEPS + exit_reach.STEPS
           + (block_constants, path_inputs, release_inputs, path_coeffs, load_state, store_state, cues,
              tilt_within_budget, tilt_room, grown_tilt_limits, tilt_with_budget))
# Every step is compiled by numba as a function of its own, and LLVM inlines them into the
# loop when it optimises it. numba's own inlining (`inline="always"`, as the leaf steps had)
# types and lowers a step twice, once on its own and again inside its caller: the kernel took
# about twice the compile time for no speed (docs/performance.md, "Compiling").

# numba's options of the compiled loop. nogil: the report's sums and the trace writer run beside
# it in other threads. fastmath "contract" only: fused multiply-adds (~8 % faster), no
# reassociation and no approximations; the plain loop agrees to ~1e-13, and the critical
# actuator compares on a 1e-12 grid, so rounding does not change it.
LOOP_OPTIONS = {"fastmath": {"contract"}, "error_model": "numpy"}
KERNEL_OPTIONS = {"nogil": True, **LOOP_OPTIONS}
# Each step has the loop's floating-point options too: a function that numba compiles from
# another one takes its caller's value of every such option it does not set itself, so a step
# compiled from the loop would have them anyway, and one compiled on its own (kernel_steps.py)
# must be given them to be the same code. No C callback: only compiled code calls a step.
STEP_OPTIONS = {"no_cfunc_wrapper": True, **LOOP_OPTIONS}

# The loop's signature (jit.array_type): acc, om, prm, base, plat, the map's axes and tables
# (read-only), then the carried state, the outputs and the exit's room (written).
ARGS = (("in f8 2",) * 2 + ("in f8 1",) + ("in f8 2",) * 2 + ("in f8 1",) * 2 + ("in f8 2",) * 2
        + ("out f8 1",) + ("out f8 2",) * 3 + ("out f8 1",) * 2 + ("out i8 1",) + ("out f8 2",) * 3)
# The files the compiled loop is made of: its steps, and the constants they read (G).
SOURCES = tuple(m.__file__ for m in (filters, kinematics, high_level, release, exit_reach, conventions))


def register_steps() -> None:
    """The steps registered with numba, each compiled where the compiled loop calls it and
    cached on disk under the loop's own stamp (this file, its options, and SOURCES), so that an
    edit of any of them compiles every step again and a second process can compile them beside
    the loop's compile (core/kernel_steps.py)."""
    from numba.extending import register_jitable

    from mca_cli.core import jit

    for fn in HELPERS:
        jit.cache_step(fn, (__file__, *SOURCES))
        register_jitable(cache=True, **STEP_OPTIONS)(fn)


def build_kernel(jit):
    """The MCA loop compiled with `jit` (identity for plain Python)."""
    if jit is not identity:
        register_steps()
    return jit(run)


run_plain = run
