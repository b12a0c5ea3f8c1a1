"""The release of the latched factors (`--mode release`, docs/algorithm.md, "Release"): the bound
it rests on holds, the report names the mode; ordinary driving keeps the sensitive tuning in the
default mode, restore (issue 21); and the paper's latch stays available.

The road drives are generated (tests/road_drives.py), recorded as a phone would; specific-force
RMSE is computed from the traces there and leg lengths by hexapods.leg_lengths_independent, not
taken from the report or the kernel. The same property on random hexapods with their derived
maps is in tests/test_map_derivation.py, which derives them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hexapods import leg_lengths_independent
from mca_cli.commands.pipeline import run
from mca_cli.config.loaded_setup import load_setup
from mca_cli.core import kernel as K
from mca_cli.core.engine import Engine
from mca_cli.core.release import stored_motion
from road_drives import judge, road_drives
@pytest.fixture(scope="module")
def setup():
    s = load_setup(mode="release")
    assert load_setup().washout.adaptive.mode == "restore", "the default mode"
    assert s.map.derived_mode == "restore", "the shipped map covers restore, and so release"
    return s


def test_road_drives_keep_the_sensitive_tuning(setup):
    """On the shipped platform with the shipped map and default settings (restore mode): wherever
    classical keeps a phone-recorded road drive inside the stroke, the adaptive MCA gives up at
    most 2 % of specific-force RMSE, and it leaves the stroke on none. (Release mode holds the
    factor until the platform settles and gives up up to 3.2 % here: docs/algorithm.md.)"""
    rows = judge(load_setup(), road_drives(setup.washout.rate_hz))
    for r in rows:
        assert r["e_adaptive"] < 1.0, r
        assert not r["inside"] or r["ratio"] <= 1.02, r
    assert sum(r["inside"] for r in rows) >= 8, "most road drives stay inside with classical"
    assert sum(r["inside"] and r["scale_min"] < 1.0 for r in rows) >= 2, \
        "the family must hold drives where the factor is lowered (and given back)"


def test_latch_mode_keeps_the_papers_latch(setup):
    """--mode latch: the factor never rises; the same drive in release mode gives it back."""
    d = road_drives(setup.washout.rate_hz)["town and country x0.7, 51 Hz, vibration 1 m/s² 8-20 Hz"]
    latch = replace(setup, washout=replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode="latch")))
    a_latch = run(latch, d, adaptive=True)
    a_release = run(setup, d, adaptive=True)
    assert a_latch.block.scale.min() < 1.0
    assert np.all(np.diff(a_latch.block.scale) <= 0.0)
    assert np.any(np.diff(a_release.block.scale) > 0.0) and a_release.block.scale[-1] == 1.0


def test_stored_motion_bounds_the_free_response(setup):
    """From states a drive leaves in the filters, the free response (no input at all from then
    on, factors held) moves no leg further from neutral than stored_motion's Δe says, nor faster
    than its Δv, by the independent IK."""
    geo = setup.geometry
    d = road_drives(setup.washout.rate_hz)["Monza at road speed (0.3 g), 50 Hz, vibration 3 m/s² 5-15 Hz"]
    rng = np.random.default_rng(4)
    rate = setup.washout.rate_hz
    checked = 0
    for stop in rng.integers(200, d.accel_mps2.shape[0], 12):
        eng = Engine(geo, setup.washout, setup.map, adaptive=True)
        eng.step_block(d.accel_mps2[:stop], d.omega_radps[:stop])
        ts, ks, rs, _ = K.load_state(eng.state)
        de, dv = stored_motion(ts, ks, rs, tuple(eng.params[K.P_REL:K.P_REL + 30]),
                               (eng.params[K.P_K_ANGLE], eng.params[K.P_K_RATE]))
        eng.params[K.P_ADAPT] = 0.0   # factors held where they are
        free = eng.step_block(np.zeros((int(40 * rate), 3)), np.zeros((int(40 * rate), 3)))
        legs = leg_lengths_independent(geo, free.pose)
        neutral = leg_lengths_independent(geo, np.zeros((1, 6)))
        assert np.abs(legs - neutral).max() / (0.5 * geo.stroke_m) <= de * (1 + 1e-9) + 1e-12
        speed = np.abs(np.diff(legs, axis=0)).max() * rate / geo.max_velocity_mps
        assert speed <= dv * (1 + 1e-9) + 1e-12
        checked += de < 0.5
    assert checked >= 3, "some of the states must be small enough to be near a release"


def test_the_slacks_come_from_the_maps_battery_extremes(setup):
    """The shipped map carries its battery's extremes (its `derivation`), and the slacks are the
    room between them and 0.96; a map without them is taken to use the whole margin (0.92)."""
    from mca_cli.config.scalemap import map_from_mapping, map_to_mapping
    from mca_cli.core.release import slacks

    smap = setup.map
    assert (smap.battery_max_excursion, smap.battery_max_velocity) == (0.8924, 0.9156)
    assert slacks(smap) == pytest.approx((0.96 - 0.8924, 0.96 - 0.9156))
    bare = map_from_mapping(map_to_mapping(smap), "bare.yaml")          # no derivation written
    assert bare.battery_max_excursion is None and slacks(bare) == pytest.approx((0.04, 0.04))
    odd = map_from_mapping(map_to_mapping(smap, derivation={"battery_max_excursion": "high"}), "odd.yaml")
    assert odd.battery_max_velocity is None


def test_the_report_names_the_mode_and_counts_the_releases(setup):
    """report.json's `adaptive` block: the mode, and the stretches over which the scale factor
    rose, counted over blocks of uneven length as a plain loop over the whole trace counts them;
    report.md says the factors were given back (release) or latched (latch)."""
    from mca_cli.analysis.report import ReportSums
    from mca_cli.render.report_markdown import factor_sentence

    d = road_drives(setup.washout.rate_hz)["town and country x0.7, 51 Hz, vibration 1 m/s² 8-20 Hz"]
    res = run(setup, d, adaptive=True)
    scale = res.block.scale
    rises, rising = 0, False
    for k in range(1, scale.size):
        up = scale[k] > scale[k - 1]
        rises += up and not rising
        rising = up
    assert rises >= 1
    sums = ReportSums(setup.geometry, setup.washout.rate_hz, setup.cost, mode="release")
    cuts = [0, 1, 2, 777, 5000, scale.size // 2, scale.size - 1, scale.size]
    for a, b in zip(cuts[:-1], cuts[1:]):
        sums.add(res.time_s[a:b], res.block.rows(a, b), res.veh_f_mps2[a:b], res.veh_w_radps[a:b])
    rep = sums.report(res.latched, algorithm="adaptive", inputs={})
    assert rep.adaptive.mode == "release" and rep.adaptive.scale_rises == rises
    assert rep.to_json()["adaptive"] == {"mode": "release", "scale_rises": rises, "scale_last": float(scale[-1])}
    assert rep.scale_min <= rep.adaptive.scale_last
    assert f"rose again {rises} time" in factor_sentence(rep) and "latched" not in factor_sentence(rep)
    latch = ReportSums(setup.geometry, setup.washout.rate_hz, setup.cost, mode="latch")
    latch.add(res.time_s, res.block, res.veh_f_mps2, res.veh_w_radps)
    assert "Final latched factors" in factor_sentence(latch.report(res.latched, algorithm="adaptive", inputs={}))
