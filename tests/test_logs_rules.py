"""Issue 12, items 1-2: one set of reading rules over chunks — the first bad row named, the
repairs and time derivatives across chunk boundaries equal to the whole log's, and the
plausibility refusals and warnings (docs/errors.md)."""

from __future__ import annotations

import numpy as np
import pytest

from mca_cli.cli import main
from mca_cli.errors import InputError
from mca_cli.io.drive import read_drive
from mca_cli.io.repair import Repair
from mca_cli.io.stream import file_blocks
from synthetic import synthetic_motion

HEADER = "time,ax,ay,az,wx,wy,wz\n"


def _write(path, t, rows6, header=HEADER, fmt="{:.9g}"):
    lines = [header.rstrip("\n")] + [",".join([fmt.format(ti)] + [f"{v:.7g}" for v in r]) for ti, r in zip(t, rows6)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _motion(n, rate, seed=1):
    m = synthetic_motion(0, n, rate, seed)
    return m[:, 0], m[:, 1:7]


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# --- the first bad row, whatever the chunking ----------------------------------------------

@pytest.mark.parametrize("block_bytes", [300, 4096, 1 << 22])
def test_the_bad_last_row_is_named_with_any_chunking(tmp_path, monkeypatch, block_bytes):
    t, m = _motion(3000, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    with open(path, "a") as fh:
        fh.write("30.0,0,0,oops,0,0,0\n")
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", block_bytes)
    with pytest.raises(InputError, match=r"d.csv: row 3002, column 'az': expected a number, got 'oops'"):
        file_blocks(path, 100.0)


def test_a_bad_row_is_reported_before_the_rest_is_read(tmp_path, monkeypatch):
    """A bad row near the start of a log whose later part is unreadable garbage: the error is
    the first bad row's, so the reader stopped there."""
    t, m = _motion(500, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    text = path.read_text().splitlines()
    text[10] = text[10].replace(text[10].split(",")[2], "x", 1)
    path.write_text("\n".join(text) + "\n" + "\x00garbage" * 20000 + "\n")
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 2048)
    with pytest.raises(InputError, match="row 11, column 'ay'"):
        file_blocks(path, 100.0)


@pytest.mark.parametrize("seed", range(4))
def test_repairs_across_chunks_equal_the_whole_logs(tmp_path, monkeypatch, seed):
    """NaN runs and duplicated stamps placed at random, read in tiny and in one chunk: the
    same drive, and the NaN runs filled by linear interpolation in time (checked by hand)."""
    rng = np.random.default_rng(seed)
    n = 1500
    t = np.arange(n) / 100.0
    m = rng.normal(size=(n, 6))
    cells = [[f"{v:.7g}" for v in r] for r in m]
    runs = []
    for _ in range(6):
        a = int(rng.integers(5, n - 20))
        b = a + int(rng.integers(1, 5))
        col = int(rng.integers(0, 6))
        for k in range(a, b):
            cells[k][col] = "" if rng.random() < 0.5 else "nan"
        runs.append((a, b, col))
    stamps = [f"{x:.9g}" for x in t]
    dups = sorted(int(k) for k in rng.choice(np.arange(30, n - 30), 5, replace=False))
    rows = []
    for k in range(n):
        rows.append(",".join([stamps[k]] + cells[k]))
        if k in dups:
            rows.append(",".join([stamps[k], "9", "9", "9", "9", "9", "9"]))   # dropped: the first is kept
    path = tmp_path / "r.csv"
    path.write_text(HEADER + "\n".join(rows) + "\n")
    repair = Repair(nan_gap_s=0.1, drop_duplicate_times=True)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 1 << 22)
    whole = read_drive(path, repair=repair)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 700)
    small = read_drive(path, repair=repair)
    for x, y in ((whole.time_s, small.time_s), (whole.accel_mps2, small.accel_mps2),
                 (whole.omega_radps, small.omega_radps)):
        np.testing.assert_array_equal(x, y)
    assert whole.notes == small.notes and whole.n == n
    x = np.hstack([whole.accel_mps2, whole.omega_radps])
    for a, b, col in runs:
        lo = a - 1
        while np.isnan(m[lo, col]) or any(r[0] <= lo < r[1] and r[2] == col for r in runs):
            lo -= 1
        hi = b
        while any(r[0] <= hi < r[1] and r[2] == col for r in runs):
            hi += 1
        want = np.interp(t[a:b], [t[lo], t[hi]], [float(f"{m[lo, col]:.7g}"), float(f"{m[hi, col]:.7g}")])
        np.testing.assert_allclose(x[a:b, col], want, rtol=0, atol=1e-12)


