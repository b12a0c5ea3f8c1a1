"""Issue 12, items 4-6: Parquet and MDF4 input, `mca convert`, drive lists with a profile per
drive, and the `mca check` dry run (its sign checks against hand-made signals)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_cli.cli import main
from mca_cli.config.profile import load_profile
from mca_cli.io.drive import Drive, read_drive, write_drive_csv
from synthetic import synthetic_motion

FOREIGN_PROFILE = """\
time: {column: t_ms, unit: ms}
accel: {unit: g, x: AccX, y: -AccRight, z: -AccDown, gravity_included: true}
gyro: {unit: deg/s, x: RollRate, y: -PitchRateRight, z: -YawRateDown}
"""


def _drive(n=2500, rate=100.0, seed=4):
    m = synthetic_motion(0, n, rate, seed)
    return Drive(m[:, 0], m[:, 1:4], m[:, 4:7], "truth")


def _foreign_columns(d: Drive) -> dict[str, np.ndarray]:
    a, w = d.accel_mps2 / 9.80665, np.degrees(d.omega_radps)
    return {"t_ms": 1.7e12 + d.time_s * 1e3, "AccX": a[:, 0], "AccRight": -a[:, 1], "AccDown": -(a[:, 2] + 1.0),
            "RollRate": w[:, 0], "PitchRateRight": -w[:, 1], "YawRateDown": -w[:, 2]}


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# --- Parquet ---------------------------------------------------------------------------------

def test_parquet_with_default_names_reads_as_the_csv(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = _drive()
    cols = {"time": d.time_s, "ax": d.accel_mps2[:, 0], "ay": d.accel_mps2[:, 1], "az": d.accel_mps2[:, 2],
            "wx": d.omega_radps[:, 0], "wy": d.omega_radps[:, 1], "wz": d.omega_radps[:, 2], "extra": d.time_s}
    pq.write_table(pa.table(cols), tmp_path / "d.parquet", row_group_size=700)
    got = read_drive(tmp_path / "d.parquet")
    np.testing.assert_array_equal(got.accel_mps2, d.accel_mps2)
    np.testing.assert_array_equal(got.omega_radps, d.omega_radps)


def test_parquet_through_a_profile_and_its_errors(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from mca_cli.errors import InputError

    d = _drive()
    pq.write_table(pa.table(_foreign_columns(d)), tmp_path / "f.parquet")
    (tmp_path / "p.yaml").write_text(FOREIGN_PROFILE)
    got = read_drive(tmp_path / "f.parquet", load_profile(tmp_path / "p.yaml"))
    np.testing.assert_allclose(got.accel_mps2, d.accel_mps2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.omega_radps, d.omega_radps, rtol=0, atol=1e-12)
    with pytest.raises(InputError, match="f.parquet: columns: no column 'time'"):
        read_drive(tmp_path / "f.parquet")
    (tmp_path / "x.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="x.parquet: not readable as Parquet"):
        read_drive(tmp_path / "x.parquet")
    cols = _foreign_columns(d)
    cols["AccX"] = np.where(np.arange(d.n) == 1234, np.nan, cols["AccX"])
    pq.write_table(pa.table(cols), tmp_path / "nan.parquet")
    with pytest.raises(InputError, match="nan.parquet: row 1235, column 'AccX': expected a finite number"):
        read_drive(tmp_path / "nan.parquet", load_profile(tmp_path / "p.yaml"))


def test_parquet_integer_nanosecond_stamps_read_as_the_same_csv(tmp_path):
    """int64 epoch nanoseconds (phones, ROS) are beyond the 2^53 a safe cast to float allows:
    they were refused as "holds int64 values"; they read as the same digits in a CSV do."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from mca_cli.errors import InputError

    d = _drive(1500)
    ns = 1_714_000_000_000_000_000 + np.arange(d.n, dtype=np.int64) * 10_000_000
    cols = {"stamp": ns, "ax": d.accel_mps2[:, 0], "ay": d.accel_mps2[:, 1], "az": d.accel_mps2[:, 2],
            "wx": d.omega_radps[:, 0], "wy": d.omega_radps[:, 1], "wz": d.omega_radps[:, 2]}
    pq.write_table(pa.table(cols), tmp_path / "ns.parquet")
    lines = ["stamp,ax,ay,az,wx,wy,wz"] + [",".join([str(int(ns[k]))] + [repr(float(cols[c][k])) for c in
                                                                         ("ax", "ay", "az", "wx", "wy", "wz")])
                                            for k in range(d.n)]
    (tmp_path / "ns.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "p.yaml").write_text("time: {column: stamp, unit: ns}\naccel: {x: ax, y: ay, z: az}\n"
                                     "gyro: {x: wx, y: wy, z: wz}\n")
    a = read_drive(tmp_path / "ns.parquet", load_profile(tmp_path / "p.yaml"))
    b = read_drive(tmp_path / "ns.csv", load_profile(tmp_path / "p.yaml"))
    assert a.n == b.n == d.n
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)
    # a text column: its first cell that is not a number, by its row
    text = [f"{v:.5f}" for v in d.accel_mps2[:, 0]]
    text[700] = "1,5"
    pq.write_table(pa.table({**cols, "ax": text}), tmp_path / "s.parquet")
    with pytest.raises(InputError, match=r"s.parquet: row 701, column 'ax': expected a number, got '1,5'"):
        read_drive(tmp_path / "s.parquet", load_profile(tmp_path / "p.yaml"))


