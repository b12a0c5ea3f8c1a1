"""Issue 13: offline optimal cueing (the fidelity bound), held to independent checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mca_cli.cli import main
from mca_cli.commands.pipeline import run, run_algorithm
from mca_cli.commands.study import gain_share
from mca_cli.config.loaded_setup import load_setup
from mca_cli.conventions import G, specific_force
from mca_cli.core import optimal as O
from mca_cli.core import optimal_solve
from mca_cli.core.optimal_fine import zero_phase_fine
from mca_cli.core.cue_cost import cue_cost
from mca_cli.io.drive import Drive
from hexapods import leg_lengths_independent

RATE_HZ = 100.0


def gentle_drive(duration_s: float, seed: int = 1) -> Drive:
    """Small sinusoidal accelerations and rates (0.3–1.7 Hz), faded in over 2 s: a drive that
    fits in the default hexapod's workspace."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * RATE_HZ)) / RATE_HZ
    acc = np.zeros((t.size, 3))
    om = np.zeros((t.size, 3))
    for j in range(3):
        for f in (0.3, 0.8, 1.7):
            acc[:, j] += 0.2 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    om[:, 0] = 0.01 * np.sin(2 * np.pi * 1.1 * t)
    om[:, 2] = 0.03 * np.sin(2 * np.pi * 0.4 * t)
    fade = np.clip(t / 2.0, 0.0, 1.0)[:, None]
    return Drive(t, acc * fade, om * fade, f"gentle-{seed}.csv")


@pytest.fixture(scope="module")
def setup():
    return load_setup()


@pytest.fixture(scope="module")
def gentle(setup):
    d = gentle_drive(24.0)
    return d, run_algorithm(setup, d, "optimal")


def test_gentle_drive_is_reproduced(gentle):
    d, res = gentle
    veh = specific_force(d.accel_mps2)
    rmse = np.sqrt(np.mean((res.block.sim_f_mps2 - veh) ** 2, axis=0))
    rms = np.sqrt(np.mean(d.accel_mps2 ** 2, axis=0))   # the drive's own RMS (heave without g)
    assert np.all(rmse <= 0.05 * rms), (rmse, rms)
    assert res.solver["status"] == "solved" and res.solver["windows"] >= 2


def test_no_sample_leaves_a_limit_independent_ik(setup, gentle):
    geo = setup.geometry
    _, res = gentle
    lengths = leg_lengths_independent(geo, res.block.pose)
    np.testing.assert_allclose(lengths, res.block.lengths_m, atol=1e-9)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    # the legs' speed between samples, from the independent lengths, and the reported one
    assert np.abs(np.diff(lengths, axis=0)).max() * RATE_HZ <= geo.max_velocity_mps
    assert np.abs(res.block.velocities_mps).max() <= geo.max_velocity_mps
    # the reported leg velocity is the derivative of the reported lengths (central difference)
    central = (lengths[2:] - lengths[:-2]) * RATE_HZ / 2
    np.testing.assert_allclose(res.block.velocities_mps[1:-1], central, atol=2e-3)


def test_cues_are_those_of_the_pose(gentle):
    """sim_f and sim_w recomputed from the pose trajectory by differences (docs/conventions.md)."""
    _, res = gentle
    q = res.block.pose
    h = 1.0 / RATE_HZ
    acc = (q[2:, :3] - 2 * q[1:-1, :3] + q[:-2, :3]) / h ** 2
    mid = q[1:-1]
    f_expected = np.empty_like(acc)
    for k, (f, t, p) in enumerate(mid[:, 3:]):
        rx = np.array([[1, 0, 0], [0, math.cos(f), -math.sin(f)], [0, math.sin(f), math.cos(f)]])
        ry = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
        rz = np.array([[math.cos(p), -math.sin(p), 0], [math.sin(p), math.cos(p), 0], [0, 0, 1]])
        f_expected[k] = (rz @ ry @ rx).T @ (acc[k] + np.array([0, 0, G]))
    np.testing.assert_allclose(res.block.sim_f_mps2[1:-1], f_expected, atol=0.02)


def test_optimum_beats_classical_and_adaptive_on_its_cost(setup, gentle):
    d, res = gentle
    veh_f, veh_w = specific_force(d.accel_mps2), d.omega_radps
    # the cue cost it minimises (docs/fidelity.md), recomputed here from the traces
    best = cue_cost(veh_f, veh_w, res.block.sim_f_mps2, res.block.sim_w_radps, setup.cost).per_second
    for adaptive in (False, True):
        other = run(setup, d, adaptive=adaptive, start=(1.0, 1.0))
        # a feasible point: inside every limit
        assert other.block.lengths_m.max() <= setup.geometry.max_length_m
        assert np.abs(other.block.velocities_mps).max() <= setup.geometry.max_velocity_mps
        cost = cue_cost(veh_f, veh_w, other.block.sim_f_mps2, other.block.sim_w_radps, setup.cost).per_second
        assert best < cost, (adaptive, best, cost)