def test_time_derivatives_across_chunks_are_np_gradient_of_the_whole(tmp_path, monkeypatch):
    """differentiate: true (an unwrapped heading and a speed) read in chunks of a few rows
    equals np.gradient over the whole columns, to the bit."""
    rng = np.random.default_rng(3)
    n = 700
    t = np.cumsum(rng.uniform(0.008, 0.012, n))
    heading = np.mod(np.cumsum(1.0 + rng.normal(0, 0.3, n)), 360.0) - 180.0     # wraps twice
    speed = 20 + np.cumsum(rng.normal(0, 0.1, n))
    rows = [f"{float(a)!r},{float(b)!r},{float(c)!r}" for a, b, c in zip(t, heading, speed)]
    path = tmp_path / "h.csv"
    path.write_text("t,hdg,v\n" + "\n".join(rows) + "\n")
    prof = tmp_path / "p.yaml"
    prof.write_text("time: {column: t}\naccel: {x: {column: v, unit: m/s, differentiate: true}}\n"
                    "gyro: {z: {column: hdg, unit: deg, differentiate: true, sign: -1}}\n")
    from mca_cli.config.profile import load_profile

    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 90)
    d = read_drive(path, load_profile(prof))
    tt = t - t[0]
    np.testing.assert_array_equal(d.accel_mps2[:, 0], np.gradient(speed, tt))
    np.testing.assert_array_equal(d.omega_radps[:, 2], np.gradient(np.unwrap(-np.radians(heading)), tt))


# --- plausibility ---------------------------------------------------------------------------

