"""What the model-predictive cueing expects of the vehicle (docs/mpc.md, "Preview"): the
log's future known exactly for `preview_s` — with an error that grows with the lead when
`preview_error_mps2_per_s` is set — and beyond it a prediction that decays toward zero (a
vehicle at rest: no acceleration, no rotation). Two time scales: the cue's sustained level,
estimated causally, decays with `prediction_decay_s` (0: the plan's horizon); the deviation
from it, noise at the controller step, within one step. Pure numpy.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from mca_cli.config.cost import CostConfig
from mca_cli.config.mpc import MpcConfig


class LocalLevel:
    """Per cue, the local-level model x_k = ℓ_k + n_k, ℓ_{k+1} = ℓ_k + w_k, at the controller
    step: n white (variance r), w the level's random walk (variance q per step). Its variogram
    is γ(L) = ½E[(x_{k+L} − x_k)²] = r + q·L/2 for L ≥ 1, so r and q follow from γ at lags 1
    and `lag` (exponentially weighted means, `keep` per step); the level is the steady-state
    Kalman filter's, gain K = P/(P + r) with P = (q + √(q² + 4qr))/2. A smooth signal has
    γ(L) growing faster than linearly, r = 0 and K = 1: the level is the signal, no lag.
    K is held at least 1 − keep (the level no slower than the statistics' window)."""

    def __init__(self, lag: int, keep: float):
        self.lag, self.keep = lag, keep
        self.past: deque = deque(maxlen=lag + 1)
        self.g1, self.gl = np.zeros(6), np.zeros(6)
        self.level: np.ndarray | None = None

    def gain(self) -> np.ndarray:
        q = np.maximum(2.0 * (self.gl - self.g1) / (self.lag - 1), 0.0)
        r = np.maximum(self.g1 - 0.5 * q, 0.0)
        p = 0.5 * (q + np.sqrt(q * q + 4.0 * q * r))
        with np.errstate(invalid="ignore"):
            k = np.where(r > 0.0, p / (p + r), 1.0)
        return np.maximum(k, 1.0 - self.keep)

    def update(self, x: np.ndarray) -> np.ndarray:
        """The next controller step's sample (6,) in → the level (6,)."""
        self.past.append(np.array(x, dtype=float))
        if len(self.past) == self.lag + 1:
            a = self.keep
            self.g1 = a * self.g1 + (1.0 - a) * 0.5 * (self.past[-1] - self.past[-2]) ** 2
            self.gl = a * self.gl + (1.0 - a) * 0.5 * (self.past[-1] - self.past[0]) ** 2
        self.level = self.past[-1].copy() if self.level is None else self.level + self.gain() * (x - self.level)
        return self.level


class Predictor:
    """The predicted vehicle acceleration and angular rate over a plan's horizon.

    Beyond the last known sample x (lead τ after it): ℓ·e^(−τ/T) + (x − ℓ)·e^(−τ/h_c), ℓ the
    sustained level of LocalLevel at x, T `prediction_decay_s` (0: the horizon), h_c the
    controller step; with `prediction_level_filter` off, x·e^(−τ/T). The level's statistics
    are updated with the present only (causal at every preview); its noise lag is the
    high-frequency channel's time constant 1/(2π·hf_cutoff_hz) in steps (at least 2): what
    decorrelates faster is the channel's.

    The preview error at lead τ is rate·τ·ξ per cue, ξ a unit random process per cue (an
    Ornstein–Uhlenbeck process with `preview_error_correlation_s`, advanced once per controller
    step, seeded): a predictor whose bias grows with the lead. The angular rates' error is the
    same number of perception thresholds as the specific force's: rate·thr_ω/thr_fx."""

    def __init__(self, cfg: MpcConfig, cost: CostConfig, h: float, per_step: int, total: int):
        self.h, self.total, self.per_step = h, total, per_step
        self.known = round(cfg.preview_s / h)      # samples ahead known (0: only the present)
        lead = np.arange(1, total + 1) * h
        step_s = per_step * h
        self.decay = np.exp(-lead / (cfg.prediction_decay_s or cfg.horizon_s))
        self.decay_fast = np.exp(-lead / step_s)
        lag = max(2, round(1.0 / (2.0 * math.pi * cfg.hf_cutoff_hz) / step_s))
        self.level = LocalLevel(lag, math.exp(-step_s / cfg.horizon_s)) if cfg.prediction_level_filter else None
        thr = np.array(cost.thresholds)
        self.error_rate = cfg.preview_error_mps2_per_s * thr / thr[0]   # per cue, per second of lead
        self.rng = np.random.default_rng(cfg.seed)
        self.keep = math.exp(-per_step * h / cfg.preview_error_correlation_s)
        self.xi = self.rng.standard_normal(6) if cfg.preview_error_mps2_per_s > 0 else np.zeros(6)

    def predict(self, known: np.ndarray) -> np.ndarray:
        """known (m, 6): the vehicle's acceleration (gravity excluded) and angular rate from the
        present on, as far as the preview and the log reach (m ≥ 1); called once per controller
        step (the level filter takes the present). → (total, 6) predicted (total: the longest
        horizon of the grids)."""
        m = min(known.shape[0], self.known + 1, self.total)
        out = np.empty((self.total, 6))
        out[:m] = known[:m]
        if self.error_rate.any():
            lead = np.arange(m)[:, None] * self.h
            out[:m] += lead * self.error_rate * self.xi
        level = None if self.level is None else self.level.update(known[0])
        if m < self.total:
            last, r = out[m - 1], self.total - m
            if level is None:
                out[m:] = last * self.decay[:r, None]
            else:
                sustained = self._level_at(out[:m], level)
                out[m:] = sustained * self.decay[:r, None] + (last - sustained) * self.decay_fast[:r, None]
        return out

    def _level_at(self, known: np.ndarray, level: np.ndarray) -> np.ndarray:
        """The level carried over the preview's samples to the last known one, at the controller
        step and with the present gain (the statistics stay those of the present)."""
        if known.shape[0] == 1:
            return level
        k = self.level.gain()
        for j in [*range(self.per_step, known.shape[0] - 1, self.per_step), known.shape[0] - 1]:
            level = level + k * (known[j] - level)
        return level

    def advance(self) -> None:
        """One controller step on: the error process moves on (reproducible from the seed)."""
        if self.error_rate.any():
            self.xi = self.keep * self.xi + math.sqrt(1.0 - self.keep ** 2) * self.rng.standard_normal(6)
