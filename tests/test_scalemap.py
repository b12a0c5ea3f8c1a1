"""The adaptive scale map (docs/conventions.md, docs/algorithm.md): bilinear look-up by hand and against scipy,
validation at load, and the map generated from the actuator limits."""

from __future__ import annotations

import copy
import inspect

import numpy as np
import pytest
import yaml
from scipy.interpolate import RegularGridInterpolator

from mca_cli.errors import InputError
from mca_cli.config.geometry import geometry_from_mapping
from mca_cli.config.scalemap import ScaleMap, generate_map, load_map, map_from_mapping
from mca_cli.core.map_lookup import lookup, trigger_excursion

E3 = [0.0, 0.5, 1.0]
V3 = [0.0, 0.5, 1.0]
S3 = [[1.0, 1.0, 0.9],
      [1.0, 0.8, 0.6],
      [0.7, 0.5, 0.3]]
F3 = [[1.0, 1.0, 1.0],
      [1.0, 0.9, 0.8],
      [0.8, 0.7, 0.6]]
DATA = {"name": "small", "excursion": E3, "velocity": V3, "scale": S3, "filter": F3}

GEOMETRY = geometry_from_mapping({
    "name": "g",
    "base_joints": {"radius": 1.2, "angles_deg": [350, 10, 110, 130, 230, 250], "z": 0.0},
    "platform_joints": {"radius": 0.8, "angles_deg": [310, 50, 70, 170, 190, 290], "z": 0.0},
    "neutral_height": 0.9764,
    "actuator": {"min_length": 1.05, "max_length": 1.45, "max_velocity": 0.5, "max_acceleration": 5.0},
}, "g.yaml")


def small_map():
    return map_from_mapping(copy.deepcopy(DATA), "small.yaml")


# ------------------------------------------------------------------ look-up


@pytest.mark.parametrize("e, v, scale, filt", [
    # grid points
    (0.0, 0.0, 1.0, 1.0), (0.5, 0.5, 0.8, 0.9), (1.0, 1.0, 0.3, 0.6), (1.0, 0.0, 0.7, 0.8),
    # centre of the first cell: mean of 1, 1, 1, 0.8 = 0.95; filter mean of 1, 1, 1, 0.9 = 0.975
    (0.25, 0.25, 0.95, 0.975),
    # on a cell edge: halfway between rows e = 0.5 (0.8) and e = 1 (0.5) at v = 0.5
    (0.75, 0.5, 0.65, 0.8),
    # halfway along row e = 0.5 between 0.8 and 0.6
    (0.5, 0.75, 0.7, 0.85),
    # e = 0.6 (tx = 0.2), v = 0.9 (ty = 0.8) in the cell [0.5, 1]²:
    # 0.8·0.2·0.8 + 0.2·0.2·0.5 + 0.8·0.8·0.6 + 0.2·0.8·0.3 = 0.128 + 0.02 + 0.384 + 0.048 = 0.58
    # filter: 0.8·0.2·0.9 + 0.2·0.2·0.7 + 0.8·0.8·0.8 + 0.2·0.8·0.6 = .144 + .028 + .512 + .096 = 0.78
    (0.6, 0.9, 0.58, 0.78),
    # clamped beyond the axes
    (2.0, 5.0, 0.3, 0.6), (-1.0, -1.0, 1.0, 1.0), (0.75, -3.0, 0.85, 0.9), (3.0, 0.25, 0.6, 0.75),
])
def test_lookup_by_hand(e, v, scale, filt):
    s, f = lookup(small_map(), np.array([e]), np.array([v]))
    assert s[0] == pytest.approx(scale, abs=1e-12)
    assert f[0] == pytest.approx(filt, abs=1e-12)


def test_lookup_matches_scipy_on_random_points():
    rng = np.random.default_rng(17)
    e_ax = np.array([0.0, 0.1, 0.35, 0.5, 0.8, 1.0])
    v_ax = np.array([-0.5, 0.0, 0.2, 0.7, 1.0])
    table = rng.uniform(0.2, 1.0, (e_ax.size, v_ax.size))
    filt = rng.uniform(0.2, 1.0, (e_ax.size, v_ax.size))
    smap = ScaleMap("r", e_ax, v_ax, table, filt)
    e = rng.uniform(-0.3, 1.3, 500)
    v = rng.uniform(-0.8, 1.4, 500)
    s, f = lookup(smap, e, v)
    pts = np.stack([np.clip(e, 0.0, 1.0), np.clip(v, -0.5, 1.0)], axis=1)
    np.testing.assert_allclose(s, RegularGridInterpolator((e_ax, v_ax), table)(pts), atol=1e-12)
    np.testing.assert_allclose(f, RegularGridInterpolator((e_ax, v_ax), filt)(pts), atol=1e-12)


