"""What the adaptive MCA does with a scale map (docs/algorithm.md): the bilinear look-up of its
factors over whole arrays, the trigger corridor of the paper's Figure 5, and the path limits
the map brings to the washout. The look-up interpolates with the kernel's own `bilinear`,
so both give the same factors."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import WashoutConfig
from mca_cli.core.high_level import bilinear


def _cells(axis: np.ndarray, x) -> tuple[np.ndarray, np.ndarray]:
    """Index i and weight t of every x in a strictly increasing axis, clamped to its ends
    (as `high_level.cell`, over arrays)."""
    x = np.clip(np.asarray(x, dtype=float), axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, len(axis) - 2)
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


def lookup(smap: ScaleMap, excursion_abs, velocity_toward) -> tuple[np.ndarray, np.ndarray]:
    """The map's (scale, filter) factors at |e| and normalised velocity toward the nearer
    limit, arrays of one shape: bilinear interpolation, clamped to the table's edges."""
    i, tx = _cells(smap.excursion, excursion_abs)
    j, ty = _cells(smap.velocity, velocity_toward)
    return bilinear(smap.scale, i, tx, j, ty), bilinear(smap.filter, i, tx, j, ty)


def corridor_excursion(smap: ScaleMap, velocity_toward: float) -> float:
    """Smallest |e| where the scale falls below 1 at the given velocity (1.0 if never,
    the axis start if already below 1 there)."""
    e = np.linspace(smap.excursion[0], smap.excursion[-1], 2001)
    s = lookup(smap, e, np.full_like(e, velocity_toward))[0]
    below = np.flatnonzero(s < 1.0 - 1e-9)
    return float(e[below[0] - 1]) if below.size and below[0] > 0 else (float(e[0]) if below.size else 1.0)


def velocity_trigger(smap: ScaleMap) -> float:
    """The largest |v|/v_max, toward the nearer limit and away from it, up to which a leg at
    mid-stroke keeps both factors at 1 (on a grid of 0.001; 1.0 if it does to the limit)."""
    v = np.linspace(0.0, 1.0, 1001)
    last = 1000
    for sign in (1.0, -1.0):
        scale, filt = lookup(smap, np.zeros_like(v), sign * v)
        below = np.flatnonzero((scale < 1.0) | (filt < 1.0))
        if below.size:
            last = min(last, max(int(below[0]) - 1, 0))
    return float(v[last])


def tilt_room_on(smap: ScaleMap, washout: WashoutConfig) -> tuple[float | None, tuple[float, float, float] | None]:
    """The room the adaptive MCA's tilt gets above the map's path limits on this washout (its own,
    not yet limited; docs/algorithm.md): the speed budget (a share of max_velocity) where the map's
    tilt rate is below the washout's, else None; and the growing angle limit as (the held angle,
    the angle at a factor of 1: the map's, at most the washout's, the factor at and below which
    the held angle holds) where that angle is above the held one, else None."""
    limited = limit_paths(smap, washout).tilt
    budget = smap.tilt_speed_budget if washout.tilt.rate_limit_radps > limited.rate_limit_radps else None
    growth = None
    if smap.tilt_angle_at_full_scale_rad is not None:
        top = min(washout.tilt.angle_limit_rad, smap.tilt_angle_at_full_scale_rad)
        if top > limited.angle_limit_rad:
            growth = (limited.angle_limit_rad, top, tilt_growth_floor(smap))
    return budget, growth


def grown_tilt_angle_rad(growth: tuple[float, float, float], scale) -> np.ndarray:
    """The tilt angle limit [rad] at each factor it grows with (`lagged_factor` of the applied
    one), for `tilt_room_on`'s growth (held, at a factor of 1, floor): the held angle at and below
    the floor, linear to the angle at a factor of 1 (the kernel's `grown_tilt_limits`, over arrays)."""
    held, top, floor = growth
    return held + (top - held) * np.clip((np.asarray(scale, dtype=float) - floor) / (1.0 - floor), 0.0, 1.0)