def test_parquet_with_a_corrupt_data_page_names_the_file(tmp_path, capsys):
    """The footer intact, a data page overwritten: pyarrow's "Couldn't deserialize thrift" came
    out with no file named."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = _drive(5000)
    cols = {"time": d.time_s, **{k: d.accel_mps2[:, i] for i, k in enumerate(("ax", "ay", "az"))},
            **{k: d.omega_radps[:, i] for i, k in enumerate(("wx", "wy", "wz"))}}
    path = tmp_path / "c.parquet"
    pq.write_table(pa.table(cols), path, row_group_size=1000, compression="none")
    raw = bytearray(path.read_bytes())
    raw[4:64] = b"\xff" * 60   # the first column chunk's first page header
    path.write_bytes(bytes(raw))
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and err.startswith("mca: error: c.parquet: row 1: not readable as Parquet from here"), err
    assert err.count("\n") == 1


# --- MDF4 --------------------------------------------------------------------------------------

def _mdf(path: Path, groups: list[tuple[np.ndarray, dict[str, np.ndarray]]]):
    from asammdf import MDF, Signal

    m = MDF(version="4.10")
    for t, chans in groups:
        m.append([Signal(v, t, name=name) for name, v in chans.items()])
    m.save(path, overwrite=True)
    m.close()
    return path


def test_mdf4_with_default_names_reads_without_a_profile(tmp_path):
    d = _drive()
    path = _mdf(tmp_path / "d.mf4", [(d.time_s, {n: d.accel_mps2[:, i] for i, n in enumerate(("ax", "ay", "az"))}),
                                     (d.time_s, {n: d.omega_radps[:, i] for i, n in enumerate(("wx", "wy", "wz"))})])
    got = read_drive(path)
    np.testing.assert_array_equal(got.accel_mps2, d.accel_mps2)
    np.testing.assert_array_equal(got.omega_radps, d.omega_radps)


def test_mdf4_channels_by_name_in_groups_at_their_own_rates(tmp_path, monkeypatch):
    """Accelerometer channels in a 200 Hz group, gyro channels in a 100 Hz group (each with
    its master channel): merged on the accelerometer's stamps, read in small record chunks."""
    d = _drive(n=4000, rate=200.0)
    f = _foreign_columns(d)
    t = d.time_s
    slow = slice(None, None, 2)
    path = _mdf(tmp_path / "car.mf4", [(t, {k: f[k] for k in ("AccX", "AccRight", "AccDown")}),
                                       (t[slow], {k: f[k][slow] for k in ("RollRate", "PitchRateRight", "YawRateDown")})])
    prof = tmp_path / "p.yaml"
    prof.write_text(FOREIGN_PROFILE.replace("{column: t_ms, unit: ms}", "{column: time, unit: s}"))
    monkeypatch.setattr("mca_cli.io.mdf_reader.CHUNK_RECORDS", 333)
    got = read_drive(path, load_profile(prof))
    np.testing.assert_allclose(got.accel_mps2, d.accel_mps2[: got.n], rtol=0, atol=1e-9)
    w_true = np.column_stack([np.interp(t[: got.n], t[slow], d.omega_radps[slow, i]) for i in range(3)])
    np.testing.assert_allclose(got.omega_radps, w_true, rtol=0, atol=1e-12)
    assert any("channel group 1" in n for n in got.notes)
    from mca_cli.errors import InputError

    prof.write_text(FOREIGN_PROFILE.replace("AccX", "LongAcc"))
    with pytest.raises(InputError, match="car.mf4: channels: no channel 'LongAcc'"):
        read_drive(path, load_profile(prof))


