"""The done-criteria of the adaptive MCA on the shipped sample drives (issue 3).

Limits are checked against an independent count from the traces (lengths and velocities
against the geometry), not against the report's own numbers.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mca_cli.config import defaults
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive
from mca_cli.config.geometry import load_geometry
from mca_cli.commands.pipeline import run
from mca_cli.commands.runin import runin_drives
from mca_cli.core.map_derivation import derive_map
from mca_cli.config.loaded_setup import load_setup

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = sorted((ROOT / "sample_drives").glob("*.csv"))
LAPS = ["monza_qss_lap.csv", "spielberg_qss_lap.csv"]


@pytest.fixture(scope="module")
def setup():
    return load_setup()


@pytest.fixture(scope="module")
def drives(setup):
    return {p.name: resample_drive(read_drive(p), setup.washout.rate_hz) for p in SAMPLES}


def outside_limits(res, geo) -> tuple[int, int]:
    L, V = res.block.lengths_m, res.block.velocities_mps
    n_len = int(np.count_nonzero(((L > geo.max_length_m) | (L < geo.min_length_m)).any(axis=1)))
    n_vel = int(np.count_nonzero((np.abs(V) > geo.max_velocity_mps).any(axis=1)))
    return n_len, n_vel


@pytest.mark.parametrize("lap", LAPS)
def test_racetrack_classical_violates_adaptive_keeps_limits(setup, drives, lap):
    geo = setup.geometry
    classical = run(setup, drives[lap], adaptive=False)
    adaptive = run(setup, drives[lap], adaptive=True)
    assert outside_limits(classical, geo)[0] > 0, "the default washout must drive an actuator past its stroke"
    assert outside_limits(adaptive, geo) == (0, 0)
    # Not by collapsing: the factor stays a usable cue level.
    assert adaptive.block.scale.min() > 0.35
    latch = replace(setup, washout=replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode="latch")))
    latched = run(latch, drives[lap], adaptive=True)
    assert outside_limits(latched, geo) == (0, 0)
    assert np.all(np.diff(latched.block.scale) <= 0.0), "latch mode: the applied factor never rises"
    assert np.all(np.diff(latched.block.filter_factor) <= 0.0)
    assert latched.latched[0] > 0.35


def test_highway_classical_inside_and_adaptive_stays_sensitive(setup, drives):
    d = drives["comma2k19_highway.csv"]
    assert outside_limits(run(setup, d, adaptive=False), setup.geometry) == (0, 0)
    res = run(setup, d, adaptive=True)
    assert res.latched[0] >= 0.95
    assert res.block.scale.min() >= 0.95


@pytest.mark.parametrize("lap", LAPS)
def test_factor_drop_puts_no_step_in_specific_force(setup, drives, lap):
    """When the factor drops, sim_fx/sim_fy stay continuous: no step larger than classical's."""
    classical = run(setup, drives[lap], adaptive=False)
    adaptive = run(setup, drives[lap], adaptive=True)
    assert adaptive.block.scale.min() < 0.9, "the test needs a drive where the factor drops"
    step_c = np.abs(np.diff(classical.block.sim_f_mps2[:, :2], axis=0)).max(axis=0)
    step_a = np.abs(np.diff(adaptive.block.sim_f_mps2[:, :2], axis=0)).max(axis=0)
    assert np.all(step_a <= step_c)
    # and while the factor is falling in particular
    falling = np.flatnonzero(np.diff(adaptive.block.scale) < 0)
    assert falling.size
    step_fall = np.abs(np.diff(adaptive.block.sim_f_mps2[:, :2], axis=0))[falling].max(axis=0)
    assert np.all(step_fall <= step_c)


def test_runin_then_classical_replay_with_latched_factors_inside_limits(setup, drives):
    ds = [drives[p.name] for p in SAMPLES]
    (scale, filt), records = runin_drives(setup, ds)
    assert 0.3 < scale < 1.0 and 0.3 < filt <= 1.0
    # latched state carried across: the factor after each drive never rises
    after = [r["scale_after"] for r in records]
    assert all(b <= a for a, b in zip(after, after[1:]))
    assert scale == pytest.approx(after[-1])
    for d in ds:
        res = run(setup, d, adaptive=False, start=(scale, filt))
        assert outside_limits(res, setup.geometry) == (0, 0), d.source
        assert np.all(res.block.scale == scale)


def test_shipped_map_is_what_generate_writes(setup):
    """maps/default.yaml is what the derivation gives for the default geometry and washout."""
    smap, derivation = derive_map(load_geometry(defaults.geometry_path()), setup.washout)
    np.testing.assert_allclose(setup.map.scale, smap.scale, atol=1e-6)
    np.testing.assert_allclose(setup.map.filter, smap.filter, atol=1e-6)
    np.testing.assert_allclose(setup.map.velocity, smap.velocity, atol=1e-6)
    assert setup.map.tilt_angle_limit_rad == pytest.approx(smap.tilt_angle_limit_rad, abs=1e-6)
    np.testing.assert_allclose(setup.map.translation_limit_mps2, smap.translation_limit_mps2, atol=1e-4)
    np.testing.assert_allclose(setup.map.rotation_limit_radps, smap.rotation_limit_radps, atol=1e-5)
    assert not derivation.token
