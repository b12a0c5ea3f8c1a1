"""The typed replay report (analysis/replay_report.py): report.json is its `to_json()`, it
reads back from it unchanged, `to_pandas()` holds the same numbers, and the Python API
returns the report the CLI writes. And the one table-cell formatter (render/tables.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mca_cli.analysis.replay_report import ReplayReport, SolverInfo, Violations
from mca_cli.cli import main
from mca_cli.commands import replay
from mca_cli.commands.options import TraceOptions
from mca_cli.render.tables import MISSING, cell, degrees, seconds, table

ROOT = Path(__file__).resolve().parents[1]
KART = ROOT / "sample_drives" / "krp_kart_essay.csv"   # short, and classical leaves the limits


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[ReplayReport, Path]:
    """A classical replay through the Python API (it violates: every part of the report is filled)."""
    out = tmp_path_factory.mktemp("rep") / "out"
    rep = replay.replay(KART, out, algorithm="classical", traces=TraceOptions(plots=False, html=False)).result
    return rep, out / "report.json"


def _leaves(doc, path=()):
    """Every leaf of a JSON document with its key path (list items numbered from 1), by hand."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _leaves(v, path + (str(i + 1),))
    else:
        yield path, doc


def test_report_json_is_to_json_and_reads_back(written):
    rep, path = written
    assert isinstance(rep, ReplayReport) and rep.violated and rep.violations.length.samples > 0
    text = path.read_text(encoding="utf-8")
    assert json.dumps(rep.to_json(), indent=2) + "\n" == text          # the same bytes, key order included
    back = ReplayReport.from_json(json.loads(text))
    assert back == rep
    assert json.dumps(back.to_json(), indent=2) + "\n" == text
    assert "optimal" not in json.loads(text)                           # the optional block left out


def test_attributes_are_the_json_values(written):
    rep, path = written
    doc = json.loads(path.read_text())
    v = rep.violations
    assert v.length.samples == doc["violations"]["length"]["samples"]
    assert v.velocity.max_overshoot_mps == doc["violations"]["velocity"]["max_overshoot_mps"]
    assert [a.first_time_s for a in v.length.per_actuator] == \
        [a["first_time_s"] for a in doc["violations"]["length"]["per_actuator"]]
    firsts = [t for t in (doc["violations"]["length"]["first_time_s"], doc["violations"]["velocity"]["first_time_s"])
              if t is not None]
    assert v.first_time_s == min(firsts)
    assert rep.fidelity.specific_force.y.pearson == doc["fidelity"]["specific_force"]["y"]["pearson"]
    assert rep.fidelity.perceived.angular_rate.z.rmse == doc["fidelity"]["perceived"]["angular_rate"]["z"]["rmse"]
    assert rep.fidelity.thresholds.physical.angular_rate.x == pytest.approx(math.radians(3.0))
    assert rep.fidelity.summary.sf_axes == ("x", "y")
    assert rep.max_excursion == max(rep.max_excursion_per_actuator) == doc["max_excursion"]


def test_to_pandas_holds_every_number_of_the_json(written):
    rep, path = written
    doc = json.loads(path.read_text())
    df = rep.to_pandas()
    assert df.shape[0] == 1 and df.index[0] == "classical"
    numbers = {".".join(p): x for p, x in _leaves(doc)
               if x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))}
    assert list(df.columns) == list(numbers)
    for key, x in numbers.items():
        got = df.iloc[0][key]
        assert (math.isnan(got) if x is None else got == x), key
    assert df.iloc[0]["violations.length.per_actuator.1.samples"] == doc["violations"]["length"]["per_actuator"][0]["samples"]
    assert df.iloc[0]["max_excursion_per_actuator.6"] == doc["max_excursion_per_actuator"][5]
    assert np.isnan(df.iloc[0]["violations.velocity.first_time_s"]) == (doc["violations"]["velocity"]["first_time_s"] is None)


def test_the_python_api_returns_the_report_the_cli_writes(written, tmp_path, capsys):
    rep, _ = written
    out = tmp_path / "cli"
    assert main(["replay", str(KART), "--out", str(out), "--algorithm", "classical", "--no-plots", "--no-html",
                 "-q"]) == 0
    assert ReplayReport.from_json(json.loads((out / "report.json").read_text())) == rep


def test_solver_block_reads_back_in_its_order():
    """The optimal block as core/optimal.py writes it: the typed part keeps every key, in order."""
    from mca_cli.core.optimal import SolveInfo

    d = SolveInfo(windows=3, qp_solves=17, linearisations_max=4, tightenings=1, fallbacks=0, fine_gain_min=0.75,
                  statuses={"Solved": 16, "AlmostSolved": 1}).as_dict()
    info = SolverInfo.from_json(d)
    assert info.windows == 3 and info.qp_statuses == {"Solved": 16, "AlmostSolved": 1}
    assert json.dumps(info.to_json()) == json.dumps(d)


def test_violations_from_a_counter_with_nothing_out():
    from mca_cli.analysis.violations import violations
    from mca_cli.config.loaded_setup import load_setup

    g = load_setup().geometry
    n = 50
    v = Violations.from_json(violations(np.arange(n) / 100, np.full((n, 6), g.mid_length_m), np.zeros((n, 6)), g, 0.01))
    assert not v.violated and v.first_time_s is None and v.length.per_actuator[5].actuator == 6


