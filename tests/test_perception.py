"""Perception models against independent facts.

Oracles: the published constants typed in here (not imported from the module), complex
arithmetic by hand, partial-fraction step responses, and scipy.signal.freqs of the
continuous transfer function.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from mca_cli.errors import InputError
from mca_cli.analysis.perception import (
    canal_sos,
    otolith_sos,
    perceived_angular_rate,
    perceived_specific_force,
)

G = 9.80665
# Telban & Cardullo (2005), NASA/CR-2005-213747 — typed in independently of the module.
K, TA_O, TL_O, TS_O = 0.4, 13.2, 5.33, 0.66          # otolith
TA_C, TL_C, TS_C = 80.0, 5.73, 0.005                 # semicircular canals


def h_otolith(w):
    s = 1j * np.asarray(w, float)
    return K * (TA_O * s + 1) / ((TL_O * s + 1) * (TS_O * s + 1))


def h_canal(w):
    s = 1j * np.asarray(w, float)
    return TA_C * TL_C * s**2 / ((TA_C * s + 1) * (TL_C * s + 1) * (TS_C * s + 1))


def step_response(zeros_num_poly, poles, t):
    """Unit-step response of N(s)/Π(s − p_i) by residues (distinct real poles).

    N is given as a polynomial in s (descending); F(s) = N(s) / (s Π(s − p_i)).
    """
    allp = [0.0, *poles]
    y = np.zeros_like(t)
    for i, p in enumerate(allp):
        others = [q for j, q in enumerate(allp) if j != i]
        r = np.polyval(zeros_num_poly, p) / np.prod([p - q for q in others])
        y += (r * np.exp(p * t)).real
    return y


# ---------------------------------------------------------------- otolith


def test_otolith_hand_computed_magnitude_at_1_rad_s():
    # |0.4 (13.2j + 1)| / |(5.33j + 1)(0.66j + 1)| by hand:
    # 0.4 * sqrt(175.24) / (sqrt(29.4089) * sqrt(1.4356)) = 5.29511 / 6.49771 = 0.81492
    assert abs(h_otolith(1.0)) == pytest.approx(0.81492, abs=2e-5)
    # the implementation at 100 Hz, via a sine at 1 rad/s, steady state
    rate = 100.0
    t = np.arange(0, 200, 1 / rate)
    y = perceived_specific_force(np.sin(t), rate)
    tail = t > 100
    A = np.c_[np.sin(t[tail]), np.cos(t[tail])]
    coef, *_ = np.linalg.lstsq(A, y[tail], rcond=None)
    assert np.hypot(*coef) == pytest.approx(0.81492, rel=1e-3)


def test_otolith_at_rest_has_no_transient():
    n = 5000
    f = np.tile([0.0, 0.0, G], (n, 1))
    y = perceived_specific_force(f, 100.0)
    assert y.shape == (n, 3)
    np.testing.assert_allclose(y[:, 2], K * G, rtol=1e-10)
    np.testing.assert_allclose(y[:, :2], 0.0, atol=1e-12)


def test_otolith_step_matches_partial_fractions_and_dc_gain():
    rate = 200.0
    t = np.arange(0, 60, 1 / rate)
    u = np.ones_like(t)
    u[0] = 0.0  # at rest, then a unit step from the second sample on
    y = perceived_specific_force(u, rate)
    # N(s)/(s (s+1/τL)(s+1/τs)) with N = K τa/(τL τs) (s + 1/τa)
    num = K * TA_O / (TL_O * TS_O) * np.array([1.0, 1.0 / TA_O])
    t_step = t[1:] - t[1]
    exact = step_response(num, [-1 / TL_O, -1 / TS_O], t_step)
    # bilinear at 200 Hz: error dominated by half-sample timing of the step
    np.testing.assert_allclose(y[1:], exact, atol=5e-3)
    assert y[-1] == pytest.approx(K, abs=1e-4)  # DC gain K = 0.4
    # the lead makes the response overshoot to ≈ K τa / τL before settling (published shape)
    assert y.max() > 0.8


# ---------------------------------------------------------------- canals


def test_canal_hand_computed_magnitude_mid_band_and_low():
    # ω = 1 rad/s: |80*5.73*(-1)| / |(80j+1)(5.73j+1)(0.005j+1)|
    #   = 458.4 / (80.00625 * 5.81660 * 1.0000125) = 0.98502
    assert abs(h_canal(1.0)) == pytest.approx(0.98502, abs=2e-5)
    rate = 100.0
    t = np.arange(0, 300, 1 / rate)
    for w, ref in ((1.0, abs(h_canal(1.0))), (0.05, abs(h_canal(0.05)))):
        y = perceived_angular_rate(np.sin(w * t), rate)
        tail = t > 150
        A = np.c_[np.sin(w * t[tail]), np.cos(w * t[tail])]
        coef, *_ = np.linalg.lstsq(A, y[tail], rcond=None)
        assert np.hypot(*coef) == pytest.approx(ref, rel=5e-3)


def test_canal_constant_rate_decays_with_long_time_constant():
    rate = 100.0
    t = np.arange(0, 120, 1 / rate)
    w0 = np.radians(10.0)
    u = np.full_like(t, w0)
    u[0] = 0.0
    y = perceived_angular_rate(u, rate)
    # H(s)/s = τaτL s / ((τa s+1)(τL s+1)(τs s+1)) = (1/τs) s² / (s Π(s + 1/τi))
    num = np.array([1.0 / TS_C, 0.0, 0.0])
    exact = w0 * step_response(num, [-1 / TA_C, -1 / TL_C, -1 / TS_C], t[1:] - t[1])
    # skip the first 5 samples: the 5 ms pole is half a sample at 100 Hz
    np.testing.assert_allclose(y[6:], exact[5:], atol=2e-3 * w0)
    # decay from 1 s to 1 s + τL: close to e^-1 (the 80 s adaptation lowers it a little)
    i1, i2 = int(1 * rate), int((1 + TL_C) * rate)
    assert y[i2] / y[i1] == pytest.approx(np.exp(-1), rel=0.15)
    # adaptation: the sensation reverses (after-effect) while the rate is still constant
    assert y[int(60 * rate)] < 0


def test_canal_steady_constant_rate_start_perceives_nothing():
    y = perceived_angular_rate(np.full((1000, 3), 0.2), 100.0)
    np.testing.assert_allclose(y, 0.0, atol=1e-12)


# ---------------------------------------------------------------- discretisation


@pytest.mark.parametrize("rate", [50.0, 100.0, 1000.0])
def test_discrete_matches_continuous_below_tenth_of_nyquist(rate):
    w = np.logspace(-3, np.log10(0.1 * np.pi * rate), 200)  # up to Nyquist/10 [rad/s]
    for sos, (num, den) in (
        (otolith_sos(rate), (K * np.array([TA_O, 1.0]), np.polymul([TL_O, 1], [TS_O, 1]))),
        (canal_sos(rate), ([TA_C * TL_C, 0, 0],
                           np.polymul(np.polymul([TA_C, 1], [TL_C, 1]), [TS_C, 1]))),
    ):
        _, hc = signal.freqs(num, den, worN=w)
        _, hd = signal.sosfreqz(sos, worN=w / rate)  # rad/sample
        # tolerance: 1 % magnitude, 1 degree phase (bilinear warping at Nyquist/10 ≈ 0.8 %)
        np.testing.assert_allclose(np.abs(hd), np.abs(hc), rtol=1e-2)
        dphi = np.angle(hd / hc, deg=True)
        assert np.max(np.abs(dphi)) < 1.0


# ---------------------------------------------------------------- shapes and errors


def test_shapes_and_columns_are_independent():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 3))
    y3 = perceived_specific_force(x, 100.0)
    for i in range(3):
        np.testing.assert_allclose(y3[:, i], perceived_specific_force(x[:, i], 100.0), rtol=1e-12)
    assert perceived_angular_rate(x[:, 0], 100.0).shape == (400,)


@pytest.mark.parametrize("bad", [np.zeros((0,)), np.zeros((3, 3, 3)), np.array([1.0, np.nan])])
def test_bad_input_raises(bad):
    with pytest.raises(InputError):
        perceived_specific_force(bad, 100.0)


def test_bad_rate_raises():
    with pytest.raises(InputError):
        perceived_angular_rate(np.zeros(10), 0.0)