# --- convert -----------------------------------------------------------------------------------

@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_convert_writes_the_default_form(tmp_path, capsys, suffix):
    d = _drive()
    cols = _foreign_columns(d)
    header = list(cols)
    data = np.column_stack([cols[k] for k in header])
    with open(tmp_path / "f.csv", "w") as fh:
        fh.write(",".join(header) + "\n")
        np.savetxt(fh, data, fmt="%.17g", delimiter=",")
    (tmp_path / "p.yaml").write_text(FOREIGN_PROFILE)
    out = tmp_path / f"drive{suffix}"
    code, text, err = run_cli(["convert", tmp_path / "f.csv", "--profile", tmp_path / "p.yaml", "--out", out], capsys)
    assert code == 0, err
    back = read_drive(out)
    via = read_drive(tmp_path / "f.csv", load_profile(tmp_path / "p.yaml"))
    tol = 1e-6 if suffix == ".csv" else 0.0         # CSV keeps 7 significant digits
    np.testing.assert_allclose(back.accel_mps2, via.accel_mps2, rtol=tol, atol=tol)
    np.testing.assert_allclose(back.omega_radps, via.omega_radps, rtol=tol, atol=tol)
    np.testing.assert_allclose(back.time_s, via.time_s, rtol=0, atol=1e-9)
    code, text, err = run_cli(["convert", tmp_path / "f.csv", "--profile", tmp_path / "p.yaml",
                               "--out", tmp_path / "x.txt"], capsys)
    assert code == 2 and "expected a file name ending in .csv or .parquet" in err


# --- drive lists -----------------------------------------------------------------------------

def test_a_drive_list_gives_each_drive_its_own_profile(tmp_path, capsys):
    """runin over [default-form log, foreign log + its profile] latches exactly as runin over
    the two default-form logs; batch takes the same list."""
    a, b = _drive(seed=5), _drive(seed=6)
    b = Drive(b.time_s, 2.5 * b.accel_mps2, b.omega_radps, "b")
    write_drive_csv(a, tmp_path / "a.csv")
    write_drive_csv(b, tmp_path / "b.csv")
    cols = _foreign_columns(b)
    with open(tmp_path / "b_foreign.csv", "w") as fh:
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(list(cols.values())), fmt="%.17g", delimiter=",")
    (tmp_path / "foreign.yaml").write_text(FOREIGN_PROFILE)
    (tmp_path / "drives.yaml").write_text("drives:\n  - a.csv\n  - {log: b_foreign.csv, profile: foreign.yaml}\n")
    code, _, err = run_cli(["runin", tmp_path / "drives.yaml", "--out", tmp_path / "l1.yaml", "--quiet"], capsys)
    assert code == 0, err
    code, _, err = run_cli(["runin", tmp_path / "a.csv", tmp_path / "b.csv", "--out", tmp_path / "l2.yaml", "--quiet"], capsys)
    assert code == 0, err
    import yaml

    l1, l2 = (yaml.safe_load((tmp_path / f).read_text()) for f in ("l1.yaml", "l2.yaml"))
    assert l1["scale"] < 1.0
    assert abs(l1["scale"] - l2["scale"]) < 1e-4 and abs(l1["filter_factor"] - l2["filter_factor"]) < 1e-4
    code, _, err = run_cli(["batch", tmp_path / "drives.yaml", "--out", tmp_path / "batch", "--jobs", "1",
                            "--no-plots", "--quiet"], capsys)
    assert code == 0, err
    assert {"a", "b_foreign"} <= {p.name for p in (tmp_path / "batch").iterdir()}
    (tmp_path / "bad.yaml").write_text("drives:\n  - {log: a.csv, profle: foreign.yaml}\n")
    code, _, err = run_cli(["runin", tmp_path / "bad.yaml", "--out", tmp_path / "l3.yaml"], capsys)
    assert code == 2 and "key 'drives[0].profle': unknown key" in err


# --- check -------------------------------------------------------------------------------------

