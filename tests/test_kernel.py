"""The per-sample loop through the engine: blocks vs whole, plain vs compiled, simulator cues
against finite differences of the pose, and the adaptive high-level unit (docs/algorithm.md, docs/conventions.md)
against an independent re-computation of the map look-ups (scipy) and of the factor rules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator
from scipy.spatial.transform import Rotation

from mca_cli.conventions import body_rate_from_euler_rate
from mca_cli.core.engine import Engine, run_drive
from mca_cli.core.kinematics import leg_lengths, leg_velocities
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import (AdaptiveParams, RotationParams, TiltParams, TranslationParams,
                             WashoutConfig)
from testdata import GEOMETRY

G = 9.80665
RATE = 100.0
DT = 1.0 / RATE

CFG = WashoutConfig(
    rate_hz=RATE,
    translation=TranslationParams(scale=(0.5, 0.5, 0.5), limit_mps2=(6.0, 6.0, 4.0), cutoff_hz=0.6,
                                  damping=1.0, first_order_cutoff_hz=0.1),
    tilt=TiltParams(scale=(0.5, 0.5), cutoff_hz=0.5, damping=1.0, rate_limit_radps=math.radians(6.0),
                    angle_limit_rad=math.radians(15.0)),
    rotation=RotationParams(scale=(0.5, 0.5, 0.5), limit_radps=(math.radians(30.0),) * 3, cutoff_hz=0.3,
                            damping=1.0),
    adaptive=AdaptiveParams(mode="latch", scale_translation=True, scale_tilt=True, scale_rotation=True,
                            filter_translation=True, filter_rotation=True, filter_tilt=False,
                            factor_rate_down_per_s=2.0, factor_rate_up_per_s=0.1),
    name="test",
)
# restore mode with a slower fall, so that the rate-down limit is active on the test drive
RESTORE = replace(CFG, adaptive=replace(CFG.adaptive, mode="restore", factor_rate_down_per_s=0.5))
DOWN_R = 0.5


# A hand-made map that starts to scale down at |e| = 0.2 (sooner when moving toward the limit).
MAP_E = np.array([0.0, 0.2, 0.4, 0.7, 1.0])
MAP_V = np.array([-1.0, 0.0, 0.3, 1.0])
MAP_S = np.array([[1.0, 1.0, 1.0, 0.9],
                  [1.0, 1.0, 0.95, 0.8],
                  [0.9, 0.85, 0.75, 0.6],
                  [0.6, 0.55, 0.5, 0.4],
                  [0.3, 0.3, 0.25, 0.2]])
MAP_F = 0.5 + 0.5 * MAP_S
SMAP = ScaleMap("test-map", MAP_E, MAP_V, MAP_S, MAP_F)


def drive(seconds=30.0, strength=1.0):
    """A constructed drive: a big longitudinal manoeuvre, lateral, heave, yaw and roll events,
    then quiet so that the platform comes back to rest."""
    n = int(seconds * RATE)
    t = np.arange(n) * DT
    acc = np.zeros((n, 3))
    om = np.zeros((n, 3))
    acc[:, 0] = 6 * np.sin(2 * np.pi * 0.4 * t) * (t < 4)
    acc[:, 1] = 4 * np.sin(2 * np.pi * 0.7 * t + 1) * ((t > 3) & (t < 8))
    acc[:, 2] = 2 * np.sin(2 * np.pi * 1.1 * t) * ((t > 10) & (t < 14))
    om[:, 2] = 0.6 * np.sin(2 * np.pi * 0.5 * t) * ((t > 5) & (t < 11))
    om[:, 0] = 0.3 * np.sin(2 * np.pi * 0.9 * t) * ((t > 12) & (t < 16))
    return t, strength * acc, strength * om


def replay(cfg=CFG, adaptive=True, seconds=30.0, kernel_name=None, smap=SMAP, scale=1.0, filt=1.0,
           strength=1.0):
    t, acc, om = drive(seconds, strength)
    eng = Engine(GEOMETRY, cfg, smap, adaptive=adaptive, scale=scale, filter_factor=filt,
                 kernel_name=kernel_name)
    return run_drive(eng, t, acc, om), eng


# ------------------------------------------------------------------ independent map look-up


def _rgi(table):
    interp = RegularGridInterpolator((MAP_E, MAP_V), table, method="linear")

    def f(e_abs, v_toward):
        pts = np.stack([np.clip(e_abs, MAP_E[0], MAP_E[-1]), np.clip(v_toward, MAP_V[0], MAP_V[-1])], -1)
        return interp(pts.reshape(-1, 2)).reshape(np.shape(e_abs))

    return f


LOOKUP_S, LOOKUP_F = _rgi(MAP_S), _rgi(MAP_F)


def factors_from_outputs(block):
    """Per-sample, per-actuator map factors from the reported lengths and velocities,
    following docs/algorithm.md: e = (l − l_mid)/(stroke/2), velocity toward the nearer limit."""
    e = (block.lengths_m - 1.25) / 0.2
    toward = np.where(e >= 0, block.velocities_mps, -block.velocities_mps) / 0.5
    return LOOKUP_S(np.abs(e), toward), LOOKUP_F(np.abs(e), toward), np.abs(e)


def follow(targets_fn, start, n, down, up):
    """The applied factor following its target at limited rates (an independent re-statement
    of docs/algorithm.md + the documented factor_rate_*_per_s)."""
    applied = np.empty(n)
    cur = tgt = start
    for k in range(n):
        applied[k] = cur
        tgt = targets_fn(k, tgt)
        cur = max(tgt, cur - down * DT) if tgt < cur else min(tgt, cur + up * DT)
    return applied, tgt


# ------------------------------------------------------------------ (d) blocks vs whole


@pytest.mark.parametrize("adaptive", [True, False])
def test_blocks_equal_whole(adaptive):
    t, acc, om = drive(20.0)
    whole = run_drive(Engine(GEOMETRY, CFG, SMAP, adaptive=adaptive), t, acc, om).block
    eng = Engine(GEOMETRY, CFG, SMAP, adaptive=adaptive)
    rng = np.random.default_rng(2024)
    parts, start = [], 0
    while start < t.size:
        stop = min(t.size, start + int(rng.integers(1, 400)))
        parts.append(eng.step_block(acc[start:stop], om[start:stop]))
        start = stop
    assert len(parts) > 5
    for field in ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "sim_f_mps2",
                  "sim_w_radps"):
        got = np.concatenate([getattr(p, field) for p in parts])
        np.testing.assert_allclose(got, getattr(whole, field), rtol=0, atol=1e-12, err_msg=field)
    np.testing.assert_array_equal(np.concatenate([p.critical for p in parts]), whole.critical)
    if adaptive:
        assert whole.scale.min() < 0.99   # the adaptive unit acted


def test_run_drive_block_size_does_not_matter():
    t, acc, om = drive(12.0)
    a = run_drive(Engine(GEOMETRY, CFG, SMAP, adaptive=True), t, acc, om).block
    b = run_drive(Engine(GEOMETRY, CFG, SMAP, adaptive=True), t, acc, om, block_samples=137).block
    np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.scale, a.scale, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ (e) plain vs compiled


@pytest.mark.parametrize("cfg", [CFG, RESTORE], ids=["latch", "restore"])
def test_plain_and_compiled_kernels_agree(cfg):
    fast, _ = replay(cfg, seconds=30.0, kernel_name="fast")
    plain, _ = replay(cfg, seconds=30.0, kernel_name="plain")
    assert fast.block.scale.min() < 0.9    # the adaptive unit acts on this drive
    for field in ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "sim_f_mps2",
                  "sim_w_radps"):
        np.testing.assert_allclose(getattr(plain.block, field), getattr(fast.block, field),
                                   rtol=0, atol=1e-9, err_msg=field)
    np.testing.assert_array_equal(plain.block.critical, fast.block.critical)


# ------------------------------------------------------------------ (f) cues from the pose


def _smooth_drive(seconds=20.0):
    n = int(seconds * RATE)
    t = np.arange(n) * DT
    x = np.clip(t / 3.0, 0, 1)
    ramp = x ** 3 * (10 - 15 * x + 6 * x ** 2)   # smooth start: C² 'smootherstep' from 0 to 1
    # tilt stays below its rate limit (the rate-limited tilt has corners where finite
    # differences are not accurate)
    acc = np.stack([1.2 * np.sin(2 * np.pi * 0.3 * t), 1.0 * np.sin(2 * np.pi * 0.45 * t + 0.5),
                    1.0 * np.sin(2 * np.pi * 0.7 * t + 1.0)], axis=1) * ramp[:, None]
    om = np.stack([0.15 * np.sin(2 * np.pi * 0.5 * t + 0.2), 0.1 * np.sin(2 * np.pi * 0.35 * t),
                   0.3 * np.sin(2 * np.pi * 0.25 * t + 2.0)], axis=1) * ramp[:, None]
    return t, acc, om


def test_sim_specific_force_is_rotated_pose_acceleration_minus_gravity():
    t, acc, om = _smooth_drive()
    b = run_drive(Engine(GEOMETRY, CFG, SMAP, adaptive=False), t, acc, om).block
    pos = b.pose[:, :3]
    a_p = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / DT ** 2          # central 2nd difference
    rot = Rotation.from_euler("ZYX", b.pose[1:-1, [5, 4, 3]]).as_matrix()
    f_ref = np.einsum("nji,nj->ni", rot, a_p - np.array([0.0, 0.0, -G]))   # Rᵀ(a_p − g_vec)
    err = np.abs(b.sim_f_mps2[1:-1] - f_ref)
    # With trapezoidal integration the second difference of p is (a₋₁ + 2a₀ + a₊₁)/4, which
    # differs from a₀ by ≈ T²/4·ä ≈ T²/4·ω²|a| ≈ 1.4e-4 m/s² for 0.7 Hz at 0.28 m/s².
    assert np.max(np.abs(a_p)) > 0.15 and np.max(np.abs(b.pose[:, 3:5])) > 0.02
    assert np.max(err) < 5e-4


def _body_rate_error(cfg, acc, om):
    b = run_drive(Engine(GEOMETRY, cfg, SMAP, adaptive=False), np.arange(acc.shape[0]) * DT, acc, om).block
    ang = b.pose[:, 3:]
    rate = (ang[2:] - ang[:-2]) / (2 * DT)                        # central differences
    w_ref = body_rate_from_euler_rate(ang[1:-1, 0], ang[1:-1, 1], rate)
    ang_acc = (ang[2:] - 2 * ang[1:-1] + ang[:-2]) / DT ** 2
    return np.abs(b.sim_w_radps[1:-1] - w_ref), np.max(np.abs(w_ref)), np.max(np.abs(ang_acc))


def test_sim_angular_rate_is_body_rate_of_pose_angles_rotation_path():
    t, acc, om = _smooth_drive()
    cfg = replace(CFG, tilt=replace(CFG.tilt, scale=(0.0, 0.0)))
    err, peak, _ = _body_rate_error(cfg, acc, om)
    assert peak > 0.05
    # trapezoidal angles: the central difference is (ṙ₋₁ + 2ṙ₀ + ṙ₊₁)/4, within ~1e-5 of ṙ₀
    assert np.max(err) < 5e-5


def test_sim_angular_rate_is_body_rate_of_pose_angles_with_tilt():
    t, acc, om = _smooth_drive()
    err, peak, ang_acc = _body_rate_error(CFG, acc, om)
    assert peak > 0.1
    # The tilt part of sim_w is the one-sample backward difference of the rate-limited tilt
    # angle, i.e. the rate half a sample earlier: against central differences that is an
    # error of T/2·|θ̈| (≈ 1e-3 rad/s here); anything else (a wrong sign, a wrong frame, a
    # wrong transform) would be of the order of the rate itself (0.1 rad/s).
    assert np.max(err) < 0.5 * DT * ang_acc * 1.05 + 5e-5


def test_reported_lengths_and_velocities_match_kinematics_of_reported_pose():
    t, acc, om = _smooth_drive(10.0)
    b = run_drive(Engine(GEOMETRY, CFG, SMAP, adaptive=True), t, acc, om).block
    # hand-written rather than the kernel's inline loop: kinematics.leg_lengths of the pose
    np.testing.assert_allclose(b.lengths_m, leg_lengths(b.pose, GEOMETRY), rtol=0, atol=1e-12)
    # leg velocities: finite difference of the lengths
    fd = (b.lengths_m[2:] - b.lengths_m[:-2]) / (2 * DT)
    assert np.max(np.abs(fd)) > 0.05
    np.testing.assert_allclose(b.velocities_mps[1:-1], fd, rtol=0, atol=2e-3)
    # and the analytic form with the base-frame rate R·ω_body
    ang = b.pose[:, 3:]
    vel = np.gradient(b.pose[:, :3], DT, axis=0)
    rot = Rotation.from_euler("ZYX", ang[:, ::-1]).as_matrix()
    w_base = np.einsum("nij,nj->ni", rot, b.sim_w_radps)
    np.testing.assert_allclose(leg_velocities(b.pose, vel, w_base, GEOMETRY)[1:-1], b.velocities_mps[1:-1],
                               rtol=0, atol=2e-3)


# ------------------------------------------------------------------ 5. adaptive unit


def test_latch_scale_is_monotone_and_latches_the_minimum_map_factor():
    res, eng = replay(CFG)
    b = res.block
    assert np.all(np.diff(b.scale) <= 0.0)
    assert np.all(np.diff(b.filter_factor) <= 0.0)
    fs, ff, _ = factors_from_outputs(b)
    fmin = fs.min(axis=1)
    assert fmin.min() < 0.8                 # the drive reaches well into the map
    assert res.latched[0] == pytest.approx(fmin.min(), abs=1e-12)
    assert res.latched[1] == pytest.approx(ff.min(axis=1).min(), abs=1e-12)
    # long quiet end: the applied factor has reached the latched one and stays there
    assert b.scale[-1] == pytest.approx(fmin.min(), abs=1e-12)
    assert res.scale_final == pytest.approx(fmin.min(), abs=1e-12)
    # the applied factor never falls faster than factor_rate_down_per_s
    assert np.min(np.diff(b.scale)) >= -2.0 * DT - 1e-12
    # exactly the rule: target = running min of the map factor, applied follows at ≤ 2/s
    exp, _ = follow(lambda k, tgt: min(tgt, fmin[k]), 1.0, b.scale.size, 2.0, 0.1)
    np.testing.assert_allclose(b.scale, exp, rtol=0, atol=1e-12)


def test_restore_returns_toward_one_at_the_configured_rate():
    res, _ = replay(RESTORE, seconds=30.0)
    b = res.block
    fs, ff, _ = factors_from_outputs(b)
    fmin = fs.min(axis=1)
    d = np.diff(b.scale)
    assert b.scale.min() < 0.8
    # never faster than the configured rates, either way
    assert d.min() >= -DOWN_R * DT - 1e-12
    assert d.max() <= 0.1 * DT + 1e-12
    # the rate-down limit is reached somewhere (so the bound above is a real check)
    assert d.min() == pytest.approx(-DOWN_R * DT, abs=1e-12)
    # after each event (the map factor back up) the factor climbs back toward 1 at exactly
    # factor_rate_up_per_s = 0.1 /s wherever the map would allow more than that
    limited_up = fmin[:-1] >= b.scale[:-1] + 0.1 * DT
    assert limited_up.sum() > 100
    np.testing.assert_allclose(d[limited_up], 0.1 * DT, rtol=0, atol=1e-12)
    # and where the map allows less, it follows the map (never overshoots it)
    partial = (fmin[:-1] > b.scale[:-1]) & ~limited_up
    np.testing.assert_allclose(b.scale[1:][partial], fmin[:-1][partial], rtol=0, atol=1e-12)
    # the same rule, sample by sample: target = min(start, map factor now)
    exp, _ = follow(lambda k, tgt: min(1.0, fmin[k]), 1.0, b.scale.size, DOWN_R, 0.1)
    np.testing.assert_allclose(b.scale, exp, rtol=0, atol=1e-12)
    expf, _ = follow(lambda k, tgt: min(1.0, ff.min(axis=1)[k]), 1.0, b.scale.size, DOWN_R, 0.1)
    np.testing.assert_allclose(b.filter_factor, expf, rtol=0, atol=1e-12)


def test_restore_comes_back_to_one_after_the_event():
    res, _ = replay(RESTORE, seconds=40.0)
    b = res.block
    assert b.scale.min() < 0.8
    assert b.scale[-1] == pytest.approx(1.0, abs=1e-12)
    assert res.latched[0] == pytest.approx(1.0, abs=1e-12)


def test_critical_actuator_has_the_smallest_map_factor():
    res, _ = replay(CFG, seconds=20.0)
    b = res.block
    fs, _, e = factors_from_outputs(b)
    rows = np.arange(b.critical.size)
    assert np.all((b.critical >= 0) & (b.critical < 6))
    np.testing.assert_allclose(fs[rows, b.critical], fs.min(axis=1), rtol=0, atol=1e-12)
    # where one actuator is clearly the most critical, it is the one reported
    srt = np.sort(fs, axis=1)
    clear = srt[:, 1] - srt[:, 0] > 1e-6
    assert clear.sum() > 100
    np.testing.assert_array_equal(b.critical[clear], np.argmin(fs, axis=1)[clear])


def test_critical_actuator_in_the_flat_region_is_the_largest_excursion():
    # where every factor is 1 (no actuator in the corridor) the critical actuator is the one
    # with the largest excursion: that is what Figure 5 plots
    res, _ = replay(CFG, seconds=20.0, strength=0.3)
    b = res.block
    fs, _, e = factors_from_outputs(b)
    flat = np.all(fs == 1.0, axis=1) & (np.max(e, axis=1) > 1e-3)
    srt = np.sort(e, axis=1)
    flat &= srt[:, -1] - srt[:, -2] > 1e-9
    assert flat.sum() > 200
    np.testing.assert_array_equal(b.critical[flat], np.argmax(e, axis=1)[flat])


@pytest.mark.parametrize("start", [1.0, 0.8])
def test_adaptation_off_keeps_the_start_value(start):
    res, _ = replay(CFG, adaptive=False, scale=start, filt=start)
    np.testing.assert_array_equal(res.block.scale, start)
    np.testing.assert_array_equal(res.block.filter_factor, start)
    assert res.latched == (start, start)


def test_classical_critical_is_largest_excursion():
    res, _ = replay(CFG, adaptive=False, seconds=15.0)
    e = np.abs(res.block.lengths_m - 1.25) / 0.2
    # the largest |e|, legs within 1e-12 of each other tying to the first (at rest all six do)
    chosen = e[np.arange(e.shape[0]), res.block.critical]
    assert np.all(chosen >= e.max(axis=1) - 1e-12)
    ahead = np.arange(6)[None, :] < res.block.critical[:, None]
    assert not np.any(ahead & (e >= chosen[:, None] + 1e-12))
    moving = e.max(axis=1) - np.sort(e, axis=1)[:, -2] > 1e-9   # one clear largest
    assert moving.mean() > 0.75   # the drive's start is at rest
    np.testing.assert_array_equal(res.block.critical[moving], np.argmax(e, axis=1)[moving])


def test_latched_start_scales_the_cues():
    # starting from a latched factor s scales the translation input by s: in the linear
    # range (soft limit negligible) the platform position scales by s exactly
    t = np.arange(1500) * DT
    acc = np.zeros((t.size, 3))
    acc[:, 0] = 0.05 * np.sin(2 * np.pi * 0.5 * t)
    flat = ScaleMap("flat", np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.ones((2, 2)), np.ones((2, 2)))
    cfg = replace(CFG, adaptive=replace(CFG.adaptive, filter_translation=False))
    full = run_drive(Engine(GEOMETRY, cfg, flat, adaptive=True), t, acc, np.zeros_like(acc)).block
    half = run_drive(Engine(GEOMETRY, cfg, flat, adaptive=True, scale=0.5), t, acc, np.zeros_like(acc)).block
    np.testing.assert_array_equal(half.scale, 0.5)
    np.testing.assert_allclose(half.pose[:, 0], 0.5 * full.pose[:, 0], rtol=0, atol=1e-7)


FLAT = ScaleMap("flat", np.array([0.0, 1.0]), np.array([-1.0, 1.0]), np.ones((2, 2)), np.ones((2, 2)))


@pytest.mark.parametrize("scale_tilt", [True, False])
def test_scale_factor_multiplies_the_tilt_input_when_switched_on(scale_tilt):
    n = int(30 * RATE)
    acc = np.zeros((n, 3))
    acc[100:, 0] = -4.0
    cfg = replace(CFG, adaptive=replace(CFG.adaptive, scale_tilt=scale_tilt))
    eng = Engine(GEOMETRY, cfg, FLAT, adaptive=True, scale=0.5)
    b = run_drive(eng, np.arange(n) * DT, acc, np.zeros_like(acc)).block
    np.testing.assert_array_equal(b.scale, 0.5)
    # by hand: tilt input 0.5 (tilt scale) · s · 4 m/s², pitch = asin(that/g)
    f = 0.5 * (0.5 if scale_tilt else 1.0) * 4.0
    assert b.pose[-1, 4] == pytest.approx(math.asin(f / G), abs=1e-6)
    assert b.sim_f_mps2[-1, 0] == pytest.approx(-f, abs=1e-4)


@pytest.mark.parametrize("freq", [0.3, 1.0])
def test_filter_factor_divides_the_translation_cutoffs(freq):
    # filter factor c = 0.5: the high-pass corners become ω/c and ω_b/c (faster washout)
    c = 0.5
    t = np.arange(int((40 + 20) * RATE)) * DT
    acc = np.zeros((t.size, 3))
    acc[:, 0] = 0.1 * np.sin(2 * np.pi * freq * t)
    cfg = replace(CFG, tilt=replace(CFG.tilt, scale=(0.0, 0.0)))
    b = run_drive(Engine(GEOMETRY, cfg, FLAT, adaptive=True, filter_factor=c), t, acc, np.zeros_like(acc)).block
    np.testing.assert_array_equal(b.filter_factor, c)
    fit = slice(int(40 * RATE), None)
    w_t = 2 * np.pi * freq
    m = np.stack([np.sin(w_t * t[fit]), np.cos(w_t * t[fit]), np.ones(t[fit].size)], axis=1)
    (a, bb, _), *_ = np.linalg.lstsq(m, b.sim_f_mps2[fit, 0], rcond=None)
    h = complex(a, bb) / 0.1
    s = 2j * np.pi * freq
    w, wb = 2 * np.pi * 0.6 / c, 2 * np.pi * 0.1 / c
    expected = 0.5 * s ** 2 / (s ** 2 + 2 * w * s + w ** 2) * s / (s + wb)
    assert abs(h) == pytest.approx(abs(expected), rel=0.01)
    assert abs(np.angle(h / expected)) < math.radians(0.5)


def test_rotation_path_reproduces_the_high_passed_body_rate():
    # docs/algorithm.md, rotational path: the scaled, limited body rate is high-passed, then turned into Euler rates
    # and integrated; the platform's body rate must therefore be the high-passed rate itself
    # (scipy's bilinear s²/(s²+2ζωs+ω²) here), even at large angles where Euler rates and
    # body rates differ. The kernel evaluates the Euler-rate transform at the previous
    # sample's angles: an error of order T·|ω|² ≈ 1e-3 rad/s.
    from scipy import signal

    n = 2000
    t = np.arange(n) * DT
    x = np.clip(t / 3.0, 0, 1)
    ramp = x ** 3 * (10 - 15 * x + 6 * x ** 2)
    om = np.stack([0.8 * np.sin(2 * np.pi * 0.3 * t), 0.9 * np.sin(2 * np.pi * 0.25 * t + 1),
                   1.0 * np.sin(2 * np.pi * 0.2 * t + 2)], axis=1) * ramp[:, None]
    cfg = replace(CFG, tilt=replace(CFG.tilt, scale=(0.0, 0.0)),
                  rotation=replace(CFG.rotation, scale=(1.0, 1.0, 1.0)))
    b = run_drive(Engine(GEOMETRY, cfg, FLAT, adaptive=False), t, np.zeros((n, 3)), om).block
    w = 2 * np.pi * cfg.rotation.cutoff_hz
    num, den, _ = signal.cont2discrete(([1.0, 0.0, 0.0], [1.0, 2 * w, w * w]), DT, method="bilinear")
    lim = cfg.rotation.limit_radps[0]
    u = om / np.sqrt(1.0 + (om / lim) ** 2)
    ref = np.stack([signal.lfilter(np.ravel(num), np.ravel(den), u[:, i]) for i in range(3)], axis=1)
    assert np.max(np.abs(b.pose[:, 3:5])) > 0.15     # angles where Euler ≠ body rates by ~2 %
    np.testing.assert_allclose(b.sim_w_radps, ref, rtol=0, atol=2e-3)
