"""Input profiles: loading and validation, mapping units/axes/gravity/levelling, and physics
checks of the shipped sample conversions (signs verified against the logs' speed traces)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mca_cli.io.drive import read_drive
from mca_cli.errors import InputError
from mca_cli.config.profile import load_profile
from mca_cli.conventions import rotation_onto_z

ROOT = Path(__file__).resolve().parents[1]
PROFILES = ROOT / "configs" / "profiles"
SAMPLES = ROOT / "sample_drives"
G = 9.80665


def yaml_file(tmp_path, text, name="p.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def csv_file(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --- shipped profiles ---------------------------------------------------------------------

@pytest.mark.parametrize("name", ["default", "comma2k19_highway", "racekeeper_mettet_r8", "krp_kart_essay"])
def test_shipped_profiles_load(name):
    p = load_profile(PROFILES / f"{name}.yaml")
    assert p.name and p.source.endswith(f"{name}.yaml")


def test_default_profile_reads_like_no_profile():
    path = SAMPLES / "racekeeper_mettet_r8.csv"
    plain = read_drive(path)
    via = read_drive(path, load_profile(PROFILES / "default.yaml"))
    np.testing.assert_array_equal(plain.time_s, via.time_s)
    np.testing.assert_array_equal(plain.accel_mps2, via.accel_mps2)
    np.testing.assert_array_equal(plain.omega_radps, via.omega_radps)


# --- mapping, hand-computed ---------------------------------------------------------------

FRD_PROFILE = """
name: frd
time: {column: t_ms, unit: ms}
accel:
  unit: g
  gravity_included: true
  x: fwd
  y: -right
  z: -down
gyro:
  unit: deg/s
  x: gx
  y: {column: gy, sign: -1}
  z: {column: gz, sign: -1, scale: 0.5}