def _speed_log(path: Path, flip_wz: bool = False, accel_unit_mps2: float = 1.0):
    """A drive whose ay = v·wz and ax = dv/dt exactly, with its speed column; the accelerations
    written in units of accel_unit_mps2 (9.80665: in g)."""
    t = np.arange(0, 60.0, 0.01)
    v = 20 + 5 * np.sin(2 * np.pi * t / 15)
    ax = np.gradient(v, t) / accel_unit_mps2
    wz = 0.2 * np.sin(2 * np.pi * t / 7)
    ay = v * wz / accel_unit_mps2
    rows = np.column_stack([t, ax, ay, 0 * t, 0 * t, 0 * t, -wz if flip_wz else wz, v])
    with open(path, "w") as fh:
        fh.write("time,ax,ay,az,wx,wy,wz,v\n")
        np.savetxt(fh, rows, fmt="%.10g", delimiter=",")
    prof = path.with_suffix(".yaml")
    prof.write_text("accel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\nspeed: {column: v}\n")
    return path, prof


def test_check_reports_and_signs(tmp_path, capsys):
    log, prof = _speed_log(tmp_path / "s.csv")
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0, err
    assert "s.csv: would replay" in out and "samples 6000, duration 59.990 s" in out and "rate 100 Hz" in out
    assert "corr(ay, v*wz) = +1.000" in out and "corr(ax, dv/dt) = +1.000" in out
    assert not list(tmp_path.glob("*out*"))   # writes nothing
    log2, prof2 = _speed_log(tmp_path / "f.csv", flip_wz=True)
    code, out, err = run_cli(["check", log2, "--profile", prof2], capsys)
    assert code == 0 and "corr(ay, v*wz) = -1.000" in out
    assert "gravity on" not in out and "times v*wz" not in out, out   # a flipped sign is the sign, named above
    # a lap of one direction (its mean ay is its net cornering) with ay flipped: not gravity either
    lap = Path(__file__).resolve().parents[1] / "sample_drives" / "monza_qss_lap.csv"
    prof2.write_text("accel: {x: ax, y: -ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\nspeed: {column: speed_mps}\n")
    code, out, err = run_cli(["check", lap, "--profile", prof2], capsys)
    assert code == 0 and "corr(ay, v*wz) = -1.000" in out and "gravity on" not in out, out


def test_check_names_accelerations_logged_in_g(tmp_path, capsys):
    """Logged in g and read as m/s², ax and ay are 1/g of the speed's dv/dt and v·wz: check warns,
    for each, with the slope; the same log in m/s² draws no such warning, nor does the profile
    that reads it in g."""
    log, prof = _speed_log(tmp_path / "g.csv", accel_unit_mps2=9.80665)
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0, err
    assert "warning: ax is 0.102 times dv/dt" in out and "warning: ay is 0.102 times v*wz" in out
    assert "look like they are in g" in out
    prof.write_text(prof.read_text().replace("accel: {", "accel: {unit: g, "))
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0 and "look like they are in g" not in out, out
    log, prof = _speed_log(tmp_path / "m.csv")
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0 and "look like" not in out and "looks like" not in out and "warning" not in out
    # a real phone log in g: its accelerations lag and are filtered against the speed's (slope 0.74
    # read right), so in g its slope is 0.74/g, not 1/g: still named
    hw = Path(__file__).resolve().parents[1] / "sample_drives" / "comma2k19_highway.csv"
    frame = pd.read_csv(hw)
    for c in ("ax", "ay", "az"):
        frame[c] = frame[c] / 9.80665
    frame.to_csv(tmp_path / "hw_g.csv", index=False)
    code, out, err = run_cli(["check", tmp_path / "hw_g.csv"], capsys)
    assert "ax is 0.07" in out and "look like they are in g" in out, out
    code, out, err = run_cli(["check", hw], capsys)
    assert "look like" not in out and "looks like" not in out, out
    # the speed in km/h read as m/s: v and dv/dt 3.6 times too large
    prof.write_text(prof.read_text().replace("speed: {column: v}", "speed: {column: v, scale: 3.6}"))
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert "warning: ax is 0.278 times dv/dt" in out and "the speed looks like it is in km/h" in out, out


