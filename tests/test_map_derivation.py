"""The derived map: its bounds, its guarantee on hexapods and drives it was not derived on, and
the sensitivity it keeps (issue 10).

Limits are checked with leg lengths computed in these tests from the commanded pose
(hexapods.leg_lengths_independent), not with the kernel's own lengths.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from hexapods import (chained_drive, hexapod_mapping, leg_lengths_independent, outside, random_hexapod, severe_drives,
                      two_sample_part)
from road_drives import judge, road_drives
from mca_cli.cli import main
from mca_cli.commands.pipeline import run
from mca_cli.config import defaults
from mca_cli.config.scalemap import load_map, map_from_mapping, map_to_mapping
from mca_cli.config.loaded_setup import load_setup
from mca_cli.conventions import G
from mca_cli.core.engine import Engine
from mca_cli.core.manoeuvres import battery
from mca_cli.core.map_derivation import derive_map
from mca_cli.core.washout_bounds import path_bounds
from mca_cli.core.map_lookup import limit_paths
from mca_cli.errors import InputError
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def test_translation_bound_is_reached_by_its_worst_input(setup):
    """|x| ≤ L·Σ|h|, and the input sign(h) reversed reaches it: the bound is exact."""
    w = setup.washout
    b = path_bounds(w)
    t = w.translation
    n = 3000
    h = np.zeros(n)
    for_pattern = Engine(setup.geometry, w, setup.map, adaptive=False)
    unit = np.zeros((n, 3))
    unit[0, 0] = 1e-6  # a tiny unit sample: the soft limit is linear there
    h = for_pattern.step_block(unit, np.zeros((n, 3))).pose[:, 0] / (1e-6 * t.scale[0])
    acc = np.zeros((n, 3))
    acc[:, 0] = 1e7 * np.sign(h[::-1] + 1e-300)  # far past the soft limit: |u| → L
    x = Engine(setup.geometry, w, setup.map, adaptive=False).step_block(acc, np.zeros((n, 3))).pose[:, 0]
    assert abs(x[-1]) == pytest.approx(b.position_m[0], rel=1e-4)
    assert np.abs(x).max() <= b.position_m[0] * (1 + 1e-9)


def test_bounds_agree_with_the_continuous_filters(setup):
    """The discrete L1 norms are those of the continuous transfer functions (Tustin is close
    below a tenth of the rate): within 3 %."""
    w = setup.washout
    b = path_bounds(w)
    wt, z, wb = 2 * math.pi * w.translation.cutoff_hz, w.translation.damping, 2 * math.pi * w.translation.first_order_cutoff_hz
    tt = np.linspace(0, 80, 400001)
    _, hp = signal.impulse(signal.lti([1, 0], np.polymul([1, 2 * z * wt, wt * wt], [1, wb])), T=tt)
    assert b.position_m[0] == pytest.approx(w.translation.limit_mps2[0] * np.trapezoid(np.abs(hp), tt), rel=0.03)
    wr, zr = 2 * math.pi * w.rotation.cutoff_hz, w.rotation.damping
    _, ha = signal.impulse(signal.lti([1, 0], [1, 2 * zr * wr, wr * wr]), T=tt)
    assert b.rotation_rad[2] == pytest.approx(w.rotation.limit_radps[2] * np.trapezoid(np.abs(ha), tt), rel=0.03)


def test_map_file_round_trip_keeps_path_limits_and_provenance(setup, tmp_path):
    smap = setup.map
    assert smap.tilt_angle_limit_rad is not None and smap.washout_sha256 and smap.geometry_sha256
    again = map_from_mapping(map_to_mapping(smap), "x.yaml")
    assert again.tilt_angle_limit_rad == pytest.approx(smap.tilt_angle_limit_rad, abs=1e-6)
    np.testing.assert_allclose(again.rotation_limit_radps, smap.rotation_limit_radps, atol=1e-6)
    np.testing.assert_allclose(again.translation_limit_mps2, smap.translation_limit_mps2, atol=1e-4)
    # the adaptive engine runs the washout with them, classical without
    limited = limit_paths(smap, setup.washout)
    assert limited.tilt.angle_limit_rad <= setup.washout.tilt.angle_limit_rad
    assert max(limited.translation.limit_mps2) <= max(setup.washout.translation.limit_mps2)


DRIVE_SEEDS = [11, 12, 13]


@pytest.fixture(scope="module")
def family(setup):
    """{seed: (geometry, derived map, derivation)} of the random hexapods, derived once."""
    out = {}
    for seed in DRIVE_SEEDS:
        geo = random_hexapod(np.random.default_rng(seed))
        out[seed] = (geo, *derive_map(geo, setup.washout))
    return out


def test_derived_map_keeps_every_limit_on_random_hexapods(setup, test_drives, family):
    """Hexapods of the family, each with its map derived in the default mode (restore), on drives
    other than the derivation's battery: no sample leaves a limit, in restore mode and in the
    modes that map covers because they give the factor back later (release, latch); the
    classical washout leaves them on some."""
    latch, release = (replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=m))
                      for m in ("latch", "release"))
    classical_out = 0
    for seed, (geo, smap, derivation) in family.items():
        assert smap.derived_mode == "restore"
        for name, (acc, om) in test_drives.items():
            block = Engine(geo, setup.washout, smap, adaptive=True).step_block(acc, om)
            assert outside(geo, block, 100.0) == (0, 0), (seed, name, derivation.to_mapping())
            released = Engine(geo, release, smap, adaptive=True).step_block(acc, om)
            assert outside(geo, released, 100.0) == (0, 0), (seed, name, "release")
            latched = Engine(geo, latch, smap, adaptive=True).step_block(acc, om)
            assert outside(geo, latched, 100.0) == (0, 0), (seed, name, "latch")
            assert np.all(np.diff(latched.scale) <= 0.0), "latch: the factor never rises"
            classical = Engine(geo, setup.washout, smap, adaptive=False).step_block(acc, om)
            classical_out += sum(outside(geo, classical, 100.0))
    assert classical_out > 0, "the drives must be hard enough that classical leaves a limit"


def test_the_sample_logs_keep_every_limit_on_random_hexapods(setup, family):
    """The recorded and lap logs of sample_drives/ (a kart, a road car on a track and on a
    highway, race laps) on each hexapod of the family with its map (seed 11's has 0.22 m of
    stroke): no sample leaves a limit, and the legs' speeds alternate from sample to sample no
    more than classical's; classical leaves a limit on some."""
    classical_out = 0
    for path in sorted((ROOT / "sample_drives").glob("*.csv")):
        d = resample_drive(read_drive(path), setup.washout.rate_hz)
        for seed, (geo, smap, _) in family.items():
            block = Engine(geo, setup.washout, smap, adaptive=True).step_block(d.accel_mps2, d.omega_radps)
            assert outside(geo, block, setup.washout.rate_hz) == (0, 0), (seed, path.name)
            classical = Engine(geo, setup.washout, smap, adaptive=False).step_block(d.accel_mps2, d.omega_radps)
            classical_out += sum(outside(geo, classical, setup.washout.rate_hz))
            alternating = [two_sample_part(geo, b, setup.washout.rate_hz) for b in (block, classical)]
            assert alternating[0] <= 1.1 * alternating[1] + 10, (seed, path.name, alternating)
    assert classical_out > 0


