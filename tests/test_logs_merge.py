"""Issue 12, item 3: several source files merged on their own time stamps — an accelerometer
and a gyroscope file split from a sample drive at different rates (and a slow speed file),
read back through one profile: the merged replay equals the original within resampling
error."""

from __future__ import annotations

import re

from pathlib import Path

import numpy as np
import pytest

from mca_cli.commands import pipeline
from mca_cli.config.profile import load_profile
from mca_cli.config.loaded_setup import load_setup
from mca_cli.io.stream import load_drive
from mca_cli.io.drive import read_drive

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"

PROFILE = """\
name: phone-split
files:
  accel: accelerometer.csv
  gyro: {file: gyroscope.csv, time: {column: t_ns, unit: ns}}
  speed: {file: location.csv, time: {column: t_s, unit: s}}
time: {column: t_ns, unit: ns}
accel: {unit: g, x: x, y: y, z: z}
gyro: {unit: deg/s, x: x, y: y, z: z}
speed: {column: kmh, unit: km/h}
"""


def _split(folder: Path, seed: int, t0_ns: float = 1.6e18):
    """The lap (100 Hz) as a 250 Hz accelerometer file (g, jittered stamps) and a 160 Hz gyro
    file (deg/s, starting 0.05 s later), each with its own nanosecond stamps, and a 10 Hz
    speed file (km/h, a speed whose derivative is ax)."""
    d = read_drive(LAP)
    rng = np.random.default_rng(seed)
    t = d.time_s
    ta = np.arange(0, t[-1], 1 / 250.0) + rng.uniform(-3e-4, 3e-4, int(np.ceil(t[-1] * 250)))[: np.arange(0, t[-1], 1 / 250.0).size]
    ta = np.sort(np.clip(ta, 0, t[-1]))
    tg = np.arange(0.05, t[-1], 1 / 160.0)
    ts = np.arange(0.0, t[-1] + 1e-9, 0.1)
    acc = np.column_stack([np.interp(ta, t, d.accel_mps2[:, i]) for i in range(3)]) / 9.80665
    gyr = np.degrees(np.column_stack([np.interp(tg, t, d.omega_radps[:, i]) for i in range(3)]))
    v = 90 + np.concatenate([[0], np.cumsum(0.5 * (d.accel_mps2[1:, 0] + d.accel_mps2[:-1, 0]) * np.diff(t))])
    folder.mkdir(parents=True, exist_ok=True)
    for name, tt, x in (("accelerometer.csv", ta, acc), ("gyroscope.csv", tg, gyr)):
        rows = [f"{t0_ns + round(ti * 1e9):.0f},{a:.9g},{b:.9g},{c:.9g}" for ti, (a, b, c) in zip(tt, x)]
        (folder / name).write_text("t_ns,x,y,z\n" + "\n".join(rows) + "\n")
    (folder / "location.csv").write_text("t_s,kmh\n" + "\n".join(
        f"{t0_ns / 1e9 + ti:.6f},{3.6 * vi:.6f}" for ti, vi in zip(ts, np.interp(ts, t, v))) + "\n")
    (folder / "phone.yaml").write_text(PROFILE)
    return d, ta, tg


@pytest.mark.parametrize("seed", [0, 1])
def test_merged_replay_equals_the_original_within_resampling_error(tmp_path, seed):
    orig, ta, tg = _split(tmp_path / "log", seed)
    setup = load_setup()
    rate = setup.washout.rate_hz
    merged = load_drive(tmp_path / "log", load_profile(tmp_path / "log" / "phone.yaml"), rate)
    assert any("merged accelerometer.csv, gyroscope.csv, location.csv" in n for n in merged.notes)
    # the merged drive starts where every file has data: the first accelerometer stamp at or
    # after the gyro's first (0.05 s)
    start = ta[ta >= tg[0]][0]
    x_true = np.column_stack([np.interp(merged.time_s + start, orig.time_s, c)
                              for c in np.hstack([orig.accel_mps2, orig.omega_radps]).T])
    x = np.hstack([merged.accel_mps2, merged.omega_radps])
    # resampling error bound: linear interpolation and the 10 ms box average of a
    # piecewise-linear signal move it by at most its largest second difference
    d2 = np.abs(np.diff(np.hstack([orig.accel_mps2, orig.omega_radps]), 2, axis=0)).max(axis=0)
    err = np.abs(x - x_true).max(axis=0)
    assert np.all(err <= d2 + 1e-9), (err, d2)
    assert np.abs(x - x_true).mean() < 0.05 * np.abs(x_true).mean()
    # and the replay: the platform motion of the original on the same grid, within that error
    from mca_cli.io.drive import Drive

    ref = Drive(merged.time_s, x_true[:, :3], x_true[:, 3:], "reference")
    a = pipeline.run(setup, merged, adaptive=True)
    b = pipeline.run(setup, ref, adaptive=True)
    np.testing.assert_allclose(a.block.lengths_m, b.block.lengths_m, rtol=0, atol=1e-3)
    assert abs(a.latched[0] - b.latched[0]) < 0.01


def test_the_speed_file_feeds_the_sign_checks(tmp_path):
    from mca_cli.commands.check import check_log as check

    _split(tmp_path / "log", 3)
    res = check(tmp_path / "log", load_profile(tmp_path / "log" / "phone.yaml"))
    assert res.corr_ax_dvdt > 0.95          # speed built from ax: dv/dt = ax
    assert "speed_mps" in res.channels and res.channels["speed_mps"][0] > 0   # the one speed column's name


def test_files_that_do_not_overlap_are_refused(tmp_path):
    from mca_cli.errors import InputError

    _split(tmp_path / "log", 4)
    g = tmp_path / "log" / "gyroscope.csv"
    lines = g.read_text().splitlines()
    shifted = [lines[0]] + [f"{float(r.split(',')[0]) + 1e12:.0f}," + r.split(",", 1)[1] for r in lines[1:]]
    g.write_text("\n".join(shifted) + "\n")
    with pytest.raises(InputError, match="do not overlap") as err:
        read_drive(tmp_path / "log", load_profile(tmp_path / "log" / "phone.yaml"))
    # each file named with its span, so that two clocks show as such
    spans = [tuple(map(float, m)) for m in re.findall(r"\.csv ([0-9.]+) … ([0-9.]+) s", str(err.value))]
    assert len(spans) == 3 and spans[1][0] - spans[0][0] > 999, str(err.value)   # the gyro 1000 s later


def test_a_bad_row_in_a_second_file_names_that_file(tmp_path):
    from mca_cli.errors import InputError

    _split(tmp_path / "log", 5)
    g = tmp_path / "log" / "gyroscope.csv"
    lines = g.read_text().splitlines()
    lines[40] = lines[40].rsplit(",", 1)[0] + ",zz"
    g.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="gyroscope.csv: row 41, column 'z'"):
        read_drive(tmp_path / "log", load_profile(tmp_path / "log" / "phone.yaml"))
