"""Cue-fidelity metrics against hand-computed values and independent computations."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import signal

from mca_cli.errors import InputError
from mca_cli.analysis.fidelity import axis_metrics, fidelity
from mca_cli.analysis.replay_report import Fidelity
from mca_cli.render.report_markdown import fidelity_table_md

G = 9.80665


# ---------------------------------------------------------------- axis_metrics


def test_rmse_gain_pearson_by_hand():
    veh = np.array([1.0, 2.0, 3.0, 4.0])
    sim = np.array([2.0, 2.0, 2.0, 6.0])
    m = axis_metrics(veh, sim, 10.0, threshold=0.5)
    # errors 1, 0, -1, 2 -> mean square 6/4
    assert m["rmse"] == pytest.approx(math.sqrt(1.5), rel=1e-12)
    # Σ sim·veh = 2+4+6+24 = 36, Σ veh² = 30
    assert m["gain"] == pytest.approx(1.2, rel=1e-12)
    # by hand: veh-mean = -1.5,-.5,.5,1.5 ; sim-mean = -1,-1,-1,3 ; Σ = 1.5+.5-.5+4.5 = 6
    # sqrt(5 * 12) = sqrt(60) -> r = 6 / sqrt(60)
    assert m["pearson"] == pytest.approx(6 / math.sqrt(60), rel=1e-12)
    assert m["pearson"] == pytest.approx(np.corrcoef(veh, sim)[0, 1], rel=1e-12)


def test_pearson_matches_numpy_on_random_data():
    rng = np.random.default_rng(7)
    veh = rng.normal(size=1000)
    sim = 0.3 * veh + rng.normal(size=1000)
    m = axis_metrics(veh, sim, 100.0, 0.1)
    assert m["pearson"] == pytest.approx(np.corrcoef(veh, sim)[0, 1], rel=1e-10)
    assert m["gain"] == pytest.approx(np.linalg.lstsq(veh[:, None], sim, rcond=None)[0][0])


def test_constant_and_zero_signals_give_none():
    veh = np.zeros(50)
    sim = np.linspace(0, 1, 50)
    m = axis_metrics(veh, sim, 10.0, 0.1)
    assert m["gain"] is None and m["pearson"] is None and m["delay_s"] is None
    assert m["rmse"] == pytest.approx(np.sqrt(np.mean(sim**2)))
    m2 = axis_metrics(sim, np.full(50, 3.0), 10.0, 0.1)
    assert m2["pearson"] is None and m2["delay_s"] is None and m2["gain"] is not None


@pytest.mark.parametrize("delay", [0.37, -0.37])
def test_sine_delay_found(delay):
    rate = 100.0
    t = np.arange(0, 60, 1 / rate)
    f = 0.3  # period 3.3 s > 2·max_delay: one correlation peak in ±2 s
    veh = np.sin(2 * np.pi * f * t)
    sim = 0.5 * np.sin(2 * np.pi * f * (t - delay))  # sim(t) = veh(t − d): lags by d
    m = axis_metrics(veh, sim, rate, 0.1)
    assert abs(m["delay_s"] - delay) <= 1 / rate + 1e-12


def test_broadband_delay_exact_and_fractional():
    rng = np.random.default_rng(3)
    b, a = signal.butter(2, 0.1)
    x = signal.lfilter(b, a, rng.normal(size=20000))
    rate = 100.0
    veh, sim = x[100:-100], x[63:-137]  # sim[n] = x[n+63] = veh[n−37]: lags 37 samples
    assert axis_metrics(veh, sim, rate, 0.1)["delay_s"] == pytest.approx(0.37, abs=1e-12)
    # 50 Hz: 0.37 s = 18.5 samples -> within one sample
    t = np.arange(0, 40, 1 / 50.0)
    m = axis_metrics(np.sin(2 * np.pi * 0.25 * t), np.sin(2 * np.pi * 0.25 * (t - 0.37)), 50.0, 0.1)
    assert abs(m["delay_s"] - 0.37) <= 1 / 50.0


def test_delay_search_window_is_respected():
    rate = 100.0
    t = np.arange(0, 60, 1 / rate)
    veh = np.sin(2 * np.pi * 0.1 * t)
    sim = np.sin(2 * np.pi * 0.1 * (t - 1.5))
    assert axis_metrics(veh, sim, rate, 0.1, max_delay_s=2.0)["delay_s"] == pytest.approx(1.5, abs=0.011)
    assert abs(axis_metrics(veh, sim, rate, 0.1, max_delay_s=1.0)["delay_s"]) <= 1.0


def test_false_cues_counted_by_hand():
    veh = np.array([1.0, 1.0, -1.0, 0.0, 0.0, 2.0, -2.0, 1.0, 1.0])
    sim = np.array([-0.5, -0.05, 0.3, 0.5, -0.5, -0.2, 0.2, 0.1, -0.1])
    # 0: opposite, above -> yes; 1: below threshold; 2: yes; 3, 4: vehicle exactly 0 -> no;
    # 5: yes; 6: yes; 7: same sign; 8: |sim| == threshold (not strictly above) -> no
    m = axis_metrics(veh, sim, 10.0, threshold=0.1)
    assert m["false_cue_samples"] == 4
    assert m["false_cue_duration_s"] == pytest.approx(0.4)
    assert isinstance(m["false_cue_samples"], int)
    # a vehicle within 1e-9 of 0 (round-off) has no direction either; 1e-6 has one
    m = axis_metrics(np.array([1e-12, -3e-12, 1e-6]), np.array([-0.5, 0.5, -0.5]), 10.0, threshold=0.1)
    assert m["false_cue_samples"] == 1


def test_a_drive_without_heave_has_no_perceived_heave_false_cue():
    """The otolith model's output of a drive with no heave (f_z = g throughout) is its round-off,
    about 1e-12 of either sign, not a direction: the simulator's heave, however large, opposes
    nothing there (3408 perceived false cues on Monza before); a vehicle's real heave still counts."""
    from mca_cli.analysis.perception import OTOLITH_TELBAN_2005, SosStream, otolith_sos

    n, rate = 3000, 100.0
    t = np.arange(n) / rate
    f = np.zeros((n, 3))
    f[:, 0] = 3.0 * np.sin(2 * np.pi * 0.2 * t)
    f[:, 2] = 9.80665
    w = np.zeros((n, 3))
    sim_f = f.copy()
    sim_f[:, 2] += 1.5 * np.sin(2 * np.pi * 0.5 * t)    # a heave cue the vehicle does not have
    perceived_z = SosStream(otolith_sos(rate))(f)[:, 2] - OTOLITH_TELBAN_2005.gain * 9.80665
    assert 0 < np.abs(perceived_z).max() < 1e-9     # round-off, as the rule assumes
    fid = fidelity(f, w, sim_f, w, rate, perceived=True)
    assert fid["perceived"]["specific_force"]["z"]["false_cue_samples"] == 0
    f[:, 2] += 0.5 * np.sin(2 * np.pi * 0.5 * t + np.pi)   # now the vehicle heaves against the cue
    fid = fidelity(f, w, sim_f, w, rate, perceived=True)
    assert fid["perceived"]["specific_force"]["z"]["false_cue_samples"] > 0


