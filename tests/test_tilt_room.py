"""The tilt's room above the map's path limits while the factor is high (docs/algorithm.md, "The
tilt's speed budget" and "The tilt's angle above the held tilt"): where a derived map holds the
tilt rate below the washout's, the tilt moves faster, up to the washout's rate, as far as every
leg's speed stays within the budget; where it holds the tilt angle below the washout's, the angle
limit grows with the factor from the held tilt at the map's floor to the washout's at 1. Classical
and maps without them are unchanged.

The platforms are the hexapods of the test family (tests/hexapods.py) whose derived tilt rate is at
most 0.8 of the washout's, or whose held tilt is at most 0.9 of its angle, found by the test from
seed 300 on (no seed that a benchmark or another test uses)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import lfilter

from hexapods import leg_lengths_independent, outside, random_hexapod, severe_drives, two_sample_part
from road_drives import ROAD_CAR, sf_rmse
from mca_cli.config.loaded_setup import load_setup
from mca_cli.config.scalemap import generate_map, map_from_mapping, map_to_mapping
from mca_cli.core.engine import Engine
from mca_cli.core.map_derivation import TILT_RESERVE, path_limits, with_tilt_room
from mca_cli.core.map_lookup import TILT_LIMIT_LAG_S, lookup, tilt_growth_floor, velocity_trigger
from mca_cli.errors import InputError
from tracklap import CarLimits, lap_drive

ROOT = Path(__file__).resolve().parents[1]


def bound_platforms(washout, count: int, bound: str = "rate"):
    """[(seed, geometry, map)]: the first `count` family hexapods from seed 300 whose derived tilt
    rate (bound "rate") is at most 0.8 of the washout's, or whose held tilt (bound "angle") is at most
    0.9 of its angle, each with the plain map rule, the derivation's path limits and
    its tilt budget."""
    out, seed = [], 300
    while len(out) < count:
        geo = random_hexapod(np.random.default_rng(seed))
        seed += 1
        try:
            _, limits = path_limits(geo, washout, tilt_reserve=TILT_RESERVE, tilt_speed_share=0.25,
                                    instant_speed_share=0.9, source="test")
        except InputError:
            continue
        if bound == "rate" and limits.tilt_rate_radps >= 0.8 * washout.tilt.rate_limit_radps:
            continue
        if bound == "angle" and limits.tilt_angle_rad >= 0.9 * washout.tilt.angle_limit_rad:
            continue
        smap = replace(generate_map(geo, trigger=0.7, velocity_trigger=0.85, scale_floor=0.3),
                       tilt_angle_limit_rad=limits.tilt_angle_rad, tilt_rate_limit_radps=limits.tilt_rate_radps,
                       translation_limit_mps2=limits.translation_mps2, rotation_limit_radps=limits.rotation_radps)
        out.append((seed - 1, geo, with_tilt_room(smap, washout)))
    return out


@pytest.fixture(scope="module")
def setup():
    return load_setup()


@pytest.fixture(scope="module")
def platforms(setup):
    return bound_platforms(setup.washout, 3)


@pytest.fixture(scope="module")
def angle_platforms(setup):
    return bound_platforms(setup.washout, 3, bound="angle")


def test_the_budget_is_a_share_of_the_maps_velocity_trigger(setup, platforms):
    """The budget is 0.9 of the velocity at which a leg at mid-stroke first lowers a factor, read
    from the map's own tables here; a map whose tilt rate is the washout's gets none."""
    for _, _, smap in platforms:
        v = np.linspace(0.0, 1.0, 100001)
        s_toward, f_toward = lookup(smap, np.zeros_like(v), v)
        s_away, f_away = lookup(smap, np.zeros_like(v), -v)
        first = v[np.flatnonzero((s_toward < 1) | (f_toward < 1) | (s_away < 1) | (f_away < 1))[0]]
        assert abs(velocity_trigger(smap) - first) <= 1.5e-3
        assert abs(smap.tilt_speed_budget - 0.9 * first) <= 1.5e-3   # the share the docs give
    assert with_tilt_room(setup.map, setup.washout).tilt_speed_budget is None   # shipped: 6 °/s both


def test_map_file_keeps_the_budget_and_refuses_a_bad_one(platforms):
    smap = platforms[0][2]
    data = map_to_mapping(smap)
    assert map_from_mapping(data, "m.yaml").tilt_speed_budget == pytest.approx(smap.tilt_speed_budget, abs=1e-4)
    for bad in (0.0, 1.5, "fast"):
        data["path_limits"]["tilt_speed_budget"] = bad
        with pytest.raises(InputError, match="tilt_speed_budget"):
            map_from_mapping(data, "m.yaml")


def drives(rate_hz: float) -> dict:
    """A road lap at 0.45 g, a racing lap at 1.2 g and the severe synthetic drives."""
    out = {}
    for name, limits in (("Spielberg road 0.45 g", CarLimits(mu=0.45, **ROAD_CAR)), ("Monza 1.2 g", CarLimits(mu=1.2))):
        line = name.split()[0]
        d = lap_drive(ROOT / "sample_drives" / "racelines" / f"{line}.csv", limits, rate_hz)
        out[name] = (d.accel_mps2, d.omega_radps)
    return out | severe_drives(rate_hz, seed=4)


def tilt_gains(geo, poses: np.ndarray) -> np.ndarray:
    """(n, 6, 2) ∂|l_i|/∂(roll, pitch) [m/rad] at the poses: central differences of the test's own
    leg lengths (a leg's speed is Σ ∂|l_i|/∂q_j · q̇_j over the pose coordinates q)."""
    out = np.empty((poses.shape[0], 6, 2))
    for j, axis in enumerate((3, 4)):
        up, down = poses.copy(), poses.copy()
        up[:, axis] += 1e-6
        down[:, axis] -= 1e-6
        out[:, :, j] = (leg_lengths_independent(geo, up) - leg_lengths_independent(geo, down)) / 2e-6
    return out


def test_the_tilt_is_faster_only_within_the_budget(setup, platforms):
    """With the rotation path off, the pose's roll and pitch are the tilt's. Its rate never passes
    the washout's. Where it passes the map's, the part beyond the map's rate (the rate clipped to
    the map's is what the tilt would have done without a budget) takes no leg's speed past the
    budget, unless that leg was already beyond it without that part and it brings the leg back;
    up to the one sample's change of pose the budget is taken at. And it does pass the map's."""
    washout = replace(setup.washout, rotation=replace(setup.washout.rotation, scale=(0.0, 0.0, 0.0)))
    rate_hz = washout.rate_hz
    faster = 0
    for seed, geo, smap in platforms:
        budget = smap.tilt_speed_budget * geo.max_velocity_mps
        for name, (acc, om) in drives(rate_hz).items():
            b = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
            rate = np.diff(np.vstack([np.zeros((1, 2)), b.pose[:, [3, 4]]]), axis=0) * rate_hz   # roll, pitch
            assert np.abs(rate).max() <= washout.tilt.rate_limit_radps + 1e-9, (seed, name)
            fast = np.flatnonzero((np.abs(rate) > smap.tilt_rate_limit_radps + 1e-9).any(axis=1))
            faster += fast.size
            if not fast.size:
                continue
            extra = rate[fast] - np.clip(rate[fast], -smap.tilt_rate_limit_radps, smap.tilt_rate_limit_radps)
            speed = b.velocities_mps[fast]
            without = speed - np.einsum("nij,nj->ni", tilt_gains(geo, b.pose[fast]), extra)
            allowed = np.maximum(budget, np.abs(without)) + 0.01 * geo.max_velocity_mps
            assert np.all(np.abs(speed) <= allowed), (seed, name, float(np.max(np.abs(speed) - allowed)))
    assert faster > 1000


def path_limit_ratios(setup, platforms, mu: float, variants) -> list:
    """[(lap, seed, {label: ratio})]: on two laps of Spielberg and of Monza at grip mu with the road
    car, on each platform where classical keeps the laps inside, the specific-force RMSE of the
    map's path limits alone (its factors held at 1) against classical's, for each variant
    (label, function of the held map → the map to run)."""
    out = []
    for line in ("Spielberg", "Monza"):
        d = lap_drive(ROOT / "sample_drives" / "racelines" / f"{line}.csv", CarLimits(mu=mu, **ROAD_CAR),
                      setup.washout.rate_hz, laps=2)
        for seed, geo, smap in platforms:
            held = replace(smap, scale=np.ones_like(smap.scale), filter=np.ones_like(smap.filter))
            classical = Engine(geo, setup.washout, smap, adaptive=False).step_block(d.accel_mps2, d.omega_radps)
            if np.abs(classical.lengths_m - geo.mid_length_m).max() >= 0.5 * geo.stroke_m:
                continue
            ratio = {}
            for label, variant in variants:
                b = Engine(geo, setup.washout, variant(held), adaptive=True).step_block(d.accel_mps2, d.omega_radps)
                ratio[label] = sf_rmse(b, d.accel_mps2) / sf_rmse(classical, d.accel_mps2)
            out.append((line, seed, ratio))
    return out


def test_the_budget_gives_back_what_the_tilt_rate_limit_took(setup, platforms):
    """Issue 21 on platforms whose tilt rate the map holds below the washout's: on road laps that
    classical keeps inside, the map's path limits alone (its factors held at 1) cost, with the
    budget, within 0.2 % of specific-force RMSE what they cost with the washout's own tilt rate
    (the rest is the held tilt's angle and the narrowed soft limits), and more without it."""
    def rate_alone(m):   # the angle as the washout's, to see the rate alone
        return replace(m, tilt_angle_at_full_scale_rad=None, tilt_angle_limit_rad=None)

    rows = path_limit_ratios(setup, platforms, 0.4, (
        ("budget", rate_alone),
        ("rate limit", lambda m: rate_alone(replace(m, tilt_speed_budget=None))),
        ("washout's rate", lambda m: rate_alone(replace(m, tilt_speed_budget=None, tilt_rate_limit_radps=None)))))
    for line, seed, ratio in rows:
        assert ratio["budget"] <= ratio["washout's rate"] + 0.002, (line, seed, ratio)
        assert ratio["rate limit"] > ratio["budget"] + 0.005, (line, seed, ratio)
    assert len(rows) >= 4


def test_the_report_counts_the_tilt_rate_held_between_the_two_rates(setup, platforms):
    """The report's path-limit watch (analysis/path_limits.py) reads the tilt rate from the pose:
    with a budget, a tilt at the washout's own rate was not held by the map, one between the
    map's rate and the washout's was; without a budget, both are at or beyond the map's limit."""
    from mca_cli.analysis.path_limits import path_limit_watch

    smap = platforms[0][2]
    map_rate, own_rate = smap.tilt_rate_limit_radps, setup.washout.tilt.rate_limit_radps
    dt = 1.0 / setup.washout.rate_hz
    pitch = np.concatenate([np.arange(0, 11) * own_rate * dt,                   # from 0, 10 moves at 6 °/s
                            10 * own_rate * dt + np.arange(1, 21) * 0.5 * (map_rate + own_rate) * dt])
    pose = np.zeros((pitch.size, 6))
    pose[:, 4] = pitch
    zeros = np.zeros((pitch.size, 3))
    for m, held in ((smap, 20), (replace(smap, tilt_speed_budget=None), 30)):
        watch = path_limit_watch(setup.washout, m)
        watch.add(zeros, zeros, pose)
        assert watch.acted().get("tilt rate") == held


def test_the_tilt_angle_grows_with_the_factor(setup, angle_platforms):
    """With the rotation path off, the pose's roll and pitch are the tilt's: at every sample within
    the limit at that sample's factor lagged by TILT_LIMIT_LAG_S (the held tilt at the map's floor,
    the washout's angle at 1, linear between) or coming back to it at least at the map's rate where
    the limit fell, and beyond the held tilt on many samples."""
    washout = replace(setup.washout, rotation=replace(setup.washout.rotation, scale=(0.0, 0.0, 0.0)))
    beyond = lagging = 0
    for seed, geo, smap in angle_platforms:
        held, top = smap.tilt_angle_limit_rad, smap.tilt_angle_at_full_scale_rad
        assert top == washout.tilt.angle_limit_rad > held
        floor = tilt_growth_floor(smap)
        for name, (acc, om) in drives(washout.rate_hz).items():
            b = Engine(geo, washout, smap, adaptive=True).step_block(acc, om)
            # the lag dx/dt = (s − x)/τ, exact for s held over a sample, by scipy's filter
            a1 = np.exp(-1.0 / (washout.rate_hz * TILT_LIMIT_LAG_S))
            lagged = lfilter([1.0 - a1], [1.0, -a1], b.scale, zi=[a1 * b.scale[0]])[0]
            limit = held + (top - held) * np.clip((lagged - floor) / (1.0 - floor), 0.0, 1.0)
            tilt = np.abs(b.pose[:, 3:5])
            # a tilt above a limit that fell comes back at least at the map's rate
            back = np.vstack([np.zeros((1, 2)), tilt[:-1]]) - smap.tilt_rate_limit_radps / washout.rate_hz
            over = tilt - np.maximum(limit[:, None], back)
            assert np.all(over <= 1e-12), (seed, name, float(over.max()))
            unlagged = held + (top - held) * np.clip((b.scale - floor) / (1.0 - floor), 0.0, 1.0)
            lagging += int(np.count_nonzero(tilt - np.maximum(unlagged[:, None], back) > 1e-6))
            beyond += int(np.count_nonzero(tilt.max(axis=1) > held + np.radians(0.2)))
    assert beyond > 1000
    assert lagging > 0, "the lag must hold the limit above the applied factor's while it falls"


def test_the_angle_gives_back_what_the_held_tilt_took(setup, angle_platforms):
    """On road laps that classical keeps inside, the map's path limits alone (its factors held at
    1) cost, with the tilt's room, within 0.2 % of specific-force RMSE what they cost with the
    washout's own tilt angle and rate (the rest is the narrowed soft limits), and more without it."""
    rows = path_limit_ratios(setup, angle_platforms, 0.3, (
        ("room", lambda m: m),
        ("held tilt", lambda m: replace(m, tilt_angle_at_full_scale_rad=None)),
        ("washout's tilt", lambda m: replace(m, tilt_speed_budget=None, tilt_rate_limit_radps=None,
                                             tilt_angle_limit_rad=None, tilt_angle_at_full_scale_rad=None))))
    for line, seed, ratio in rows:
        assert ratio["room"] <= ratio["washout's tilt"] + 0.002, (line, seed, ratio)
        assert ratio["held tilt"] > ratio["room"] + 0.002, (line, seed, ratio)
    assert len(rows) >= 3


def test_map_generate_names_the_tilts_room(platforms):
    """`mca map generate`'s line names the angle at a factor of 1 and the speed budget, each kind of
    number in its one format (degrees with 2 decimals, |v|/v_max with 3)."""
    from mca_cli.commands.map import generate_summary

    smap = replace(platforms[0][2], tilt_angle_limit_rad=np.radians(8.4), tilt_angle_at_full_scale_rad=np.radians(10.0))
    d = {"tilt_angle_limit_deg": 8.4, "scale_floor": 0.1, "trigger": 0.7, "full": 1.0,
         "velocity_trigger": 0.95, "battery_max_excursion": 0.9, "battery_max_velocity_ratio": 0.9}
    text = generate_summary("m", d, smap)
    assert "tilt limit 8.40° at the floor, 10.00° at a factor of 1" in text
    assert f"tilt rate {np.degrees(smap.tilt_rate_limit_radps):.2f}°/s" in text
    assert f"within |v|/v_max {smap.tilt_speed_budget:.3f}" in text
    assert "at a factor of 1" not in generate_summary("m", d)


def test_the_report_counts_the_tilt_angle_held_at_the_samples_limit(setup, angle_platforms):
    """With the angle growing with the factor, the report's watch counts a tilt at the limit of its
    sample's factor, below the washout's own: at the floor the held tilt is the map's doing, at a
    factor of 1 the washout's 10° is not; without the growth, both count."""
    from mca_cli.analysis.path_limits import AT_LIMIT, path_limit_watch

    smap = angle_platforms[0][2]
    floor, held = tilt_growth_floor(smap), smap.tilt_angle_limit_rad
    # the factor at the floor, then at 1, the tilt level until the lagged factor has reached 1 too
    pose = np.zeros((120, 6))
    pose[:10, 4], pose[110:, 4] = held, setup.washout.tilt.angle_limit_rad
    scale = np.r_[np.full(10, floor), np.ones(110)]
    zeros = np.zeros((120, 3))
    for m, counted in ((smap, 10), (replace(smap, tilt_angle_at_full_scale_rad=None), 20)):
        watch = path_limit_watch(setup.washout, m)
        watch.add(zeros, zeros, pose, scale)
        assert watch.acted().get("tilt angle") == counted
    # a factor falling from 1 to the floor, the tilt at the limit of the applied factor: below the
    # lagged limit while the lag holds it higher, so counted only where the two are within 0.1 %;
    # the same streamed in blocks of any length
    top, rate = smap.tilt_angle_at_full_scale_rad, setup.washout.rate_hz
    scale = np.r_[np.ones(20), np.linspace(1.0, floor, 50), np.full(60, floor)]
    applied_limit = held + (top - held) * np.clip((scale - floor) / (1.0 - floor), 0.0, 1.0)
    a1 = np.exp(-1.0 / (rate * TILT_LIMIT_LAG_S))
    lagged = lfilter([1.0 - a1], [1.0, -a1], scale, zi=[a1])[0]
    lagged_limit = held + (top - held) * np.clip((lagged - floor) / (1.0 - floor), 0.0, 1.0)
    expected = int(np.count_nonzero((applied_limit >= AT_LIMIT * lagged_limit)
                                    & (lagged_limit < AT_LIMIT * setup.washout.tilt.angle_limit_rad)))
    pose = np.zeros((scale.size, 6))
    pose[:, 4] = applied_limit
    zeros = np.zeros((scale.size, 3))
    unlagged = int(np.count_nonzero(applied_limit < AT_LIMIT * setup.washout.tilt.angle_limit_rad))
    assert 0 < expected < unlagged - 10   # the lag holds the limit above the tilt on some samples
    for cuts in ([], [7, 41, 42, 90], list(range(1, scale.size))):
        watch = path_limit_watch(setup.washout, smap)
        for part in np.split(np.arange(scale.size), cuts):
            watch.add(zeros[part], zeros[part], pose[part], scale[part])
        assert watch.acted().get("tilt angle") == expected, cuts


def test_the_angle_never_grows_past_the_washout_in_use(setup):
    """A map derived for a 10° washout, run with a washout that allows 6°: the adaptive tilt stays
    within 6° at a factor of 1 (the map's angle at full scale is capped by the washout in use),
    as classical's does."""
    washout = replace(setup.washout, tilt=replace(setup.washout.tilt, angle_limit_rad=np.radians(6.0)),
                      rotation=replace(setup.washout.rotation, scale=(0.0, 0.0, 0.0)))
    assert setup.map.tilt_angle_at_full_scale_rad == pytest.approx(np.radians(10.0))
    acc = np.zeros((1500, 3))
    acc[100:, 0] = 4.0   # a held surge: the tilt's target is beyond 6°
    b = Engine(setup.geometry, washout, setup.map, adaptive=True).step_block(acc, np.zeros_like(acc))
    assert b.scale.min() == 1.0
    assert np.abs(b.pose[:, 4]).max() == pytest.approx(np.radians(6.0), abs=1e-12)


def test_map_file_keeps_the_angle_at_full_scale_and_refuses_one_below_the_held_tilt(setup):
    data = map_to_mapping(setup.map)
    assert data["path_limits"]["tilt_angle_at_full_scale_deg"] == 10.0
    back = map_from_mapping(data, "m.yaml")
    assert back.tilt_angle_at_full_scale_rad == pytest.approx(np.radians(10.0))
    data["path_limits"]["tilt_angle_limit_deg"] = data["path_limits"]["tilt_angle_at_full_scale_deg"] = 0.549
    assert map_from_mapping(data, "m.yaml").tilt_angle_at_full_scale_rad == pytest.approx(np.radians(0.549))
    data["path_limits"]["tilt_angle_at_full_scale_deg"] = 0.5
    with pytest.raises(InputError, match="tilt_angle_at_full_scale_deg"):
        map_from_mapping(data, "m.yaml")


def test_the_factor_and_a_tilt_at_its_grown_limit_do_not_alternate(setup):
    """A rig whose tilt sits at the angle limit that grows with the factor (short, slow actuators:
    tests/data/short_stroke_rig.yaml, with its derived map), on the sample race laps and the kart:
    its legs' speeds alternate from sample to sample no more than classical's, which has no factor
    (the laps' own kinks). With the angle limit following the applied factor without the lag
    (the kernel's lag share 1), a factor that falls moves the tilt, the legs and the map's target
    at once, and they alternate on several times as many samples."""
    import mca_cli.core.kernel as K
    from mca_cli.config.geometry import load_geometry
    from mca_cli.config.scalemap import load_map
    from mca_cli.io.drive import read_drive
    from mca_cli.io.resample import resample_drive

    geo = load_geometry(ROOT / "tests" / "data" / "short_stroke_rig.yaml")
    smap = load_map(ROOT / "tests" / "data" / "short_stroke_rig_map.yaml")
    assert smap.tilt_angle_at_full_scale_rad > smap.tilt_angle_limit_rad   # the limit grows
    rate, lowered = setup.washout.rate_hz, 0
    for name in ("monza_qss_lap.csv", "spielberg_qss_lap.csv", "krp_kart_essay.csv"):
        d = resample_drive(read_drive(ROOT / "sample_drives" / name), setup.washout.rate_hz)
        classical = Engine(geo, setup.washout, smap, adaptive=False).step_block(d.accel_mps2, d.omega_radps)
        lagged = Engine(geo, setup.washout, smap, adaptive=True)
        unlagged = Engine(geo, setup.washout, smap, adaptive=True)
        assert 0.0 < lagged.params[K.P_K_LAG] < 1.0
        unlagged.params[K.P_K_LAG] = 1.0
        b = lagged.step_block(d.accel_mps2, d.omega_radps)
        lowered += b.scale.min() < 0.6
        base = two_sample_part(geo, classical, rate)
        assert two_sample_part(geo, b, rate) <= 1.1 * base + 10, name
        u = unlagged.step_block(d.accel_mps2, d.omega_radps)
        assert two_sample_part(geo, u, rate) > 3 * base, name
        assert outside(geo, b, setup.washout.rate_hz) == (0, 0), name
    assert lowered == 3


@pytest.mark.parametrize("rate_hz", [1.0, 10.0, 100.0, 1000.0, 10000.0])
def test_the_lagged_factor_is_the_kernels_recursion(rate_hz):
    """map_lookup.lagged_factor, computed in chunks at once, against the recursion sample by sample
    (x += share·(s − x), as the kernel runs it) on random traces of many lengths, with the value it
    carries to the next block."""
    from mca_cli.core.map_lookup import lagged_factor, tilt_limit_lag_share

    share, rng = tilt_limit_lag_share(rate_hz), np.random.default_rng(int(rate_hz))
    for n in (1, 2, 63, 64, 65, 700, 8193):
        s = rng.uniform(0.05, 1.0, n)
        got, last = lagged_factor(s, rate_hz, 0.7)
        x, want = 0.7, np.empty(n)
        for k in range(n):
            x += share * (s[k] - x)
            want[k] = x
        assert np.max(np.abs(got - want)) < 1e-12 and abs(last - x) < 1e-12, (n, float(np.max(np.abs(got - want))))
    assert lagged_factor(np.empty(0), rate_hz, 0.3)[1] == 0.3
    assert lagged_factor([0.5, 0.4], rate_hz)[0][0] == pytest.approx(0.5, abs=1e-15)   # starts at its first factor
