"""The high-level unit (docs/algorithm.md): the scale map's look-up for every leg, the
critical actuator, and the applied scale and filter factors following the map.

Plain Python functions that the interpreted loop runs as they are and the compiled one has
numba compile where it calls them (kernel.build_kernel). `safe_box` runs once per map, in
numpy.
"""

from __future__ import annotations

import math

import numpy as np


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


def interpolate(ae, toward, map_e, map_v, map_s, map_f, inv_e, inv_v):
    """The map's (scale, filter) factors at |e| = ae and normalised velocity toward the
    nearer limit `toward`, and the scale factor on the 1e-12 grid the critical actuator is
    chosen on. map_*: the axes and tables; inv_e, inv_v: the axes' `cell` guesses."""
    ie, te = cell(map_e, ae, inv_e)
    iv, tv = cell(map_v, toward, inv_v)
    f = bilinear(map_s, ie, te, iv, tv)
    return f, bilinear(map_f, ie, te, iv, tv), float(math.floor(f * 1e12))


def in_safe_box(ae, toward, lut):
    """Whether (|e|, v toward) is inside the map's `safe_box`, where `interpolate` gives
    SAFE_FACTORS. lut: (inv_e, inv_v) the axes' `cell` guesses, then the box."""
    return ae <= lut[2] and toward >= lut[3] and toward <= lut[4]


SAFE_FACTORS = (1.0, 1.0, 1e12)


def leg_excursion(li, ld, lmid, inv_half, inv_vmax):
    """(|e|, v toward the nearer limit / v_max) of a leg of length li [m] and velocity
    ld [m/s]: the map's two coordinates."""
    e = (li - lmid) * inv_half
    return abs(e), (ld * inv_vmax if e >= 0.0 else -ld * inv_vmax)


NO_FACTORS = (2.0, 2.0, 2.0)          # the factors when the unit is off
NO_LEG = (2.0, 2.0, 2e12, -1.0, 0)    # `select_leg` before the first leg


def select_leg(sel, i, ae, factors, adapt):
    """The selection sel = (lowest scale factor, lowest filter factor, the critical leg's
    factor and excursion on the 1e-12 grid, the critical leg) after leg i of excursion |e| =
    ae and map factors `factors` (`interpolate`, or NO_FACTORS when `adapt` is off).

    The critical actuator is the one of the lowest factor, then of the largest excursion,
    both compared on a 1e-12 grid: legs within that of each other (symmetric poses, a plateau
    of the map) tie, and a tie goes to the first leg, whatever the rounding of the last bits
    (fused multiply-adds or not). Classical: the largest excursion, on the same grid."""
    fmin, ffmin, fqmin, emax, ic = sel
    f, ff, fq = factors
    aq = math.floor(ae * 1e12)
    if adapt:
        better = (fq < fqmin) | ((fq == fqmin) & (aq > emax))
    else:
        better = aq > emax
    # The critical actuator flips often between near-equal ones: selects, not branches,
    # keep mispredicted jumps out of the loop.
    return (min(fmin, f), min(ffmin, ff), fq if better else fqmin, aq if better else emax,
            i if better else ic)


def rate_follow(cur, tgt, down, up):
    """The applied factor one step toward its target at a limited rate."""
    if tgt < cur:
        return max(tgt, cur - down)
    if tgt > cur:
        return min(tgt, cur + up)
    return cur


def factor_update(fac, fmin, ffmin, latch, down, up):
    """The factors (scale, filter, their two targets, the two the run started from) after a
    sample whose lowest map factors were fmin, ffmin; down, up: the largest step of an
    applied factor per sample."""
    s, c, s_tgt, c_tgt, s_base, c_base = fac
    # Latch keeps the lowest factor reached (min, not product); restore follows the map
    # back up to the factors the run started from.
    # Branches, not min(): the factors seldom change, so the processor runs on into the
    # next sample while this one's look-ups finish, instead of waiting for them.
    if latch:
        if fmin < s_tgt:
            s_tgt = fmin
        if ffmin < c_tgt:
            c_tgt = ffmin
    else:
        s_tgt = min(s_base, fmin)
        c_tgt = min(c_base, ffmin)
    # The applied factors follow their targets at a limited rate, so that a drop does not
    # itself put a step into the simulator's specific force.
    return (rate_follow(s, s_tgt, down, up), rate_follow(c, c_tgt, down, up), s_tgt, c_tgt,
            s_base, c_base)


STEPS = (cell, bilinear, interpolate, in_safe_box, leg_excursion, select_leg, rate_follow, factor_update)
