"""Model-predictive cueing (core/mpc*.py, docs/mpc.md): the limits hold at every sample (an
independent inverse kinematics), the ordering optimal < mpc < adaptive on the cue cost of a
short generated drive, the preview predictor, the move-blocked grids, the fallback, streaming
and the configuration."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_cli.cli import main
from mca_cli.commands.pipeline import run_algorithm
from mca_cli.config.cost import DEFAULT_COST
from mca_cli.config.loaded_setup import load_setup, with_preview
from mca_cli.config.mpc import MpcConfig
from mca_cli.config.washout import washout_from_mapping
from mca_cli.conventions import specific_force
from mca_cli.core import mpc as M
from mca_cli.core.cue_cost import cue_cost
from mca_cli.core.mpc_grid import block_sizes, make_grid
from mca_cli.errors import InputError
from mca_cli.io.drive import Drive
from hexapods import leg_lengths_independent

RATE_HZ = 100.0
FAST = MpcConfig(controller_rate_hz=25.0, horizon_s=3.0, hf_channel=False)   # a light controller, the plan alone
FAST_HF = replace(FAST, hf_channel=True)                   # the same with the high-frequency channel (the default)


def braking_turn(duration_s: float = 5.0) -> Drive:
    """A hard stop into a turn: 1 s cruise, braking at 6 m/s², then 5 m/s² to the left with the
    yaw rate of a 30 m curve, each ramped over 0.3 s (more than the platform can give)."""
    t = np.arange(int(duration_s * RATE_HZ)) / RATE_HZ
    def ramp(t0):
        return np.clip((t - t0) / 0.3, 0.0, 1.0)
    acc = np.zeros((t.size, 3))
    om = np.zeros((t.size, 3))
    acc[:, 0] = -6.0 * (ramp(1.0) - ramp(2.5))
    acc[:, 1] = 5.0 * ramp(2.5)
    om[:, 2] = math.sqrt(5.0 / 30.0) * ramp(2.5)
    return Drive(t, acc, om, "braking-turn.csv")


@pytest.fixture(scope="module")
def setup():
    s = load_setup()
    return replace(s, washout=replace(s.washout, mpc=FAST))


@pytest.fixture(scope="module")
def runs(setup):
    d = braking_turn()
    return d, {name: run_algorithm(setup, d, name) for name in ("adaptive", "mpc", "optimal")}


def test_no_sample_leaves_a_limit_and_the_cost_is_between_the_bound_and_adaptive(setup, runs):
    d, res = runs
    geo = setup.geometry
    b = res["mpc"].block
    lengths = leg_lengths_independent(geo, b.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    np.testing.assert_allclose(b.lengths_m, lengths, atol=1e-9)
    assert np.abs(b.velocities_mps).max() <= geo.max_velocity_mps
    assert np.abs(np.diff(lengths, axis=0)).max() * RATE_HZ <= geo.max_velocity_mps * 1.01
    # the platform is used: the drive asks more than it can give
    assert np.abs(lengths - geo.mid_length_m).max() > 0.5 * 0.5 * geo.stroke_m
    veh_f = specific_force(d.accel_mps2)
    cost = {n: cue_cost(veh_f, d.omega_radps, r.block.sim_f_mps2, r.block.sim_w_radps, setup.cost).per_second
            for n, r in res.items()}
    assert cost["optimal"] < cost["mpc"] < cost["adaptive"], cost


def test_cues_are_those_of_the_pose(runs):
    """The reported specific force is Rᵀ(a − g_vec) of the pose differenced twice (a second computation)."""
    _, res = runs
    q = res["mpc"].block.pose
    h = 1.0 / RATE_HZ
    acc = (q[2:, :3] - 2 * q[1:-1, :3] + q[:-2, :3]) / h ** 2
    f_expected = np.empty_like(acc)
    for k, (f, t, p) in enumerate(q[1:-1, 3:]):
        rx = np.array([[1, 0, 0], [0, math.cos(f), -math.sin(f)], [0, math.sin(f), math.cos(f)]])
        ry = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
        rz = np.array([[math.cos(p), -math.sin(p), 0], [math.sin(p), math.cos(p), 0], [0, 0, 1]])
        f_expected[k] = (rz @ ry @ rx).T @ (acc[k] + np.array([0, 0, 9.80665]))
    # piecewise-constant acceleration: the central difference straddles its steps (a few samples)
    err = np.abs(res["mpc"].block.sim_f_mps2[1:-1] - f_expected).max(axis=1)
    assert np.median(err) < 1e-6 and np.mean(err < 1e-6) > 0.7


def test_report_block(runs):
    info = runs[1]["mpc"].solver
    assert info["solver"] == "daqp" and info["controller_rate_hz"] == 25.0 and info["preview_s"] == 0.0
    assert info["steps"] == 125 and 0 <= info["fallbacks"] <= info["steps"]
    assert info["hf_channel"] is False and info["hf_clipped_samples"] == info["hf_dropped_steps"] == 0
    t = info["step_time_ms"]
    assert 0 < t["median"] <= t["p99"] <= t["max"] and info["real_time_factor"] > 0


def test_a_failing_solver_keeps_the_last_plan(setup, monkeypatch):
    """Every QP failing: every step goes on with the last plan, which is rest at neutral (and
    the high-frequency channel, where it is on, moves within its reserve about it)."""
    monkeypatch.setattr(M, "solve_qp", lambda qp: (None, -1, None))
    d = braking_turn(1.5)
    b, info = M.mpc_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, FAST, DEFAULT_COST)
    assert info.fallbacks == info.steps > 0
    np.testing.assert_array_equal(b.pose, 0.0)
    b, _ = M.mpc_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, FAST_HF)
    np.testing.assert_array_equal(b.pose[:, 3:], 0.0)
    assert np.linalg.norm(b.pose[:, :3], axis=1).max() <= FAST.hf_stroke_share * setup.geometry.stroke_m + 1e-12


def test_streamed_in_any_blocks_is_the_whole(setup):
    d = braking_turn(1.2)
    whole, _ = M.mpc_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, replace(FAST, preview_s=0.5))
    mc = M.MpcCueing(setup.geometry, RATE_HZ, replace(FAST, preview_s=0.5))
    parts, at = [], 0
    for size in (7, 1, 30, 33):
        parts += mc.feed(d.time_s[at:at + size], d.accel_mps2[at:at + size], d.omega_radps[at:at + size])
        at += size
    parts += mc.feed(d.time_s[at:], d.accel_mps2[at:], d.omega_radps[at:]) + mc.finish()
    pose = np.concatenate([p[3].pose for p in parts])
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), d.time_s)
    np.testing.assert_allclose(pose, whole.pose, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([50.0, 100.0, 200.0]), st.floats(20.0, 100.0), st.floats(0.5, 6.0),
       st.integers(1, 4), st.floats(0.05, 0.8))
def test_each_grid_refines_the_last(rate, ctrl, horizon, blocks, top_s):
    """The grid one step later keeps every boundary of this one inside their overlap, and
    reaches at least as far: the last plan, shifted, is exactly a plan of the next step."""
    cfg = MpcConfig(controller_rate_hz=ctrl, horizon_s=horizon, blocks_per_level=blocks, max_block_s=top_s)
    sizes = block_sizes(cfg, rate)
    k, top = sizes[0], sizes[-1]
    prev = None
    for start in range(0, 2 * top + k, k):
        g = make_grid(cfg, rate, start % top)
        assert np.all(np.isin(g.lengths, sizes)) and g.total * g.h >= horizon - g.h
        bounds = set((start + np.concatenate([g.starts, [g.total]])).tolist())
        if prev is not None:
            assert {b for b in prev if b >= start} <= bounds
            assert max(bounds) >= max(prev)
        prev = bounds


def test_mpc_section_and_preview_options_are_checked(tmp_path, capsys):
    cfg = washout_from_mapping({"mpc": {"controller_rate_hz": 40, "horizon_s": 3.0}}, "w.yaml")
    assert cfg.mpc.controller_rate_hz == 40.0 and cfg.mpc.horizon_s == 3.0
    for bad, key in (({"controller_rate_hz": 200}, "mpc.controller_rate_hz"), ({"horizon": 3}, "mpc.horizon"),
                     ({"blocks_per_level": 2.5}, "mpc.blocks_per_level")):
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            washout_from_mapping({"mpc": bad}, "w.yaml")
    with pytest.raises(InputError, match="--preview"):
        with_preview(cfg, -1.0, None)
    assert with_preview(cfg, 2.0, 0.5).mpc.preview_s == 2.0
    drive = tmp_path / "d.csv"
    drive.write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n")
    assert main(["replay", str(drive), "--algorithm", "mpc", "--preview", "-2", "--out", str(tmp_path / "o")]) == 2
    assert "--preview" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_study_previews_are_checked_and_tabled():
    from mca_cli.commands.study import check_previews, configs, preview_markdown

    assert check_previews([0, 1.5]) == [0.0, 1.5]
    for bad in ([-1.0], [31.0], [1.0, 1.0]):
        with pytest.raises(InputError, match="--preview"):
            check_previews(bad)
    assert configs(True, (0.0, 3.0))[-3:] == ("mpc-preview-0s", "mpc-preview-3s", "optimal")
    totals = [{"config": "adaptive-fresh"}, {"config": "mpc-preview-1s", "cost_per_s": 12.5, "gain_share": 0.61,
                                             "length_violation_samples": 0, "velocity_violation_samples": 0,
                                             "real_time_factor": 2.3}]
    md = "\n".join(preview_markdown({"totals": totals}))
    assert "What preview is worth" in md and "| 1s | 12.5" in md and "0.61" in md and "2.30" in md
    assert preview_markdown({"totals": totals[:1]}) == []


def test_study_refuses_a_preview_beyond_the_horizon_before_any_run(tmp_path, capsys, monkeypatch):
    """`mca study --preview 6` with the default 4 s horizon: one line and exit 2 before a drive is
    read or a tuning runs (it was raised from a task after minutes of tuning)."""
    from mca_cli.commands import study

    def no_work(*args, **kwargs):
        raise AssertionError("reached the runs")

    monkeypatch.setattr(study, "study_table", no_work)
    monkeypatch.setattr(study, "spool_drives", no_work)
    drive = tmp_path / "d.csv"
    drive.write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n")
    assert main(["study", str(drive), "--preview", "1", "--preview", "6", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "--preview: 6 s is beyond the controller's horizon of 4 s" in err and err.count("\n") == 1
    assert not (tmp_path / "s").exists()


def test_the_stroke_margin_grows_with_the_lead(setup):
    """The QP's leg-length bounds at lead s keep length_margin_m + growth·s from each limit."""
    from mca_cli.core.mpc_grid import grid_maps
    from mca_cli.core.mpc_qp import _limit_rows
    from mca_cli.core.pose_partials import legs_and_jacobian

    geo = setup.geometry
    cfg = replace(FAST, length_margin_m=0.004, length_margin_growth_m_per_s=0.01)
    limits = grid_maps(make_grid(cfg, RATE_HZ))[1]
    q = np.zeros((limits.s.size, 6))
    rows = _limit_rows(limits, q, np.zeros_like(q), geo, cfg)
    lo, hi = rows.lo, rows.hi
    k = limits.s.size
    length = legs_and_jacobian(q, geo)[0]
    margin = 0.004 + 0.01 * limits.s[:, None]
    np.testing.assert_allclose(hi[:6 * k].reshape(k, 6), geo.max_length_m - margin - length, atol=1e-12)
    np.testing.assert_allclose(lo[:6 * k].reshape(k, 6), geo.min_length_m + margin - length, atol=1e-12)