def test_load_map_from_file(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(DATA), encoding="utf-8")
    smap = load_map(p)
    np.testing.assert_array_equal(smap.scale, S3)
    np.testing.assert_array_equal(smap.filter, F3)
    no_filter = {k: v for k, v in DATA.items() if k != "filter"}
    assert np.all(map_from_mapping(no_filter, "x.yaml").filter == 1.0)


def test_shipped_map_loads_and_is_valid():
    from pathlib import Path

    smap = load_map(Path(__file__).resolve().parent.parent / "maps" / "default.yaml")
    assert np.all(np.diff(smap.excursion) > 0) and np.all(np.diff(smap.velocity) > 0)
    assert np.all((smap.scale > 0) & (smap.scale <= 1)) and np.all((smap.filter > 0) & (smap.filter <= 1))
    # at rest at mid-stroke nothing is scaled down
    s, f = lookup(smap, np.array([0.0]), np.array([0.0]))
    assert s[0] == 1.0 and f[0] == 1.0


# ------------------------------------------------------------------ validation


def _expect(tmp_path, data, key_fragment):
    p = tmp_path / "bad-map.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_map(p)
    msg = str(err.value)
    assert str(p) in msg, msg
    assert key_fragment in msg, msg
    return msg


@pytest.mark.parametrize("key, axis", [
    ("excursion", [0.0, 0.5, 0.5]), ("excursion", [0.0, 1.0, 0.5]),
    ("velocity", [0.0, 1.0, 0.5]), ("velocity", [1.0, 0.5, 0.0]),
])
def test_non_monotone_axes_rejected(tmp_path, key, axis):
    data = copy.deepcopy(DATA)
    data[key] = axis
    msg = _expect(tmp_path, data, f"'{key}'")
    assert "increasing" in msg


@pytest.mark.parametrize("table, value, shown", [
    ("scale", 0.0, "scale[1][2]"), ("scale", 1.2, "scale[1][2]"), ("scale", -0.1, "scale[1][2]"),
    ("filter", 0.0, "filter[1][2]"), ("filter", 1.0001, "filter[1][2]"),
])
def test_factors_outside_unit_interval_rejected(tmp_path, table, value, shown):
    data = copy.deepcopy(DATA)
    data[table][1][2] = value
    _expect(tmp_path, data, shown)


def test_factor_exactly_one_is_allowed():
    data = copy.deepcopy(DATA)
    data["scale"][2][2] = 1.0
    assert map_from_mapping(data, "ok.yaml").scale[2, 2] == 1.0


