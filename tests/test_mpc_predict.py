"""The model-predictive cueing's prediction (mca_cli/core/mpc_predict.py, docs/mpc.md "Preview"):
the known part exact, the two time scales against a second implementation written here, the
level filter's gain against the Riccati recursion, its estimates against data of known statistics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from mca_cli.config.cost import DEFAULT_COST
from mca_cli.config.mpc import MpcConfig
from mca_cli.config.washout import washout_from_mapping
from mca_cli.core.mpc_predict import LocalLevel, Predictor
from mca_cli.errors import InputError

H, PER_STEP = 0.01, 2          # 100 Hz output, a 50 Hz controller


def riccati_gain(q: float, r: float) -> float:
    """The steady-state Kalman gain of the local-level model by iterating its Riccati recursion."""
    p = q + r
    for _ in range(100000):
        p, last = p * r / (p + r) + q, p
        if abs(p - last) <= 1e-15 * p:
            break
    return p / (p + r)


def reference_prediction(xs: np.ndarray, lag: int, keep: float, decay_s: float, total: int) -> np.ndarray:
    """The causal prediction after the controller-step samples xs (n, 6), written a second time:
    per cue, plain loops over the variogram's weighted means and the filter."""
    out = np.empty((total, 6))
    step_s = PER_STEP * H
    for c in range(6):
        g1 = gl = 0.0
        level = xs[0, c]
        for k in range(1, xs.shape[0]):
            if k >= lag:
                g1 = keep * g1 + (1 - keep) * 0.5 * (xs[k, c] - xs[k - 1, c]) ** 2
                gl = keep * gl + (1 - keep) * 0.5 * (xs[k, c] - xs[k - lag, c]) ** 2
            q = max(2 * (gl - g1) / (lag - 1), 0.0)
            r = max(g1 - q / 2, 0.0)
            gain = 1.0 if r == 0 else riccati_gain(q, r) if q > 0 else 0.0
            level += max(gain, 1 - keep) * (xs[k, c] - level)
        x = xs[-1, c]
        out[0, c] = x
        for j in range(1, total):
            out[j, c] = level * math.exp(-j * H / decay_s) + (x - level) * math.exp(-j * H / step_s)
    return out


def run_causal(cfg: MpcConfig, xs: np.ndarray, total: int) -> np.ndarray:
    p = Predictor(cfg, DEFAULT_COST, H, PER_STEP, total)
    for x in xs[:-1]:
        p.predict(x[None])
        p.advance()
    return p.predict(xs[-1:])


def test_two_time_scales_against_a_second_implementation():
    """Noise on a slow signal: the prediction is the level decaying with the horizon plus the
    deviation decaying within a controller step, as computed independently above."""
    rng = np.random.default_rng(4)
    t = np.arange(300) * PER_STEP * H
    xs = 0.4 * rng.standard_normal((300, 6)) + np.sin(0.3 * t)[:, None] * np.arange(1, 7)
    xs[:, 5] = 2.0 * t                                  # a noiseless ramp: its level is itself
    cfg = MpcConfig()
    lag = round(1 / (2 * math.pi * cfg.hf_cutoff_hz) / (PER_STEP * H))
    keep = math.exp(-PER_STEP * H / cfg.horizon_s)
    got = run_causal(cfg, xs, 150)
    want = reference_prediction(xs, lag, keep, cfg.horizon_s, 150)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got[1:, 5], xs[-1, 5] * np.exp(-np.arange(1, 150) * H / cfg.horizon_s), rtol=1e-12)


def test_smooth_signal_is_its_own_level_and_decays_with_the_setting():
    """A noiseless drive (a ramp and a slow sine): no lag, x·e^(−τ/T), T the setting or the horizon."""
    t = np.arange(200) * PER_STEP * H
    xs = np.column_stack([3 * t, np.sin(t), np.cos(0.5 * t), -t, 0.2 * t, np.sin(2 * t)])
    lead = np.arange(1, 100) * H
    for cfg, decay in ((MpcConfig(), MpcConfig().horizon_s), (MpcConfig(prediction_decay_s=1.5), 1.5),
                       (MpcConfig(horizon_s=7.0), 7.0)):
        got = run_causal(cfg, xs, 100)
        np.testing.assert_allclose(got[1:], xs[-1] * np.exp(-lead / decay)[:, None], rtol=1e-9, atol=1e-12)


