"""Extreme but valid input (issue 5, item 3): kerb strikes, a 10 g crash pulse, a sustained
2 g, pure yaw spinning, an hour at 1 kHz. With the shipped geometry, washout and map the
adaptive MCA must keep every actuator inside its length and velocity limits; where the
classical washout leaves them, the report must count exactly what the traces show."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from commandline import mca_command
from mca_cli.conventions import G
from mca_cli.io.drive import Drive, read_drive, write_drive_csv
from mca_cli.io.resample import resample_drive
from mca_cli.core.engine import Engine, run_drive
from mca_cli.analysis.report import replay_report
from mca_cli.config.loaded_setup import load_setup

ROOT = Path(__file__).resolve().parents[1]
RATE = 100.0
SETUP = load_setup()
GEO = SETUP.geometry


def _drive(duration_s: float, fill) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(int(round(duration_s * RATE)) + 1) / RATE
    a = np.zeros((t.size, 3))
    w = np.zeros((t.size, 3))
    fill(t, a, w)
    return t, a, w


def kerbs(t, a, w):
    """Kerb strikes while cornering: 6 g vertical spikes of 20-50 ms, 3 g lateral ones."""
    rng = np.random.default_rng(3)
    a[:, 1] = 8.0 * np.sin(2 * np.pi * 0.05 * t)
    w[:, 2] = 0.3 * np.sin(2 * np.pi * 0.05 * t)
    for t0 in np.arange(2.0, 38.0, 0.7):
        width = rng.uniform(0.02, 0.05)
        a[(t >= t0) & (t < t0 + width), 2] += 6 * G * rng.choice([-1, 1])
        a[(t >= t0 + 0.3) & (t < t0 + 0.3 + width), 1] += 3 * G * rng.choice([-1, 1])


def crash(t, a, w):
    """Braking, then a 10 g longitudinal crash pulse of 100 ms."""
    a[(t > 2) & (t < 5), 0] = -0.8 * G
    a[(t >= 5) & (t < 5.1), 0] = -10 * G


def crash_rear(t, a, w):
    a[(t >= 3) & (t < 3.1), 0] = 10 * G


def crash_side(t, a, w):
    a[(t >= 3) & (t < 3.1), 1] = -10 * G
    w[(t >= 3) & (t < 3.5), 2] = 2.0


def lateral_2g(t, a, w):
    """A sustained 2 g lateral for 30 s, sudden onset and release."""
    a[(t > 1) & (t < 31), 1] = 2 * G


def longitudinal_2g(t, a, w):
    a[(t > 1) & (t < 31), 0] = 2 * G


def braking_2g(t, a, w):
    a[(t > 1) & (t < 31), 0] = -2 * G


def yaw_spin(t, a, w):
    """Pure yaw spinning at 2 rad/s for 60 s."""
    w[(t > 1) & (t < 61), 2] = 2.0


def yaw_ramp(t, a, w):
    """Yaw rate ramping up to 3 rad/s over 60 s, held, then stopping at once."""
    w[:, 2] = np.where(t < 70, 3.0 * np.clip(t / 60, 0, 1), 0.0)


EXTREMES = {
    "kerbs": (40, kerbs), "crash": (12, crash), "crash_rear": (10, crash_rear), "crash_side": (10, crash_side),
    "lateral_2g": (40, lateral_2g), "longitudinal_2g": (40, longitudinal_2g), "braking_2g": (40, braking_2g),
    "yaw_spin": (65, yaw_spin), "yaw_ramp": (80, yaw_ramp),
}


def spin_out(t, a, w):
    """A spin-out: 2 g lateral and 2 rad/s yaw, then 1.2 g braking while still spinning."""
    a[:, 1] = 2 * G * (t > 1)
    w[:, 2] = 2.0 * (t > 1)
    a[(t > 10) & (t < 15), 0] = -1.2 * G


def slalom_2g(t, a, w):
    """A 2 g slalom switching sign every second, with the yaw rate switching along (1 rad/s)."""
    sq = np.sign(np.sin(2 * np.pi * 0.5 * t))
    a[:, 1] = 2 * G * sq
    w[:, 2] = 1.0 * sq


COMBINED = {"spin_out": (30, spin_out), "slalom_2g": (40, slalom_2g)}


def independent_counts(lengths, velocities) -> tuple[int, int, float, float]:
    over_l = np.maximum(lengths - GEO.max_length_m, GEO.min_length_m - lengths)
    over_v = np.abs(velocities) - GEO.max_velocity_mps
    return (int((over_l > 0).any(axis=1).sum()), int((over_v > 0).any(axis=1).sum()),
            float(over_l.max()), float(over_v.max()))


def _run(t, a, w, adaptive):
    res = run_drive(Engine(GEO, SETUP.washout, SETUP.map, adaptive=adaptive), t, a, w)
    rep = replay_report(res, GEO, algorithm="adaptive" if adaptive else "classical", inputs={})
    return res, rep


def _story(res) -> str:
    b = res.block
    n_l, n_v, o_l, o_v = independent_counts(b.lengths_m, b.velocities_mps)
    return (f"length: {n_l} samples (overshoot {1000 * max(o_l, 0):.1f} mm), velocity: {n_v} samples "
            f"(overshoot {max(o_v, 0):.3f} m/s), final scale {res.scale_final:.3f}")


def _check(name, t, a, w):
    res_c, rep_c = _run(t, a, w, adaptive=False)
    n_l, n_v, o_l, o_v = independent_counts(res_c.block.lengths_m, res_c.block.velocities_mps)
    v = rep_c.violations
    assert (v.length.samples, v.velocity.samples) == (n_l, n_v)
    assert v.length.max_overshoot_m == pytest.approx(max(o_l, 0.0), abs=1e-12)
    assert v.velocity.max_overshoot_mps == pytest.approx(max(o_v, 0.0), abs=1e-12)

    res_a, rep_a = _run(t, a, w, adaptive=True)
    assert np.all(np.isfinite(res_a.block.lengths_m))
    va = rep_a.violations
    assert va.length.samples == 0 and va.velocity.samples == 0, f"{name}: adaptive {_story(res_a)}"
    assert independent_counts(res_a.block.lengths_m, res_a.block.velocities_mps)[:2] == (0, 0)


@pytest.mark.parametrize("name", list(EXTREMES))
def test_adaptive_stays_inside_the_limits_on_extreme_drives(name):
    duration, fill = EXTREMES[name]
    _check(name, *_drive(duration, fill))


@pytest.mark.parametrize("name", list(COMBINED))
def test_adaptive_stays_inside_the_limits_on_combined_extremes(name):
    duration, fill = COMBINED[name]
    _check(name, *_drive(duration, fill))


def test_one_hour_at_1khz_in_blocks():
    """A Monza lap resampled to 1 kHz and repeated for an hour (3.6 M samples), with sensor
    noise (0.05 m/s², 0.005 rad/s RMS), through the compiled engine at 1 kHz in blocks."""
    setup = load_setup(rate_hz=1000.0)
    lap = resample_drive(read_drive(ROOT / "sample_drives" / "monza_qss_lap.csv"), 1000.0)
    rng = np.random.default_rng(11)
    total = 3_600_000
    for adaptive in (False, True):
        eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, kernel_name="fast")
        done = bad_l = bad_v = 0
        while done < total:
            m = min(lap.n - 1, total - done)  # the lap's last sample is the next lap's first
            b = eng.step_block(lap.accel_mps2[:m] + rng.normal(0, 0.05, (m, 3)),
                               lap.omega_radps[:m] + rng.normal(0, 0.005, (m, 3)))
            n_l, n_v, _, _ = independent_counts(b.lengths_m[:m], b.velocities_mps[:m])
            bad_l, bad_v = bad_l + n_l, bad_v + n_v
            assert np.all(np.isfinite(b.lengths_m[:m]))
            done += m
        if adaptive:
            assert (bad_l, bad_v) == (0, 0)
            assert 0.3 < eng.scale < 1.0  # adapted, not collapsed
        else:
            assert bad_l > 0  # the classical washout does leave the stroke on this lap


# --- through the real command ---------------------------------------------------------------


def _in_process(argv) -> subprocess.CompletedProcess:
    """`mca argv` through mca_cli.cli.main in this process, as subprocess.run reports it."""
    import contextlib
    import io

    from mca_cli.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())


@pytest.mark.parametrize("name", ["kerbs", "crash", "lateral_2g", "yaw_spin"])
def test_extreme_drives_through_mca_replay(tmp_path, name):
    duration, fill = EXTREMES[name]
    t, a, w = _drive(duration, fill)
    path = tmp_path / f"{name}.csv"
    write_drive_csv(Drive(t, a, w, name), path)
    for algorithm in ("classical", "adaptive"):
        out = tmp_path / algorithm
        argv = ["replay", str(path), "--algorithm", algorithm, "--out", str(out), "--quiet", "--no-plots",
                "--fail-on-violation"]
        res = _in_process(argv) if name != "kerbs" else subprocess.run(   # kerbs: the real command
            [*mca_command(), *argv], capture_output=True, text=True, timeout=120)
        assert "Traceback" not in res.stderr
        rep = json.loads((out / "report.json").read_text())
        traces = pd.read_csv(out / "traces.csv")
        L = traces[[f"l{i}" for i in range(1, 7)]].to_numpy()
        V = traces[[f"ldot{i}" for i in range(1, 7)]].to_numpy()
        n_l, n_v, _, _ = independent_counts(L, V)
        assert rep["violations"]["length"]["samples"] == n_l
        assert rep["violations"]["velocity"]["samples"] == n_v
        assert res.returncode == (1 if n_l or n_v else 0), res.stderr
        if algorithm == "adaptive":
            assert (n_l, n_v) == (0, 0) and res.returncode == 0


def test_values_beyond_any_vehicle_are_refused_not_replayed(tmp_path):
    """1e6 m/s² is a broken log, not a drive: exit 2 naming the row, never a 'safe' report."""
    t, a, w = _drive(5, lateral_2g)
    a[200, 0] = 1e6
    path = tmp_path / "broken.csv"
    write_drive_csv(Drive(t, a, w, "broken"), path)
    res = subprocess.run([*mca_command(), "replay", str(path), "--out", str(tmp_path / "out"), "--quiet",
                          "--no-plots"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "row 202, column 'ax'" in res.stderr and "beyond any vehicle" in res.stderr
    assert not (tmp_path / "out").exists()