@pytest.mark.parametrize("mutate, shown", [
    (lambda d: d.update(scale=[[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]), "scale"),
    (lambda d: d.update(excursion=[0.0]), "excursion"),
    (lambda d: d.update(velocity=["a", "b", "c"]), "velocity"),
    (lambda d: d.update(colour=1), "colour"),
    (lambda d: d.update(excursion=[-0.5, 0.5, 1.0]), "excursion"),
    # each cell named by its place; a scalar where a table goes is named as the table
    (lambda d: d.update(scale=0.5), "key 'scale': expected a list of equal-length rows of numbers, got 0.5"),
    (lambda d: d["scale"].__setitem__(1, 3), "key 'scale[1]': expected a row (a list) of numbers, got 3"),
    (lambda d: d["filter"][1].__setitem__(0, "high"), "key 'filter[1][0]': expected a finite number, got 'high'"),
    (lambda d: d["scale"][2].__setitem__(1, float("nan")), "key 'scale[2][1]': expected a finite number, got nan"),
    (lambda d: d["scale"][0].__setitem__(0, 10 ** 400), "the integer '10000000000000000000... is beyond every floating-point"),
    (lambda d: d.update(velocity=[0.0, float("inf"), 1.0]), "key 'velocity[1]': expected a finite number, got inf"),
])
def test_other_map_errors(tmp_path, mutate, shown):
    data = copy.deepcopy(DATA)
    mutate(data)
    _expect(tmp_path, data, shown)


# ------------------------------------------------------------------ generated map


def _generated():
    kwargs = dict(a_stop_mps2=5.0, trigger=0.5, full=0.9, scale_floor=0.2, filter_floor=0.4)
    if "velocity_trigger" in inspect.signature(generate_map).parameters:
        kwargs["velocity_trigger"] = 0.8    # keep a velocity-only trigger out of the hand checks
    return generate_map(GEOMETRY, **kwargs)


def _at(smap, e, v):
    i = int(np.flatnonzero(np.isclose(smap.excursion, e))[0])
    j = int(np.flatnonzero(np.isclose(smap.velocity, v))[0])
    return smap.scale[i, j], smap.filter[i, j]


def test_generated_map_is_valid_and_one_below_the_trigger():
    smap = _generated()
    assert np.all(np.diff(smap.excursion) > 0) and np.all(np.diff(smap.velocity) > 0)
    assert smap.excursion[0] == 0.0 and smap.excursion[-1] == 1.0 and smap.velocity[-1] == 1.0
    assert np.all((smap.scale > 0) & (smap.scale <= 1))
    # stopping distance at v: (v·0.5 m/s)²/(2·5 m/s²)/(0.2 m) in units of half the stroke
    e = smap.excursion[:, None]
    v = np.clip(smap.velocity[None, :], 0.0, None)
    predicted = e + (v * 0.5) ** 2 / 10.0 / 0.2
    below = (predicted <= 0.5) & (np.abs(smap.velocity[None, :]) <= 0.8)
    assert below.sum() > 10
    assert np.all(smap.scale[below] == 1.0) and np.all(smap.filter[below] == 1.0)
    # beyond 'full' the factor is the floor
    beyond = predicted >= 0.9
    assert beyond.sum() > 5
    np.testing.assert_allclose(smap.scale[beyond], 0.2, atol=1e-12)
    np.testing.assert_allclose(smap.filter[beyond], 0.4, atol=1e-12)


def test_generated_map_is_monotone_non_increasing():
    smap = _generated()
    assert np.all(np.diff(smap.scale, axis=0) <= 1e-12)
    assert np.all(np.diff(smap.filter, axis=0) <= 1e-12)
    toward = smap.velocity >= 0.0     # velocity toward the nearer limit
    assert np.all(np.diff(smap.scale[:, toward], axis=1) <= 1e-12)
    assert np.all(np.diff(smap.filter[:, toward], axis=1) <= 1e-12)


def test_generated_map_stopping_distance_rule_by_hand():
    smap = _generated()
    # e = 0.5, v = 0.5·max_velocity = 0.25 m/s: stopping distance 0.25²/(2·5) = 0.00625 m,
    # 0.03125 of half the stroke (0.2 m) → predicted 0.53125; weight (0.53125 − 0.5)/(0.9 − 0.5)
    # = 0.078125 → scale 1 − 0.078125·(1 − 0.2) = 0.9375, filter 1 − 0.078125·0.6 = 0.953125
    s, f = _at(smap, 0.5, 0.5)
    assert s == pytest.approx(0.9375, abs=1e-12)
    assert f == pytest.approx(0.953125, abs=1e-12)
    # e = 0.7 at rest: weight 0.5 → scale 0.6, filter 0.7
    s, f = _at(smap, 0.7, 0.0)
    assert s == pytest.approx(0.6, abs=1e-12) and f == pytest.approx(0.7, abs=1e-12)
    # the corridor at rest starts at the trigger
    assert trigger_excursion(smap) == pytest.approx(0.5, abs=1e-3)


def test_generate_map_rejects_bad_settings():
    with pytest.raises(InputError):
        generate_map(GEOMETRY, trigger=0.9, full=0.5)
    with pytest.raises(InputError):
        generate_map(GEOMETRY, scale_floor=0.0)
    with pytest.raises(InputError):
        generate_map(GEOMETRY, a_stop_mps2=-1.0)


def test_libyaml_and_pure_python_loaders_read_the_same(monkeypatch):
    """The shipped configs read through libyaml (when PyYAML has it) equal the pure-Python
    loader's reading; a document libyaml refuses gets the pure-Python loader's error."""
    from mca_cli.config import defaults
    from mca_cli.config import yamlio

    paths = (defaults.map_path(), defaults.geometry_path(), defaults.washout_path())
    fast = [yamlio.read_yaml_mapping(p) for p in paths]
    monkeypatch.delattr(yaml, "CSafeLoader", raising=False)
    assert [yamlio.read_yaml_mapping(p) for p in paths] == fast
    with pytest.raises(yaml.YAMLError) as pure:
        yamlio._parse("a: [1, 2\nb: 3\n")
    monkeypatch.undo()
    with pytest.raises(yaml.YAMLError) as either:
        yamlio._parse("a: [1, 2\nb: 3\n")
    assert str(either.value) == str(pure.value)
