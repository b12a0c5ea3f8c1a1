"""QSS racetrack lap: curvature sign, friction-limited speed, braking/accel limits, flying lap."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mca_cli.io.drive import read_drive
from mca_cli.errors import InputError
from tracklap import CarLimits, curvature_along, lap_drive, qss_lap, read_raceline

G = 9.80665
SAMPLES = Path(__file__).resolve().parents[1] / "sample_drives"


def circle(radius, spacing=5.0, ccw=True):
    n = int(round(2 * np.pi * radius / spacing))
    phi = 2 * np.pi * np.arange(n) / n
    if not ccw:
        phi = -phi
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def stadium(straight, radius, spacing=1.0):
    """Counter-clockwise: straight along +x at y = -R, left half-turn, back along -x, half-turn."""
    pts = []
    xs = np.arange(0, straight, spacing)
    pts += [(x, -radius) for x in xs]
    arc = np.arange(0, np.pi * radius, spacing) / radius
    pts += [(straight + radius * np.sin(a), -radius * np.cos(a)) for a in arc]
    pts += [(straight - x, radius) for x in xs]
    pts += [(-radius * np.sin(a), radius * np.cos(a)) for a in arc]
    return np.array(pts)


def ellipse_use(ax, ay, car):
    along = np.where(ax >= 0, ax / car.accel_max_mps2, ax / car.brake_max_mps2)
    return along**2 + (ay / car.lateral_max_mps2) ** 2


@pytest.mark.parametrize("radius", [30.0, 120.0])
def test_circle_ccw_runs_at_the_grip_limit(radius):
    car = CarLimits(mu=1.3)
    d = qss_lap(circle(radius), car).to_drive(100.0)
    v = np.sqrt(car.mu * G * radius)                     # hand: v = sqrt(mu g R)
    np.testing.assert_allclose(d.accel_mps2[:, 1], car.mu * G, rtol=5e-3)   # ay = mu g, to the left
    np.testing.assert_allclose(d.omega_radps[:, 2], v / radius, rtol=5e-3)  # wz = v/R > 0
    np.testing.assert_allclose(d.accel_mps2[:, 0], 0.0, atol=0.05)
    np.testing.assert_allclose(d.duration_s, 2 * np.pi * radius / v, rtol=5e-3, atol=0.011)
    assert np.all(d.accel_mps2[:, 2] == 0) and np.all(d.omega_radps[:, :2] == 0)


def test_circle_clockwise_turns_right():
    d = qss_lap(circle(50.0, ccw=False)).to_drive()
    assert np.all(d.accel_mps2[:, 1] < 0) and np.all(d.omega_radps[:, 2] < 0)


def test_curvature_of_a_circle_is_one_over_r():
    s, k = curvature_along(circle(80.0), ds_m=1.0, smooth_m=0.0)
    np.testing.assert_allclose(k, 1 / 80.0, rtol=1e-3)
    np.testing.assert_allclose(s[-1], 2 * np.pi * 80.0, rtol=1e-3)


def test_top_speed_caps_a_huge_circle():
    car = CarLimits(v_max_mps=40.0)
    d = qss_lap(circle(2000.0, spacing=20.0), car).to_drive(10.0)
    np.testing.assert_allclose(d.omega_radps[:, 2] * 2000.0, 40.0, rtol=1e-3)


def test_stadium_braking_and_acceleration_limits_and_straight_speed():
    car = CarLimits(mu=1.2, accel_max_mps2=5.0, brake_max_mps2=11.0, v_max_mps=200.0)
    straight, radius = 400.0, 40.0
    # a little smoothing: an interpolating spline rings where the curvature jumps
    lap = qss_lap(stadium(straight, radius), car, ds_m=0.5, smooth_m=4.0)
    d = lap.to_drive(100.0)
    ax, ay = d.accel_mps2[:, 0], d.accel_mps2[:, 1]
    assert ax.min() >= -car.brake_max_mps2 * (1 + 1e-6)
    assert ax.max() <= car.accel_max_mps2 * (1 + 1e-6)
    assert ax.min() < -0.99 * car.brake_max_mps2      # it does brake hard before the corner
    assert ellipse_use(ax, ay, car).max() <= 1.0 + 2e-3
    # hand: leave the corner at v_c, accelerate at a, brake at b back to v_c within L:
    # (v_p² - v_c²)/(2a) + (v_p² - v_c²)/(2b) = L
    a, b = car.accel_max_mps2, car.brake_max_mps2
    v_c2 = car.mu * G * radius
    v_peak = np.sqrt(v_c2 + 2 * straight * a * b / (a + b))
    # (smoothing eases the corner exits, so the car starts accelerating slightly earlier)
    np.testing.assert_allclose(lap.v_mps.max(), v_peak, rtol=0.015)
    np.testing.assert_allclose(lap.v_mps.min(), np.sqrt(v_c2), rtol=1e-3)


def test_flying_lap_is_periodic():
    lap = qss_lap(stadium(300.0, 30.0), ds_m=1.0)
    np.testing.assert_allclose(lap.v_mps[0], lap.v_mps[-1], rtol=1e-12)
    assert lap.v_mps[0] > 20.0                          # no standing start
    one, two = lap.to_drive(100.0), lap.to_drive(100.0, laps=2)
    period = lap.lap_time_s
    second = two.time_s > period
    again = np.interp(two.time_s[second] - period, one.time_s, one.accel_mps2[:, 1])
    np.testing.assert_allclose(two.accel_mps2[second, 1], again, atol=0.15)  # ay, 10 ms sampling
    # no jump at the lap boundary
    assert np.max(np.abs(np.diff(two.accel_mps2[:, 1]))) < 0.5


def test_read_raceline_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# x_m,y_m\n0,0\n1,x\n")
    with pytest.raises(InputError, match=r"bad\.csv: line 3: expected two numbers"):
        read_raceline(bad)
    few = tmp_path / "few.csv"
    few.write_text("# x_m,y_m\n0,0\n1,0\n1,1\n")
    with pytest.raises(InputError, match="at least 8 points"):
        read_raceline(few)
    with pytest.raises(InputError, match="file not found"):
        read_raceline(tmp_path / "none.csv")


def test_car_limits_validated():
    with pytest.raises(InputError, match="mu"):
        CarLimits(mu=0)


def test_monza_sample_lap():
    d = read_drive(SAMPLES / "monza_qss_lap.csv")
    car = CarLimits()
    ax, ay = d.accel_mps2[:, 0], d.accel_mps2[:, 1]
    assert ax.min() < -10.9 and ax.min() >= -11.0 - 1e-4          # heavy braking zones
    assert ellipse_use(ax, ay, car).max() <= 1.0 + 2e-3
    np.testing.assert_allclose(np.mean(np.diff(d.time_s)), 0.01, rtol=1e-9)
    # Monza is run clockwise: the yaw angle over one lap is -360 deg
    yaw = np.sum(0.5 * (d.omega_radps[1:, 2] + d.omega_radps[:-1, 2]) * np.diff(d.time_s))
    np.testing.assert_allclose(np.degrees(yaw), -360.0, atol=2.0)
    # wz = v κ and ay = v² κ, so ay = v · wz with the shipped speed trace
    import pandas as pd
    v = pd.read_csv(SAMPLES / "monza_qss_lap.csv")["speed_mps"].to_numpy()
    np.testing.assert_allclose(ay, v * d.omega_radps[:, 2], atol=2e-4)
    assert 5600 < pd.read_csv(SAMPLES / "monza_qss_lap.csv")["distance_m"].max() < 5900


def test_lap_drive_from_file_matches_sample_generator():
    d = lap_drive(SAMPLES / "racelines" / "Spielberg.csv")
    shipped = read_drive(SAMPLES / "spielberg_qss_lap.csv")
    assert d.n == shipped.n
    np.testing.assert_allclose(d.accel_mps2, shipped.accel_mps2, atol=1e-5, rtol=1e-6)
