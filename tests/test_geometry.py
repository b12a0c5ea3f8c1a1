"""Geometry loading and validation (docs/conventions.md)."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from mca_cli.errors import InputError
from mca_cli.config.geometry import geometry_from_mapping, load_geometry

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "configs" / "geometry.yaml"

BASE_DEG = [350, 10, 110, 130, 230, 250]
PLAT_DEG = [310, 50, 70, 170, 190, 290]

GOOD = {
    "name": "t",
    "base_joints": {"radius": 1.2, "angles_deg": BASE_DEG, "z": 0.0},
    "platform_joints": {"radius": 0.8, "angles_deg": PLAT_DEG, "z": 0.0},
    "neutral_height": 1.0,
    "actuator": {"min_length": 1.05, "max_length": 1.45, "max_velocity": 0.5},
}


def _write(tmp_path, data, name="geo.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


def _expect_error(tmp_path, data, key_fragment):
    p = _write(tmp_path, data)
    with pytest.raises(InputError) as err:
        load_geometry(p)
    msg = str(err.value)
    assert str(p) in msg, msg
    assert key_fragment in msg, msg
    return msg


def test_shipped_geometry_loads_with_neutral_legs_at_mid_stroke():
    geo = load_geometry(SHIPPED)
    raw = yaml.safe_load(SHIPPED.read_text())
    lmin, lmax = raw["actuator"]["min_length"], raw["actuator"]["max_length"]
    legs = geo.neutral_leg_lengths_m()
    assert legs.shape == (6,)
    np.testing.assert_allclose(legs, 0.5 * (lmin + lmax), atol=1e-3)
    # independent of the code: all joint pairs of the shipped file are 40 deg apart on
    # 1.2 m / 0.8 m circles (checked here), so every leg is sqrt(d² + h²)
    b, p = raw["base_joints"], raw["platform_joints"]
    d2 = b["radius"] ** 2 + p["radius"] ** 2 - 2 * b["radius"] * p["radius"] * math.cos(math.radians(40))
    for ab, ap in zip(b["angles_deg"], p["angles_deg"]):
        assert abs(((ab - ap + 180) % 360) - 180) == pytest.approx(40)
    hand = math.sqrt(d2 + (raw["neutral_height"] + p["z"] - b["z"]) ** 2)
    np.testing.assert_allclose(legs, hand, atol=1e-9)


def test_geometry_values_and_arrays_are_read_only():
    geo = geometry_from_mapping(GOOD, "t.yaml")
    assert geo.min_length_m == 1.05 and geo.max_length_m == 1.45 and geo.max_velocity_mps == 0.5
    assert geo.stroke_m == pytest.approx(0.4) and geo.mid_length_m == pytest.approx(1.25)
    assert geo.neutral_height_m == 1.0
    a = math.radians(350)
    np.testing.assert_allclose(geo.base_joints_m[0], [1.2 * math.cos(a), 1.2 * math.sin(a), 0.0], atol=1e-15)
    with pytest.raises(ValueError):
        geo.base_joints_m[0, 0] = 0.0


def test_explicit_points_equal_circle_form():
    def pts(r, deg, z):
        return [[r * math.cos(math.radians(d)), r * math.sin(math.radians(d)), z] for d in deg]

    explicit = copy.deepcopy(GOOD)
    explicit["base_joints"] = pts(1.2, BASE_DEG, 0.0)
    explicit["platform_joints"] = pts(0.8, PLAT_DEG, 0.0)
    g1 = geometry_from_mapping(GOOD, "circle.yaml")
    g2 = geometry_from_mapping(explicit, "points.yaml")
    np.testing.assert_allclose(g1.base_joints_m, g2.base_joints_m, atol=1e-15)
    np.testing.assert_allclose(g1.platform_joints_m, g2.platform_joints_m, atol=1e-15)
    np.testing.assert_allclose(g1.neutral_leg_lengths_m(), g2.neutral_leg_lengths_m(), atol=1e-15)


def test_explicit_points_with_z_offsets(tmp_path):
    data = copy.deepcopy(GOOD)
    data["platform_joints"] = [[0.8 * math.cos(math.radians(d)), 0.8 * math.sin(math.radians(d)), -0.1]
                               for d in PLAT_DEG]
    geo = load_geometry(_write(tmp_path, data))
    d2 = 1.2 ** 2 + 0.8 ** 2 - 2 * 1.2 * 0.8 * math.cos(math.radians(40))
    np.testing.assert_allclose(geo.neutral_leg_lengths_m(), math.sqrt(d2 + 0.9 ** 2), atol=1e-12)


def test_error_five_joints_list(tmp_path):
    data = copy.deepcopy(GOOD)
    data["base_joints"] = [[1.2 * math.cos(math.radians(d)), 1.2 * math.sin(math.radians(d)), 0.0]
                           for d in BASE_DEG[:5]]
    msg = _expect_error(tmp_path, data, "base_joints")
    assert "6" in msg


def test_error_five_joints_circle(tmp_path):
    data = copy.deepcopy(GOOD)
    data["platform_joints"]["angles_deg"] = PLAT_DEG[:5]
    _expect_error(tmp_path, data, "platform_joints.angles_deg")


@pytest.mark.parametrize("lmin, lmax", [(1.45, 1.45), (1.5, 1.45)])
def test_error_min_not_below_max(tmp_path, lmin, lmax):
    data = copy.deepcopy(GOOD)
    data["actuator"]["min_length"], data["actuator"]["max_length"] = lmin, lmax
    _expect_error(tmp_path, data, "min_length")


@pytest.mark.parametrize("height", [0.3, 2.0])
def test_error_unreachable_neutral_pose(tmp_path, height):
    # height 0.3: legs sqrt(0.609 + 0.09) = 0.84 m < min 1.05; 2.0: legs 2.15 m > max 1.45
    data = copy.deepcopy(GOOD)
    data["neutral_height"] = height
    msg = _expect_error(tmp_path, data, "neutral_height")
    assert "unreachable" in msg


def test_error_neutral_leg_exactly_outside_stroke(tmp_path):
    # every leg is 1.268540 m at height 1.0: a stroke that ends just below that must fail
    data = copy.deepcopy(GOOD)
    data["actuator"]["max_length"] = 1.26
    data["actuator"]["min_length"] = 1.0
    _expect_error(tmp_path, data, "neutral_height")


@pytest.mark.parametrize("value", [-0.5, 0.0])
def test_error_nonpositive_velocity(tmp_path, value):
    data = copy.deepcopy(GOOD)
    data["actuator"]["max_velocity"] = value
    _expect_error(tmp_path, data, "actuator.max_velocity")


@pytest.mark.parametrize("where, key, shown", [
    ((), "colour", "colour"),
    (("actuator",), "max_speed", "actuator.max_speed"),
    (("base_joints",), "radious", "base_joints.radious"),
])
def test_error_unknown_key(tmp_path, where, key, shown):
    data = copy.deepcopy(GOOD)
    target = data
    for w in where:
        target = target[w]
    target[key] = 1.0
    msg = _expect_error(tmp_path, data, shown)
    assert "unknown" in msg


@pytest.mark.parametrize("present, missing, hint", [
    ("max_lenght", "max_length", "(there is a key 'max_lenght': a misspelling?)"),   # two letters swapped
    ("maxlength", "max_length", "(there is a key 'maxlength': a misspelling?)"),     # one dropped
    ("min_lenght", "min_length", "(there is a key 'min_lenght': a misspelling?)"),
    (None, "min_length", None),   # max_length is two slips from min_length: another key, no hint
])
def test_a_missing_key_names_a_key_one_slip_away(tmp_path, present, missing, hint):
    data = copy.deepcopy(GOOD)
    value = data["actuator"].pop(missing)
    if present is not None:
        data["actuator"][present] = value
    msg = _expect_error(tmp_path, data, f"key 'actuator.{missing}': missing")
    assert (hint in msg) if hint else "misspelling" not in msg, msg


@pytest.mark.parametrize("path, shown", [
    (("neutral_height",), "neutral_height"),
    (("actuator", "min_length"), "actuator.min_length"),
    (("base_joints", "radius"), "base_joints.radius"),
])
def test_error_non_numeric(tmp_path, path, shown):
    data = copy.deepcopy(GOOD)
    target = data
    for w in path[:-1]:
        target = target[w]
    target[path[-1]] = "high"
    _expect_error(tmp_path, data, shown)


def test_error_non_numeric_point(tmp_path):
    data = copy.deepcopy(GOOD)
    data["base_joints"] = [[1.2, 0.0, 0.0]] * 5 + [["a", 0.0, 0.0]]
    _expect_error(tmp_path, data, "base_joints[5]")


def test_error_missing_file(tmp_path):
    with pytest.raises(InputError) as err:
        load_geometry(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(err.value)


def test_a_neutral_pose_far_off_mid_stroke_warns_with_the_height_that_centres_it(tmp_path):
    """max_length typed as 145 (for 1.45): the neutral legs sit at the bottom of a 144 m stroke.
    Still a platform, so not refused, but warned with the legs' e and the neutral height that puts
    them at mid-stroke (computed here from the joints); the shipped geometry draws no warning."""
    import warnings

    from mca_cli.errors import MCAWarning

    data = copy.deepcopy(GOOD)
    data["actuator"]["max_length"] = 145.0
    with pytest.warns(MCAWarning, match=r"at neutral the legs are at e -1\.00 … -1\.00 of their half-stroke") as rec:
        geo = load_geometry(_write(tmp_path, data))
    mid = 0.5 * (1.05 + 145.0)
    reach = np.hypot(*(geo.platform_joints_m[:, :2] - geo.base_joints_m[:, :2]).T)
    height = float(np.sqrt(mid ** 2 - reach[0] ** 2))   # every leg has the same reach here (symmetric)
    assert np.allclose(reach, reach[0]) and f"neutral_height {height:.4f} m puts the legs at mid-stroke" in str(
        rec[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MCAWarning)
        load_geometry(SHIPPED)
        load_geometry(_write(tmp_path, GOOD, "good.yaml"))
