"""The classical washout (docs/algorithm.md) through the engine, against the continuous transfer
functions, their bilinear (Tustin) discretisation computed by scipy, and steady states
derived by hand from the conventions of docs/conventions.md."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from mca_cli.core.engine import Engine, run_drive
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import (AdaptiveParams, RotationParams, TiltParams, TranslationParams,
                             WashoutConfig)
from testdata import GEOMETRY

G = 9.80665
RATE = 100.0
DT = 1.0 / RATE

# Every parameter spelled out, so that the tests do not depend on the shipped defaults.
T_SCALE, T_LIMIT, T_FC, T_ZETA, T_FB = 0.5, 6.0, 0.6, 1.0, 0.1
K_SCALE, K_FC, K_ZETA, K_RATE, K_ANGLE = 0.5, 0.5, 1.0, math.radians(6.0), math.radians(15.0)
R_SCALE, R_LIMIT, R_FC, R_ZETA = 0.5, math.radians(30.0), 0.3, 1.0

CFG = WashoutConfig(
    rate_hz=RATE,
    translation=TranslationParams(scale=(T_SCALE,) * 3, limit_mps2=(T_LIMIT, T_LIMIT, 4.0),
                                  cutoff_hz=T_FC, damping=T_ZETA, first_order_cutoff_hz=T_FB),
    tilt=TiltParams(scale=(K_SCALE, K_SCALE), cutoff_hz=K_FC, damping=K_ZETA,
                    rate_limit_radps=K_RATE, angle_limit_rad=K_ANGLE),
    rotation=RotationParams(scale=(R_SCALE,) * 3, limit_radps=(R_LIMIT,) * 3, cutoff_hz=R_FC,
                            damping=R_ZETA),
    adaptive=AdaptiveParams(),
    name="test",
)


ONES_MAP = ScaleMap("ones", np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.ones((2, 2)), np.ones((2, 2)))


def no_tilt(cfg=CFG):
    return replace(cfg, tilt=replace(cfg.tilt, scale=(0.0, 0.0)))


def replay(acc, om=None, cfg=CFG, kernel_name=None):
    n = acc.shape[0]
    om = np.zeros((n, 3)) if om is None else om
    eng = Engine(GEOMETRY, cfg, ONES_MAP, adaptive=False, kernel_name=kernel_name)
    return run_drive(eng, np.arange(n) * DT, acc, om)


def soft(u, lim):
    """docs/algorithm.md: the soft limit u/sqrt(1+(u/L)²) of a scaled input."""
    return u / np.sqrt(1.0 + (u / lim) ** 2)


def hp_translation_acc(s, w=2 * np.pi * T_FC, zeta=T_ZETA, wb=2 * np.pi * T_FB):
    """Continuous s²/(s²+2ζωs+ω²)·s/(s+ω_b): scaled specific force → platform acceleration."""
    return s ** 2 / (s ** 2 + 2 * zeta * w * s + w ** 2) * s / (s + wb)


def hp_rotation_angle(s, w=2 * np.pi * R_FC, zeta=R_ZETA):
    """Continuous s/(s²+2ζωs+ω²): scaled angular rate → angle."""
    return s / (s ** 2 + 2 * zeta * w * s + w ** 2)


def lp_tilt(s, w=2 * np.pi * K_FC, zeta=K_ZETA):
    return w ** 2 / (s ** 2 + 2 * zeta * w * s + w ** 2)


def sine_drive(freq, settle_s=40.0, periods=None):
    periods = periods or max(2, int(math.ceil(20.0 * freq)))
    n_settle = int(settle_s * RATE)
    n_fit = int(round(periods / freq * RATE))
    t = np.arange(n_settle + n_fit) * DT
    return t, slice(n_settle, n_settle + n_fit)


def complex_amplitude(y, t, freq):
    """Least-squares a·sin + b·cos + c on whole periods → a + ib (= H for a unit sine in)."""
    w = 2 * np.pi * freq
    m = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (a, b, _), *_ = np.linalg.lstsq(m, y, rcond=None)
    return complex(a, b)


def assert_response(measured, expected, rel=0.01, deg=0.5):
    assert abs(measured) == pytest.approx(abs(expected), rel=rel)
    dphi = math.degrees(np.angle(measured / expected))
    assert abs(dphi) < deg, f"phase off by {dphi:.2f} deg"


# ------------------------------------------------------------------ (a) frequency response


@pytest.mark.parametrize("axis, amp", [(0, 0.1), (1, 0.1), (2, 0.06)])
@pytest.mark.parametrize("freq", [0.1, 0.3, 0.6, 1.5, 4.0])
def test_translation_frequency_response(axis, amp, freq):
    t, fit = sine_drive(freq)
    acc = np.zeros((t.size, 3))
    acc[:, axis] = amp * np.sin(2 * np.pi * freq * t)
    lim = (T_LIMIT, T_LIMIT, 4.0)[axis]
    assert T_SCALE * amp / lim < 0.01          # the soft limit is linear to < 1e-4 here
    res = replay(acc, cfg=no_tilt())
    b = res.block
    assert np.max(np.abs(b.pose[:, 3:])) == 0.0   # no tilt, no rotation: R = I
    # with R = I the simulator specific force is a_p − g_vec: sim_fz carries +g
    a_p = b.sim_f_mps2[:, axis] - (G if axis == 2 else 0.0)
    h = complex_amplitude(a_p[fit], t[fit], freq) / amp
    assert_response(h, T_SCALE * hp_translation_acc(2j * np.pi * freq))
    # position = acceleration / (jω)²; the trapezoidal double integration warps this by
    # (ωT/2)²/tan²(ωT/2) ≈ 1 − (ωT)²/6: 1 % at 4 Hz
    hp = complex_amplitude(b.pose[fit, axis], t[fit], freq) / amp
    assert_response(hp, T_SCALE * hp_translation_acc(2j * np.pi * freq) / (2j * np.pi * freq) ** 2,
                    rel=0.03, deg=1.0)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("freq", [0.05, 0.3, 1.0, 3.0])
def test_rotation_frequency_response(axis, freq):
    amp = 0.01   # scaled rate 0.005 rad/s: u/L < 0.01
    t, fit = sine_drive(freq)
    om = np.zeros((t.size, 3))
    om[:, axis] = amp * np.sin(2 * np.pi * freq * t)
    res = replay(np.zeros((t.size, 3)), om)
    angle = res.block.pose[:, 3 + axis]
    h = complex_amplitude(angle[fit], t[fit], freq) / amp
    assert_response(h, R_SCALE * hp_rotation_angle(2j * np.pi * freq))
    # no translation from a pure rotation input
    assert np.max(np.abs(res.block.pose[:, :3])) == 0.0


@pytest.mark.parametrize("channel", ["pitch", "roll"])
@pytest.mark.parametrize("freq", [0.1, 0.3, 0.6, 1.0, 2.0])
def test_tilt_low_pass_frequency_response(channel, freq):
    amp = 0.5
    t, fit = sine_drive(freq)
    acc = np.zeros((t.size, 3))
    col = 0 if channel == "pitch" else 1
    acc[:, col] = amp * np.sin(2 * np.pi * freq * t)
    cfg = replace(CFG, translation=replace(CFG.translation, scale=(0.0, 0.0, 0.0)))
    res = replay(acc, cfg=cfg)
    angle = res.block.pose[:, 4 if channel == "pitch" else 3]
    assert np.max(np.abs(np.diff(angle))) / DT < 0.8 * K_RATE   # the rate limit is not active
    # pitch = −asin(LP(k f_x)/g), roll = +asin(LP(k f_y)/g); asin ≈ identity here (|x| < 0.026)
    sign = -1.0 if channel == "pitch" else 1.0
    h = complex_amplitude(angle[fit], t[fit], freq) / amp
    assert_response(h, sign * K_SCALE / G * lp_tilt(2j * np.pi * freq))


# ------------------------------------------------------------------ (a) exact Tustin
#
# The kernel integrates the filters' state equations ẋ = Ax + Bu with the trapezoidal rule
# x₁ = x₀ + (T/2)(A(x₀+x₁) + B(u₀+u₁)). Taking z-transforms, (z−1)X = (T/2)(z+1)(AX + BU),
# i.e. (sI − A)X = BU with s = (2/T)(z−1)/(z+1): exactly the bilinear (Tustin) transform of
# the continuous system. With zero initial state (and u₋₁ = 0) the engine output must
# therefore equal scipy's bilinear discretisation run through lfilter, up to round-off.


def _tustin(num, den):
    numd, dend, _ = signal.cont2discrete((num, den), DT, method="bilinear")
    return np.ravel(numd), np.ravel(dend)


def _smooth_random(rng, n, sigma, taps=15):
    x = rng.normal(0.0, sigma, n + taps)
    return np.convolve(x, np.ones(taps) / taps, mode="valid")[:n]


@pytest.mark.parametrize("fb_hz", [T_FB, 0.0])
def test_translation_equals_bilinear_transform(fb_hz):
    rng = np.random.default_rng(42)
    n = 600
    acc = np.zeros((n, 3))
    acc[:, 0] = rng.normal(0.0, 3.0, n)       # large enough that the soft limit bends it
    cfg = no_tilt(replace(CFG, translation=replace(CFG.translation, first_order_cutoff_hz=fb_hz)))
    res = replay(acc, cfg=cfg)
    u = soft(T_SCALE * acc[:, 0], T_LIMIT)
    w, zeta, wb = 2 * np.pi * T_FC, T_ZETA, 2 * np.pi * fb_hz
    den = np.polymul([1.0, wb], [1.0, 2 * zeta * w, w * w])
    # position: s/((s+ω_b)(s²+2ζωs+ω²)) of u; acceleration: s³/(…)
    x_ref = signal.lfilter(*_tustin([1.0, 0.0], den), u)
    a_ref = signal.lfilter(*_tustin([1.0, 0.0, 0.0, 0.0], den), u)
    assert np.max(np.abs(x_ref)) > 1e-3
    np.testing.assert_allclose(res.block.pose[:, 0], x_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.block.sim_f_mps2[:, 0], a_ref, rtol=0, atol=1e-9)
    # dlsim on the state-space form gives the same (a second discretisation route)
    sys_d = signal.cont2discrete(signal.tf2ss([1.0, 0.0], den), DT, method="bilinear")
    _, x_ss, _ = signal.dlsim(sys_d[:4] + (DT,), u)
    np.testing.assert_allclose(res.block.pose[:, 0], np.ravel(x_ss), rtol=0, atol=1e-9)


def test_rotation_equals_bilinear_transform():
    rng = np.random.default_rng(7)
    n = 600
    om = np.zeros((n, 3))
    om[:, 0] = rng.normal(0.0, 0.8, n)         # scaled 0.4 rad/s vs limit 0.52: soft limit bends
    res = replay(np.zeros((n, 3)), om)
    u = soft(R_SCALE * om[:, 0], R_LIMIT)
    w, zeta = 2 * np.pi * R_FC, R_ZETA
    # With only a roll rate the Euler-rate transform is the identity (pitch stays 0), so the
    # roll angle is s/(s²+2ζωs+ω²) of u exactly, at any amplitude.
    ref = signal.lfilter(*_tustin([1.0, 0.0], [1.0, 2 * zeta * w, w * w]), u)
    np.testing.assert_allclose(res.block.pose[:, 3], ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.block.pose[:, 4:], 0.0, atol=0)


def test_tilt_equals_bilinear_low_pass_then_asin():
    rng = np.random.default_rng(9)
    n = 800
    acc = np.zeros((n, 3))
    acc[:, 0] = _smooth_random(rng, n, 4.0)
    acc[:, 1] = _smooth_random(rng, n, 4.0)
    cfg = replace(CFG, translation=replace(CFG.translation, scale=(0.0, 0.0, 0.0)),
                  tilt=replace(CFG.tilt, rate_limit_radps=10.0))   # rate limit out of the way
    res = replay(acc, cfg=cfg)
    w, zeta = 2 * np.pi * K_FC, K_ZETA
    lp = _tustin([w * w], [1.0, 2 * zeta * w, w * w])
    fx = signal.lfilter(*lp, K_SCALE * acc[:, 0])
    fy = signal.lfilter(*lp, K_SCALE * acc[:, 1])
    pitch = np.clip(-np.arcsin(fx / G), -K_ANGLE, K_ANGLE)
    roll = np.clip(np.arcsin(fy / G), -K_ANGLE, K_ANGLE)
    assert np.max(np.abs(np.diff(pitch))) / DT < 10.0
    assert np.max(np.abs(pitch)) > 0.01
    np.testing.assert_allclose(res.block.pose[:, 4], pitch, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.block.pose[:, 3], roll, rtol=0, atol=1e-9)


# ------------------------------------------------------------------ (b) sustained cues


def _step(n, start, value):
    x = np.zeros(n)
    x[start:] = value
    return x


def test_sustained_braking_washes_out_and_is_carried_by_pitch():
    n = int(40 * RATE)
    acc = np.zeros((n, 3))
    acc[:, 0] = _step(n, 100, -4.0)       # braking at 4 m/s² from t = 1 s
    res = replay(acc)
    b = res.block
    # position back at neutral (only washout poles, slowest 0.1 Hz: e^(−0.63·39) ≈ 2e−11)
    assert np.all(np.abs(b.pose[-int(10 * RATE):, :3]) < 1e-3)
    # the onset moved the platform (the test is not trivially at rest)
    assert np.min(b.pose[:, 0]) < -0.01
    # By hand: scaled f_x = 0.5·(−4) = −2 m/s²; pitch = −asin(f_x/g) = asin(2/9.80665)
    #   = asin(0.203943) ≈ x + x³/6 + 3x⁵/40 = 0.205384 rad (11.77 deg, within the 15 deg
    #   limit), nose down.
    assert math.asin(2.0 / G) == pytest.approx(0.205384, abs=1e-6)
    assert b.pose[-1, 4] > 0
    assert b.pose[-1, 4] == pytest.approx(0.205384, abs=1e-5)
    assert np.all(np.abs(b.pose[-1, [3, 5]]) < 1e-12)
    # Gravity in a nose-down platform: f = Rᵀ(0, 0, g) = (−g sin θ, 0, g cos θ)
    #   = (−2.0, 0, sqrt(g² − 4)) = (−2.0, 0, 9.60054) m/s²: the scaled vehicle cue.
    assert b.sim_f_mps2[-1, 0] == pytest.approx(-2.0, abs=1e-4)
    assert b.sim_f_mps2[-1, 1] == pytest.approx(0.0, abs=1e-9)
    assert b.sim_f_mps2[-1, 2] == pytest.approx(math.sqrt(G ** 2 - 4.0), abs=1e-4)
    # the onset cue has the braking sign from the first sample of the step on
    assert np.all(b.sim_f_mps2[100:150, 0] < 0)


def test_sustained_left_acceleration_is_carried_by_roll():
    n = int(40 * RATE)
    acc = np.zeros((n, 3))
    acc[:, 1] = _step(n, 100, 3.0)        # 3 m/s² to the left
    res = replay(acc)
    b = res.block
    assert np.all(np.abs(b.pose[-int(10 * RATE):, :3]) < 1e-3)
    # By hand: f_y = 0.5·3 = 1.5 m/s², roll = asin(1.5/g) = asin(0.152957) ≈ 0.153560 rad > 0:
    # right side down, so gravity has a +y (left) component in the platform frame.
    assert math.asin(1.5 / G) == pytest.approx(0.153560, abs=1e-6)
    assert b.pose[-1, 3] == pytest.approx(0.153560, abs=1e-5)
    assert b.pose[-1, 3] > 0
    # f = Rᵀ(0,0,g) for roll φ = (0, g sin φ, g cos φ) = (0, 1.5, sqrt(g² − 2.25))
    assert b.sim_f_mps2[-1, 1] == pytest.approx(1.5, abs=1e-4)
    assert b.sim_f_mps2[-1, 0] == pytest.approx(0.0, abs=1e-9)
    assert b.sim_f_mps2[-1, 2] == pytest.approx(math.sqrt(G ** 2 - 2.25), abs=1e-4)


# ------------------------------------------------------------------ (c) tilt limits


def _harsh(rng, n):
    """Steps of random size (up to ±15 m/s², beyond g once scaled by 1) at random instants."""
    acc = np.zeros((n, 3))
    k = 0
    while k < n:
        length = int(rng.integers(20, 300))
        acc[k:k + length, 0] = rng.uniform(-15, 15)
        acc[k:k + length, 1] = rng.uniform(-15, 15)
        k += length
    return acc


@pytest.mark.parametrize("tilt_scale", [0.5, 1.0])
def test_tilt_rate_and_angle_never_exceed_limits(tilt_scale):
    rng = np.random.default_rng(123)
    n = 6000
    acc = _harsh(rng, n)
    cfg = replace(CFG, tilt=replace(CFG.tilt, scale=(tilt_scale, tilt_scale)))
    res = replay(acc, cfg=cfg)
    for col in (3, 4):     # roll, pitch: pure tilt here (no rotation input)
        ang = res.block.pose[:, col]
        rate = np.abs(np.diff(np.concatenate([[0.0], ang]))) / DT
        assert np.max(rate) <= K_RATE + 1e-12
        assert np.max(np.abs(ang)) <= K_ANGLE + 1e-12
        # the input is harsh enough that both limits are reached
        assert np.max(rate) == pytest.approx(K_RATE, rel=1e-9)
        assert np.max(np.abs(ang)) == pytest.approx(K_ANGLE, rel=1e-9)
    assert np.all(np.isfinite(res.block.sim_f_mps2))


def test_washout_yaml_round_trip_keeps_round_degrees():
    """What `mca tune` writes reads back as the same config, with 6° written as 6.0."""
    from mca_cli.config.washout import WashoutConfig, washout_from_mapping, washout_to_mapping

    cfg = WashoutConfig()
    data = washout_to_mapping(cfg)
    assert data["tilt"]["rate_limit_degps"] == 6.0 and data["rotation"]["limit_degps"] == [20.0] * 3
    back = washout_from_mapping(data, "round-trip")
    assert back.tilt == cfg.tilt and back.rotation == cfg.rotation and back.translation == cfg.translation