def test_the_factor_given_back_keeps_the_battery_within_96_percent(setup, family):
    """The battery's manoeuvres (alone, not the derivation's 0.5 s chains) chained into one drive
    with 6 s of calm after each: the factor is given back in the calm, by restore (the default)
    and by release (its rule: docs/algorithm.md, "Release"), and the next manoeuvre meets it;
    every leg stays within 96 % of the stroke and of max_velocity."""
    manoeuvres = battery(setup.washout, chained=False)
    calm = np.zeros((int(6 * setup.washout.rate_hz), 3))
    acc = np.concatenate([x for _, a, _ in manoeuvres for x in (a, calm)])
    om = np.concatenate([x for _, _, o in manoeuvres for x in (o, calm)])
    for mode in ("restore", "release"):
        washout = replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=mode))
        released = 0
        for seed, (geo, smap, _) in [(0, (setup.geometry, setup.map, None))] + list(family.items()):
            block = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
            lengths = leg_lengths_independent(geo, block.pose)
            assert np.abs(lengths - geo.mid_length_m).max() <= 0.96 * 0.5 * geo.stroke_m, (mode, seed)
            speed = np.abs(np.diff(lengths, axis=0)).max() * setup.washout.rate_hz
            assert speed <= 0.96 * geo.max_velocity_mps, (mode, seed)
            low = np.flatnonzero(block.scale < 0.95)   # lowered, then all the way back to 1
            released += int(low.size > 0 and block.scale[low[0]:].max() >= 1.0 - 1e-9)
        assert released >= 2, (mode, "the factor must have been given back between manoeuvres")