# The time constant [s] of the lag through which the tilt angle limit follows the applied factor
# (the kernel's S_K_FACTOR; docs/algorithm.md, "The tilt's angle above the held tilt"). At the
# factor's fastest fall (factor_rate_down_per_s, 2 per second by default) the limit lags it by
# 0.1 of a factor. Measured: 0.02 s leaves the factor and the tilt alternating on some platforms,
# 0.32 s (the tilt low-pass's own time constant) moves some derived maps' corridors earlier.
TILT_LIMIT_LAG_S = 0.05


def tilt_limit_lag_share(rate_hz: float) -> float:
    """The share of the way to the applied factor that the lagged factor moves per sample: the
    exact first-order lag of TILT_LIMIT_LAG_S at the sample rate [Hz]."""
    return float(-np.expm1(-1.0 / (rate_hz * TILT_LIMIT_LAG_S)))


def lagged_factor(scale, rate_hz: float, start: float | None = None) -> tuple[np.ndarray, float]:
    """The factor the tilt angle limit grows with at each sample of an applied scale trace, as the
    kernel lags it (x_k = x_(k-1) + share·(s_k − x_(k-1))), and its last value (the start of the
    next block). start: its value before the first sample (None: the first applied factor, as a
    run from `engine.initial_state` has)."""
    s = np.asarray(scale, dtype=float).ravel()
    x0 = float(start) if start is not None else float(s[0]) if s.size else 1.0
    if not s.size:
        return np.empty(0), x0
    share = tilt_limit_lag_share(rate_hz)
    a = 1.0 - share
    if a <= 0.0:
        return s.copy(), float(s[-1])
    # In chunks of m samples, all at once: each chunk's response from 0, share·a^k·Σ s_j·a^(−j)
    # (m short enough that a^(−m) stays below e^600 at any rate), then the chunks' starts carried
    # from one to the next, the start's part a^(k+1)·x added.
    m = int(min(LAG_CHUNK, max(1.0, 600.0 / -np.log(a))))
    k = np.arange(m)
    chunks = np.concatenate([s, np.zeros(-s.size % m)]).reshape(-1, m)
    zero_start = share * a ** k * np.cumsum(chunks * a ** -k, axis=1)
    starts, x, am = np.empty(chunks.shape[0]), x0, a ** m
    for c, end in enumerate(zero_start[:, -1].tolist()):   # one step per chunk, not per sample
        starts[c] = x
        x = am * x + end
    out = (zero_start + a ** (k + 1) * starts[:, None]).ravel()[:s.size]
    return out, float(out[-1])


LAG_CHUNK = 64


def tilt_growth_floor(smap: ScaleMap) -> float:
    """The factor at and below which the tilt angle limit is the map's held tilt, where it grows
    with the factor (ScaleMap.tilt_angle_at_full_scale_rad): the map's scale floor, and for a map
    whose factor never falls, just below 1 (the limit is then the one at a factor of 1)."""
    return min(float(np.min(smap.scale)), 1.0 - 1e-6)


def trigger_excursion(smap: ScaleMap) -> float:
    """|e| at which downscaling starts for an actuator at rest (the corridor of Figure 5)."""
    return corridor_excursion(smap, 0.0)


def limit_paths(smap: ScaleMap, washout: WashoutConfig) -> WashoutConfig:
    """The washout with the map's path limits applied (the tighter of the two), as the
    adaptive MCA runs it; classical runs the washout as it is."""
    tilt, trans, rot = washout.tilt, washout.translation, washout.rotation

    def tighter(own, mine):
        return own if mine is None else type(own)(np.minimum(own, mine).tolist()) if isinstance(own, tuple) \
            else min(own, mine)

    angle = tighter(tilt.angle_limit_rad, smap.tilt_angle_limit_rad)
    rate = tighter(tilt.rate_limit_radps, smap.tilt_rate_limit_radps)
    t_lim = tighter(trans.limit_mps2, smap.translation_limit_mps2)
    r_lim = tighter(rot.limit_radps, smap.rotation_limit_radps)
    if (angle, rate, t_lim, r_lim) == (tilt.angle_limit_rad, tilt.rate_limit_radps, trans.limit_mps2, rot.limit_radps):
        return washout
    return replace(washout, tilt=replace(tilt, angle_limit_rad=angle, rate_limit_radps=rate),
                   translation=replace(trans, limit_mps2=t_lim), rotation=replace(rot, limit_radps=r_lim))