@pytest.mark.parametrize("change, says", [
    ("gyro: {unit: deg/s, ", "warning: ay is 57.296 times v*wz (expected near 1): the yaw rate looks like it is in rad/s"),
    ("speed: {unit: km/h, ", "warning: ay is 3.600 times v*wz (expected near 1): the speed looks like it is in m/s, read"),
    ("accel: {unit: g, ", "warning: ay is 9.807 times v*wz (expected near 1): the accelerations look like they are in m/s²"),
])
def test_check_names_units_that_make_a_channel_too_small_or_too_large(tmp_path, capsys, change, says):
    """The other way round from g and km/h read as m/s²: m/s² read as g, m/s as km/h, and a yaw
    rate in rad/s read as deg/s (57 times too small: both sign checks still agree)."""
    log, prof = _speed_log(tmp_path / "u.csv")
    group = change.split(":")[0]
    prof.write_text(prof.read_text().replace(f"{group}: {{", change))
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0 and says in out, out
    assert "gravity on" not in out


@pytest.mark.parametrize("axis", ["ax", "ay"])
def test_gravity_on_a_horizontal_axis_is_named(tmp_path, capsys, axis):
    """A log with g on ax or ay (az reads 0, so the gravity rule passes) read as the default form:
    check names the constant between the channel and the speed's kinematics; on ax, every
    command names its mean, beyond what the drive's change of speed allows."""
    log, prof = _speed_log(tmp_path / "g.csv")
    rows = np.loadtxt(log, delimiter=",", skiprows=1)
    rows[:, 1 if axis == "ax" else 2] += 9.80665
    with open(log, "w") as fh:
        fh.write("time,ax,ay,az,wx,wy,wz,v\n")
        np.savetxt(fh, rows, fmt="%.10g", delimiter=",")
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    ref = "dv/dt" if axis == "ax" else "v*wz"
    assert code == 0 and f"warning: {axis} is {ref} + 9.81 m/s² (expected {ref} alone): gravity on {axis}" in out, out
    assert ("channel ax: its mean over the 59.99 s drive is 9.81 m/s²" in out) == (axis == "ax"), out
    code, out, err = run_cli(["replay", log, "--profile", prof, "--out", tmp_path / "o", "-q", "--no-plots"], capsys)
    assert code == 0 and ("channel ax: its mean over the 59.99 s drive" in err) == (axis == "ax"), err


@settings(max_examples=30, deadline=None)
@given(seconds=st.floats(31.0, 1200.0), top_mps=st.floats(5.0, 90.0), seed=st.integers(0, 10_000))
def test_a_drive_whose_ax_is_its_speed_s_rate_never_warns_of_its_mean(seconds, top_mps, seed):
    """The mean of ax is the change of speed over the drive, so no drive that starts and ends at
    any speeds up to 90 m/s warns, however it gets there (the bound: 150 m/s over the drive, and
    never below 0.2 g); the same drive with g on ax always does."""
    from mca_cli.io.forward_mean import ForwardMean

    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 0.1)
    knots = rng.uniform(0.0, top_mps, size=max(2, int(seconds / 20)))
    v = np.interp(t, np.linspace(0.0, seconds, knots.size), knots)
    x = np.zeros((t.size, 6))
    x[:, 0] = np.gradient(v, t) + rng.normal(0.0, 1.0, t.size)   # a phone's noise on top
    for shift, warns in ((0.0, False), (9.80665, True)):
        check = ForwardMean()
        for chunk in np.array_split(np.arange(t.size), 7):
            check.add(t[chunk], x[chunk] + [shift, 0, 0, 0, 0, 0])
        assert bool(check.warnings()) == warns


def test_check_names_a_speed_beyond_any_vehicle_without_a_float_warning(tmp_path, capsys):
    """A speed column of 1e300 (a logger's fill value): one warning that names the speed and the
    unit key, and the sign checks undefined, not numpy's overflow warning."""
    log, prof = _speed_log(tmp_path / "s.csv")
    text = log.read_text().splitlines()
    text[100] = ",".join(text[100].split(",")[:-1] + ["1e300"])
    log.write_text("\n".join(text) + "\n")
    code, out, err = run_cli(["check", log, "--profile", prof], capsys)
    assert code == 0 and "warning: the speed reaches 1e+300 m/s, beyond any road or race vehicle" in out
    assert "overflow" not in out + err and "check.py" not in out + err, out + err


