"""Issue 12, item 3: profile features — ns and scaled time, date-time strings, decimal commas,
mount rotation, earth-frame input (heading, quaternion), the input low-pass — each checked
against the drive it was generated from (docs/input-profiles.md)."""

from __future__ import annotations

import numpy as np
import pytest

from mca_cli.config.profile import load_profile
from mca_cli.conventions import G, base_from_platform
from mca_cli.io.drive import read_drive
from synthetic import synthetic_motion


def _truth(n=2000, rate=100.0, seed=2):
    m = synthetic_motion(0, n, rate, seed)
    return m[:, 0], m[:, 1:4], m[:, 4:7]


def _csv(path, header, columns, fmt="%.10g", delimiter=","):
    data = np.column_stack(columns)
    with open(path, "w") as fh:
        fh.write(delimiter.join(header) + "\n")
        np.savetxt(fh, data, fmt=fmt, delimiter=delimiter)
    return path


def _profile(tmp_path, text):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    return load_profile(p)


FULL = "accel: {x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n"


@pytest.mark.parametrize("unit, factor, scale", [("ns", 1e9, None), ("us", 1e6, None), ("s", 1 / 0.01, 0.01),
                                                 ("ms", 2e3, 0.5)])
def test_time_units_and_scale(tmp_path, unit, factor, scale):
    t, a, w = _truth()
    stamp = 1.7e9 * factor + np.round(t * factor)
    log = _csv(tmp_path / "d.csv", ["stamp", "ax", "ay", "az", "wx", "wy", "wz"], [stamp, a, w], fmt="%.17g")
    scale_key = f", scale: {scale}" if scale else ""
    d = read_drive(log, _profile(tmp_path, f"time: {{column: stamp, unit: {unit}{scale_key}}}\n" + FULL))
    # 64-bit floats hold epoch nanoseconds to 256 ns: the time base to that precision
    np.testing.assert_allclose(d.time_s, t - t[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(d.accel_mps2, a, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("unit, per_s, step", [("ms", 1000, 32), ("us", 10**6, 31_250), ("ns", 10**9, 10_000_000)])
def test_epoch_stamps_in_a_unit_of_their_own_keep_their_steps_exact(tmp_path, unit, per_s, step):
    """Epoch stamps in ms or µs differ in their own unit before they are scaled to seconds: a
    32 ms step is read as 0.032 s (it was read as 0.0320000648 s, the rounding of 1.7e9 s in
    64-bit floats), and `mca convert` writes it so; ns beyond 2^53 keep their 256 ns."""
    n = 400
    raw = 1_714_000_123 * per_s + 456 * per_s // 1000 + step * np.arange(n, dtype=np.int64)
    t, a, w = _truth(n=n)
    rows = [",".join([str(int(r))] + [f"{v:.10g}" for v in (*ai, *wi)]) for r, ai, wi in zip(raw, a, w)]
    log = tmp_path / "epoch.csv"
    log.write_text("stamp,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    prof = _profile(tmp_path, f"time: {{column: stamp, unit: {unit}}}\n" + FULL)
    d = read_drive(log, prof)
    exact = np.arange(n) * (step / per_s)
    np.testing.assert_allclose(d.time_s, exact, rtol=0, atol=3e-7 if unit == "ns" else 1e-12)
    assert any(f"first stamp {raw[0]:.15g} {unit} subtracted" in note for note in d.notes)
    if unit == "ms":
        from mca_cli.cli import main

        assert main(["convert", str(log), "--profile", str(tmp_path / "p.yaml"), "--out", str(tmp_path / "o.csv"),
                     "-q"]) == 0
        times = [line.split(",")[0] for line in (tmp_path / "o.csv").read_text().splitlines()[1:5]]
        assert times == ["0", "0.032", "0.064", "0.096"]


def test_files_on_one_clock_in_two_units_share_its_origin(tmp_path):
    """An accelerometer stamped in epoch ms and a gyro file in epoch s on the same clock: the
    merge sees them where they are (the gyro's half-second lead dropped), as when both are in s, and
    the ms stamps keep their exact steps."""
    n = 600
    t_ms = 1_714_000_000_000 + 10 * np.arange(n, dtype=np.int64)
    t_s = (t_ms - 500) / 1000.0
    _, a, w = _truth(n=n)

    def write(name, stamps, cols, fmt):
        rows = [",".join([fmt(x)] + [f"{v:.10g}" for v in c]) for x, c in zip(stamps, cols)]
        (tmp_path / name).write_text("t,x,y,z\n" + "\n".join(rows) + "\n")

    write("acc.csv", t_ms, a, lambda x: str(int(x)))
    write("gyro.csv", t_s, w, lambda x: f"{x:.3f}")
    write("acc_s.csv", t_ms / 1000.0, a, lambda x: f"{x:.3f}")
    body = "accel: {x: x, y: y, z: z}\ngyro: {x: x, y: y, z: z}\n"
    mixed = _profile(tmp_path, "files: {accel: {file: acc.csv, time: {column: t, unit: ms}}, gyro: gyro.csv}\n"
                     "time: {column: t, unit: s}\n" + body)
    d = read_drive(tmp_path / "acc.csv", mixed)
    same = _profile(tmp_path, "files: {accel: acc_s.csv, gyro: gyro.csv}\ntime: {column: t, unit: s}\n" + body)
    e = read_drive(tmp_path / "acc_s.csv", same)
    assert d.n == e.n and d.n < n
    np.testing.assert_allclose(d.time_s, e.time_s, rtol=0, atol=1e-6)
    # the ms stamps differenced in ms: steps of exactly 10 ms (scaled to s first, they were off by 2e-7 s)
    np.testing.assert_allclose(np.diff(d.time_s), 0.01, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.omega_radps, e.omega_radps, rtol=0, atol=1e-5)   # e: stamps parsed as 1.7e9 s


@pytest.mark.parametrize("fmt, spec", [("iso", "%Y-%m-%dT%H:%M:%S.%f"), ("%d.%m.%Y %H:%M:%S.%f", "%d.%m.%Y %H:%M:%S.%f")])
def test_date_time_strings(tmp_path, fmt, spec):
    import datetime as dt

    t, a, w = _truth(n=800)
    start = dt.datetime(2024, 5, 1, 23, 59, 58, 250000)    # crosses midnight
    stamps = [(start + dt.timedelta(seconds=float(x))).strftime(spec) for x in t]
    rows = [",".join([s] + [f"{v:.10g}" for v in (*ai, *wi)]) for s, ai, wi in zip(stamps, a, w)]
    log = tmp_path / "d.csv"
    log.write_text("when,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    d = read_drive(log, _profile(tmp_path, f"time: {{column: when, format: '{fmt}'}}\n" + FULL))
    np.testing.assert_allclose(d.time_s, t - t[0], rtol=0, atol=2e-6)
    bad = tmp_path / "bad.csv"
    bad.write_text("when,ax,ay,az,wx,wy,wz\n" + "\n".join(rows[:300] + ["yesterday,0,0,0,0,0,0"] + rows[300:]) + "\n")
    from mca_cli.errors import InputError

    with pytest.raises(InputError, match="row 302, column 'when': expected .*date-time.*'yesterday'"):
        read_drive(bad, _profile(tmp_path, f"time: {{column: when, format: '{fmt}'}}\n" + FULL))


def test_iso_stamps_across_a_change_of_summer_time_are_one_timeline(tmp_path):
    """+01:00 then +02:00 (summer time begins at 01:00 UTC): the clock jumps an hour, the drive
    does not; it was refused as "stamps of one form". Stamps with and without an offset still are."""
    import datetime as dt

    from mca_cli.errors import InputError

    t, a, w = _truth(n=3000)
    start = dt.datetime(2024, 3, 31, 0, 59, 45, tzinfo=dt.timezone.utc)
    stamps = []
    for x in t:
        u = start + dt.timedelta(seconds=float(x))
        hours = 1 if u < dt.datetime(2024, 3, 31, 1, tzinfo=dt.timezone.utc) else 2
        stamps.append(u.astimezone(dt.timezone(dt.timedelta(hours=hours))).isoformat(timespec="microseconds"))
    assert stamps[0].endswith("+01:00") and stamps[-1].endswith("+02:00")
    rows = [",".join([s] + [f"{v:.10g}" for v in (*ai, *wi)]) for s, ai, wi in zip(stamps, a, w)]
    log = tmp_path / "dst.csv"
    log.write_text("when,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    profile = _profile(tmp_path, "time: {column: when, format: iso}\n" + FULL)
    d = read_drive(log, profile)
    np.testing.assert_allclose(d.time_s, t - t[0], rtol=0, atol=2e-6)
    rows[2000] = rows[2000].replace("+02:00", "", 1)
    log.write_text("when,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    with pytest.raises(InputError, match="expected date-time stamps of one form"):
        read_drive(log, profile)


def test_iso_stamps_that_lose_their_offset_in_a_later_block_are_refused_at_that_row(tmp_path, monkeypatch):
    """Each block of rows is parsed on its own: offsets in the first blocks and none from a later
    one were each accepted, an hour or two apart."""
    import datetime as dt

    from mca_cli.errors import InputError
    from mca_cli.io import csv_reader

    monkeypatch.setattr(csv_reader, "READ_BLOCK_BYTES", 4096)   # blocks of about 50 rows
    t, a, w = _truth(n=1500)
    start = dt.datetime(2024, 5, 1, 12, 0, 0, tzinfo=dt.timezone(dt.timedelta(hours=2)))
    stamps = [(start + dt.timedelta(seconds=float(x))).isoformat(timespec="microseconds") for x in t]
    stamps[1000:] = [s[:-6] for s in stamps[1000:]]   # the offset gone from row 1002 on
    rows = [",".join([s] + [f"{v:.10g}" for v in (*ai, *wi)]) for s, ai, wi in zip(stamps, a, w)]
    log = tmp_path / "d.csv"
    log.write_text("when,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    profile = _profile(tmp_path, "time: {column: when, format: iso}\n" + FULL)
    with pytest.raises(InputError, match=r"(a date-time stamp without a UTC offset after stamps with one|"
                                         r"expected date-time stamps of one form)"):
        read_drive(log, profile)
    # blocks of one form each, the form changing between them: named at the first row of the other
    from mca_cli.io.datetimes import Clock, DateTimes

    parse = DateTimes("iso", "when", Clock())
    assert parse(stamps[:1000], np.arange(2, 1002), "d.csv").size == 1000
    assert parse(stamps[1000:], None, "d.csv") is None   # the fast path hands the block to the exact one
    with pytest.raises(InputError, match=r"d.csv: row 1002, column 'when': a date-time stamp without a UTC "
                                         r"offset after stamps with one"):
        parse(stamps[1000:], np.arange(1002, 1502), "d.csv")


def test_decimal_comma(tmp_path):
    t, a, w = _truth(n=600)
    log = _csv(tmp_path / "d.csv", ["t", "ax", "ay", "az", "wx", "wy", "wz"], [t, a, w], delimiter=";")
    log.write_text(log.read_text().replace(".", ","))
    d = read_drive(log, _profile(tmp_path, "csv: {delimiter: ';', decimal: ','}\ntime: {column: t}\n" + FULL))
    np.testing.assert_allclose(d.accel_mps2, a, rtol=1e-9)
    from mca_cli.errors import InputError

    with pytest.raises(InputError, match=r"decimal comma\? set csv.decimal"):
        read_drive(log, _profile(tmp_path, "csv: {delimiter: ';'}\ntime: {column: t}\n" + FULL))
    # 1,000 reads as a thousands separator as well as a decimal comma: both are named
    log = _csv(tmp_path / "d.csv", ["t", "ax", "ay", "az", "wx", "wy", "wz"], [t, a, w], delimiter=";")
    rows = log.read_text().splitlines()
    rows[5] = ";".join([rows[5].split(";")[0]] + ["1,000"] * 6)
    log.write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match=r"row 6, column 'ax': .*'1,000' \(a thousands separator, or a decimal comma"):
        read_drive(log, _profile(tmp_path, "csv: {delimiter: ';'}\ntime: {column: t}\n" + FULL))


@pytest.mark.parametrize("seed", range(3))
def test_mount_rotation_recovers_the_vehicle_frame(tmp_path, seed):
    """A logger mounted at roll/pitch/yaw R in the car logs R^T·(vehicle vectors); the profile's
    mount rotation brings them back (gravity included: removed after the rotation)."""
    rng = np.random.default_rng(seed)
    rpy = rng.uniform(-40, 40, 3)
    rot = base_from_platform(*np.radians(rpy))[0]
    t, a, w = _truth(seed=seed)
    f = a + [0, 0, G]
    fs, ws = f @ rot, w @ rot          # (R^T x) row by row
    log = _csv(tmp_path / "d.csv", ["t", "fx", "fy", "fz", "gx", "gy", "gz"], [t, fs, ws], fmt="%.15g")
    r, p, y = (float(v) for v in rpy)
    prof = _profile(tmp_path, f"time: {{column: t}}\nmount: {{roll_deg: {r!r}, pitch_deg: {p!r}, "
                              f"yaw_deg: {y!r}}}\naccel: {{gravity_included: true, x: fx, y: fy, z: fz}}\n"
                              "gyro: {x: gx, y: gy, z: gz}\n")
    d = read_drive(log, prof)
    np.testing.assert_allclose(d.accel_mps2, a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(d.omega_radps, w, rtol=0, atol=1e-12)
    assert any("mount rotation" in n for n in d.notes)


def test_earth_frame_with_a_compass_heading(tmp_path):
    """Earth frame x east, y north; a car heading ψ (yaw from east, counter-clockwise) logs
    its acceleration rotated by Rz(ψ); the compass heading is 90° − ψ."""
    t, a, w = _truth()
    psi = np.cumsum(w[:, 2]) * 0.01 + 0.3
    c, s = np.cos(psi), np.sin(psi)
    ae = np.column_stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1], a[:, 2] + G])
    compass = np.degrees(np.pi / 2 - psi)
    log = _csv(tmp_path / "d.csv", ["t", "ae", "an", "au", "yaw_rate", "hdg"], [t, ae, w[:, 2], compass], fmt="%.15g")
    prof = _profile(tmp_path, "time: {column: t}\nframe: earth\norientation: {heading: hdg, unit: deg, "
                              "convention: compass}\naccel: {gravity_included: true, x: ae, y: an, z: au}\n"
                              "gyro: {z: yaw_rate}\n")
    d = read_drive(log, prof)
    np.testing.assert_allclose(d.accel_mps2, a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(d.omega_radps[:, 2], w[:, 2], rtol=0, atol=1e-12)


def test_earth_frame_with_quaternions(tmp_path):
    rng = np.random.default_rng(5)
    t, a, w = _truth()
    # a slowly turning attitude (vehicle -> earth) from random Euler angles
    ang = np.cumsum(rng.normal(0, 0.01, (t.size, 3)), axis=0)
    rot = base_from_platform(ang[:, 0], ang[:, 1], ang[:, 2])
    ae = np.einsum("nij,nj->ni", rot, a) + [0, 0, G]
    we = np.einsum("nij,nj->ni", rot, w)
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(rot).as_quat()          # x, y, z, w
    log = _csv(tmp_path / "d.csv", ["t", "ax", "ay", "az", "wx", "wy", "wz", "qw", "qx", "qy", "qz"],
               [t, ae, we, q[:, 3], q[:, :3]], fmt="%.15g")
    prof = _profile(tmp_path, "time: {column: t}\nframe: earth\norientation: {quaternion: [qw, qx, qy, qz]}\n"
                              "accel: {gravity_included: true, x: ax, y: ay, z: az}\ngyro: {x: wx, y: wy, z: wz}\n")
    d = read_drive(log, prof)
    np.testing.assert_allclose(d.accel_mps2, a, rtol=0, atol=1e-8)
    np.testing.assert_allclose(d.omega_radps, w, rtol=0, atol=1e-10)


def test_input_low_pass_response_and_chunking(tmp_path, monkeypatch):
    """Butterworth order 2 at 5 Hz on a 200 Hz log: a constant passes unchanged, a 20 Hz
    sine comes out at the bilinear Butterworth's |H| = 1/sqrt(1 + (tan(pi 20/200)/tan(pi 5/200))^4)
    (the analog 1/sqrt(1 + (20/5)^4) with the frequency axis warped), and tiny chunks give the whole log's
    scipy.signal.sosfilt to 1e-12 (its state carried)."""
    from scipy.signal import butter, sosfilt, sosfilt_zi

    rate, n = 200.0, 4000
    t = np.arange(n) / rate
    ax = 1.5 + 0.4 * np.sin(2 * np.pi * 20.0 * t)
    wz = 0.2 * np.sin(2 * np.pi * 0.5 * t)
    log = _csv(tmp_path / "d.csv", ["t", "ax", "wz"], [t, ax, wz], fmt="%.15g")
    text = "time: {column: t}\naccel: {x: ax, lowpass_hz: 5}\ngyro: {z: wz}\n"
    whole = read_drive(log, _profile(tmp_path, text))
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 500)
    small = read_drive(log, _profile(tmp_path, text))
    np.testing.assert_allclose(small.accel_mps2, whole.accel_mps2, rtol=0, atol=1e-12)
    sos = butter(2, 5.0, fs=rate, output="sos")
    ref = sosfilt(sos, ax, zi=sosfilt_zi(sos) * ax[0])[0]
    np.testing.assert_allclose(whole.accel_mps2[:, 0], ref, rtol=0, atol=1e-12)
    tail = whole.accel_mps2[2000:, 0]
    amp = 0.5 * (tail.max() - tail.min())
    warped = np.tan(np.pi * 20 / rate) / np.tan(np.pi * 5 / rate)
    np.testing.assert_allclose(amp, 0.4 / np.sqrt(1 + warped ** 4), rtol=0.01)
    np.testing.assert_allclose(tail.mean(), 1.5, atol=1e-3)
    np.testing.assert_allclose(whole.omega_radps[:, 2], wz, rtol=0, atol=1e-14)   # the gyro group has no filter
    assert any("low-passed" in x for x in whole.notes)


def test_profile_feature_keys_are_validated(tmp_path):
    from mca_cli.errors import InputError

    cases = {"time: {unit: fortnights}\n" + FULL: "time.unit",
             "time: {scale: -1}\n" + FULL: "time.scale",
             "time: {format: yyyy}\n" + FULL: "time.format",
             "csv: {decimal: ','}\n" + FULL: "csv.decimal",
             "frame: earth\n" + FULL: "frame",
             "mount: {roll: 3}\n" + FULL: "mount.roll",
             "accel: {x: ax, lowpass_hz: 0}\n": "accel.lowpass_hz",
             "orientation: {heading: h}\n" + FULL: "orientation",
             "frame: earth\norientation: {quaternion: [a, b]}\n" + FULL: "orientation.quaternion",
             "files: {gyro: g.csv}\naccel: {x: ax}\n": "files.gyro"}
    for text, key in cases.items():
        with pytest.raises(InputError, match=f"key '{key}"):
            _profile(tmp_path, text)