def test_deterministic_and_continuous_across_windows(setup):
    d = gentle_drive(9.0, seed=2)
    settings = O.OptimalSettings(window_s=4.0, keep_s=2.0)
    a, _ = O.optimal_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, settings)
    b, info = O.optimal_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, settings)
    for f in ("pose", "lengths_m", "velocities_mps", "sim_f_mps2", "sim_w_radps"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.pose.shape == (d.n, 6) and info.windows >= 4
    # windows join without a jump: the second difference of the pose stays that of a smooth path
    acc = np.abs(np.diff(a.pose[:, :3], 2, axis=0)) * RATE_HZ ** 2
    assert acc.max() < 5.0


def test_gain_share():
    assert gain_share(5.0, 4.0, 3.0) == pytest.approx(0.5)
    assert gain_share(5.0, 5.0, 3.0) == pytest.approx(0.0)
    assert gain_share(5.0, 3.0, 3.0) == pytest.approx(1.0)
    assert gain_share(5.0, 4.0, 5.0) is None


def _write(d: Drive, path):
    rows = np.column_stack([d.time_s, d.accel_mps2, d.omega_radps])
    np.savetxt(path, rows, delimiter=",", header="time,ax,ay,az,wx,wy,wz", comments="", fmt="%.9g")


def test_replay_optimal_command(tmp_path):
    drive = tmp_path / "short.csv"
    _write(gentle_drive(6.0, seed=3), drive)
    out = tmp_path / "out"
    assert main(["replay", str(drive), "--algorithm", "optimal", "--out", str(out), "-q", "--no-plots"]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["algorithm"] == "optimal" and rep["optimal"]["status"] == "solved"
    assert rep["samples"] == 600 and rep["violations"]["length"]["samples"] == 0
    assert "Optimal cueing: solver clarabel" in (out / "report.md").read_text()
    assert (out / "traces.csv").read_text().count("\n") == 601


def test_failed_solve_names_drive_and_window(tmp_path, monkeypatch, capsys):
    drive = tmp_path / "short.csv"
    _write(gentle_drive(3.0, seed=4), drive)
    monkeypatch.setattr(optimal_solve, "_solve_qp", lambda *a: (np.full(a[0].shape[0], np.nan), "PrimalInfeasible"))
    out = tmp_path / "out"
    assert main(["replay", str(drive), "--algorithm", "optimal", "--out", str(out), "-q", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert "short.csv" in err and "window 1" in err and "PrimalInfeasible" in err
    assert not out.exists()


SMALL_HEXAPOD = (
    "name: small-hexapod\n"
    "base_joints: {radius: 0.7, angles_deg: [345, 15, 105, 135, 225, 255], z: 0.0}\n"
    "platform_joints: {radius: 0.45, angles_deg: [305, 55, 65, 175, 185, 295], z: 0.0}\n"
    "neutral_height: 0.62\n"
    "actuator: {min_length: 0.62, max_length: 0.86, max_velocity: 0.35, max_acceleration: 4.0}\n")


def test_compare_and_study_show_the_bound(tmp_path, capsys):
    drive = tmp_path / "short.csv"
    _write(gentle_drive(5.0, seed=5), drive)
    out = tmp_path / "cmp"
    capsys.readouterr()
    assert main(["compare", str(drive), "--algorithm", "optimal", "--out", str(out)]) == 0
    c = json.loads((out / "comparison.json").read_text())
    assert list(c["rows"]) == ["classical", "adaptive", "optimal"] and (out / "optimal_traces.csv").exists()
    opt = c["rows"]["optimal"]
    assert opt["scale_final"] is None and opt["filter_factor_final"] is None   # it runs no washout
    assert (f"; optimal {opt['length_violation_samples']} / {opt['velocity_violation_samples']}, "
            f"max |e| {opt['max_excursion']:.3f} -> ") in capsys.readouterr().out
    assert (out / "figure5.png").stat().st_size > 0
    assert "| | classical | adaptive | optimal |" in (out / "comparison.md").read_text()
    small = tmp_path / "small.yaml"
    small.write_text(SMALL_HEXAPOD)
    out = tmp_path / "study"
    assert main(["study", str(drive), "--optimal", "--geometry", str(small), "--geometry",
                 str(load_setup().geometry_path), "--out", str(out), "-q", "--no-plots", "--no-tuned"]) == 0
    doc = json.loads((out / "study.json").read_text())
    assert doc["geometries"] == ["small.yaml", "geometry.yaml"]
    for table in doc["studies"]:
        rows = {r["config"]: r for r in table["rows"]}
        assert rows["optimal"]["length_violation_samples"] == rows["optimal"]["velocity_violation_samples"] == 0
        # without the full tunings (--no-tuned) the share of the gain is from the uniform worst-case tuning
        assert table["gain_baseline"] == "classical-worst-case"
        wc, opt = rows["classical-worst-case"]["cost_per_s"], rows["optimal"]["cost_per_s"]
        for name in ("classical-default", "adaptive-fresh"):
            assert rows[name]["gain_share"] == pytest.approx(gain_share(wc, rows[name]["cost_per_s"], opt))
        assert rows["optimal"]["gain_share"] is None
    assert "platforms compared" in (out / "study.md").read_text()
    out = tmp_path / "batch"
    assert main(["batch", str(drive), "--algorithm", "optimal", "--out", str(out), "-q", "-j", "1", "--no-plots"]) == 0
    assert "| short.csv | optimal | 0 | 0 |" in (out / "summary.md").read_text()


@pytest.mark.parametrize("seed", [11, 12])
def test_limits_kept_on_random_hard_drives_on_a_small_hexapod(tmp_path, seed):
    """Random drives far beyond the small platform's workspace (±6 m/s², ±0.5 rad/s): every
    sample inside the limits (independent IK), the solver's status in the result."""
    from dataclasses import replace

    from mca_cli.config.geometry import load_geometry

    small = tmp_path / "small.yaml"
    small.write_text(SMALL_HEXAPOD)
    geo = load_geometry(small)
    setup = replace(load_setup(), geometry=geo)
    rng = np.random.default_rng(seed)
    t = np.arange(800) / RATE_HZ
    acc = np.zeros((t.size, 3))
    om = np.zeros((t.size, 3))
    for j in range(3):
        f = rng.uniform(0.05, 2.0, 3)
        acc[:, j] = (2.0 * np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 6, (3, 1)))).sum(axis=0)
        om[:, j] = (0.15 * np.sin(2 * np.pi * f[:, None] * t + rng.uniform(0, 6, (3, 1)))).sum(axis=0)
    res = run_algorithm(setup, Drive(t, acc, om, f"hard-{seed}.csv"), "optimal")
    lengths = leg_lengths_independent(geo, res.block.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    assert np.abs(res.block.velocities_mps).max() <= geo.max_velocity_mps
    assert np.abs(np.diff(lengths, axis=0)).max() * RATE_HZ <= geo.max_velocity_mps
    assert res.solver["status"] == "solved"


def _band_noise(n: int, rms: float, seed: int) -> np.ndarray:
    """(n, 3) noise of 5–20 Hz at 100 Hz with `rms` per axis: road texture and engine."""
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.standard_normal((n, 3)), axis=0)
    f = np.fft.rfftfreq(n, 1.0 / RATE_HZ)
    spec[(f < 5.0) | (f > 20.0)] = 0.0
    x = np.fft.irfft(spec, n, axis=0)
    return x / x.std(axis=0) * rms


@pytest.mark.parametrize("kind", ["racetrack", "road"])
def test_bound_beats_the_causal_mcas_on_a_generated_drive(setup, kind):
    """The issue's acceptance criterion on a drive made here (the race line's QSS lap with the
    sports car, or a road-style drive on it with vibration): optimal keeps every limit
    (independent IK) and its specific-force RMSE (mean of x, y, from the traces) is at most
    0.9 × the better of adaptive and worst-case classical (tuned on this drive, as `mca study`)."""
    from dataclasses import replace
    from pathlib import Path

    from tracklap import CarLimits, lap_drive

    from mca_cli.commands.tune import worst_case_tune

    line = Path(__file__).resolve().parents[1] / "sample_drives" / "racelines" / "Spielberg.csv"
    car = CarLimits() if kind == "racetrack" else CarLimits(mu=0.35, accel_max_mps2=2.0, brake_max_mps2=3.0,
                                                              v_max_mps=25.0)
    lap = lap_drive(line, car)
    n = 3000   # 30 s
    acc = lap.accel_mps2[:n] + (_band_noise(n, 0.3, seed=8) if kind == "road" else 0.0)
    d = Drive(lap.time_s[:n], acc, lap.omega_radps[:n], f"spielberg-{kind}.csv")
    geo = setup.geometry
    tuned = worst_case_tune(setup, [d])
    worst = run(replace(setup, washout=tuned.washout, latched=None), d, adaptive=False, start=(1.0, 1.0))
    adaptive = run(setup, d, adaptive=True, start=(1.0, 1.0))
    opt = run_algorithm(setup, d, "optimal")
    veh = specific_force(d.accel_mps2)

    def rmse_xy(res):
        return float(np.mean(np.sqrt(np.mean((res.block.sim_f_mps2[:, :2] - veh[:, :2]) ** 2, axis=0))))

    lengths = leg_lengths_independent(geo, opt.block.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    assert np.abs(opt.block.velocities_mps).max() <= geo.max_velocity_mps
    assert np.abs(np.diff(lengths, axis=0)).max() * RATE_HZ <= geo.max_velocity_mps
    for causal in (worst, adaptive):   # the references are feasible too: the comparison is fair
        assert causal.block.lengths_m.max() <= geo.max_length_m and causal.block.lengths_m.min() >= geo.min_length_m
        assert np.abs(causal.block.velocities_mps).max() <= geo.max_velocity_mps
    better = min(rmse_xy(worst), rmse_xy(adaptive))
    assert rmse_xy(opt) <= 0.9 * better, (rmse_xy(opt), rmse_xy(worst), rmse_xy(adaptive))


def _band_rms(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    spec = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(x.shape[0], 1.0 / RATE_HZ)
    spec[(f < lo) | (f > hi)] = 0.0
    return np.sqrt(np.mean(np.fft.irfft(spec, x.shape[0], axis=0) ** 2, axis=0))


def test_fine_part_is_zero_phase_double_integration():
    """The fine part's displacement of a 10 Hz sine is −u/(2π·10)² (times the high-pass's
    1/(1 + (2/10)⁴)), in phase; its velocity is the derivative of that, its acceleration u."""
    h = 1.0 / RATE_HZ
    t = np.arange(1200) * h
    u = np.zeros((t.size, 3))
    u[:, 1] = 0.3 * np.sin(2 * np.pi * 10.0 * t) * np.sin(np.pi * t / t[-1]) ** 2   # tapered at the ends
    x, v, a = zero_phase_fine(u, h, 2.0)
    mid = slice(400, 800)
    hp = 1.0 / (1.0 + (2.0 / 10.0) ** 4)
    ref = -u[:, 1] * hp / (2 * np.pi * 10.0) ** 2
    np.testing.assert_allclose(x[mid, 1], ref[mid], atol=0.01 * np.abs(ref).max())
    np.testing.assert_allclose(a[mid, 1], u[mid, 1] * hp, atol=0.01 * 0.3)
    w, T = 2 * np.pi * 10.0, t[-1]   # du/dt written out
    du = 0.3 * (w * np.cos(w * t) * np.sin(np.pi * t / T) ** 2 + np.sin(w * t) * np.pi / T * np.sin(2 * np.pi * t / T))
    np.testing.assert_allclose(v[mid, 1], -du[mid] * hp / w ** 2, atol=0.01 * np.abs(v).max())
    assert np.abs(x[:, [0, 2]]).max() < 1e-12


def test_vibration_is_reproduced(setup):
    """A 10 Hz, 0.3 m/s² lateral vibration on top of the gentle drive: the optimal's lateral
    specific-force error in 8–12 Hz is under 15 % of the vibration's RMS there (a causal
    double integration with washout leads in phase there and reproduces about half of it)."""
    d = gentle_drive(30.0, seed=4)
    vib = 0.3 * np.sin(2 * np.pi * 10.0 * d.time_s) * np.clip(d.time_s / 2.0, 0.0, 1.0)
    acc = d.accel_mps2.copy()
    acc[:, 1] += vib
    drive = Drive(d.time_s, acc, d.omega_radps, "vibration.csv")
    res = run_algorithm(setup, drive, "optimal")
    err = res.block.sim_f_mps2 - specific_force(acc)
    vib_rms = _band_rms(vib[:, None], 8.0, 12.0)[0]
    err_rms = _band_rms(err, 8.0, 12.0)
    assert err_rms[1] <= 0.15 * vib_rms, (err_rms, vib_rms)
    lengths = leg_lengths_independent(setup.geometry, res.block.pose)
    assert lengths.min() >= setup.geometry.min_length_m and lengths.max() <= setup.geometry.max_length_m
