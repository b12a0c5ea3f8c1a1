"""Drive data type, the default CSV form and its validation, resampling, writing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mca_cli.io.drive import Drive, read_drive, write_drive_csv
from mca_cli.io.resample import resample_drive
from mca_cli.errors import InputError

SAMPLES = Path(__file__).resolve().parents[1] / "sample_drives"
HEADER = "time,ax,ay,az,wx,wy,wz\n"


def write(tmp_path, text, name="drive.csv", mode="w"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def good_rows(n=5, dt=0.01):
    return "".join(f"{k * dt:.3f},{k},0.5,-0.25,0.01,0.02,{0.1 * k}\n" for k in range(n))


def expect_error(path, *fragments):
    with pytest.raises(InputError) as info:
        read_drive(path)
    msg = str(info.value)
    assert msg.startswith(path.name + ": "), msg
    for fragment in fragments:
        assert fragment in msg, msg
    return msg


# --- reading the default form --------------------------------------------------------------

def test_reads_default_form_values_exactly(tmp_path):
    path = write(tmp_path, "time,ax,ay,az,wx,wy,wz,speed\n0,1,2,3,0.1,0.2,0.3,9\n0.5,-1,-2,-3,-0.1,-0.2,-0.3,9\n")
    d = read_drive(path)
    assert d.n == 2 and d.source == "drive.csv"
    np.testing.assert_array_equal(d.time_s, [0.0, 0.5])
    np.testing.assert_array_equal(d.accel_mps2, [[1, 2, 3], [-1, -2, -3]])
    np.testing.assert_array_equal(d.omega_radps, [[0.1, 0.2, 0.3], [-0.1, -0.2, -0.3]])
    assert d.notes == ()
    np.testing.assert_allclose(d.specific_force_mps2[0], [1, 2, 3 + 9.80665])


def test_columns_in_any_order_quoted_and_crlf(tmp_path):
    path = write(tmp_path, b'"wz","time","ax","ay","az","wx","wy"\r\n3,0,1,1,1,1,1\r\n4,1,2,2,2,2,2\r\n')
    d = read_drive(path)
    np.testing.assert_array_equal(d.omega_radps[:, 2], [3, 4])
    np.testing.assert_array_equal(d.time_s, [0, 1])


def test_time_is_shifted_to_start_at_zero_with_a_note(tmp_path):
    path = write(tmp_path, HEADER + "10,0,0,0,0,0,0\n10.5,0,0,0,0,0,0\n11,0,0,0,0,0,0\n")
    d = read_drive(path)
    np.testing.assert_allclose(d.time_s, [0, 0.5, 1.0])
    assert any("time shifted by -10 s" in n for n in d.notes)


def test_drive_arrays_are_read_only():
    d = Drive(np.array([0.0, 1.0]), np.zeros((2, 3)), np.zeros((2, 3)), "x")
    with pytest.raises(ValueError):
        d.accel_mps2[0, 0] = 1.0


@pytest.mark.parametrize("t,a", [([0.0], np.zeros((1, 3))), ([0, 1], np.zeros((3, 3))), ([0, 0], np.zeros((2, 3)))])
def test_drive_rejects_inconsistent_arrays(t, a):
    with pytest.raises(ValueError):
        Drive(np.array(t, float), a, np.zeros_like(a), "x")


# --- validation: every bad input names file, place and expectation ---------------------------

def test_empty_file(tmp_path):
    expect_error(write(tmp_path, ""), "empty", "header row")


def test_whitespace_only_file(tmp_path):
    expect_error(write(tmp_path, "\n  \n"), "empty")


def test_header_only(tmp_path):
    expect_error(write(tmp_path, HEADER), "no data rows", "line 1")


def test_single_data_row(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,0,0,0,0\n"), "row 2", "at least 2 data rows")


def test_missing_column(tmp_path):
    expect_error(write(tmp_path, "time,ax,ay,az,wx,wy\n0,0,0,0,0,0\n1,0,0,0,0,0\n"),
                 "header (line 1)", "missing column 'wz'", "expected columns time, ax")


def test_duplicated_column(tmp_path):
    expect_error(write(tmp_path, "time,ax,ay,az,wx,wy,wz,ax\n" + "0,0,0,0,0,0,0,0\n1,0,0,0,0,0,0,0\n"),
                 "header (line 1)", "'ax' appears twice", "unique")


def test_non_numeric_cell_names_row_and_column(tmp_path):
    path = write(tmp_path, HEADER + good_rows(3) + "0.030,abc,0,0,0,0,0\n")
    msg = expect_error(path, "row 5, column 'ax'", "expected a number", "'abc'")
    assert msg == "drive.csv: row 5, column 'ax': expected a number, got 'abc'"


def test_empty_cell(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,1,2,3,4,5,6\n1,1,,3,4,5,6\n"), "row 3, column 'ay'", "empty cell")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "NaN"])
def test_non_finite_values(tmp_path, bad):
    expect_error(write(tmp_path, HEADER + good_rows(2) + f"0.02,0,0,0,0,{bad},0\n"),
                 "row 4, column 'wy'", "finite number")


def test_time_going_backwards(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,0,0,0,0\n0.2,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n"),
                 "row 4, column 'time'", "backwards", "row 3", "strictly increasing")


def test_duplicated_time_stamp(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n"),
                 "row 4, column 'time'", "duplicated time stamp", "same as row 3")


def test_gap_in_recording(tmp_path):
    rows = "".join(f"{k * 0.01:.2f},0,0,0,0,0,0\n" for k in range(20)) + "5.0,0,0,0,0,0,0\n"
    expect_error(write(tmp_path, HEADER + rows), "row 22", "gap", "median step of 0.01 s")


def test_semicolon_file(tmp_path):
    path = write(tmp_path, "time;ax;ay;az;wx;wy;wz\n0;0;0;0;0;0;0\n1;0;0;0;0;0;0\n")
    expect_error(path, "header (line 1)", "expected comma-separated columns", "';'")


def test_decimal_comma_splits_fields(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,0,0,0,0\n0,5,1,0,0,0,0,0\n"), "row 3", "expected 7 fields")


def test_short_row(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,0,0,0,0\n1,0,0\n"), "row 3", "expected 7 fields", "got 3")


def test_not_utf8(tmp_path):
    data = (HEADER + "0,0,0,0,0,0,0\n").encode() + "1,0,0,0,0,0,0 # caf\xe9\n".encode("latin-1")
    expect_error(write(tmp_path, data), "line 3", "0xe9", "UTF-8")


def test_gravity_included_in_default_form_is_refused(tmp_path):
    expect_error(write(tmp_path, HEADER + "0,0,0,9.81,0,0,0\n1,0,0,9.79,0,0,0\n"),
                 "column 'az'", "gravity", "excluded")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_drive(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="directory"):
        read_drive(tmp_path)


def test_blank_lines_and_trailing_empty_fields_are_ignored(tmp_path):
    d = read_drive(write(tmp_path, HEADER + "0,1,0,0,0,0,0\n\n1,2,0,0,0,0,0,\n,,,,,,\n"))
    np.testing.assert_array_equal(d.accel_mps2[:, 0], [1, 2])


# --- resampling ---------------------------------------------------------------------------

def ramp_drive(t):
    t = np.asarray(t, float)
    a = np.column_stack([2 * t + 1, -t, 0 * t + 0.5])
    w = np.column_stack([t, 3 * t, -t])
    return Drive(t, a, w, "ramp.csv", ("earlier",))


def test_uniform_drive_at_the_rate_is_returned_unchanged():
    d = ramp_drive(np.arange(101) / 100.0)
    assert resample_drive(d, 100.0) is d


def test_resample_regular_50_to_100_hz_is_exact_for_ramps():
    d = ramp_drive(np.arange(51) / 50.0)  # 0 ... 1 s
    r = resample_drive(d, 100.0)
    np.testing.assert_allclose(r.time_s, np.arange(101) / 100.0, atol=1e-12)
    np.testing.assert_allclose(r.accel_mps2[:, 0], 2 * r.time_s + 1, atol=1e-12)
    np.testing.assert_allclose(r.omega_radps[:, 1], 3 * r.time_s, atol=1e-12)
    assert r.notes == ("earlier", "resampled 50.0 Hz (regular) -> 100 Hz, linear")


def test_resample_irregular_log_note_states_rate_and_steps():
    steps = np.array([0.032] * 9 + [0.033])          # 10 steps, 0.321 s -> 31.15 Hz
    t = 5.0 + np.concatenate([[0], np.cumsum(np.tile(steps, 3))])
    r = resample_drive(ramp_drive(t), 100.0)
    assert r.notes[-1] == "resampled 31.2 Hz (irregular, 32-33 ms steps) -> 100 Hz, linear"
    assert r.time_s[0] == 5.0 and r.time_s[-1] <= t[-1]
    assert r.n == int(np.floor((t[-1] - t[0]) * 100)) + 1  # 0.963 s -> 97 samples
    assert r.n == 97
    np.testing.assert_allclose(r.accel_mps2[:, 0], 2 * r.time_s + 1, atol=1e-12)


def test_resample_picks_linear_value_between_samples():
    d = Drive(np.array([0.0, 0.3]), np.array([[0, 0, 0], [3, 0, 0]], float), np.zeros((2, 3)), "x")
    r = resample_drive(d, 10.0)
    np.testing.assert_allclose(r.accel_mps2[:, 0], [0, 1, 2, 3], atol=1e-12)


@pytest.mark.parametrize("rate", [0, -1, float("nan"), "abc"])
def test_resample_rejects_bad_rate(rate):
    with pytest.raises(InputError, match="rate_hz"):
        resample_drive(ramp_drive([0, 1, 2]), rate)


# --- writing ------------------------------------------------------------------------------

def test_write_read_round_trip_with_extra_columns(tmp_path):
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.005, 0.015, 200))
    d = Drive(t - t[0], rng.normal(size=(200, 3)), rng.normal(size=(200, 3)), "x")
    path = tmp_path / "out.csv"
    write_drive_csv(d, path, extra={"speed_mps": np.full(200, 12.5)})
    assert path.read_text().splitlines()[0] == "time,ax,ay,az,wx,wy,wz,speed_mps"
    back = read_drive(path)
    np.testing.assert_allclose(back.time_s, d.time_s, rtol=1e-8, atol=1e-12)  # %.9g
    np.testing.assert_allclose(back.accel_mps2, d.accel_mps2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(back.omega_radps, d.omega_radps, rtol=1e-6, atol=1e-9)
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # no temporary left behind


# --- shipped samples ----------------------------------------------------------------------

SAMPLE_FILES = sorted(SAMPLES.glob("*.csv"))


def test_samples_are_shipped():
    names = {p.name for p in SAMPLE_FILES}
    assert {"monza_qss_lap.csv", "comma2k19_highway.csv", "racekeeper_mettet_r8.csv",
            "krp_kart_essay.csv"} <= names


@pytest.mark.parametrize("path", SAMPLE_FILES, ids=lambda p: p.name)
def test_sample_reads_in_default_form_and_is_small(path):
    d = read_drive(path)
    assert d.n > 100 and d.time_s[0] == 0.0
    assert path.stat().st_size < 2_000_000
    assert abs(d.accel_mps2[:, 2].mean()) < 0.5  # gravity excluded