def test_nanosecond_stamps_in_the_default_form_are_refused_with_the_unit(tmp_path, capsys):
    t, m = _motion(2000, 100.0)
    path = _write(tmp_path / "ns.csv", 1.7e18 + t * 1e9, m, fmt="{:.0f}")
    code, out, err = run_cli(["replay", path, "--out", tmp_path / "out", "--quiet"], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "ns.csv: column 'time'" in err and "nanoseconds? set time.unit: ns" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("rate, unit, hint", [(100.0, 1e3, "milliseconds? set time.unit: ms"),
                                              (100.0, 1e6, "microseconds? set time.unit: us"),
                                              (1000.0, 1e3, "beyond any drive")])
def test_a_time_unit_read_as_seconds_is_refused(tmp_path, capsys, rate, unit, hint):
    """100 Hz in ms reads as 10 s steps; 1 kHz in ms as 1 s steps, but then the 20 s drive
    lasts 5.6 h ... and 4 minutes of it 67 h: the duration rule."""
    n = int(240 * rate) if rate == 1000.0 else 2000
    t, m = _motion(n, rate)
    path = _write(tmp_path / "u.csv", t * unit, m, fmt="{:.0f}")
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and hint in err, err


def test_microseconds_on_nanosecond_data_is_refused(tmp_path, capsys):
    """The issue's case: time.unit: us on ns stamps made a 4.7-day drive."""
    t, m = _motion(3000, 100.0)
    path = _write(tmp_path / "n.csv", t * 1e9, m, header="stamp_ns,ax,ay,az,wx,wy,wz\n", fmt="{:.0f}")
    prof = tmp_path / "p.yaml"
    prof.write_text("time: {column: stamp_ns, unit: us}\naccel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n")
    code, out, err = run_cli(["replay", path, "--profile", prof, "--out", tmp_path / "o", "--quiet"], capsys)
    assert code == 2 and "time step 10 s" in err and "time.unit" in err, err


@pytest.mark.parametrize("step_s, shown", [(9.95e-6, "time step 9.95e-06 s (median) is shorter"),
                                           (2.4e-6, "time step 2.4e-06 s (median) is shorter")])
def test_a_step_just_below_the_shortest_is_told_apart_from_it(tmp_path, capsys, step_s, shown):
    """A median step within a bin of 10 us reads with the digits that show it below 10 us."""
    t = np.arange(20_000) * step_s
    path = _write(tmp_path / "f.csv", t, np.zeros((t.size, 6)))
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and shown in err and "(1e-05 s to 1 s)" in err, err


def test_a_profile_that_maps_no_channel_is_refused(tmp_path, capsys):
    t, m = _motion(300, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    prof = tmp_path / "p.yaml"
    prof.write_text('csv: {delimiter: ","}\n')
    code, out, err = run_cli(["replay", path, "--profile", prof, "--out", tmp_path / "o", "--quiet"], capsys)
    assert code == 2 and "p.yaml: maps no channel" in err, err


@pytest.mark.parametrize("mapping, key, first", [
    ("accel: {x: ax, y: ax, z: az}", "accel.y", "accel.x"),              # a line copied, not edited
    ("accel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: -ay}", "gyro.z", "accel.y"),
    # both groups placed in one file: one file, so one column (the files line copied, not edited)
    ("files: {accel: d.csv, gyro: d.csv}\naccel: {x: ax, y: ay, z: az}\ngyro: {x: ax, y: ay, z: az}", "gyro.x",
     "accel.x"),
])
def test_two_axes_read_from_one_column_are_refused(tmp_path, capsys, mapping, key, first):
    t, m = _motion(300, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    prof = tmp_path / "p.yaml"
    prof.write_text(mapping + "\n")
    code, out, err = run_cli(["replay", path, "--profile", prof, "--out", tmp_path / "o", "--quiet"], capsys)
    assert code == 2 and f"p.yaml: key '{key}'" in err and f"as {first} does" in err, err
    assert err.count("\n") == 1 and not (tmp_path / "o").exists()


def test_a_gyro_in_deg_per_s_read_as_rad_per_s_warns_naming_the_channel(tmp_path, capsys):
    """A yaw rate of 0.3 rad/s in corners logged in deg/s (17 deg/s) and read as rad/s."""
    n = 3000
    t = np.arange(n) / 100.0
    m = np.zeros((n, 6))
    m[:, 5] = np.degrees(0.3 * np.sin(2 * np.pi * t / 20.0))
    path = _write(tmp_path / "dps.csv", t, m)
    code, out, err = run_cli(["check", path], capsys)
    assert code == 0
    assert "channel wz: |value| averages" in err or "channel wz: |value| averages" in out
    assert "deg/s read as rad/s" in out
    code, out, err = run_cli(["replay", path, "--out", tmp_path / "o", "--quiet", "--no-plots"], capsys)
    assert code == 0 and "mca: warning: dps.csv: channel wz" in err and err.count("\n") == 1, err


def test_ordinary_driving_gives_no_warning(tmp_path, capsys):
    t, m = _motion(3000, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    code, out, err = run_cli(["replay", path, "--out", tmp_path / "o", "--quiet", "--no-plots"], capsys)
    assert code == 0 and err == ""


def test_sustained_window_means_by_hand():
    from mca_cli.io.rules import Sustained

    s = Sustained(("a", "b"), (1.0, 5.0), ("u", "u"), ("", ""))
    t = np.arange(0, 3.0, 0.25)            # windows [0, 1), [1, 2), [2, 3): 4 samples each
    x = np.zeros((t.size, 2))
    x[4:8, 0] = [2.0, -2.0, 1.0, 0.0]      # window 1: mean |a| = 1.25 > 1
    x[:, 1] = 4.0
    for part in np.array_split(np.arange(t.size), 5):   # any chunking
        s.add(t[part], x[part])
    w = s.warnings()
    assert len(w) == 1 and "channel a: |value| averages 1.25 u over 1 s from t = 1 s" in w[0]


def test_the_first_problem_in_row_order_is_reported(tmp_path):
    """A bad cell in a later column but an earlier row, and a ragged row after both: the
    earliest row's problem is the one named."""
    t, m = _motion(400, 100.0)
    path = _write(tmp_path / "d.csv", t, m)
    lines = path.read_text().splitlines()
    lines[300] = lines[300].replace(lines[300].split(",")[1], "bad_ax", 1)   # row 301, column ax
    parts = lines[120].split(",")
    parts[6] = "bad_wz"                                                      # row 121, column wz
    lines[120] = ",".join(parts)
    lines[350] = "3.5,1,2"                                                   # row 351, ragged
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="row 121, column 'wz'"):
        read_drive(path)
    lines[120] = ",".join(parts[:6] + ["0"])
    lines[300] = "3.0,1"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="row 301: expected 7 fields"):
        read_drive(path)


def test_a_log_whose_rate_changes_is_named_so_not_as_a_gap(tmp_path, capsys):
    """60 s at 1 kHz, then 60 s at 100 Hz: 6000 steps ten times the median, which one gap is not;
    one pause of 2 s in the same log is a gap."""
    t = np.concatenate([np.arange(60_000) * 0.001, 60.0 + np.arange(1, 6001) * 0.01])
    m = np.zeros((t.size, 6))
    path = _write(tmp_path / "r.csv", t, m)
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and "the time step changes: 6000 steps of 10x the median step" in err, err
    assert "after row 60001" in err and err.count("\n") == 1
    t2 = np.concatenate([np.arange(60_000) * 0.001, 62.0 + np.arange(60_000) * 0.001])
    path = _write(tmp_path / "g.csv", t2, np.zeros((t2.size, 6)))
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and "gap in the recording: a step of 2.001 s" in err, err


@pytest.mark.parametrize("opened, closed", [(2900, None), (1200, 1500), (100, 101)])
def test_a_quote_left_open_is_refused_not_the_rows_after_it_swallowed(tmp_path, capsys, opened, closed):
    """A stray quote in a note column made the csv reader take the lines after it as one cell:
    the end of the log vanished (exit 0), or a gap was reported far from the cause."""
    t, m = _motion(3000, 100.0)
    rows = [",".join([f"{ti:.9g}"] + [f"{v:.7g}" for v in r] + ["x"]) for ti, r in zip(t, m)]
    rows[opened] = rows[opened][:-1] + '"ok'
    if closed is not None:
        rows[closed] = rows[closed][:-1] + 'ok"'
    path = tmp_path / "q.csv"
    path.write_text(HEADER.rstrip("\n") + ",note\n" + "\n".join(rows) + "\n")
    code, out, err = run_cli(["check", path], capsys)
    assert code == 2 and f"q.csv: line {opened + 2}: a quoted field runs on over" in err, err
    assert "stray quote" in err and err.count("\n") == 1