def test_the_fast_solve_is_the_full_qp(setup, monkeypatch):
    """solve_qp (the change of variables, the limit rows given lazily) against DAQP on each
    step's whole QP as built: the same optimal cost and every row kept, on the steps of a drive
    that rides the limits. The cost is compared to 2e-4 of itself: within DAQP's default
    tolerances, rows that are nearly degenerate let the optimum move that much (DAQP on the
    whole QP at tolerances 1e-9 moves it 1.2e-4 from its own default solution on this drive)."""
    import daqp

    from mca_cli.core import mpc_qp

    built = []
    monkeypatch.setattr(M, "build_qp", lambda *a: built.append(mpc_qp.build_qp(*a)) or built[-1])
    d = braking_turn(4.0)
    M.mpc_trajectory(setup.geometry, RATE_HZ, d.accel_mps2, d.omega_radps, FAST, DEFAULT_COST)
    lazy = 0
    for qp in built[::4]:
        x, flag, solves = mpc_qp.solve_qp_variables(qp)
        H, f, A, bu, bl, sense = qp.full()
        ref, full_cost, full_flag, _ = daqp.solve(H, f, A, bu, bl, sense.copy())
        assert flag >= 1 and full_flag >= 1
        cost = 0.5 * x @ H @ x + f @ x
        assert abs(cost - full_cost) <= 2e-4 * max(1.0, abs(full_cost)), (cost, full_cost)
        rows = np.concatenate([x, A @ x])
        free = sense == 0
        assert np.all(rows[free] <= bu[free] + 1e-6) and np.all(rows[free] >= bl[free] - 1e-6)
        np.testing.assert_allclose(rows[~free], bu[~free], atol=1e-6)
        lazy += solves > 1
    assert lazy > 0   # some steps needed rows beyond the screen: that path was exercised


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_leg_velocity_rows_are_the_derivative_of_the_leg_velocity(seed):
    """The velocity rows' ∂l̇/∂pose (one difference of ∇l along q̇) against central differences
    of l̇ = ∇l·q̇ coordinate by coordinate."""
    from mca_cli.core.mpc_grid import grid_maps
    from mca_cli.core.mpc_qp import _limit_rows
    from mca_cli.core.pose_partials import legs_and_jacobian
    from hexapods import random_hexapod

    rng = np.random.default_rng(seed)
    geo = random_hexapod(rng) if seed % 2 else load_setup().geometry
    limits = grid_maps(make_grid(FAST, RATE_HZ))[1]
    k = limits.s.size
    q = rng.uniform(-1, 1, (k, 6)) * [0.05, 0.05, 0.03, 0.05, 0.05, 0.1]
    v = rng.uniform(-1, 1, (k, 6)) * [0.3, 0.3, 0.2, 0.3, 0.3, 0.4]
    rows = _limit_rows(limits, q, v, geo, FAST)
    A = rows.rows(np.arange(12 * k))
    du = rng.standard_normal((limits.P.shape[1], 6))
    np.testing.assert_allclose(rows.values(du), A @ du.reshape(-1), atol=1e-12)   # the two forms agree
    def ldot(qq):
        return np.einsum("kld,kd->kl", legs_and_jacobian(qq, geo)[1], v)
    dldq = np.empty((k, 6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-5
        dldq[:, :, j] = (ldot(q + e) - ldot(q - e)) / 2e-5
    jac = legs_and_jacobian(q, geo)[1]
    expect = (jac[:, :, None, :] * limits.V[:, None, :, None] + dldq[:, :, None, :] * limits.P[:, None, :, None])
    np.testing.assert_allclose(A[6 * k:], expect.reshape(6 * k, -1), atol=1e-5)


def _braking_turn_at_3s(seed):
    from hexapods import random_hexapod

    geo = random_hexapod(np.random.default_rng(seed))
    d = braking_turn(6.0)
    return geo, *M.mpc_trajectory(geo, RATE_HZ, d.accel_mps2, d.omega_radps, replace(FAST, preview_s=3.0))


@settings(max_examples=3, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_a_plan_riding_the_stroke_never_leaves_a_limit(seed):
    """A long exact preview on a drive that asks more than the platform gives: the plans ride
    the stroke limits, and on any generated platform no sample leaves a limit (independent IK),
    whatever the steps that fall back (docs/mpc.md: some platforms of the family still fall
    back on a sixth of the steps)."""
    geo, b, info = _braking_turn_at_3s(seed)
    lengths = leg_lengths_independent(geo, b.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    assert np.abs(b.velocities_mps).max() <= geo.max_velocity_mps


@pytest.mark.parametrize("seed", [1, 4, 6])
def test_a_plan_riding_the_stroke_seldom_falls_back(seed):
    """Where the reference is inside a margin the QP restores it (a slack at an exact penalty)
    instead of only not going further, so the next plan's exact check passes. Measured on eight
    generated platforms (seeds 0–7): 0–77 of 150 steps fell back before, none after; three of
    them held here to at most 5 %."""
    _, _, info = _braking_turn_at_3s(seed)
    assert info.fallbacks <= 0.05 * info.steps, (info.fallbacks, info.steps)


def test_blas_threads_are_restored_after_overlapping_controllers():
    """The one-thread BLAS limit is the process's: overlapping controllers (threads of one
    worker) leave the default in place only when the last one ends, and it is restored then."""
    from threadpoolctl import ThreadpoolController

    def blas_threads():
        return {m["num_threads"] for m in ThreadpoolController().info() if m["user_api"] == "blas"}

    before = blas_threads()
    first, second = M._one_blas_thread(), M._one_blas_thread()
    first.__enter__()
    second.__enter__()
    first.__exit__(None, None, None)
    assert blas_threads() == {1}          # the second controller still runs
    second.__exit__(None, None, None)
    assert blas_threads() == before


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_compiled_legs_are_the_numpy_kinematics(seed):
    """mpc_legs.legs (compiled, the controller's) against pose_partials' numpy kinematics."""
    from mca_cli.core.mpc_legs import legs
    from mca_cli.core.pose_partials import legs_and_jacobian
    from hexapods import random_hexapod

    rng = np.random.default_rng(seed)
    geo = random_hexapod(rng)
    q = rng.uniform(-1, 1, (50, 6)) * [0.2, 0.2, 0.1, 0.3, 0.3, 0.5]
    v = rng.uniform(-1, 1, (50, 6)) * [0.5, 0.5, 0.3, 0.5, 0.5, 0.8]
    length, jac, ldot = legs(q, v, geo)
    np.testing.assert_allclose(length, legs_and_jacobian(q, geo)[0], atol=1e-12)
    np.testing.assert_allclose(jac, legs_and_jacobian(q, geo)[1], atol=1e-12)
    np.testing.assert_allclose(ldot, np.einsum("nkj,nj->nk", legs_and_jacobian(q, geo)[1], v), atol=1e-12)


def vibration(duration_s: float, rms_mps2: float, seed: int) -> np.ndarray:
    """5–20 Hz band-limited noise per axis (road texture, engine), `rms_mps2` per axis."""
    from scipy import signal

    rng = np.random.default_rng(seed)
    sos = signal.butter(4, [5.0, 20.0], "bandpass", fs=RATE_HZ, output="sos")
    acc = signal.sosfiltfilt(sos, rng.standard_normal((int(duration_s * RATE_HZ), 3)), axis=0)
    return acc * rms_mps2 / acc.std(axis=0)


def test_the_high_frequency_channel_cues_vibration_at_preview_0(setup):
    """Vibration alone (0.3 m/s² per axis, 5–20 Hz), causal, a 25 Hz controller: the plan holds
    each acceleration for four output samples and knows only the present, so alone it does
    worse than no motion. The channel alone, linear and unclipped on a platform at rest (its
    third-order washout's transfer function, simulated here by scipy), would leave cost C_hf;
    plan + channel must get at least 3/4 of the way from no motion (C_0) to it."""
    from scipy import signal

    acc = vibration(4.0, 0.3, seed=5)
    n, om = acc.shape[0], np.zeros_like(acc)
    veh = specific_force(acc)
    def cost(f):
        return cue_cost(veh, om, f, np.zeros_like(f), DEFAULT_COST).per_second
    c_none = cost(specific_force(np.zeros_like(acc)))
    w = 2 * math.pi * FAST.hf_cutoff_hz
    washout = signal.lti([1, 0, 0, 0], np.polymul([1, 2 * w, w * w], [1, w]))
    t = np.arange(n) / RATE_HZ
    c_hf = cost(specific_force(np.column_stack([signal.lsim(washout, acc[:, i], t)[1] for i in range(3)])))
    assert c_hf < 0.5 * c_none   # the band lies above the cut-off
    geo = setup.geometry
    b, info = M.mpc_trajectory(geo, RATE_HZ, acc, om, FAST_HF, DEFAULT_COST)
    assert cost(b.sim_f_mps2) <= c_hf + 0.25 * (c_none - c_hf), (cost(b.sim_f_mps2), c_hf, c_none)
    off, _ = M.mpc_trajectory(geo, RATE_HZ, acc, om, FAST, DEFAULT_COST)
    assert cost(off.sim_f_mps2) > c_none   # without the channel: worse than no motion
    lengths = leg_lengths_independent(geo, b.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_the_channel_bounds_hold_on_the_exact_kinematics(seed):
    """The bounds the channel's reserve rests on (core/mpc_hf.py), on the independent inverse
    kinematics of a generated platform at a random pose and rate: a translation x changes every
    leg's length by at most |x|, and with |x| ≤ d and |ẋ| ≤ velocity_clip(rate) every leg's
    velocity by at most the velocity reserve (velocities by central differences in time)."""
    from mca_cli.core.mpc_hf import HighFrequencyChannel
    from hexapods import random_hexapod

    rng = np.random.default_rng(seed)
    geo = random_hexapod(rng)
    ch = HighFrequencyChannel(geo, replace(FAST_HF, hf_stroke_share=0.05, hf_velocity_share=0.3), RATE_HZ)
    q = rng.uniform(-1, 1, 6) * [0.3, 0.3, 0.2, 0.3, 0.3, 0.5] * geo.stroke_m
    v = rng.uniform(-1, 1, 6) * [1.0, 1.0, 0.5, 1.5, 1.5, 1.5] * geo.max_velocity_mps
    x = rng.standard_normal(3)
    x *= ch.length_m * rng.uniform(0, 1) / np.linalg.norm(x)
    speed = ch.velocity_clip(v)
    xdot = rng.standard_normal(3)
    xdot *= speed / np.linalg.norm(xdot)
    h = 1e-6
    def lengths(pose, rate, shift=np.zeros(3), shift_rate=np.zeros(3)):
        at = [pose + tau * rate + np.r_[shift + tau * shift_rate, 0, 0, 0] for tau in (-h, 0.0, h)]
        lg = leg_lengths_independent(geo, np.array(at))
        return lg[1], (lg[2] - lg[0]) / (2 * h)
    l_plan, ldot_plan = lengths(q, v)
    l_both, ldot_both = lengths(q, v, x, xdot)
    assert np.abs(l_both - l_plan).max() <= np.linalg.norm(x) + 1e-9
    assert np.abs(ldot_both - ldot_plan).max() <= ch.velocity_mps + 1e-6


@settings(max_examples=3, deadline=None)
@given(st.integers(0, 2 ** 31 - 1))
def test_no_sample_leaves_a_limit_with_the_channel(seed):
    """A drive asking more than the platform gives, with strong vibration (1 m/s² per axis), on
    generated platforms at preview 0: plans ride the limits and the channel is clipped, and no
    sample of plan + channel leaves a limit (independent IK); the bounds alone keep it, the
    exact check's safety net never refuses the channel."""
    from hexapods import random_hexapod

    geo = random_hexapod(np.random.default_rng(seed))
    d = braking_turn(4.0)
    acc = d.accel_mps2 + vibration(4.0, 1.0, seed=seed % 1000)
    b, info = M.mpc_trajectory(geo, RATE_HZ, acc, d.omega_radps, FAST_HF)
    lengths = leg_lengths_independent(geo, b.pose)
    assert lengths.min() >= geo.min_length_m and lengths.max() <= geo.max_length_m
    assert np.abs(b.velocities_mps).max() <= geo.max_velocity_mps
    assert np.abs(np.diff(lengths, axis=0)).max() * RATE_HZ <= geo.max_velocity_mps * 1.01
    assert info.hf_dropped == 0 and info.hf_clipped > 0


def test_compare_also_mpc_is_the_mpc_replay(tmp_path):
    """`mca compare --also mpc` runs the controller beside classical and adaptive (it failed on
    the report's solver block) and its row is what `mca replay --algorithm mpc` reports."""
    import json

    from mca_cli.io.drive import write_drive_csv

    drive = tmp_path / "turn.csv"
    write_drive_csv(braking_turn(3.0), drive)
    washout = tmp_path / "w.yaml"
    washout.write_text("mpc: {controller_rate_hz: 25, horizon_s: 3.0, hf_channel: false}\n")
    assert main(["compare", str(drive), "--also", "mpc", "--washout", str(washout), "--out", str(tmp_path / "c"),
                 "-q", "--no-plots"]) == 0
    rows = json.loads((tmp_path / "c" / "comparison.json").read_text())["rows"]
    assert list(rows) == ["classical", "adaptive", "mpc"]
    assert main(["replay", str(drive), "--algorithm", "mpc", "--washout", str(washout), "--out", str(tmp_path / "r"),
                 "-q", "--no-plots"]) == 0
    replayed = json.loads((tmp_path / "r" / "report.json").read_text())
    assert rows["mpc"]["cost_per_s"] == pytest.approx(replayed["cost"]["per_second"], rel=1e-12)
    assert rows["mpc"]["length_violation_samples"] == rows["mpc"]["velocity_violation_samples"] == 0
    assert "mpc" in replayed and replayed["mpc"]["horizon_s"] == 3.0
