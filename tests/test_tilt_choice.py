"""Step 6 of the map's derivation (docs/algorithm.md, "How `mca map generate` derives the map"):
where the map chosen for fidelity gives up more than 2 % of classical's specific-force RMSE on
ordinary driving, the candidates with the tilt left to its path limits join in, and the most
faithful within 2 % is taken.

Losses and limits are computed here from the commanded pose (hexapods.leg_lengths_independent)
and the specific force written out (road_drives.sf_rmse), not with the derivation's own code.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hexapods import leg_lengths_independent, outside, random_hexapod
from road_drives import ROAD_CAR, sf_rmse
from mca_cli.config.loaded_setup import load_setup
from mca_cli.config.scalemap import map_from_mapping, map_to_mapping
from mca_cli.core import map_derivation as M
from mca_cli.core.engine import Engine
from mca_cli.errors import InputError
from mca_cli.core.manoeuvres import ordinary_drives
from mca_cli.core.ordinary_loss import LOSS_TOLERANCE, ORDINARY_LOSS, ordinary_driving, ordinary_loss
from mca_cli.io.resample import resample_drive
from tracklap import CarLimits, lap_drive

ROOT = Path(__file__).resolve().parents[1]
SLOW = 20   # a 0.35 m-stroke hexapod of the family on slow actuators: its corridor is bound by max_velocity


@pytest.fixture(scope="module")
def setup():
    return load_setup()


@pytest.fixture(scope="module")
def slow(setup):
    """The slow platform, its map as derived, and the map the paper's scaled tilt gets by fidelity
    alone (steps 1–5)."""
    geo = random_hexapod(np.random.default_rng(SLOW))
    searched, search = [], M._safe_candidates

    def kept(geometry, washout, **kw):   # the derivation's own search, kept (it takes most of the time)
        searched.append((washout.adaptive.scale_tilt, search(geometry, washout, **kw)))
        return searched[-1][1]

    M._safe_candidates = kept
    try:
        derived = M.derive_map(geo, setup.washout)
    finally:
        M._safe_candidates = search
    return geo, derived, M.choose(next(found for flag, found in searched if flag))[1:]


def losses(geo, washout, smap, drives) -> list[float]:
    """adaptive / classical − 1 of specific-force RMSE on the drives classical keeps inside."""
    out = []
    for acc, om in drives:
        c = Engine(geo, washout, smap, adaptive=False).step_block(acc, om)
        lengths = leg_lengths_independent(geo, c.pose)
        speed = np.abs(np.diff(lengths, axis=0)).max() * washout.rate_hz
        if np.abs(lengths - geo.mid_length_m).max() < 0.5 * geo.stroke_m and speed < 0.99 * geo.max_velocity_mps:
            a = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
            out.append(sf_rmse(a, acc) / sf_rmse(c, acc) - 1.0)
    return out


def test_map_file_keeps_whether_the_factor_scales_the_tilt(setup):
    data = map_to_mapping(setup.map)
    assert "scale_tilt" not in data and map_from_mapping(data, "m.yaml").scale_tilt
    data = map_to_mapping(replace(setup.map, scale_tilt=False))
    assert data["scale_tilt"] is False and not map_from_mapping(data, "m.yaml").scale_tilt


def test_shipped_platform_keeps_the_papers_scaled_tilt(setup):
    """The shipped map scales the tilt, and its ordinary loss, recomputed here, is within 2 %."""
    assert setup.map.scale_tilt
    found = losses(setup.geometry, setup.washout, setup.map, [(a, o) for _, a, o in ordinary_drives(setup.washout)])
    assert len(found) == 16 and max(found) <= ORDINARY_LOSS
    ordinary = ordinary_driving(setup.geometry, setup.washout, setup.map)
    assert max(found) == pytest.approx(ordinary_loss(setup.geometry, setup.washout, setup.map, ordinary), abs=2e-3)
    # a run that stops at the first drive past a bound says so, and no more than the whole run
    stopped = ordinary_loss(setup.geometry, setup.washout, setup.map, ordinary, stop_above=0.005)
    assert 0.005 < stopped <= max(found) + 2e-3
    assert ordinary_loss(setup.geometry, setup.washout, setup.map, ordinary, stop_above=0.02) == pytest.approx(
        max(found), abs=2e-3)


def test_slow_platform_leaves_the_tilt_and_gives_up_less(setup, slow):
    """On the slow platform the most faithful map with the paper's scaled tilt gives up more than 2 %
    of classical's cue on ordinary driving; the map derived leaves the tilt alone and gives up at
    most 2 %, by the measure written here."""
    geo, (smap, d), (s_map, s_d) = slow
    drives = [(a, o) for _, a, o in ordinary_drives(setup.washout)]
    alone = replace(setup.washout, adaptive=replace(setup.washout.adaptive, scale_tilt=False))
    scaled_loss, chosen_loss = max(losses(geo, setup.washout, s_map, drives)), max(losses(geo, alone, smap, drives))
    assert scaled_loss > ORDINARY_LOSS + LOSS_TOLERANCE
    assert not smap.scale_tilt and not d.scale_tilt and s_map.scale_tilt
    assert chosen_loss <= ORDINARY_LOSS + 1e-3
    assert d.ordinary_loss == pytest.approx(chosen_loss, abs=2e-3)
    assert "scale_tilt false" in M.rule_of(smap) and d.to_mapping()["scale_tilt"] is False
    from mca_cli.commands.map import generate_summary

    assert f"not scaled by the factor (ordinary driving gives up {100 * d.ordinary_loss:.1f} % of classical's" in \
        generate_summary("m", d.to_mapping(), smap)


def test_the_maps_flag_decides_whether_the_factor_scales_the_tilt(setup, slow, test_drives):
    """The slow platform's map on a hard lap, with the washout's flag on: as with the flag off, and
    not as the same table with the tilt scaled (the factor falls there)."""
    geo, (smap, _), _ = slow
    acc, om = test_drives["Monza 1 g"]
    alone = replace(setup.washout, adaptive=replace(setup.washout.adaptive, scale_tilt=False))
    by_map = Engine(geo, setup.washout, smap, adaptive=True).step_block(acc, om)
    by_flag = Engine(geo, alone, smap, adaptive=True).step_block(acc, om)
    scaled = Engine(geo, setup.washout, replace(smap, scale_tilt=True), adaptive=True).step_block(acc, om)
    assert by_map.scale.min() < 0.9
    np.testing.assert_array_equal(by_map.pose, by_flag.pose)
    assert np.abs(by_map.pose[:, 3:5] - scaled.pose[:, 3:5]).max() > 1e-3


def test_slow_platform_keeps_ordinary_laps_within_2_percent(setup, slow):
    """Issue 21, item 5, on laps the derivation never ran: the two sample race lines driven by a road
    car at 0.35 and 0.45 g, two laps each. Where classical keeps a lap inside, the chosen map gives up
    at most 2 %; the scaled tilt gave up more on at least one (4.6 % on the TUMFTM circuits)."""
    geo, (smap, _), (s_map, _) = slow
    laps = []
    for line in ("Monza", "Spielberg"):
        for mu in (0.35, 0.45):
            d = resample_drive(lap_drive(ROOT / "sample_drives" / "racelines" / f"{line}.csv",
                                         CarLimits(mu=mu, **ROAD_CAR), 100.0, laps=2), setup.washout.rate_hz)
            laps.append((d.accel_mps2, d.omega_radps))
    chosen = losses(geo, setup.washout, smap, laps)
    assert len(chosen) >= 3 and max(chosen) <= 0.02, chosen
    assert max(losses(geo, setup.washout, s_map, laps)) > 0.02


@pytest.mark.parametrize("mode", ["restore", "release", "latch"])
def test_a_map_that_leaves_the_tilt_keeps_every_limit(setup, slow, test_drives, mode):
    """The chosen map on drives other than its battery (severe drives, hard laps, a held 2 g
    corner), in the mode it was derived in and those that give the factor back later."""
    geo, (smap, _), _ = slow
    washout = replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=mode))
    for name, (acc, om) in test_drives.items():
        block = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
        assert outside(geo, block, 100.0) == (0, 0), (mode, name)


def _candidates(base_map, base_d, scale_tilt: bool, rows) -> list[tuple]:
    """Stand-in safe candidates: rows of (fidelity score, ordinary loss, token floor)."""
    return [(score, replace(base_map, name=f"{scale_tilt}-{i}"),
             replace(base_d, fidelity_score=score, token=token, scale_tilt=scale_tilt))
            for i, (score, _, token) in enumerate(rows)]


@pytest.mark.parametrize("scaled_rows, alone_rows, expected", [
    # the most faithful scaled map is within the bound: the tilt is not looked at again
    ([(0.760, 0.019, False), (0.770, 0.001, False)], [(0.700, 0.0, False)], "True-0"),
    # it is not: the most faithful of those within the bound, of either flag (scaled first on a tie)
    ([(0.760, 0.030, False), (0.770, 0.015, False)], [(0.765, 0.010, False), (0.7715, 0.0, False)], "False-0"),
    ([(0.760, 0.030, False), (0.765, 0.015, False)], [(0.766, 0.010, False)], "True-1"),
    # none within: the least loss, if clearly less, and a token floor not for one above it
    ([(0.760, 0.030, False)], [(0.765, 0.025, False), (0.770, 0.021, True)], "False-0"),
    ([(0.760, 0.030, False)], [(0.765, 0.0295, False)], "True-0"),
    ([(0.760, 0.030, False)], [(0.765, 0.027, False), (0.766, 0.022, False), (0.767, 0.022, False),
                               (0.768, 0.024, False)], "False-1"),   # the least, the first of equals
    # a token floor within the bound is not taken for a map above it, nor is a token floor least
    ([(0.760, 0.030, False)], [(0.700, 0.010, True), (0.765, 0.019, False)], "False-1"),
    ([(0.760, 0.030, False)], [(0.700, 0.021, True), (0.765, 0.025, False)], "False-1"),
    # no safe map with the tilt left alone: the scaled ones alone
    ([(0.760, 0.030, False), (0.770, 0.015, False)], None, "True-1"),
])
def test_the_choice_holds_ordinary_driving_to_its_bound(setup, monkeypatch, scaled_rows, alone_rows, expected):
    """derive_map's rule of step 6 on stand-in candidates and losses (the search and the drives stubbed)."""
    base_d = M.Derivation(0.1, 0.1, 0.1, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.3, 0.4, 0.7, 0.9, 1.0, 0.5,
                          0.9, 0.9, "", False, 0.0)
    losses = {}
    for flag, rows in ((True, scaled_rows), (False, alone_rows or [])):
        for c, row in zip(_candidates(setup.map, base_d, flag, rows), rows):
            losses[c[1].name] = row[1]

    def search(geometry, washout, **kw):
        if not washout.adaptive.scale_tilt and alone_rows is None:
            raise InputError(None, "map generate", "no safe map")
        return _candidates(setup.map, base_d, washout.adaptive.scale_tilt,
                           scaled_rows if washout.adaptive.scale_tilt else alone_rows)

    monkeypatch.setattr(M, "_safe_candidates", search)
    monkeypatch.setattr(M, "ordinary_driving", lambda *a: None)

    def loss(geometry, washout, smap, ordinary, stop_above=np.inf):
        """The stand-in loss; a run that passes stop_above stops there, with a share above it (as
        the drives' runs do: the largest so far)."""
        if washout.adaptive.scale_tilt != smap.name.startswith("True"):
            return float("nan")
        return min(losses[smap.name], stop_above + 1e-4)

    monkeypatch.setattr(M, "ordinary_loss", loss)
    calls = []
    smap, d = M.derive_map(setup.geometry, setup.washout, progress=lambda done, total: calls.append((done, total)))
    assert smap.name == expected and smap.scale_tilt == expected.startswith("True") == d.scale_tilt
    assert d.ordinary_loss == losses[expected]
    # the progress ends once, at the end (a bar that reaches its total stops drawing)
    assert calls[-1][0] == calls[-1][1] and all(done < total for done, total in calls[:-1])
    assert [done for done, _ in calls] == sorted(done for done, _ in calls)