def test_check_channel_statistics_by_hand(tmp_path):
    from mca_cli.commands.check import check_log as check

    d = _drive()
    write_drive_csv(d, tmp_path / "d.csv")
    res = check(tmp_path / "d.csv")
    back = read_drive(tmp_path / "d.csv")
    x = np.hstack([back.accel_mps2, back.omega_radps])
    for i, name in enumerate(("ax", "ay", "az", "wx", "wy", "wz")):
        lo, hi, mean = res.channels[name]
        assert lo == x[:, i].min() and hi == x[:, i].max()
        np.testing.assert_allclose(mean, x[:, i].mean(), rtol=1e-12, atol=1e-15)
    assert res.samples == d.n and abs(res.mean_rate_hz - 100.0) < 1e-6


def test_check_exit_2_when_it_would_not_replay(tmp_path, capsys):
    (tmp_path / "d.csv").write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n")
    code, out, err = run_cli(["check", tmp_path / "d.csv"], capsys)
    assert code == 2 and "expected at least 1 s" in err and out == ""


def test_a_cell_may_be_as_long_as_a_line(tmp_path, capsys):
    """A logger's free-text column with a 300 kB quoted note replays (the csv module's own limit
    is 128 kB); a 2 MB field, past the longest line a log may have, is refused in one line."""
    rows = ["time,ax,ay,az,wx,wy,wz,note"]
    for k in range(400):
        rows.append(f"{k * 0.01:.2f},0.1,0.2,0,0,0,0.01," + ('"' + "x" * 300_000 + '"' if k == 5 else "n"))
    (tmp_path / "note.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run_cli(["check", tmp_path / "note.csv"], capsys)
    assert code == 0 and "samples 400" in out, err
    rows[6] = "0.05,0.1,0.2,0,0,0,0.01,\"" + "x" * 2_000_000 + '"'
    (tmp_path / "long.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run_cli(["check", tmp_path / "long.csv"], capsys)
    assert code == 2 and "long.csv: line 7: a field longer than 1 MB" in err and err.count("\n") == 1, err


@pytest.mark.parametrize("units", ["s,m/s^2,m/s^2,m/s^2,rad/s,rad/s,rad/s", "[s],[g],[g],[g],[deg/s],[deg/s],[deg/s]"])
def test_a_units_row_under_the_header_is_named_with_the_profile_key_that_skips_it(tmp_path, capsys, units):
    rows = ["time,ax,ay,az,wx,wy,wz", units] + [f"{k * 0.01:.2f},0.1,0.2,0,0,0,0.01" for k in range(300)]
    (tmp_path / "u.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run_cli(["check", tmp_path / "u.csv"], capsys)
    assert code == 2 and "u.csv: row 2, column 'time': expected a number" in err, err
    assert "skip it with csv.skip_lines: [2]" in err and err.count("\n") == 1
    prof = tmp_path / "p.yaml"
    prof.write_text("csv: {skip_lines: [2]}\naccel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n")
    code, out, err = run_cli(["check", tmp_path / "u.csv", "--profile", prof], capsys)
    assert code == 0 and "samples 300" in out, err


# --- another text encoding ------------------------------------------------------------------------

@pytest.mark.parametrize("encoding", ["utf-16-le", "utf-16-be", "utf-16", "latin-1"])
def test_a_log_in_another_encoding_reads_through_csv_encoding(tmp_path, encoding):
    """What the refusal of a UTF-16 log without a byte-order mark advises works: the same drive
    as its UTF-8 original, to the bit."""
    d = _drive(800)
    write_drive_csv(d, tmp_path / "d.csv")
    text = (tmp_path / "d.csv").read_text(encoding="utf-8")
    (tmp_path / "e.csv").write_bytes(text.encode(encoding))
    (tmp_path / "p.yaml").write_text(f"csv: {{encoding: {encoding}}}\naccel: {{x: ax, y: ay, z: az}}\n"
                                     "gyro: {x: wx, y: wy, z: wz}\n")
    a = read_drive(tmp_path / "d.csv")
    b = read_drive(tmp_path / "e.csv", load_profile(tmp_path / "p.yaml"))
    np.testing.assert_array_equal(a.time_s, b.time_s)
    np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)
    np.testing.assert_array_equal(a.omega_radps, b.omega_radps)


def test_replay_names_a_log_in_g_and_a_wrong_sign_as_check_does(tmp_path, capsys):
    """The sign and unit checks of `mca check` run in every replay of a log with a speed channel:
    a log in g and one with ay flipped each replay with the warning on stderr and in report.json;
    the log read right draws none."""
    lap = Path(__file__).resolve().parents[1] / "sample_drives" / "monza_qss_lap.csv"
    frame = pd.read_csv(lap)
    in_g, flipped = frame.copy(), frame.copy()
    for c in ("ax", "ay", "az"):
        in_g[c] = in_g[c] / 9.80665
    flipped["ay"] = -flipped["ay"]
    cases = {"g.csv": (in_g, "ax is 0.102 times dv/dt (expected near 1): the accelerations look like they are in g"),
             "flip.csv": (flipped, "corr(ay, v*wz) = -1.000: one of ay, wz has the wrong sign"),
             "right.csv": (frame, None)}
    for name, (data, says) in cases.items():
        data.to_csv(tmp_path / name, index=False)
        code, out, err = run_cli(["replay", tmp_path / name, "--out", tmp_path / name[:-4], "--no-plots",
                                  "--algorithm", "classical"], capsys)
        notes = json.loads((tmp_path / name[:-4] / "report.json").read_text())["notes"]
        assert code == 0
        if says is None:
            assert "warning" not in err and not [n for n in notes if "dv/dt" in n or "v*wz" in n], (err, notes)
        else:
            assert f"mca: warning: {name}: {says}" in err and any(says in n for n in notes), (err, notes)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(1, 400), min_size=1, max_size=12), st.integers(0, 2 ** 32 - 1))
