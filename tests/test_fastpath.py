"""The compiled kernel against the plain Python loop it is built from (issue 6): same traces
to 1e-9, and the map look-up's first guess never changes the cell a scan from 0 finds."""

from __future__ import annotations

import numpy as np
import pytest

from mca_cli.core.high_level import cell, safe_box
from mca_cli.core.engine import Engine
from mca_cli.config.loaded_setup import load_setup
from mca_cli.core.map_lookup import lookup
from synthetic import synthetic_motion


@pytest.mark.parametrize("adaptive", [True, False])
def test_fast_equals_plain(adaptive):
    setup = load_setup(rate_hz=200.0)
    m = synthetic_motion(0, 4000, 200.0, seed=3)
    m[:, 1:3] *= 2.5  # hard enough that the adaptive unit latches
    out = {}
    for name in ("plain", "fast"):
        eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, kernel_name=name)
        out[name] = (eng.step_block(m[:, 1:4], m[:, 4:7]), eng.state.copy())
    (bp, sp), (bf, sf) = out["plain"], out["fast"]
    if adaptive:
        assert bp.scale.min() < 0.99  # the unit acted
    for field in ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "sim_f_mps2", "sim_w_radps"):
        np.testing.assert_allclose(getattr(bf, field), getattr(bp, field), rtol=0, atol=1e-9, err_msg=field)
    np.testing.assert_array_equal(bf.critical, bp.critical)
    np.testing.assert_allclose(sf, sp, rtol=0, atol=1e-9)


def _scan(axis, x):
    """The look-up as first written: a scan from 0."""
    m = axis.shape[0]
    if x <= axis[0]:
        return 0, 0.0
    if x >= axis[m - 1]:
        return m - 2, 1.0
    i = 0
    while x >= axis[i + 1]:
        i += 1
    return i, (x - axis[i]) / (axis[i + 1] - axis[i])


@pytest.mark.parametrize("uniform", [True, False])
def test_cell_guess_equals_scan(uniform):
    rng = np.random.default_rng(7)
    axis = np.linspace(-1.0, 1.0, 41) if uniform else np.cumsum(rng.uniform(0.01, 0.3, 17)) - 1.0
    inv = (axis.size - 1) / (axis[-1] - axis[0])
    xs = np.concatenate([rng.uniform(axis[0] - 0.2, axis[-1] + 0.2, 3000), axis, np.nextafter(axis, -9),
                         np.nextafter(axis, 9)])
    for x in xs:
        assert cell(axis, float(x), inv) == _scan(axis, float(x))


def test_safe_box_is_where_both_tables_are_one():
    """Every look-up inside the map's safe box interpolates 1.0 (to rounding) in both tables,
    and the box is the largest such box of whole cells on the shipped map."""
    smap = load_setup(rate_hz=200.0).map
    e_safe, v_lo, v_hi = safe_box(smap.excursion, smap.velocity, smap.scale, smap.filter)
    assert 0 < e_safe < 1 and v_lo < 0 < v_hi
    rng = np.random.default_rng(5)
    e = np.concatenate([rng.uniform(0, e_safe, 2000), [0.0, e_safe]])
    v = np.concatenate([rng.uniform(v_lo, v_hi, 2000), [v_lo, v_hi]])
    s, f = lookup(smap, e, v)
    np.testing.assert_allclose(s, 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(f, 1.0, rtol=0, atol=1e-15)
    ie = np.searchsorted(smap.excursion, e_safe)
    jv = np.searchsorted(smap.velocity, [v_lo, v_hi])
    assert np.all(smap.scale[:ie + 1, jv[0]:jv[1] + 1] == 1.0)
    # no box for a map without a 1.0 corner
    assert safe_box(smap.excursion, smap.velocity, 0.9 * smap.scale, smap.filter) == (-1.0, 1.0, -1.0)


@pytest.mark.parametrize("rate", [37.0, 100.0, 1000.0])
def test_perception_filters_equal_scipy(rate):
    """The numpy design and the compiled section loop against scipy.signal (the oracle)."""
    from scipy import signal

    from mca_cli.analysis import perception as P

    o, c = P.OTOLITH_TELBAN_2005, P.CANAL_TELBAN_2005
    cases = [(P.otolith_sos(rate), [-1 / o.tau_a_s], [-1 / o.tau_l_s, -1 / o.tau_s_s],
              o.gain * o.tau_a_s / (o.tau_l_s * o.tau_s_s)),
             (P.canal_sos(rate), [0.0, 0.0], [-1 / c.tau_a_s, -1 / c.tau_l_s, -1 / c.tau_s_s], 1 / c.tau_s_s)]
    x = np.random.default_rng(2).standard_normal((3000, 3)) + [0.0, 0.0, 9.80665]
    for sos, z, p, k in cases:
        ref = signal.zpk2sos(*signal.bilinear_zpk(np.array(z), np.array(p), k, fs=rate))
        np.testing.assert_allclose(sos, ref, rtol=1e-12, atol=0)
        np.testing.assert_allclose(P.sosfilt_zi(sos), signal.sosfilt_zi(ref), rtol=1e-12, atol=1e-15)
        y_ref, _ = signal.sosfilt(ref, x, axis=0, zi=signal.sosfilt_zi(ref)[:, :, None] * x[0][None, None, :])
        stream = P.SosStream(sos)
        y = np.concatenate([stream(x[:1001]), stream(x[1001:])])  # in blocks, state carried
        np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-12)


def test_block_sums_equal_numpy():
    """The one-pass compiled block sums of AxisSums against their numpy definitions."""
    from mca_cli.analysis import fidelity as F

    rng = np.random.default_rng(11)
    veh = rng.standard_normal((5000, 6))
    sim = 0.8 * veh + 0.3 * rng.standard_normal((5000, 6))
    veh[::7, 2] = 0.0
    thr = np.full(6, 0.2)
    shift_v, shift_s = veh.mean(axis=0), sim.mean(axis=0)
    sums, v, s = np.empty((F._N_SUMS, 6)), np.empty(veh.shape), np.empty(sim.shape)
    F._compiled_block_sums()(veh, sim, shift_v, shift_s, thr, sums, v, s)
    dv, ds = veh - shift_v, sim - shift_s
    false = (np.abs(sim) > thr) & (np.sign(sim) == -np.sign(veh)) & (veh != 0)
    ref = [((sim - veh) ** 2).sum(0), (sim * veh).sum(0), (veh ** 2).sum(0), veh.min(0), veh.max(0),
           sim.min(0), sim.max(0), np.abs(veh).max(0), false.sum(0), dv.sum(0), ds.sum(0),
           (dv ** 2).sum(0), (ds ** 2).sum(0), (ds * dv).sum(0)]
    for got, want in zip(sums, ref):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(v, dv)
    np.testing.assert_array_equal(s, ds)
