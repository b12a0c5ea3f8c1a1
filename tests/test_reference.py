"""The compiled kernel against the straightforward per-sample reference (tests/reference.py),
a second implementation of the MCA: same traces to 1e-9 and the same critical actuator, on a
real-track lap and on the adaptive unit's variants. The reference's filters are held to
scipy's bilinear transform of their transfer functions."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

import reference
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive
from mca_cli.core.engine import Engine
from mca_cli.config.loaded_setup import load_setup
from synthetic import synthetic_motion

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "sim_f_mps2", "sim_w_radps")


def both(setup, acc, om, *, adaptive, start=(1.0, 1.0), blocks=1):
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=start[0],
                 filter_factor=start[1])
    n = acc.shape[0]
    cuts = np.linspace(0, n, blocks + 1).astype(int)
    parts = [eng.step_block(acc[a:b], om[a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    fast = {f: np.concatenate([getattr(p, f) for p in parts]) for f in FIELDS + ("critical",)}
    ref, latched = reference.replay(setup.geometry, setup.washout, setup.map, acc, om, adaptive=adaptive,
                                    scale=start[0], filter_factor=start[1])
    return fast, ref, eng.latched, latched


def assert_same(fast, ref, latched_fast, latched_ref):
    for f in FIELDS:
        np.testing.assert_allclose(fast[f], getattr(ref, f), rtol=0, atol=1e-9, err_msg=f)
    np.testing.assert_array_equal(fast["critical"], ref.critical)
    np.testing.assert_allclose(latched_fast, latched_ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("adaptive", [True, False])
def test_monza_lap_equals_reference(adaptive):
    """The Monza lap's first 40 s: in the first chicane classical leaves the stroke (at 13.9 s)
    and the adaptive MCA lowers its factor to its lowest of the lap and gives it back, every
    actuator critical in turn; the shipped map reads the exit's reach. (The reference takes
    1.5 ms a sample: the whole lap took 35 s.)"""
    setup = load_setup()
    assert setup.map.exit_reach
    d = resample_drive(read_drive(ROOT / "sample_drives" / "monza_qss_lap.csv"), setup.washout.rate_hz)
    acc, om = d.accel_mps2[:4000], d.omega_radps[:4000]
    fast, ref, lf, lr = both(setup, acc, om, adaptive=adaptive, blocks=3)
    if adaptive:
        assert ref.scale.min() < 0.5 and np.unique(ref.critical).size == 6  # the unit acted
        assert np.any(np.diff(ref.scale) > 0), "and gave the factor back"
    else:
        assert np.abs(ref.lengths_m - setup.geometry.mid_length_m).max() > 0.5 * setup.geometry.stroke_m
    assert_same(fast, ref, lf, lr)


VARIANTS = {
    "restore": dict(mode="restore", factor_rate_up_per_s=0.5),
    "latch": dict(mode="latch"),
    "all_filters": dict(filter_translation=True, filter_rotation=True, filter_tilt=True),
    "translation_only": dict(scale_tilt=False, scale_rotation=False, filter_translation=False),
    # each flag alone: the parameter vector orders the scale flags (translation, tilt,
    # rotation) and the filter flags (translation, rotation, tilt) differently
    "scale_tilt_filter_rotation": dict(scale_translation=False, scale_rotation=False,
                                       filter_translation=False, filter_rotation=True),
    "scale_rotation_filter_tilt": dict(scale_translation=False, scale_tilt=False,
                                       filter_translation=False, filter_tilt=True),
}


@pytest.mark.parametrize("variant", VARIANTS)
def test_adaptive_variants_equal_reference(variant):
    setup = load_setup(rate_hz=200.0)
    wash = setup.washout
    wash = replace(wash, adaptive=replace(wash.adaptive, **VARIANTS[variant]),
                   translation=replace(wash.translation, first_order_cutoff_hz=0.0 if variant == "restore" else 0.1))
    setup = replace(setup, washout=wash)
    m = synthetic_motion(0, 3000, 200.0, seed=11)
    m[:, 1:3] *= 2.5   # hard enough that the unit acts
    m[:, 4:7] *= 3.0
    fast, ref, lf, lr = both(setup, m[:, 1:4], m[:, 4:7], adaptive=True, start=(0.9, 0.95), blocks=2)
    assert ref.scale.min() < 0.85
    if variant == "restore":
        assert np.any(np.diff(ref.scale) > 0)  # it came back up
    assert_same(fast, ref, lf, lr)


def test_release_equals_reference():
    """The release (`--mode release`): a hard corner lowers the factors, the calm after it lets
    the stored motion settle and gives them back, and a second corner lowers them again."""
    setup = load_setup(rate_hz=50.0, mode="release")
    rate, n = 50.0, 1500
    t = np.arange(n) / rate
    acc, om = np.zeros((n, 3)), np.zeros((n, 3))
    corner = ((t > 1) & (t < 6)) | (t > 24)
    acc[:, 1] = 14.0 * corner * np.sin(2 * np.pi * 0.3 * t)
    acc[:, 0] = -6.0 * ((t > 3) & (t < 5))
    om[:, 2] = acc[:, 1] / 20.0
    acc += np.random.default_rng(3).normal(0.0, 0.2, (n, 3))
    fast, ref, lf, lr = both(setup, acc, om, adaptive=True, blocks=3)
    assert ref.scale.min() < 0.9
    rises = np.flatnonzero(np.diff(ref.scale) > 0)
    assert rises.size and ref.scale[rises[-1] + 1] == 1.0, "released back to 1"
    assert ref.scale[-1] < 1.0, "and lowered again by the second corner"
    assert_same(fast, ref, lf, lr)


# The tilt's room above the map's path limits (docs/algorithm.md): (the map's fields, the field
# that takes the room away, the drive's seed and gain).
TILT_ROOM = {
    # the rate held to 2 °/s with a budget of half of max_velocity: the tilt moves faster where the
    # legs allow it (the reference takes the tilt's share of the legs' speed by differences of its
    # own kinematics); the release bounds the tilt at the washout's rate
    "speed budget": (dict(tilt_rate_limit_radps=np.radians(2.0), tilt_speed_budget=0.5), "tilt_speed_budget", 12, 2.0),
    # the angle held to 6° at the floor, growing to the washout's 10° at a factor of 1; the release
    # bounds the tilt at 10°
    "growing angle": (dict(tilt_angle_limit_rad=np.radians(6.0), tilt_angle_at_full_scale_rad=np.radians(10.0)),
                      "tilt_angle_at_full_scale_rad", 13, 2.5),
}


@pytest.mark.parametrize("mode", ["restore", "release"])
@pytest.mark.parametrize("room", TILT_ROOM)
def test_tilt_room_equals_reference(room, mode):
    fields, key, seed, gain = TILT_ROOM[room]
    setup = load_setup(mode=mode)
    # the room alone: on this drive the closed loop of restore with the exit's reach amplifies the
    # two implementations' rounding (a difference of 1e-15 reaches 5e-9 in 2.4 s, as the factor
    # follows the reach that follows the factor); the reach has its own tests (test_exit_reach.py)
    # and the other runs here have it on
    setup = replace(setup, map=replace(setup.map, **fields, exit_reach=False))
    m = synthetic_motion(0, 1200, 100.0, seed=seed)
    m[:, 1:3] *= gain
    fast, ref, lf, lr = both(setup, m[:, 1:4], m[:, 4:7], adaptive=True, blocks=2)
    held = Engine(setup.geometry, setup.washout, replace(setup.map, **{key: None}),
                  adaptive=True).step_block(m[:, 1:4], m[:, 4:7])
    assert np.abs(ref.pose[:, 3:5] - held.pose[:, 3:5]).max() > np.radians(1.0), "the room acted"
    assert ref.scale.min() < 0.9
    assert_same(fast, ref, lf, lr)


def test_classical_with_latched_factors_equals_reference():
    """Replay with run-in factors and adaptation off (`mca replay --params`)."""
    setup = load_setup(rate_hz=200.0)
    m = synthetic_motion(0, 3000, 200.0, seed=5)
    m[:, 1:3] *= 2.0
    fast, ref, lf, lr = both(setup, m[:, 1:4], m[:, 4:7], adaptive=False, start=(0.7, 0.8), blocks=2)
    assert np.all(ref.scale == 0.7) and np.all(ref.filter_factor == 0.8)
    assert_same(fast, ref, lf, lr)


def _tustin_filter(num, den, u, dt):
    b, a, _ = signal.cont2discrete((num, den), dt, method="bilinear")
    return signal.lfilter(np.ravel(b), a, u)


@pytest.mark.parametrize("name", ["translation", "tilt", "rotation"])
def test_reference_filters_are_the_bilinear_transform(name):
    """Each (A, B, C, D) of the reference, stepped by trapezoidal_step, equals scipy's
    bilinear discretisation of the washout's transfer function run through lfilter."""
    dt, w, zeta, wb = 0.01, 2 * np.pi * 0.6, 0.8, 2 * np.pi * 0.1
    system, num, den = {
        "translation": (reference.translation_filter(w, zeta, wb), [1.0, 0.0, 0.0, 0.0],
                        np.polymul([1.0, wb], [1.0, 2 * zeta * w, w * w])),
        "tilt": (reference.tilt_filter(w, zeta), [w * w], [1.0, 2 * zeta * w, w * w]),
        "rotation": (reference.rotation_filter(w, zeta), [1.0, 0.0, 0.0], [1.0, 2 * zeta * w, w * w]),
    }[name]
    rng = np.random.default_rng(2)
    u = np.convolve(rng.normal(0, 2.0, 2000), np.ones(9) / 9, mode="same")
    x = np.zeros((1, system[0].shape[0]))
    y = np.empty_like(u)
    prev = np.zeros(1)
    for k in range(u.size):
        x, out = reference.trapezoidal_step(system, x, prev, u[k:k + 1], dt / 2)
        y[k], prev = out[0], u[k:k + 1]
    np.testing.assert_allclose(y, _tustin_filter(num, den, u, dt), rtol=0, atol=1e-9 * np.abs(u).max())