def test_level_filter_removes_white_noise():
    """A constant under white noise: the level's error is a fraction of the noise, and the far
    prediction carries the level, not the present sample's noise."""
    rng = np.random.default_rng(1)
    xs = 2.0 + 0.3 * rng.standard_normal((1000, 6))
    cfg = MpcConfig()
    p = Predictor(cfg, DEFAULT_COST, H, PER_STEP, 200)
    errors = []
    for x in xs:
        out = p.predict(x[None])
        p.advance()
        errors.append(out[10] - 2.0 * math.exp(-10 * H / cfg.horizon_s))
    assert np.sqrt(np.mean(np.square(errors[500:]))) < 0.3 * 0.3


@settings(max_examples=40, deadline=None)
@given(st.floats(1e-6, 1.0), st.floats(1e-6, 1.0), st.integers(2, 8))
@example(1e-6, 1.0, 2)   # the floor
def test_gain_is_the_riccati_fixed_point(q, r, lag):
    f = LocalLevel(lag, 0.999)
    f.g1, f.gl = np.full(6, r + q / 2), np.full(6, r + q * lag / 2)   # the variogram of (q, r)
    # held at least 1 − keep (the level no slower than its statistics' window): q/r below
    # about 1e-6 has a Riccati gain under 0.001
    np.testing.assert_allclose(f.gain(), max(riccati_gain(q, r), 1.0 - 0.999), rtol=1e-6)


@pytest.mark.parametrize("q, r", [(0.1, 1.0), (0.1, 0.1), (1.0, 0.01)])
def test_variogram_estimates_the_gain_of_a_local_level_process(q, r):
    rng = np.random.default_rng(7)
    n = 30000
    level = np.cumsum(math.sqrt(q) * rng.standard_normal((n, 6)), axis=0)
    xs = level + math.sqrt(r) * rng.standard_normal((n, 6))
    f = LocalLevel(4, 1.0 - 1.0 / 10000)
    for x in xs:
        f.update(x)
    np.testing.assert_allclose(f.gain(), riccati_gain(q, r), rtol=0.15)


def test_preview_known_exactly_then_the_same_two_time_scales():
    known = np.arange(60, dtype=float).reshape(10, 6) + 1.0
    off = MpcConfig(preview_s=0.05, prediction_decay_s=0.5, prediction_level_filter=False)
    p = Predictor(off, DEFAULT_COST, H, PER_STEP, 20).predict(known)
    np.testing.assert_array_equal(p[:6], known[:6])                     # 0.05 s ahead known exactly
    np.testing.assert_allclose(p[6:], known[5] * np.exp(-np.arange(1, 15) * H / 0.5)[:, None])
    on = Predictor(replace(off, prediction_level_filter=True), DEFAULT_COST, H, PER_STEP, 20).predict(known)
    np.testing.assert_array_equal(on[:6], known[:6])
    np.testing.assert_allclose(on[6:], p[6:])          # a first sample: no statistics yet, gain 1
    causal = Predictor(MpcConfig(prediction_level_filter=False), DEFAULT_COST, H, PER_STEP, 5).predict(known)
    np.testing.assert_allclose(causal[1], known[0] * math.exp(-H / MpcConfig().horizon_s))   # only the present


def test_preview_error_is_seeded_and_in_thresholds():
    cfg = MpcConfig(preview_s=0.05, preview_error_mps2_per_s=2.0, seed=3)
    known = np.arange(60, dtype=float).reshape(10, 6) + 1.0
    a, b = (Predictor(cfg, DEFAULT_COST, H, PER_STEP, 20) for _ in range(2))
    pa, pb = a.predict(known), b.predict(known)
    np.testing.assert_array_equal(pa, pb)                               # seeded: reproducible
    err = pa[:6] - known[:6]
    assert np.all(err[0] == 0.0)                                        # no error at zero lead
    thr = np.array(DEFAULT_COST.thresholds)
    np.testing.assert_allclose(np.abs(err[5]), 2.0 * 0.05 * thr / thr[0] * np.abs(a.xi), rtol=1e-12)


def test_prediction_settings_are_checked():
    cfg = washout_from_mapping({"mpc": {"prediction_decay_s": 2, "prediction_level_filter": False}}, "w.yaml")
    assert cfg.mpc.prediction_decay_s == 2.0 and cfg.mpc.prediction_level_filter is False
    for bad, key in (({"prediction_decay_s": -1}, "prediction_decay_s"),
                     ({"prediction_level_filter": 1}, "prediction_level_filter")):
        with pytest.raises(InputError, match=key):
            washout_from_mapping({"mpc": bad}, "w.yaml")