def test_road_drives_of_random_hexapods_keep_the_sensitive_tuning(setup, family):
    """Issue 21 on the smaller hexapods of the family, each with its derived map: on phone-recorded
    road drives with calm moments (the highway, town and country: tests/road_drives.py) the
    default mode (restore) gives back what the factor took: wherever classical keeps the drive inside, the
    adaptive MCA (default settings) gives up at most 2 % of specific-force RMSE against the same
    MCA with its factors held at 1 (the map's path limits alone, which on a small platform
    compress strong vibration: docs/algorithm.md); it leaves the stroke on none."""
    drives = {k: d for k, d in road_drives(setup.washout.rate_hz, seed=1).items() if "road speed" not in k}
    judged = lowered = 0
    for seed in (11, 12):   # strokes 0.22 and 0.33 m
        geo, smap, _ = family[seed]
        held = replace(smap, scale=np.ones_like(smap.scale), filter=np.ones_like(smap.filter))
        rows = judge(replace(setup, geometry=geo, map=smap), drives)
        base = {r["drive"]: r for r in judge(replace(setup, geometry=geo, map=held), drives)}
        for r in rows:
            assert r["e_adaptive"] < 1.0, (seed, r)
            if r["inside"]:
                judged += 1
                lowered += r["scale_min"] < 1.0
                assert r["ratio"] <= 1.02 * base[r["drive"]]["ratio"], (seed, r, base[r["drive"]])
    assert judged >= 10 and lowered >= 3, (judged, lowered)


def test_actuators_too_slow_for_any_cue_get_no_map(setup):
    """At 1 mm/s the derived path limits would be a fifteenth of a perception threshold and less:
    no cue, so no map, and one line that says why (at 1e-9 m/s they were written to the map file
    as 0, which its loader refused). At 1 cm/s the path limits are above those minimums, and read
    back from a map file as derived."""
    from mca_cli.core.map_derivation import path_limits

    slow = replace(setup.geometry, max_velocity_mps=0.001)
    with pytest.raises(InputError, match="leave no room for a cue") as err:
        derive_map(slow, setup.washout)
    assert "max_velocity 0.001 m/s" in str(err.value)
    _, lim = path_limits(replace(setup.geometry, max_velocity_mps=0.01), setup.washout, tilt_reserve=0.2,
                         tilt_speed_share=0.25, instant_speed_share=0.9, source="test")
    smap = replace(setup.map, tilt_rate_limit_radps=lim.tilt_rate_radps, translation_limit_mps2=lim.translation_mps2,
                   rotation_limit_radps=lim.rotation_radps)
    back = map_from_mapping(map_to_mapping(smap), "slow.yaml")
    assert back.tilt_rate_limit_radps == pytest.approx(lim.tilt_rate_radps, rel=1e-3)
    assert np.allclose(back.translation_limit_mps2, lim.translation_mps2, rtol=1e-2)
    assert np.allclose(back.rotation_limit_radps, lim.rotation_radps, rtol=1e-2)