def test_one_cell_formatter_and_one_dash():
    assert cell(1.23456) == "1.235" and cell(2, None) == "2" and cell(0.5, 1, scale=1000.0) == "500.0"
    assert cell(None) == cell(float("nan")) == cell(math.inf, 2) == seconds(None) == degrees(None) == MISSING == "–"
    assert seconds(12.3456) == "12.35 s" and cell(3.0, 0, unit="mm/s") == "3 mm/s"
    assert degrees(math.pi) == "180.00" and cell(123456.0, significant=4) == "1.235e+05"
    assert table(["", "a", "b"], [["x", 1, cell(None)]], align=["l", "r", "r"]) == [
        "| | a | b |", "|---|---:|---:|", "| x | 1 | – |"]


def test_a_replay_result_to_pandas_is_its_traces(written, tmp_path):
    """ReplayResult.to_pandas() (beside the report's): one row per sample, the columns of
    traces.csv, each the engine's array, the critical actuator 1-based; the file written from
    the same run reads back as the same frame."""
    import pandas as pd

    from mca_cli.commands.pipeline import run
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive
    from mca_cli.io.traces import TRACE_COLUMNS, write_traces

    setup = load_setup()
    res = run(setup, load_drive(KART, None, setup.washout.rate_hz), adaptive=True)
    df = res.to_pandas()
    assert list(df.columns) == list(TRACE_COLUMNS) and len(df) == res.n
    np.testing.assert_array_equal(df[[f"l{i}" for i in range(1, 7)]].to_numpy(), res.block.lengths_m)
    np.testing.assert_array_equal(df["critical"].to_numpy(), res.block.critical + 1)
    np.testing.assert_array_equal(df[["veh_fx", "veh_fy", "veh_fz"]].to_numpy(), res.veh_f_mps2)
    np.testing.assert_array_equal(df["yaw"].to_numpy(), res.block.pose[:, 5])
    write_traces(res, tmp_path / "t.csv")
    back = pd.read_csv(tmp_path / "t.csv")
    pd.testing.assert_frame_equal(back, df, check_exact=False, rtol=1e-12, check_dtype=False)   # a column of 0s reads as int


def test_leg_acceleration_is_the_velocity_change_between_samples_from_rest():
    """Hand-computed: leg 3 ramps up at 2 m/s² for 0.5 s (at 100 Hz: 0.02 m/s per sample) and then
    stops at once (a step of −1 m/s over one sample: 100 m/s²); against a max_acceleration of
    5 m/s², one sample is above it (the stop) and the first sample's change from rest is 0.02 m/s.
    The same streamed in blocks of any length."""
    from mca_cli.analysis.report import ReportSums
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.core.engine import empty_block

    geo = load_setup().geometry
    assert geo.max_acceleration_mps2 == 5.0
    n, rate = 80, 100.0
    time_s = np.arange(n) / rate
    v = np.zeros((n, 6))
    v[:50, 2] = 0.02 * np.arange(1, 51)        # 0.02 … 1.0 m/s
    block = empty_block(n)
    for name in ("pose", "lengths_m", "sim_f_mps2", "sim_w_radps"):
        getattr(block, name)[:] = 0.0
    block.lengths_m[:] = geo.mid_length_m
    block.velocities_mps[:] = v
    block.scale[:], block.filter_factor[:], block.critical[:] = 1.0, 1.0, 0
    zeros = np.zeros((n, 3))
    for cuts in ([], [1, 49, 50, 51], list(range(1, n))):
        sums = ReportSums(geo, rate)
        for part in np.split(np.arange(n), cuts):
            sums.add(time_s[part], block.rows(part[0], part[-1] + 1), zeros[part], zeros[part])
        a = sums.report((1.0, 1.0), algorithm="classical", inputs={}).leg_acceleration
        assert a.max_mps2 == pytest.approx(100.0) and a.max_time_s == pytest.approx(0.50), cuts
        assert a.limit_mps2 == 5.0 and a.samples_over == 1, cuts


def test_the_report_names_the_leg_acceleration(written):
    """report.json carries it, equal to the velocity columns' change in traces.csv (written and
    read back), and report.md has its sentence."""
    import pandas as pd

    rep, path = written
    doc = json.loads(path.read_text())
    traces = pd.read_csv(path.parent / "traces.csv", comment="#")
    cols = [c for c in traces.columns if c.startswith("ldot")]
    assert len(cols) == 6
    v = np.vstack([np.zeros((1, 6)), traces[cols].to_numpy()])
    acc = np.abs(np.diff(v, axis=0)).max(axis=1) * doc["rate_hz"]
    a = doc["leg_acceleration"]
    assert a["max_mps2"] == pytest.approx(acc.max(), rel=1e-6)
    assert a["samples_over"] == int(np.count_nonzero(acc > a["limit_mps2"])) > 0
    assert "Largest leg acceleration" in (path.parent / "report.md").read_text()


def test_report_md_names_the_axes_whose_cue_is_all_but_absent(written):
    """report.md says which axes the simulator gives almost none of (|gain| below 0.05), read
    from report.json's own gains, in each of the two tables."""
    rep, path = written
    doc = json.loads(path.read_text())["fidelity"]
    md = (path.parent / "report.md").read_text()
    for quantity, title in (("specific_force", "**Specific force"), ("angular_rate", "**Angular rate")):
        faint = [ax for ax in "xyz" if doc[quantity][ax]["gain"] is not None and abs(doc[quantity][ax]["gain"]) < 0.05]
        part = md.split(title)[1].split("**")[1] if title in md else ""
        line = next((t for t in part.splitlines() if "gives almost none of this cue" in t), None)
        assert (line is not None) == bool(faint), (quantity, faint, line)
        if faint:
            assert line.startswith(", ".join(faint) + ":"), line
    assert "gives almost none of this cue" in md   # the kart's classical run has such an axis