"""


def test_forward_right_down_in_g_and_deg_s_maps_to_iso(tmp_path):
    prof = load_profile(yaml_file(tmp_path, FRD_PROFILE))
    log = csv_file(tmp_path, "t_ms,fwd,right,down,gx,gy,gz,junk\n"
                             "1000,0.1,0.2,-1.0,10,20,-90,x\n"
                             "1010,-0.1,-0.2,-1.1,-10,-20,180,y\n")
    d = read_drive(log, prof)
    np.testing.assert_allclose(d.time_s, [0.0, 0.01])
    np.testing.assert_allclose(d.accel_mps2, [[0.1 * G, -0.2 * G, 0.0], [-0.1 * G, 0.2 * G, 0.1 * G]], atol=1e-12)
    r = np.pi / 180
    np.testing.assert_allclose(d.omega_radps, [[10 * r, -20 * r, 45 * r], [-10 * r, 20 * r, -90 * r]], atol=1e-12)
    assert any("1000 ms subtracted" in n for n in d.notes)
    assert any("gravity removed" in n for n in d.notes)


def test_absent_channels_are_zero_with_a_note(tmp_path):
    prof = load_profile(yaml_file(tmp_path, "accel: {unit: G, x: lon, y: -lat}\ngyro: {unit: deg/s, z: -yaw}\n"))
    d = read_drive(csv_file(tmp_path, "time,lon,lat,yaw\n0,1,0.5,10\n0.1,0,-0.5,-10\n"), prof)
    np.testing.assert_allclose(d.accel_mps2[:, 2], 0)
    np.testing.assert_allclose(d.omega_radps[:, :2], 0)
    np.testing.assert_allclose(d.accel_mps2[:, 1], [-0.5 * G, 0.5 * G])
    np.testing.assert_allclose(d.omega_radps[:, 2], np.radians([-10, 10]))
    assert any(n == "no az, wx, wy channel in the log: set to 0" for n in d.notes)


def test_kart_like_layout_with_units_row_and_line_numbers(tmp_path):
    prof = load_profile(yaml_file(tmp_path, 'csv: {header_line: 3, skip_lines: [4]}\ntime: {column: Time}\n'
                                  'accel: {unit: G, x: LonAcc}\n'))
    text = '"Format","x"\n\n"Time","LonAcc"\n"s","G"\n\n"0.0","0.5"\n"0.1","0.25"\n"0.2","bad"\n'
    log = csv_file(tmp_path, text)
    with pytest.raises(InputError) as info:
        read_drive(log, prof)
    assert str(info.value) == "log.csv: row 8, column 'LonAcc': expected a number, got 'bad'"
    log.write_text(text.replace('"bad"', '"0"'))
    d = read_drive(log, prof)
    np.testing.assert_allclose(d.accel_mps2[:, 0], [0.5 * G, 0.25 * G, 0])


def test_differentiated_compass_heading_gives_left_positive_yaw_rate(tmp_path):
    # compass heading decreasing through north = turning left at 20 deg/s
    prof = load_profile(yaml_file(tmp_path, "gyro:\n  z: {column: hdg, unit: deg, differentiate: true, sign: -1}\n"))
    t = np.arange(6) * 0.1
    hdg = np.mod(5 - 20 * t, 360)  # 5, 3, 1, 359, 357, 355
    rows = "".join(f"{a:.1f},{b:.1f}\n" for a, b in zip(t, hdg))
    d = read_drive(csv_file(tmp_path, "time,hdg\n" + rows), prof)
    np.testing.assert_allclose(d.omega_radps[:, 2], np.radians(20), atol=1e-9)


def test_levelling_recovers_a_pitched_mount(tmp_path):
    # vehicle: zero-mean longitudinal/lateral acceleration, sensor pitched 4 deg nose-up
    n = 400
    t = np.arange(n) * 0.01
    a = np.column_stack([np.sin(2 * np.pi * t), 0.5 * np.cos(2 * np.pi * t), 0 * t])
    f_vehicle = a + [0, 0, G]
    th = np.radians(4.0)
    ry = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    f_sensor = f_vehicle @ ry          # = (ryᵀ f) per row: the sensor's axes are rotated by ry
    w_vehicle = np.column_stack([0 * t, 0 * t, 0.2 + 0 * t])
    w_sensor = w_vehicle @ ry
    rows = "".join(",".join(f"{v:.12g}" for v in (t[k], *f_sensor[k], *w_sensor[k])) + "\n" for k in range(n))
    log = csv_file(tmp_path, "time,fx,fy,fz,gx,gy,gz\n" + rows)
    prof = load_profile(yaml_file(tmp_path, "accel: {gravity_included: true, level: mean_gravity, x: fx, y: fy, z: fz}\n"
                                  "gyro: {x: gx, y: gy, z: gz}\n"))
    d = read_drive(log, prof)
    # the mean of a over whole periods is 0, so levelling finds the mount exactly
    np.testing.assert_allclose(d.accel_mps2, a, atol=1e-9)
    np.testing.assert_allclose(d.omega_radps, w_vehicle, atol=1e-9)
    assert any("rotated 4.00 deg" in n for n in d.notes)
    # read as is (no levelling), the tilt shows as a sustained x offset of -g sin(4°)
    plain = load_profile(yaml_file(tmp_path, "accel: {gravity_included: true, x: fx, y: fy, z: fz}\n", "q.yaml"))
    np.testing.assert_allclose(read_drive(log, plain).accel_mps2[:, 0].mean(), -G * np.sin(th), rtol=1e-6)


def test_the_levelling_rotation_maps_the_mean_onto_z():
    rng = np.random.default_rng(3)
    for _ in range(20):
        f = rng.normal(size=(50, 3)) + rng.normal(size=3) * 3 + [0, 0, 9]
        mean = f.mean(axis=0)
        rot, _ = rotation_onto_z(mean)
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(rot @ mean, [0, 0, np.linalg.norm(mean)], atol=1e-9)


def test_gravity_on_the_wrong_axis_sign_is_caught(tmp_path):
    prof = load_profile(yaml_file(tmp_path, "accel: {gravity_included: true, x: f, y: r, z: down}\n"))
    log = csv_file(tmp_path, "time,f,r,down\n0,0,0,-9.8\n0.1,0,0,-9.8\n")
    with pytest.raises(InputError, match=r"log\.csv: column 'down' \(accel\.z\).*sign of accel\.z"):
        read_drive(log, prof)


def test_missing_source_column_names_profile_key(tmp_path):
    prof = load_profile(yaml_file(tmp_path, "accel: {x: LonAcc, y: LatAcc}\n"))
    log = csv_file(tmp_path, "time,LonAcc\n0,0\n1,0\n")
    with pytest.raises(InputError) as info:
        read_drive(log, prof)
    msg = str(info.value)
    assert msg.startswith("log.csv: header (line 1): no column 'LatAcc'") and "accel.y" in msg and "p.yaml" in msg


def test_profile_delimiter_semicolon(tmp_path):
    prof = load_profile(yaml_file(tmp_path, "csv: {delimiter: ';'}\naccel: {x: ax}\n"))
    d = read_drive(csv_file(tmp_path, "time;ax\n0;1.5\n1;2.5\n"), prof)
    np.testing.assert_allclose(d.accel_mps2[:, 0], [1.5, 2.5])


def test_numeric_time_offset_drops_earlier_rows(tmp_path):
    prof = load_profile(yaml_file(tmp_path, "time: {column: t, unit: s, offset: 1.0}\naccel: {x: a}\n"))
    d = read_drive(csv_file(tmp_path, "t,a\n0.5,1\n1.0,2\n1.5,3\n2.0,4\n"), prof)
    np.testing.assert_allclose(d.time_s, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(d.accel_mps2[:, 0], [2, 3, 4])


# --- profile validation -------------------------------------------------------------------

@pytest.mark.parametrize("text,place,expect", [
    ("acel: {x: a}\n", "key 'acel'", "unknown key"),
    ("accel: {x: a, w: b}\n", "key 'accel.w'", "unknown key"),
    ("accel: {unit: m/s/s, x: a}\n", "key 'accel.unit'", "unknown unit 'm/s/s'"),
    ("gyro: {unit: rpm, z: a}\n", "key 'gyro.unit'", "expected one of rad/s, deg/s"),
    ("time: {unit: min}\n", "key 'time.unit'", "expected one of s, ms, us"),
    ("time: {offset: start}\n", "key 'time.offset'", "expected 'first' or a number"),
    ("gyro: {z: {column: y, sign: 2}}\n", "key 'gyro.z.sign'", "expected 1 or -1"),
    ("gyro: {z: {column: y, units: deg/s}}\n", "key 'gyro.z.units'", "unknown key"),
    ("gyro: {z: {column: h, differentiate: true}}\n", "key 'gyro.z.unit'", "missing"),
    ("gyro: {z: {column: h, differentiate: true, unit: deg/s}}\n", "key 'gyro.z.unit'", "expected one of rad, deg"),
    ("accel: {level: mean_gravity, x: a, y: b, z: c}\n", "key 'accel.level'", "gravity_included: true"),
    ("accel: {level: tilt, x: a}\n", "key 'accel.level'", "expected one of none, mean_gravity"),
    ("accel: {gravity_included: yes please, x: a}\n", "key 'accel.gravity_included'", "true or false"),
    ("accel: {gravity_included: true, x: a}\n", "key 'accel.z'", "vertical"),
    ("csv: {header_line: 0}\n", "key 'csv.header_line'", "line number"),
    ("csv: {delimiter: ';;'}\n", "key 'csv.delimiter'", "one character"),
    ("csv: {encoding: klingon}\n", "key 'csv.encoding'", "unknown text encoding"),
    ("accel: [a, b]\n", "key 'accel'", "expected a mapping"),
    ("accel: {x: '-'}\n", "key 'accel.x'", "column name"),
])
def test_bad_profiles_name_file_and_key(tmp_path, text, place, expect):
    path = yaml_file(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_profile(path)
    msg = str(info.value)
    assert msg.startswith(str(path) + ": " + place + ": "), msg
    assert expect in msg, msg


def test_yaml_syntax_error_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"p\.yaml: line 3, column 1: invalid YAML"):
        load_profile(yaml_file(tmp_path, "accel:\n  x: [a\n"))


# --- physics checks of the shipped conversions ---------------------------------------------

def sample(name):
    import pandas as pd
    d = read_drive(SAMPLES / name)
    extra = pd.read_csv(SAMPLES / name)
    return d, extra


def smooth(x, n):
    return np.convolve(x, np.ones(n) / n, mode="valid")


def corr(a, b):
    return float(np.corrcoef(a, b)[0, 1])


def test_comma2k19_signs_and_levelling():
    d, x = sample("comma2k19_highway.csv")
    v = x["speed_mps"].to_numpy()
    n = 104  # 1 s moving average: the raw 104 Hz IMU is dominated by road vibration
    ay, vwz = smooth(d.accel_mps2[:, 1], n), smooth(v * d.omega_radps[:, 2], n)
    assert corr(ay, vwz) > 0.75                   # left turn: ay ≈ v·wz > 0
    ax, dvdt = smooth(d.accel_mps2[:, 0], n), smooth(np.gradient(v, d.time_s), n)
    assert corr(ax, dvdt) > 0.8
    # levelling removed the mount's -0.57 m/s² fake braking: mean ax now within 0.1 of dv/dt
    mean_dvdt = (v[-1] - v[0]) / d.duration_s      # +0.054 m/s²
    assert abs(d.accel_mps2[:, 0].mean() - mean_dvdt) < 0.1


def test_racekeeper_signs():
    d, x = sample("racekeeper_mettet_r8.csv")
    v = x["speed_mps"].to_numpy()
    assert corr(d.accel_mps2[:, 1], v * d.omega_radps[:, 2]) > 0.9
    assert corr(d.accel_mps2[:, 0], np.gradient(v, d.time_s)) > 0.9
    # the tight corner is a left turn: heading turns anticlockwise, ay > 0 there
    corner = v * d.omega_radps[:, 2] > 3.0
    assert corner.sum() > 50 and d.accel_mps2[corner, 1].mean() > 3.0
    assert abs(d.accel_mps2[:, 2].mean()) < 0.1   # gravity removed


def test_kart_signs():
    d, x = sample("krp_kart_essay.csv")
    v = x["speed_mps"].to_numpy()
    assert corr(d.accel_mps2[:, 1], v * d.omega_radps[:, 2]) > 0.9
    assert corr(smooth(d.accel_mps2[:, 0], 3), smooth(np.gradient(v, d.time_s), 3)) > 0.85
    # absolute sign: the yaw rate turns with the course of the position trace (CCW positive)
    px, py = x["pos_x_m"].to_numpy(), x["pos_y_m"].to_numpy()
    course = np.unwrap(np.arctan2(np.gradient(py, d.time_s), np.gradient(px, d.time_s)))
    moving = v > 5
    assert corr(d.omega_radps[moving, 2], np.gradient(course, d.time_s)[moving]) > 0.9
    # five clockwise laps: about -5 x 360 deg of yaw
    yaw_deg = np.degrees(np.sum(d.omega_radps[:-1, 2] * np.diff(d.time_s)))
    assert -1900 < yaw_deg < -1700
