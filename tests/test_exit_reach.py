"""The exit's reach (core/exit_reach.py, docs/algorithm.md "The exit's reach"): the free response
against scipy's matrix exponential of the filter at its own cut-offs; the predicted |e| against
the platform simulated after its input has ended, on random hexapods of the test family and held
inputs of random direction, size and length; the map file's key; where the engine reads it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from hexapods import leg_lengths_independent, random_hexapod
from mca_cli.config.loaded_setup import load_setup
from mca_cli.config.scalemap import map_from_mapping, map_to_mapping
from mca_cli.core import kernel as K
from mca_cli.core.engine import Engine, pack_params
from mca_cli.core.exit_reach import EXIT_TIMES, N_EXIT, exit_coefficients, exit_offsets, leg_exit_excursion
from mca_cli.core.kinematics import rotation_of
from mca_cli.errors import InputError


@pytest.mark.parametrize("seed", range(6))
def test_free_response_is_the_filters_at_their_own_cut_offs(seed):
    """p(t) − p of the translation path's free response, by the coefficients of the filter at c = 1
    with its states scaled (the kernel's), equals exp(A_c·t) of the filter at the cut-offs divided
    by c, at the times t = c·EXIT_TIMES/ω (scipy), for random washouts, factors and states."""
    rng = np.random.default_rng(seed)
    w, zeta, wb = rng.uniform(1.0, 8.0), rng.uniform(0.5, 1.5), rng.uniform(0.0, 1.5)
    c = rng.uniform(0.3, 1.0)
    coeffs = exit_coefficients(w, zeta, wb)
    p, v, q = rng.normal(0.0, 0.2, 3)
    ts = (p, v, q) + (0.0,) * 9
    a_c = np.array([[0.0, 1.0, 0.0], [-(w / c) ** 2, -2.0 * zeta * w / c, -wb / c], [0.0, 0.0, -wb / c]])
    offsets = np.zeros((N_EXIT, 3))
    exit_offsets(coeffs, 0, ts, c, offsets)
    for k, t in enumerate(EXIT_TIMES):
        direct = (expm(a_c * (c * t / w)) @ np.array([p, v, q]))[0] - p
        assert offsets[k, 0] == pytest.approx(direct, abs=1e-12)
    assert len(coeffs) == 3 * N_EXIT


def _washout_translation_only(washout):
    """The washout with its tilt and rotation paths given no input: the translation path alone moves."""
    return replace(washout, tilt=replace(washout.tilt, scale=(0.0, 0.0)),
                   rotation=replace(washout.rotation, scale=(0.0, 0.0, 0.0)))


@pytest.mark.parametrize("seed", range(300, 306))
def test_predicted_reach_is_where_the_legs_go_once_the_input_ends(seed):
    """At the moment a held input ends, each leg's predicted largest |e| is what the platform then
    does, simulated sample by sample for 12 s with no input (leg lengths by the tests' own IK):
    within 0.01 of the half-stroke (the times sampled, the step's trapezoid),
    on hexapods of the family and inputs held 0.3–8 s, of random direction and size up to twice
    the soft limit, ending early (position far out) and late (position washed back)."""
    rng = np.random.default_rng(seed)
    setup = load_setup()
    geo = random_hexapod(rng)
    washout = _washout_translation_only(setup.washout)
    rate = washout.rate_hz
    prm = pack_params(geo, washout, replace(setup.map, exit_reach=True), adaptive=True)
    plat, base = geo.platform_joints_m, geo.base_joints_m
    h0, lmid, inv_half = geo.neutral_height_m, geo.mid_length_m, 2.0 / geo.stroke_m
    for _ in range(4):
        hold = rng.uniform(0.3, 8.0)
        u = rng.normal(0.0, 1.0, 3) * np.array([1.0, 1.0, 0.4])
        u *= rng.uniform(0.3, 2.0) * 5.0 / np.linalg.norm(u)
        acc = np.vstack([np.tile(u, (int(hold * rate), 1)), np.zeros((int(12 * rate), 3))])
        engine = Engine(geo, washout, setup.map, adaptive=False)
        n_hold = int(hold * rate)
        engine.step_block(acc[:n_hold], np.zeros((n_hold, 3)))
        ts = K.load_state(engine.state)[0]
        pos = (ts[0], ts[3], ts[6])
        offsets = np.zeros((N_EXIT, 3))
        bound = exit_offsets(prm, K.P_EXIT_C, ts, 1.0, offsets) * inv_half
        signed = np.array([leg_exit_excursion(rotation_of(0.0, 0.0, 0.0), pos, plat, base, h0, i, offsets,
                                              lmid, inv_half) for i in range(6)])
        predicted = np.abs(signed)
        after = engine.step_block(acc[n_hold:], np.zeros((len(acc) - n_hold, 3)))
        e = (leg_lengths_independent(geo, after.pose) - lmid) * inv_half
        now = (leg_lengths_independent(geo, np.array([[*pos, 0.0, 0.0, 0.0]]))[0] - lmid) * inv_half
        simulated = np.maximum(np.abs(e).max(axis=0), np.abs(now))
        np.testing.assert_allclose(predicted, simulated, atol=0.01, err_msg=f"held {hold:.1f} s, {u}")
        # and on the side the simulated legs go to (where the two sides are not within the tolerance)
        sides = np.vstack([e, now[None, :]])
        far = sides[np.argmax(np.abs(sides), axis=0), np.arange(6)]
        clear = np.abs(np.abs(sides.max(axis=0)) - np.abs(sides.min(axis=0))) > 0.02
        assert np.all(np.sign(signed[clear]) == np.sign(far[clear]))
        # the bound the kernel skips by holds over every leg
        assert np.all(predicted <= np.abs(now) + bound + 1e-12)


def test_the_map_file_keeps_the_key_and_refuses_a_bad_one():
    setup = load_setup()
    assert setup.map.exit_reach   # the shipped map, derived with it
    data = map_to_mapping(setup.map)
    assert data["exit_reach"] is True
    assert map_from_mapping(data, "m.yaml").exit_reach
    del data["exit_reach"]
    assert not map_from_mapping(data, "m.yaml").exit_reach   # a map without it: the excursion alone
    with pytest.raises(InputError, match="exit_reach"):
        map_from_mapping(dict(data, exit_reach="yes"), "m.yaml")


def test_only_the_adaptive_mca_with_such_a_map_reads_it():
    """Classical is the same with and without the key, to the bit; the adaptive MCA lowers its
    factor earlier with it on a drive that ends a long, hard corner (the reach sees the exit
    coming while the legs are still far from the corridor), and never lowers it later."""
    setup = load_setup()
    rate = setup.washout.rate_hz
    t = np.arange(int(20 * rate)) / rate
    acc = np.zeros((t.size, 3))
    acc[:, 1] = np.where((t > 1) & (t < 9), 0.5 * 9.81, 0.0)
    om = np.zeros_like(acc)
    on, off = setup.map, replace(setup.map, exit_reach=False)
    for adaptive in (False, True):
        a = Engine(setup.geometry, setup.washout, on, adaptive=adaptive).step_block(acc, om)
        b = Engine(setup.geometry, setup.washout, off, adaptive=adaptive).step_block(acc, om)
        if not adaptive:
            np.testing.assert_array_equal(a.pose, b.pose)
            continue
        first_on = np.flatnonzero(a.scale < 1.0)
        first_off = np.flatnonzero(b.scale < 1.0)
        assert first_on.size and (not first_off.size or first_on[0] < first_off[0])
        assert first_on[0] / rate < 9.0, "lowered while the corner is still held"
        assert math.isclose(a.scale[0], 1.0)


@pytest.mark.parametrize("mode, reads", [("restore", True), ("release", False), ("latch", False)])
def test_maps_derived_in_restore_mode_read_it(monkeypatch, mode, reads):
    """The derivation writes the key for restore, the default, only: derived in release and latch
    mode with it, the slow actuators' race laps left max_velocity (docs/algorithm.md). A quiet
    battery and fidelity set stand in for the real ones, so that the first candidate passes."""
    from mca_cli.core import map_derivation

    setup = load_setup()
    t = np.arange(200) / setup.washout.rate_hz
    gentle = np.stack([np.sin(t), np.cos(t), 0.0 * t], axis=1)
    quiet = [("race", gentle, np.zeros_like(gentle)), ("road", gentle, np.zeros_like(gentle))]
    monkeypatch.setattr(map_derivation, "battery", lambda washout: quiet)
    monkeypatch.setattr(map_derivation, "fidelity_drives", lambda washout: quiet)
    washout = replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=mode))
    smap, derivation = map_derivation.derive_map(setup.geometry, washout)
    assert smap.exit_reach is reads and derivation.mode == mode
