"""The washout's worst-case response: how far and how fast each path can move the platform.

Every path input is bounded: the translation input by its soft limit L (|u| < s·L after the
adaptive factor s), the rotation input likewise, and the tilt by its angle and rate limits.
For a linear filter with impulse response h, |y(t)| ≤ max|u|·Σ|h[k]| for every input history,
and the bound is reached by the input sign(h[t − k]) (the L1 norm is the exact worst case).
The norms are taken of the discrete filters the kernel runs (its own steps, filters.py, a unit
sample in), so they hold for the MCA as computed, not just for its continuous model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mca_cli.config.washout import WashoutConfig
from mca_cli.core import filters


@dataclass(frozen=True)
class PathBounds:
    """Worst-case motion per unit adaptive factor (tilt: absolute), platform pose DOFs.

    position_m, velocity_mps : (3,) translation |x|, |y|, |z| and their rates per unit factor;
    rotation_rad, rotation_rate_radps : (3,) rotation-path roll, pitch, yaw and their rates
        per unit factor;
    tilt_rad, tilt_rate_radps : the tilt path's angle and rate limits (they hold whatever the
        factor);
    filter_factor : the filter factor the translation bounds were computed at.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    rotation_rad: np.ndarray
    rotation_rate_radps: np.ndarray
    tilt_rad: float
    tilt_rate_radps: float
    filter_factor: float
    scaled_translation: bool = True   # whether the adaptive factor scales the path (adaptive.scale_*)
    scaled_rotation: bool = True

    def _factors(self, scale: float) -> tuple[float, float]:
        return (scale if self.scaled_translation else 1.0), (scale if self.scaled_rotation else 1.0)

    def pose_half(self, scale: float, tilt_rad: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(translation, attitude) half-widths of the box of poses the MCA can command at a
        held factor `scale`: translation and rotation paths scaled, tilt added to roll/pitch."""
        tilt = self.tilt_rad if tilt_rad is None else tilt_rad
        st, sr = self._factors(scale)
        return st * self.position_m, sr * self.rotation_rad + np.array([tilt, tilt, 0.0])

    def rate_half(self, scale: float, tilt_rate_radps: float | None = None) -> np.ndarray:
        """(6,) half-widths of the pose rates at a held factor `scale`."""
        tr = self.tilt_rate_radps if tilt_rate_radps is None else tilt_rate_radps
        st, sr = self._factors(scale)
        return np.concatenate([st * self.velocity_mps, sr * self.rotation_rate_radps + np.array([tr, tr, 0.0])])


def _samples(rate_hz: float, slowest_radps: float) -> int:
    # until the slowest mode has decayed below 1e-9 of its start (e^-21), at least 10 s
    return int(min(max(21.0 / slowest_radps, 10.0) * rate_hz, 2_000_000))


def translation_l1(w_radps: float, zeta: float, wb_radps: float, rate_hz: float) -> tuple[float, float]:
    """Σ|h| of the translation path's position and velocity for a unit-sample input."""
    sp, sv, _ = _translation_responses(w_radps, zeta, wb_radps, rate_hz)
    return sp, sv


def translation_step_speed(w_radps: float, zeta: float, wb_radps: float, rate_hz: float) -> float:
    """The largest |velocity| of the translation path after a unit step of its input [m/s per m/s²]."""
    return _translation_responses(w_radps, zeta, wb_radps, rate_hz)[2]


def _translation_responses(w_radps, zeta, wb_radps, rate_hz) -> tuple[float, float, float]:
    """(Σ|p|, Σ|v|) for a unit sample in, and max|v| for a unit step in (the step response is
    the running sum of the sample response: the filter is linear and time-invariant)."""
    h = 0.5 / rate_hz
    ca, cb, cc = filters.second_order_coeffs(w_radps, zeta, h)
    qa, qb = (1.0 - h * wb_radps) / (1.0 + h * wb_radps), 2.0 * h / (1.0 + h * wb_radps)
    kv, kp = 2.0 * zeta * w_radps, w_radps * w_radps
    p = v = q = u_prev = 0.0
    sp = sv = step_v = step_peak = 0.0
    for k in range(_samples(rate_hz, min(w_radps * zeta, wb_radps) if wb_radps > 0 else w_radps * zeta)):
        u = 1.0 if k == 0 else 0.0
        p, v, q, _ = filters.translation_step(p, v, q, u_prev, u, qa, qb, wb_radps, ca, cb, cc, kv, kp, h)
        u_prev = u
        sp += abs(p)
        sv += abs(v)
        step_v += v
        step_peak = max(step_peak, abs(step_v))
    return sp, sv, step_peak


def rotation_l1(w_radps: float, zeta: float, rate_hz: float) -> tuple[float, float]:
    """Σ|h| of the rotation path's angle (the high-passed rate integrated, trapezoidal) and of
    its rate for a unit-sample input."""
    h = 0.5 / rate_hz
    ca, cb, cc = filters.second_order_coeffs(w_radps, zeta, h)
    kv, kp = 2.0 * zeta * w_radps, w_radps * w_radps
    z = zd = u_prev = rate_prev = angle = 0.0
    sa = sr = 0.0
    for k in range(_samples(rate_hz, w_radps * zeta)):
        u = 1.0 if k == 0 else 0.0
        z, zd, rate = filters.rotation_step(z, zd, u_prev, u, ca, cb, cc, kv, kp, h)
        u_prev = u
        angle += h * (rate_prev + rate)
        rate_prev = rate
        sa += abs(angle)
        sr += abs(rate)
    return sa, sr


def path_bounds(washout: WashoutConfig, *, filter_factor: float = 1.0,
                tilt_rad: float | None = None, tilt_rate_radps: float | None = None) -> PathBounds:
    """The worst-case bounds of `washout` with its cut-offs divided by `filter_factor` on the
    paths the filter factor acts on (adaptive.filter_*)."""
    t, r, a = washout.translation, washout.rotation, washout.adaptive
    ct = filter_factor if a.filter_translation else 1.0
    cr = filter_factor if a.filter_rotation else 1.0
    two_pi = 2.0 * math.pi
    sp, sv = translation_l1(two_pi * t.cutoff_hz / ct, t.damping, two_pi * t.first_order_cutoff_hz / ct,
                            washout.rate_hz)
    sa, sr = rotation_l1(two_pi * r.cutoff_hz / cr, r.damping, washout.rate_hz)
    # a channel with input scale 0 carries nothing; the others are bounded by their soft limit
    lim_t = np.asarray(t.limit_mps2, dtype=float) * (np.asarray(t.scale) > 0)
    lim_r = np.asarray(r.limit_radps, dtype=float) * (np.asarray(r.scale) > 0)
    return PathBounds(
        position_m=lim_t * sp, velocity_mps=lim_t * sv,
        rotation_rad=lim_r * sa, rotation_rate_radps=lim_r * sr,
        tilt_rad=washout.tilt.angle_limit_rad if tilt_rad is None else tilt_rad,
        tilt_rate_radps=washout.tilt.rate_limit_radps if tilt_rate_radps is None else tilt_rate_radps,
        filter_factor=filter_factor, scaled_translation=a.scale_translation, scaled_rotation=a.scale_rotation)


# --- the motion stored in the filters (the release of the latched factor, docs/algorithm.md) ---

def _free_translation(w_radps, zeta, wb_radps, rate_hz, n):
    """sup over the free response (zero input from the next sample on) of |p| and |v| for a unit
    value of each state (p, v, q, previous input), the current sample included: 4 + 4 gains.
    w_radps, wb_radps: arrays of the cut-offs (one column per filter factor), the largest taken."""
    h = 0.5 / rate_hz
    ca, cb, cc = filters.second_order_coeffs(w_radps, zeta, h)
    qa, qb = (1.0 - h * wb_radps) / (1.0 + h * wb_radps), 2.0 * h / (1.0 + h * wb_radps)
    kv, kp = 2.0 * zeta * w_radps, w_radps * w_radps
    p, v, q, u = (np.repeat(row[:, None], w_radps.size, axis=1) for row in np.eye(4))   # column j: unit state j
    sup_p, sup_v = np.abs(p), np.abs(v)
    for _ in range(n):
        p, v, q, _ = filters.translation_step(p, v, q, u, 0.0, qa, qb, wb_radps, ca, cb, cc, kv, kp, h)
        u = 0.0 * u
        sup_p, sup_v = np.maximum(sup_p, np.abs(p)), np.maximum(sup_v, np.abs(v))
    return sup_p.max(axis=1), sup_v.max(axis=1)


def _free_rotation(w_radps, zeta, rate_hz, n):
    """sup of the rotation path's free |angle| and |rate| for a unit value of each state (z, ż,
    previous input, previous rate) with the angle itself at 0 (it adds 1·|angle|): 4 + 4 gains."""
    h = 0.5 / rate_hz
    ca, cb, cc = filters.second_order_coeffs(w_radps, zeta, h)
    kv, kp = 2.0 * zeta * w_radps, w_radps * w_radps
    z, zd, u, rate = (np.repeat(row[:, None], w_radps.size, axis=1) for row in np.eye(4))
    angle = np.zeros_like(z)
    sup_a, sup_r = np.zeros_like(z), np.abs(rate)
    for _ in range(n):
        z, zd, new_rate = filters.rotation_step(z, zd, u, 0.0, ca, cb, cc, kv, kp, h)
        u = 0.0 * u
        angle = angle + h * (rate + new_rate)
        rate = new_rate
        sup_a, sup_r = np.maximum(sup_a, np.abs(angle)), np.maximum(sup_r, np.abs(rate))
    return sup_a.max(axis=1), sup_r.max(axis=1)


def _free_tilt(w_radps, zeta, rate_hz, n):
    """sup of the tilt low-pass's free |y| and |ẏ| for a unit value of each state (y, ẏ, previous
    input): 3 + 3 gains."""
    h = 0.5 / rate_hz
    ca, cb, cc = filters.second_order_coeffs(w_radps, zeta, h)
    y, yd, u = (np.repeat(row[:, None], w_radps.size, axis=1) for row in np.eye(3))
    sup_y, sup_yd = np.abs(y), np.abs(yd)
    for _ in range(n):
        yd_new = ca * yd - cb * y + cc * (w_radps * w_radps * 0.5 * u)
        y = y + h * (yd + yd_new)
        yd, u = yd_new, 0.0 * u
        sup_y, sup_yd = np.maximum(sup_y, np.abs(y)), np.maximum(sup_yd, np.abs(yd))
    return sup_y.max(axis=1), sup_yd.max(axis=1)


def stored_motion_gains(washout: WashoutConfig, filter_factors=(1.0,)) -> np.ndarray:
    """(22,) gains that bound the free response of the washout's filters from their state, for
    every path: translation |p|, |v| (4 + 4, per unit p, v, q, previous input), rotation |angle|,
    |rate| (4 + 4, per unit z, ż, previous input, previous rate), tilt low-pass |y|, |ẏ| (3 + 3,
    per unit y, ẏ, previous input). The sup over the free response of each, the largest over the
    filter factors given (the cut-offs they divide, as `path_bounds`): the free response of a
    state x is Σ_j x_j·h_j, so |·| ≤ Σ_j |x_j|·sup|h_j|."""
    t, r, k, a = washout.translation, washout.rotation, washout.tilt, washout.adaptive
    two_pi = 2.0 * math.pi
    c = np.asarray(filter_factors, dtype=float)
    one = np.ones_like(c)
    w = two_pi * t.cutoff_hz / (c if a.filter_translation else one)
    wb = two_pi * t.first_order_cutoff_hz / (c if a.filter_translation else one)
    slowest = min(float(w.min()) * t.damping, float(wb.min())) if t.first_order_cutoff_hz > 0 else float(w.min()) * t.damping
    gains = list(_free_translation(w, t.damping, wb, washout.rate_hz, _samples(washout.rate_hz, slowest)))
    wr = two_pi * r.cutoff_hz / (c if a.filter_rotation else one)
    gains += _free_rotation(wr, r.damping, washout.rate_hz, _samples(washout.rate_hz, float(wr.min()) * r.damping))
    wk = two_pi * k.cutoff_hz / (c if a.filter_tilt else one)
    gains += _free_tilt(wk, k.damping, washout.rate_hz, _samples(washout.rate_hz, float(wk.min()) * k.damping))
    return np.concatenate(gains)
