"""Resampling onto the MCA grid: linear interpolation, and an anti-alias box average for logs
much faster than the MCA rate (vibration must not fold into the washout's pass band)."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_cli.cli import main
from mca_cli.io.drive import Drive, read_drive, write_drive_csv
from mca_cli.io.resample import _box_average, resample_drive
from mca_cli.io.stream import load_drive


def test_box_average_of_a_line_is_its_centre_value():
    t = np.linspace(0.0, 3.0, 301)
    x = 2.0 * t - 1.0
    grid = np.arange(0.0, 3.0, 0.1)
    np.testing.assert_allclose(_box_average(grid, t, x), 2.0 * grid - 1.0, atol=1e-12)


def test_box_average_by_hand():
    # x = 0, 1, 0 at t = 0, 1, 2; the mean over [0.5, 1.5] is (0.375 + 0.375) / 1 = 0.75
    t = np.array([0.0, 1.0, 2.0])
    x = np.array([0.0, 1.0, 0.0])
    assert _box_average(np.array([0.0, 1.0, 2.0]), t, x)[1] == 0.75


def test_fast_log_is_averaged_not_aliased():
    t = np.arange(0.0, 20.0, 0.001)
    a = np.zeros((t.size, 3))
    a[:, 0] = 3.0 * np.sin(2 * np.pi * 100.2 * t)    # vibration just above the 100 Hz MCA rate
    a[:, 1] = np.sin(2 * np.pi * 0.5 * t)            # a manoeuvre
    d = resample_drive(Drive(t, a, np.zeros_like(a), "vib.csv"), 100.0)
    assert "anti-alias" in d.notes[-1]
    # sampled, the vibration would come back as a 3 m/s² oscillation at 0.2 Hz
    assert np.abs(np.interp(d.time_s, t, a[:, 0])).max() > 2.5
    assert np.abs(d.accel_mps2[:, 0]).max() < 0.02
    # the box's gain at 0.5 Hz is sinc(0.005) = 1 − 4e-5
    np.testing.assert_allclose(d.accel_mps2[:, 1], np.sin(2 * np.pi * 0.5 * d.time_s), atol=1e-4)


def test_slow_log_is_interpolated_linearly():
    t = np.arange(0.0, 10.0, 1 / 150.0)
    a = np.zeros((t.size, 3))
    a[:, 0] = np.sin(t)
    d = resample_drive(Drive(t, a, np.zeros_like(a), "slow.csv"), 100.0)
    assert d.notes[-1].endswith("linear")
    np.testing.assert_array_equal(d.accel_mps2[:, 0], np.interp(d.time_s, t, a[:, 0]))


def test_replay_of_a_1khz_log_reports_the_averaging(tmp_path):
    t = np.arange(0.0, 5.0, 0.001)
    a = np.zeros((t.size, 3))
    a[:, 0] = 3.0 * np.sin(2 * np.pi * 100.2 * t)
    log = tmp_path / "vib.csv"
    write_drive_csv(Drive(t, a, np.zeros_like(a), "vib.csv"), log)
    assert main(["replay", str(log), "--out", str(tmp_path / "o"), "-q", "--no-plots"]) == 0
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert any("anti-alias" in n for n in rep["notes"])
    assert rep["max_excursion"] < 0.02, "the vibration must not move the platform"


@settings(max_examples=40, deadline=None)
@given(base_s=st.sampled_from([0.0, 3.6e3, 8.64e4, 1.7e9, 2.1e9]),
       log_hz=st.sampled_from([50.0, 100.0, 120.0, 200.0, 250.0, 400.0, 1000.0]),
       mca_hz=st.sampled_from([50.0, 100.0, 200.0]),
       tenths=st.integers(30, 400))
def test_a_log_stamped_in_epoch_seconds_keeps_its_last_grid_point(tmp_path_factory, base_s, log_hz, mca_hz,
                                                                 tenths):
    # the stamps of a log that starts at 1.7e9 s are 2.4e-7 s apart in their last place, so the
    # duration read from them can fall short of the drive's whole steps by that much; every rate
    # here is a multiple of 10 Hz, so a drive of whole tenths of a second ends on both grids
    n_log = tenths * int(log_hz) // 10
    t = base_s + np.arange(n_log + 1) / log_hz
    folder = tmp_path_factory.mktemp("epoch")
    log = folder / "epoch.csv"
    rows = [f"{v:.6f},{0.3 * np.sin(k / log_hz):.5f},0,0,0,0,0" for k, v in enumerate(t)]
    log.write_text("time,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    d = load_drive(log, None, mca_hz)
    assert d.time_s.size == tenths * int(mca_hz) // 10 + 1, "one sample of the MCA grid per step, both ends kept"
    assert abs(d.time_s[-1] - tenths / 10) < 1e-6
    whole = resample_drive(read_drive(log), mca_hz)   # the whole drive in memory: the same grid
    assert whole.time_s.size == d.time_s.size
