"""The cue cost (core/cue_cost.py, config/cost.py, docs/fidelity.md): against a second
computation written here sample by sample, streamed against whole, its YAML loader, and the
report's cost against the cost recomputed from the written traces."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_cli.config.cost import CostConfig, load_cost
from mca_cli.config.defaults import cost_path
from mca_cli.conventions import G
from mca_cli.core.cue_cost import TERMS, CueCostSums, cost_terms, cue_cost
from mca_cli.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def _by_hand(veh_f, veh_w, sim_f, sim_w, thr_f, thr_w, w_f, w_w, limit_degps, penalty_per_degps):
    """The cost per second of drive and per term, one sample at a time, in deg/s where the
    YAML speaks deg/s."""
    totals = [0.0] * 7
    n = len(veh_f)
    for k in range(n):
        for i in range(3):
            totals[i] += w_f[i] * ((sim_f[k][i] - veh_f[k][i]) / thr_f[i]) ** 2
            err_degps = math.degrees(sim_w[k][i] - veh_w[k][i])
            totals[3 + i] += w_w[i] * (err_degps / thr_w[i]) ** 2
            if i < 2 and abs(err_degps) > limit_degps:
                totals[6] += penalty_per_degps * (abs(err_degps) - limit_degps)
    per = [t / n for t in totals]
    return sum(per), per


def _signals(rng, n):
    veh_f = rng.normal(0, 2.0, (n, 3)) + [0, 0, G]
    sim_f = veh_f + rng.normal(0, 0.5, (n, 3))
    veh_w = rng.normal(0, 0.2, (n, 3))
    sim_w = veh_w + rng.normal(0, 0.15, (n, 3))
    return veh_f, veh_w, sim_f, sim_w


def test_default_cost_against_a_second_computation():
    rng = np.random.default_rng(3)
    veh_f, veh_w, sim_f, sim_w = _signals(rng, 400)
    c = cue_cost(veh_f, veh_w, sim_f, sim_w)
    total, per = _by_hand(veh_f, veh_w, sim_f, sim_w, (0.17, 0.17, 0.28), (3.0, 3.6, 2.6), (1, 1, 1), (1, 1, 1),
                          6.0, 7.0)
    assert per[6] > 0.0                      # the false rotation's penalty is exercised
    assert c.per_second == pytest.approx(total, rel=1e-12)
    assert [c.per_cue[k] for k in TERMS] == pytest.approx(per, rel=1e-12)
    assert sum(c.per_cue.values()) == pytest.approx(c.per_second, rel=1e-12)
    assert c.samples == 400


def test_weights_thresholds_and_penalty_from_a_file(tmp_path):
    f = tmp_path / "cost.yaml"
    f.write_text("thresholds: {specific_force_mps2: [0.1, 0.2, 0.3], angular_rate_degps: [1.0, 2.0, 4.0]}\n"
                 "weights: {specific_force: [2.0, 0.0, 1.0], angular_rate: [0.5, 1.0, 3.0]}\n"
                 "false_rotation: {limit_degps: 2.5, penalty_per_degps: 11.0}\n")
    cfg = load_cost(f)
    assert cfg.name == "cost"
    rng = np.random.default_rng(4)
    veh_f, veh_w, sim_f, sim_w = _signals(rng, 200)
    total, per = _by_hand(veh_f, veh_w, sim_f, sim_w, (0.1, 0.2, 0.3), (1.0, 2.0, 4.0), (2, 0, 1), (0.5, 1, 3),
                          2.5, 11.0)
    c = cue_cost(veh_f, veh_w, sim_f, sim_w, cfg)
    assert c.per_second == pytest.approx(total, rel=1e-12)
    assert [c.per_cue[k] for k in TERMS] == pytest.approx(per, rel=1e-12)


def test_perfect_cues_cost_nothing_and_a_threshold_costs_one():
    n = 50
    veh_f = np.tile([0.3, -0.2, G], (n, 1))
    veh_w = np.zeros((n, 3))
    assert cue_cost(veh_f, veh_w, veh_f, veh_w).per_second == 0.0
    sim_f = veh_f + [0.17, 0.0, 0.0]          # one threshold of surge error on every sample
    c = cue_cost(veh_f, veh_w, sim_f, veh_w)
    assert c.per_second == pytest.approx(1.0) and c.per_cue["f_x"] == pytest.approx(1.0)
    sim_w = veh_w + [math.radians(8.0), 0.0, 0.0]   # 8 deg/s of false roll: (8/3)² + 7·(8 − 6)
    assert cue_cost(veh_f, veh_w, veh_f, sim_w).per_second == pytest.approx((8 / 3) ** 2 + 14.0)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 60), min_size=1, max_size=6), st.integers(0, 2 ** 31))
def test_streamed_blocks_give_the_whole(cuts, seed):
    rng = np.random.default_rng(seed)
    sig = _signals(rng, 150)
    whole = cue_cost(*sig)
    sums, at = CueCostSums(), 0
    for size in cuts + [150]:
        sums.add(*(s[at:at + size] for s in sig))
        at = min(150, at + size)
    got = sums.finish()
    assert got.samples == 150
    assert got.per_second == pytest.approx(whole.per_second, rel=1e-12)
    assert got.per_cue == pytest.approx(whole.per_cue, rel=1e-12)


def test_cost_terms_shape_and_order():
    rng = np.random.default_rng(5)
    terms = cost_terms(*_signals(rng, 10))
    assert terms.shape == (10, 7) and np.all(terms >= 0)


def test_shipped_file_is_the_default():
    assert load_cost(cost_path()) == CostConfig()


@pytest.mark.parametrize("text, key, expected", [
    ("thresholds: {specific_force_mps2: [0.1, 0.2]}\n", "thresholds.specific_force_mps2", "list of 3 numbers"),
    ("thresholds: {angular_rate_degps: [1.0, 0.0, 2.0]}\n", "thresholds.angular_rate_degps", "positive"),
    ("weights: {specific_force: [1, -1, 1]}\n", "weights.specific_force", ">= 0"),
    ("weights: {specific_force: [0, 0, 0], angular_rate: [0, 0, 0]}\n", "weights.specific_force", "positive weight"),
    ("false_rotation: {limit_degps: -1}\n", "false_rotation.limit_degps", ">= 0"),
    ("false_rotation: {penalty: 3}\n", "false_rotation.penalty", "unknown key"),
    ("regularisation: {pose_scale_m: 0}\n", "regularisation.pose_scale_m", "positive"),
    ("threshold: {}\n", "threshold", "unknown key"),
])
def test_bad_cost_files_name_file_key_and_expectation(tmp_path, text, key, expected):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(InputError) as err:
        load_cost(f)
    msg = str(err.value)
    assert str(f) in msg and f"'{key}'" in msg and expected in msg


def test_missing_cost_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_cost(tmp_path / "none.yaml")


def test_report_cost_is_the_cost_of_its_traces(tmp_path):
    """report.json's cost recomputed from traces.csv's columns, by hand."""
    import json

    import pandas as pd

    from mca_cli.commands import replay
    from mca_cli.commands.options import TraceOptions

    out = tmp_path / "out"
    rep = replay.replay(ROOT / "sample_drives" / "krp_kart_essay.csv", out, algorithm="classical",
                        traces=TraceOptions(fmt="csv", plots=False, html=False)).result
    tr = pd.read_csv(out / "traces.csv")
    cols = lambda p: tr[[f"{p}{a}" for a in "xyz"]].to_numpy()  # noqa: E731
    total, per = _by_hand(cols("veh_f"), cols("veh_w"), cols("sim_f"), cols("sim_w"), (0.17, 0.17, 0.28),
                          (3.0, 3.6, 2.6), (1, 1, 1), (1, 1, 1), 6.0, 7.0)
    doc = json.loads((out / "report.json").read_text())
    assert doc["cost"]["per_second"] == pytest.approx(total, rel=1e-6)
    assert [doc["cost"]["per_cue"][k] for k in TERMS] == pytest.approx(per, rel=1e-6, abs=1e-9)
    assert rep.cost.per_second == doc["cost"]["per_second"]
    assert doc["inputs"]["cost"] == "cost.yaml"
    assert "Cue cost" in (out / "report.md").read_text()
