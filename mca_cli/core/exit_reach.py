"""The exit's reach (docs/algorithm.md, "The exit's reach"): how far each leg would still go if
the vehicle's translational input vanished now.

A held acceleration cue stores motion in the translation path: its first-order high-pass holds
the input (q → u/ω_b), and the end of the cue (leaving a corner, releasing the brake) is a step
of the input back to zero, which the high-pass passes on as the opposite step. So the leg a
long corner extends is extended further as the corner ends, while the tilt still holds its
angle: the excursion a leg has now says little about where it is going. The trigger therefore
reads, per leg, the larger of its excursion and the largest excursion of the free response of
the translation path's present state (position, velocity, first-order state; the input gone),
sampled at EXIT_TIMES, the legs' lengths at the pose so moved (the attitude as it is).

The free response at a filter factor c is the one at c = 1 with its time scaled by c (faster for
c < 1): with all cut-offs divided by c, p(t) = a(t/c)·p + c·b(t/c)·v + c·d(t/c)·q (a, b, d the first row of exp(A·τ) at
c = 1), so the coefficients are computed once per washout, in numpy, and the kernel's loop only
multiplies (`exit_offsets`, `exit_look_up`, plain Python that numba compiles where the
loop calls them: kernel.build_kernel).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mca_cli.core.high_level import in_safe_box
from mca_cli.core.kinematics import joint_and_leg

# The times [× 1/ω, ω the translation cut-off at c = 1] the free response is sampled at: dense
# where its extreme lies (1–4/ω in the tests' held inputs, damping 1), out to where the first-order
# corner has brought the position back.
EXIT_TIMES = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 9.0)
N_EXIT = len(EXIT_TIMES)


def _expm(m: np.ndarray) -> np.ndarray:
    """exp(m) of a small matrix by scaling and squaring a Taylor series (to rounding for the
    norms here; numpy only, so that a replay does not import scipy.linalg for it)."""
    norm = float(np.abs(m).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0 else 0
    x = m / 2.0 ** squarings
    term = out = np.eye(m.shape[0])
    for j in range(1, 20):
        term = term @ x / j
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out


@lru_cache(maxsize=64)
def exit_coefficients(w_radps: float, zeta: float, wb_radps: float) -> np.ndarray:
    """(N_EXIT·3,) the rows (a − 1, b, d) of the translation path's free response at c = 1,
    p(τ_k) − p = (a − 1)·p + b·v + d·q, for its cut-off w, damping zeta and first-order corner wb
    [rad/s] (states as the kernel's: q̇ = −wb·q, p̈ = −wb·q − w²·p − 2ζw·ṗ once the input is 0)."""
    a = np.array([[0.0, 1.0, 0.0], [-w_radps ** 2, -2.0 * zeta * w_radps, -wb_radps], [0.0, 0.0, -wb_radps]])
    rows = [_expm(a * (t / w_radps))[0] - (1.0, 0.0, 0.0) for t in EXIT_TIMES]
    out = np.concatenate(rows)
    out.setflags(write=False)   # kept per washout (lru_cache): copied into each engine's parameters
    return out


def exit_offsets(prm, at, ts, ct, out):
    """Fill out (N_EXIT, 3) with the change of each axis's position [m] at each time of the free
    response of the translation path's state ts (the kernel's tuple) at filter factor ct, from
    the coefficients prm[at:at + 3·N_EXIT] (`exit_coefficients`). Returns the largest |Δp| [m]:
    no leg's length changes by more over the exit (the triangle inequality), so a leg whose |e|
    plus this stays in the map's safe box needs no more."""
    largest = 0.0
    for k in range(N_EXIT):
        a, b, d = prm[at + 3 * k], prm[at + 3 * k + 1] * ct, prm[at + 3 * k + 2] * ct
        d0 = a * ts[0] + b * ts[1] + d * ts[2]
        d1 = a * ts[3] + b * ts[4] + d * ts[5]
        d2 = a * ts[6] + b * ts[7] + d * ts[8]
        out[k, 0], out[k, 1], out[k, 2] = d0, d1, d2
        largest = max(largest, d0 * d0 + d1 * d1 + d2 * d2)
    return math.sqrt(largest)


def leg_exit_excursion(rot, pos, plat, base, h0, i, offsets, lmid, inv_half):
    """Leg i's e of the largest |e| now and over the exit's free response (`exit_offsets`), with its
    sign (the side of mid-stroke it is on): its length |l_i + Δp_k| with the attitude as it is
    (rot: `kinematics.rotation_of`, pos the MRP's displacement [m]). Exact, not linearised: a
    corner's exit moves a small platform by a share of its legs' length. The largest
    |length − l_mid| is at the longest or the shortest length."""
    _, _, _, l0, l1, l2 = joint_and_leg(rot, pos, plat, base, h0, i)
    longest = shortest = l0 * l0 + l1 * l1 + l2 * l2
    for k in range(N_EXIT):
        x0, x1, x2 = l0 + offsets[k, 0], l1 + offsets[k, 1], l2 + offsets[k, 2]
        sq = x0 * x0 + x1 * x1 + x2 * x2
        longest, shortest = max(longest, sq), min(shortest, sq)
    out, back = (math.sqrt(longest) - lmid) * inv_half, (math.sqrt(shortest) - lmid) * inv_half
    return out if out >= -back else back


def exit_look_up(rot, pos, plat, base, h0, i, offsets, reach, ae, toward, ld, lmid, inv_half, inv_vmax, lut):
    """Where the map looks leg i up, (|e|, v toward the nearer limit / v_max): at the largest |e| now
    and over the exit (`leg_exit_excursion`), its velocity taken toward the limit of that side, so a
    leg the exit carries past mid-stroke is seen moving toward or away from the limit it goes to.
    A leg whose |e| plus the exit's bound `reach` stays in the safe box (lut: high_level's look-up
    constants) with either sign of its velocity keeps (ae, toward): the look-up gives 1 for both."""
    if in_safe_box(ae + reach, toward, lut) and in_safe_box(ae + reach, -toward, lut):
        return ae, toward
    e = leg_exit_excursion(rot, pos, plat, base, h0, i, offsets, lmid, inv_half)
    return abs(e), (ld * inv_vmax if e >= 0.0 else -ld * inv_vmax)


STEPS = (exit_offsets, leg_exit_excursion, exit_look_up)