def test_the_checks_streamed_equal_the_whole_series(cuts, seed):
    """The speed checks accumulated piece by piece, however the log is cut, give the correlations
    and fits of np.gradient and np.corrcoef over the whole 10 Hz series."""
    from mca_cli.io.resample import GridPlan
    from mca_cli.io.speed_checks import SpeedChecks

    rng = np.random.default_rng(seed)
    n = 1500
    t = np.arange(n) / 10.0
    v = 20 + np.cumsum(rng.normal(0, 0.3, n))
    wz = rng.normal(0, 0.1, n)
    ax = np.gradient(v, t) * rng.uniform(0.5, 1.0) + rng.normal(0, 0.5, n)
    ay = v * wz * rng.uniform(-1.0, 1.0) + rng.normal(0, 0.5, n)
    x = np.column_stack([ax, ay, wz, v])

    class Scan:   # a log already on the checks' 10 Hz grid
        def grid(self, rate_hz):
            return GridPlan(rate_hz, 0.0, t[-1], n, 0.1, 0.1, 0.1)

    checks = SpeedChecks(Scan())
    edges = np.unique(np.clip(np.cumsum(cuts), 0, n))
    for a, b in zip(np.r_[0, edges], np.r_[edges, n]):
        checks.push(t[a:b], x[a:b])
    checks.finish()
    r_ay, r_ax, _ = checks.results()
    dvdt = np.gradient(v, t)
    assert r_ax == pytest.approx(np.corrcoef(ax, dvdt)[0, 1], abs=1e-9)
    assert r_ay == pytest.approx(np.corrcoef(ay, v * wz)[0, 1], abs=1e-9)
    slope = np.polyfit(dvdt, ax, 1)[0]
    assert checks.ax_dvdt.fit(r_ax)[1] == pytest.approx(slope if abs(r_ax) >= 0.5 else 1.0, rel=1e-9)


@pytest.mark.parametrize("flag", [np.array([True, False]), np.array([1, 0], dtype=np.uint8)])
def test_mdf4_flag_channel_mapped_to_a_channel_is_refused(tmp_path, flag):
    """A true/false channel (asammdf gives a bool back as a 1-bit uint8) is no acceleration."""
    from mca_cli.errors import InputError

    d = _drive()
    chans = {n: d.accel_mps2[:, i] for i, n in enumerate(("ax", "ay", "az"))}
    chans.update({n: d.omega_radps[:, i] for i, n in enumerate(("wx", "wy", "wz"))})
    chans["ax"] = np.resize(flag, d.n).astype(bool) if flag.dtype == bool else np.resize(flag, d.n)
    path = _mdf(tmp_path / "f.mf4", [(d.time_s, chans)])
    if flag.dtype != bool:   # a uint8 of 0/1 is a number (an 8-bit channel), read as one
        assert read_drive(path).n == d.n
        return
    with pytest.raises(InputError, match="channel 'ax': holds bool values"):
        read_drive(path)