def test_bad_inputs_raise():
    with pytest.raises(InputError):
        axis_metrics(np.zeros(3), np.zeros(4), 10.0, 0.1)
    with pytest.raises(InputError):
        axis_metrics(np.zeros(3), np.zeros(3), -1.0, 0.1)
    with pytest.raises(InputError):
        axis_metrics(np.array([0.0, np.nan]), np.zeros(2), 10.0, 0.1)


# ---------------------------------------------------------------- fidelity


def _drive(n=3000, rate=100.0, seed=0):
    rng = np.random.default_rng(seed)
    b, a = signal.butter(2, 1.0 / (rate / 2))
    f = signal.lfilter(b, a, rng.normal(size=(n, 3)), axis=0)
    w = signal.lfilter(b, a, rng.normal(size=(n, 3)), axis=0)
    f[:, 2] += G
    return f, w


def _walk(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _walk(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _walk(v)
    else:
        yield obj


def test_fidelity_identical_signals_and_json():
    f, w = _drive()
    fid = fidelity(f, w, f.copy(), w.copy(), 100.0)
    for block in (fid, fid["perceived"]):
        for q in ("specific_force", "angular_rate"):
            for ax in "xyz":
                m = block[q][ax]
                assert m["rmse"] == pytest.approx(0.0, abs=1e-12)
                assert m["pearson"] == pytest.approx(1.0)
                assert m["gain"] == pytest.approx(1.0)
                assert m["delay_s"] == 0.0
                assert m["false_cue_samples"] == 0
    json.dumps(fid)
    assert all(v is None or type(v) in (float, int, str, bool) for v in _walk(fid))


def test_fidelity_z_is_heave_and_summary_uses_x_y():
    f, w = _drive()
    sim_f = f + np.array([0.1, 0.3, 5.0])
    fid = fidelity(f, w, sim_f, w, 100.0, perceived=False)
    assert fid["perceived"] is None
    sf = fid["specific_force"]
    assert sf["x"]["rmse"] == pytest.approx(0.1)
    assert sf["z"]["rmse"] == pytest.approx(5.0)
    assert fid["summary"]["sf_rmse_mean"] == pytest.approx(0.2)  # (0.1 + 0.3)/2: z excluded
    assert fid["summary"]["w_rmse_mean"] == pytest.approx(0.0, abs=1e-15)
    # heave gain: Σ (sim_z−g)(veh_z−g) / Σ (veh_z−g)², computed here directly
    hz, sz = f[:, 2] - G, sim_f[:, 2] - G
    assert sf["z"]["gain"] == pytest.approx(np.dot(sz, hz) / np.dot(hz, hz))


def test_fidelity_at_rest_vehicle_and_simulator():
    n = 2000
    f = np.tile([0.0, 0.0, G], (n, 1))
    w = np.zeros((n, 3))
    fid = fidelity(f, w, f, w, 100.0)
    for block in (fid, fid["perceived"]):
        assert block["specific_force"]["z"]["rmse"] == pytest.approx(0.0, abs=1e-9)
        assert block["specific_force"]["z"]["gain"] is None  # no heave in the vehicle


def test_fidelity_false_cues_and_threshold_override():
    n = 100
    f = np.tile([0.0, 0.0, G], (n, 1))
    f[:, 0] = 1.0  # vehicle brakes... no: accelerates forward, f_x = +1
    sim_f = f.copy()
    sim_f[:10, 0] = -0.5  # 10 samples of a backward cue
    w = np.zeros((n, 3))
    w[:, 2] = 0.2
    sim_w = w.copy()
    sim_w[:5, 2] = -0.04  # 0.04 rad/s = 2.29 deg/s < default yaw 2.6 deg/s threshold
    fid = fidelity(f, w, sim_f, sim_w, 50.0, perceived=False)
    assert fid["specific_force"]["x"]["false_cue_samples"] == 10
    assert fid["specific_force"]["x"]["false_cue_duration_s"] == pytest.approx(0.2)
    assert fid["angular_rate"]["z"]["false_cue_samples"] == 0
    fid2 = fidelity(f, w, sim_f, sim_w, 50.0, perceived=False,
                    thresholds={"angular_rate": {"z": 0.03}})
    assert fid2["angular_rate"]["z"]["false_cue_samples"] == 5
    assert fid2["thresholds"]["physical"]["angular_rate"]["z"] == 0.03
    assert fid2["thresholds"]["physical"]["angular_rate"]["x"] == pytest.approx(math.radians(3.0))
    with pytest.raises(InputError):
        fidelity(f, w, sim_f, sim_w, 50.0, thresholds={"angular_rate": {"q": 1.0}})


def test_fidelity_shape_errors():
    f, w = _drive(100)
    with pytest.raises(InputError):
        fidelity(f, w, f[:50], w, 100.0)
    with pytest.raises(InputError):
        fidelity(f[:, :2], w, f, w, 100.0)


def test_table_md_units_and_conversion():
    n = 500
    f = np.tile([0.0, 0.0, G], (n, 1))
    t = np.arange(n) / 100.0
    w = np.c_[np.sin(t), np.sin(t), np.sin(t)] * 0.1
    sim_w = w + math.radians(1.0)  # 1 deg/s offset -> RMSE exactly 1 deg/s
    md = fidelity_table_md(Fidelity.from_json(fidelity(f, w, f, sim_w, 100.0)))
    assert "RMSE [m/s²]" in md and "RMSE [deg/s]" in md and "delay [ms]" in md
    rate_rows = md.split("**Angular rate**")[1].splitlines()
    x_row = next(r for r in rate_rows if r.startswith("| x |"))
    assert x_row.split("|")[2].strip() == "1.000"
    assert md.count("| perceived ") == 6
    assert "| – |" in md and "—" not in md  # gain of an all-zero vehicle signal: the one dash of render/tables


def test_fidelity_gains_on_a_long_input():
    """Speed is measured in benchmarks/, not here; this checks the numbers on a long signal."""
    n = 200_000
    rate = 1000.0
    t = np.arange(n) / rate
    vf = np.c_[np.sin(0.5 * t), np.cos(0.3 * t), G + 0.1 * np.sin(t)]
    vw = 0.5 * np.c_[np.sin(0.2 * t), np.sin(0.7 * t), np.cos(0.4 * t)]
    fid = fidelity(vf, vw, vf * 0.5, vw * 0.6, rate)
    assert fid["angular_rate"]["y"]["gain"] == pytest.approx(0.6)
    assert fid["specific_force"]["x"]["gain"] == pytest.approx(0.5)
    assert fid["specific_force"]["x"]["delay_s"] == 0.0