def test_a_washout_that_leaves_the_tilt_is_held_to_the_bound_by_its_own_candidates(setup, monkeypatch):
    """A washout whose own adaptive.scale_tilt is false: no second search; of its candidates the
    most faithful within 2 %."""
    base_d = M.Derivation(0.1, 0.1, 0.1, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.3, 0.4, 0.7, 0.9, 1.0, 0.5,
                          0.9, 0.9, "", False, 0.0)
    rows = [(0.760, 0.030, False), (0.765, 0.025, False), (0.770, 0.012, False)]
    searched = []

    def search(geometry, washout, **kw):
        searched.append(washout.adaptive.scale_tilt)
        return _candidates(setup.map, base_d, False, rows)

    monkeypatch.setattr(M, "_safe_candidates", search)
    monkeypatch.setattr(M, "ordinary_driving", lambda *a: None)
    monkeypatch.setattr(M, "ordinary_loss", lambda geometry, washout, smap, ordinary, stop_above=np.inf:
                        rows[int(smap.name[-1])][1])
    alone = replace(setup.washout, adaptive=replace(setup.washout.adaptive, scale_tilt=False))
    smap, d = M.derive_map(setup.geometry, alone)
    assert searched == [False] and smap.name == "False-2" and d.ordinary_loss == 0.012 and not smap.scale_tilt
