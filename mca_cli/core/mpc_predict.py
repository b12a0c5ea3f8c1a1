"""What the model-predictive cueing expects of the vehicle (docs/mpc.md, "Preview"): the
log's future known exactly for `preview_s` — with an error that grows with the lead when
`preview_error_mps2_per_s` is set — and beyond it a prediction that decays toward zero
(a vehicle at rest: no acceleration, no rotation) with `prediction_decay_s`. Pure numpy.
"""

from __future__ import annotations

import math

import numpy as np

from mca_cli.config.cost import CostConfig
from mca_cli.config.mpc import MpcConfig


class Predictor:
    """The predicted vehicle acceleration and angular rate over a plan's horizon.

    The preview error at lead τ is rate·τ·ξ per cue, ξ a unit random process per cue (an
    Ornstein–Uhlenbeck process with `preview_error_correlation_s`, advanced once per controller
    step, seeded): a predictor whose bias grows with the lead. The angular rates' error is the
    same number of perception thresholds as the specific force's: rate·thr_ω/thr_fx."""

    def __init__(self, cfg: MpcConfig, cost: CostConfig, h: float, per_step: int, total: int):
        self.h, self.total = h, total
        self.known = int(round(cfg.preview_s / h))      # samples ahead known (0: only the present)
        self.decay = np.exp(-np.arange(1, total + 1) * h / cfg.prediction_decay_s)
        thr = np.array(cost.thresholds)
        self.error_rate = cfg.preview_error_mps2_per_s * thr / thr[0]   # per cue, per second of lead
        self.rng = np.random.default_rng(cfg.seed)
        self.keep = math.exp(-per_step * h / cfg.preview_error_correlation_s)
        self.xi = self.rng.standard_normal(6) if cfg.preview_error_mps2_per_s > 0 else np.zeros(6)

    def predict(self, known: np.ndarray) -> np.ndarray:
        """known (m, 6): the vehicle's acceleration (gravity excluded) and angular rate from the
        present on, as far as the preview and the log reach (m ≥ 1). → (total, 6) predicted
        (total: the longest horizon of the grids)."""
        m = min(known.shape[0], self.known + 1, self.total)
        out = np.empty((self.total, 6))
        out[:m] = known[:m]
        if self.error_rate.any():
            lead = np.arange(m)[:, None] * self.h
            out[:m] += lead * self.error_rate * self.xi
        if m < self.total:
            out[m:] = out[m - 1] * self.decay[:self.total - m, None]
        return out

    def advance(self) -> None:
        """One controller step on: the error process moves on (reproducible from the seed)."""
        if self.error_rate.any():
            self.xi = self.keep * self.xi + math.sqrt(1.0 - self.keep ** 2) * self.rng.standard_normal(6)