def test_a_map_that_leaves_the_tilt_equals_reference():
    """A map derived for the factor leaving the tilt alone (scale_tilt false: docs/algorithm.md, the
    map derivation's step 6) runs as the washout's own flag does, in the compiled loop and in the
    reference."""
    setup = load_setup(rate_hz=200.0)
    m = synthetic_motion(0, 3000, 200.0, seed=11)
    m[:, 1:3] *= 2.5
    m[:, 4:7] *= 3.0
    alone = replace(setup, map=replace(setup.map, scale_tilt=False))
    fast, ref, lf, lr = both(alone, m[:, 1:4], m[:, 4:7], adaptive=True, start=(0.9, 0.95))
    assert ref.scale.min() < 0.85
    assert_same(fast, ref, lf, lr)
    flag = replace(setup.washout, adaptive=replace(setup.washout.adaptive, scale_tilt=False))
    by_flag = Engine(setup.geometry, flag, setup.map, adaptive=True, scale=0.9, filter_factor=0.95).step_block(
        m[:, 1:4], m[:, 4:7])
    scaled = Engine(setup.geometry, setup.washout, setup.map, adaptive=True, scale=0.9, filter_factor=0.95).step_block(
        m[:, 1:4], m[:, 4:7])
    np.testing.assert_array_equal(by_flag.pose, fast["pose"])
    assert np.abs(scaled.pose[:, 3:5] - fast["pose"][:, 3:5]).max() > 1e-3   # the tilt differs