def test_map_for_another_geometry_or_washout_warns_once(tmp_path, capsys):
    import yaml

    other = hexapod_mapping(np.random.default_rng(3), stroke=0.4)
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(other))
    drive = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"
    assert main(["replay", str(drive), "--geometry", str(tmp_path / "other.yaml"), "--out", str(tmp_path / "a"),
                 "--no-plots", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("mca: warning:") == 1 and "another geometry" in err
    washout = yaml.safe_load(defaults.washout_path().read_text())
    washout["tilt"]["angle_limit_deg"] = 8.0
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(washout))
    assert main(["replay", str(drive), "--washout", str(tmp_path / "w.yaml"), "--out", str(tmp_path / "b"),
                 "--no-plots", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("mca: warning:") == 1 and "another washout" in err
    assert main(["replay", str(drive), "--out", str(tmp_path / "c"), "--no-plots", "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err
    # the shipped files with a comment added and a value written another way: the same content,
    # no warning (the map records the files' content hashes beside their bytes' hashes)
    (tmp_path / "w2.yaml").write_text(defaults.washout_path().read_text().replace("scale_tilt: true", "scale_tilt: yes")
                                      + "# tuned by hand, see the lab's notes\n")
    (tmp_path / "g2.yaml").write_text("# our rig\n" + defaults.geometry_path().read_text())
    assert main(["replay", str(drive), "--washout", str(tmp_path / "w2.yaml"), "--geometry", str(tmp_path / "g2.yaml"),
                 "--out", str(tmp_path / "d"), "--no-plots", "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_a_map_covers_its_own_mode_and_those_that_give_back_later(setup, family, tmp_path, capsys, monkeypatch):
    """The shipped map and the family's record the mode their battery ran in (restore, the
    washout's); `map generate --mode release` derives with the battery in release mode and the map
    records it; a run in restore mode with that map warns once, while release and latch runs with
    it, and every run with the shipped map, do not."""
    import yaml

    from mca_cli.core import map_derivation

    assert setup.map.derived_mode == "restore" and all(m.derived_mode == "restore" for _, m, _ in family.values())
    shipped = yaml.safe_load(defaults.map_path().read_text())
    ran_in = []

    class Found:   # the shipped map's derivation, as if its battery had run in the mode asked for
        token, scale_floor = False, shipped["derivation"]["scale_floor"]

        def to_mapping(self):
            return dict(shipped["derivation"], mode=ran_in[-1])

    def derive(geometry, washout, progress=None, **kw):   # the derivation itself: the family fixture
        ran_in.append(washout.adaptive.mode)
        return replace(setup.map, derived_mode=washout.adaptive.mode), Found()

    monkeypatch.setattr(map_derivation, "derive_map", derive)
    generated = tmp_path / "release_map.yaml"
    assert main(["map", "generate", "--mode", "release", "--out", str(generated), "-q"]) == 0
    monkeypatch.undo()
    assert ran_in == ["release"]
    err = capsys.readouterr().err   # one line: the restore map, the default, is the one measured safe in every mode
    assert err.count("\n") == 1 and err.startswith("mca: warning: a map derived in release mode has left")
    assert "derive it with --mode restore" in err
    smap = load_map(generated)
    assert smap.derived_mode == "release" and "mode: release" in generated.read_text()
    capsys.readouterr()
    drive = ROOT / "sample_drives" / "comma2k19_highway.csv"
    for mode, warned in (("restore", True), ("release", False), ("latch", False)):
        assert main(["replay", str(drive), "--map", str(generated), "--mode", mode, "--out", str(tmp_path / mode),
                     "--no-plots", "--no-html", "--quiet"]) == 0
        err = capsys.readouterr().err
        assert err.count("mca: warning:") == int(warned), (mode, err)
        assert not warned or "derived in release mode" in err
    for mode in ("restore", "release", "latch"):
        assert main(["replay", str(drive), "--mode", mode, "--out", str(tmp_path / f"s{mode}"),
                     "--no-plots", "--no-html", "--quiet"]) == 0
        assert "warning" not in capsys.readouterr().err
    # a map derived before the mode was recorded was derived in release (or latch) mode
    old = map_from_mapping(map_to_mapping(smap, derivation={"battery_max_excursion": 0.9,
                                                            "battery_max_velocity_ratio": 0.8}), "old.yaml")
    assert old.derived_mode == "release"
    assert map_from_mapping(map_to_mapping(smap), "plain.yaml").derived_mode is None


def test_a_token_floor_is_taken_only_without_an_equal_map_above_it(tmp_path):
    """map_derivation.choose: the most faithful safe candidate, an earlier one kept within the
    score tolerance; a token floor gives way to the first non-token candidate within the tolerance
    of it, whatever comes after; a misspelt mode in a map's derivation, and --mode with the plain
    rule, are errors."""
    from types import SimpleNamespace as C

    from mca_cli.core.map_derivation import SCORE_TOLERANCE as TOL, choose

    def cand(score, token, name):
        return (score, name, C(token=token))

    token_a, plain_b, token_c = cand(1.0, True, "a"), cand(1.0 + 0.5 * TOL, False, "b"), cand(1.0 - 0.5 * TOL, True, "c")
    assert choose([]) is None
    assert choose([token_a, plain_b, token_c])[1] == "b"     # c is not better than a by the tolerance
    assert choose([cand(1.0, False, "x"), cand(1.0 - 0.5 * TOL, False, "y")])[1] == "x"   # the earlier stays
    assert choose([token_a, cand(1.0 + 2 * TOL, False, "far")])[1] == "a"   # a token map wins by more than TOL
    assert choose([token_a, cand(1.0 - 2 * TOL, True, "better")])[1] == "better"
    smap = load_map(defaults.map_path())
    bad = map_to_mapping(smap, derivation={"battery_max_excursion": 0.9, "battery_max_velocity_ratio": 0.8,
                                           "mode": "Restore"})
    with pytest.raises(InputError, match="derivation.*expected mode one of restore, release, latch"):
        map_from_mapping(bad, "bad.yaml")
    assert main(["map", "generate", "--mode", "release", "--trigger", "0.5", "--out", str(tmp_path / "m.yaml")]) == 2
    assert not (tmp_path / "m.yaml").exists()


@pytest.mark.parametrize("seed", [21, 22, 23])
def test_random_chains_of_severe_manoeuvres_keep_every_limit(setup, family, seed):
    """The default mode (restore) gives the factor back while the platform still moves; its map
    is calibrated on the battery alone and chained in two fixed orders. Here pieces of the battery
    and of other severe drives (tests/hexapods.severe_drives, another seed) are chained at random
    (`chained_drive`): on the shipped platform and the family's hexapods with their derived maps,
    in restore mode and in release mode (which the restore-derived maps cover), no sample leaves
    a limit by the independent IK."""
    rng = np.random.default_rng(seed)
    pieces = [(a, o) for _, a, o in battery(setup.washout, chained=False)]
    pieces += list(severe_drives(100.0, seed=seed).values())
    platforms = [(setup.geometry, setup.map)] + [(g, m) for g, m, _ in family.values()]
    modes = [replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=m)) for m in ("restore", "release")]
    for trial in range(3):
        acc, om = chained_drive(rng, pieces)
        for geo, smap in platforms:
            for washout in modes:
                block = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
                assert outside(geo, block, 100.0) == (0, 0), (seed, trial, geo.stroke_m, washout.adaptive.mode)


def test_sensitivity_on_the_sample_drives(setup):
    """Issue 10's figures: Monza keeps 0 violations and an RMSE within 2 % of the previous map's
    5.4648 m/s² (the golden baseline before the derivation); on logs where classical stays
    inside, adaptive gives up at most 2 % of specific-force RMSE and of cue cost; the highway keeps
    >= 0.95."""
    from mca_cli.analysis.report import replay_report

    def report(path, adaptive):
        d = resample_drive(read_drive(ROOT / "sample_drives" / path), setup.washout.rate_hz)
        return replay_report(run(setup, d, adaptive=adaptive, start=(1.0, 1.0)), setup.geometry,
                             algorithm="x", inputs={}, cost=setup.cost)

    monza = report("monza_qss_lap.csv", True)
    assert monza.violations.length.samples == monza.violations.velocity.samples == 0
    assert monza.fidelity.summary.sf_rmse_mean <= 1.02 * 5.464787799
    for log in ("comma2k19_highway.csv", "racekeeper_mettet_r8.csv"):
        c, a = report(log, False), report(log, True)
        assert c.violations.length.samples == 0
        assert a.fidelity.summary.sf_rmse_mean <= 1.02 * c.fidelity.summary.sf_rmse_mean, log
        assert a.cost.per_second <= 1.02 * c.cost.per_second, log   # and at most 2 % of cue cost
    assert report("comma2k19_highway.csv", True).scale_final >= 0.95


def test_shipped_map_derivation_numbers(setup):
    """The shipped map was derived for the shipped geometry and washout (hashes match)."""
    from mca_cli.config.yamlio import file_sha256

    smap = load_map(defaults.map_path())
    assert smap.geometry_sha256 == file_sha256(defaults.geometry_path())
    assert smap.washout_sha256 == file_sha256(defaults.washout_path())
    assert 0.1 <= smap.scale.min() < 1.0


def test_a_jolt_does_not_latch_the_factor(setup):
    """A pothole in an ordinary drive (4 g for 50 ms, lateral and vertical, with a roll-rate
    spike) must not lower the factor for the rest of the drive."""
    from mca_cli.io.drive import Drive

    rate = setup.washout.rate_hz
    t = np.arange(int(120 * rate)) / rate
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    acc[:, 1] = 0.2 * G * np.sin(2 * math.pi * 0.05 * t)
    om[:, 2] = acc[:, 1] / 15
    k = int(60 * rate)
    acc[k:k + 5, 1:] += 40.0
    om[k:k + 5, 0] += 2.0
    res = run(setup, Drive(t, acc, om, "jolt"), adaptive=True, start=(1.0, 1.0))
    assert res.latched[0] == 1.0


def test_a_map_that_gives_up_more_than_the_bound_is_named_so(setup):
    """map generate's warning for a derived map whose ordinary driving gives up more than 2 %
    (no safe candidate gave up less), and none within the bound or for a map without the measure."""
    from mca_cli.commands.map import derivation_warnings

    assert derivation_warnings(setup.map, {"ordinary_loss": 0.0107}) == []
    assert derivation_warnings(setup.map, {"ordinary_loss": None}) == []
    (line,) = derivation_warnings(setup.map, {"ordinary_loss": 0.0541})
    assert line.startswith("on ordinary driving this map gives up 5.4 % of classical's") and "at most 2 %" in line
