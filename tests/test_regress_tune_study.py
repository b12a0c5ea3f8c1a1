"""Issue 4: worst-case tuning, the study table and the regression check."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from mca_cli.cli import main
from mca_cli.io.drive import read_drive
from mca_cli.io.resample import resample_drive
from mca_cli.commands.pipeline import run
from mca_cli.config.loaded_setup import load_setup
from mca_cli.commands.study import study_table
from mca_cli.commands.tune import worst_case_tune
from mca_cli.config.washout import load_washout, scaled_uniformly

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_drives"
BASELINE = ROOT / "tests" / "golden" / "regress_baseline.json"


@pytest.fixture(scope="module")
def setup():
    return load_setup()


def drive(name, setup):
    return resample_drive(read_drive(SAMPLES / name), setup.washout.rate_hz)


def n_outside(res, geo) -> int:
    L, V = res.block.lengths_m, res.block.velocities_mps
    return int((((L > geo.max_length_m) | (L < geo.min_length_m)).any(axis=1)
                | (np.abs(V) > geo.max_velocity_mps).any(axis=1)).sum())


def test_worst_case_factor_is_the_feasibility_edge(setup):
    ds = [drive("monza_qss_lap.csv", setup), drive("comma2k19_highway.csv", setup)]
    res = worst_case_tune(setup, ds, tolerance=0.005)
    assert 0.05 < res.factor < 1.0
    inside = replace(setup, washout=scaled_uniformly(setup.washout, res.factor))
    above = replace(setup, washout=scaled_uniformly(setup.washout, res.factor + 0.011))
    assert all(n_outside(run(inside, d, adaptive=False), setup.geometry) == 0 for d in ds)
    assert any(n_outside(run(above, d, adaptive=False), setup.geometry) > 0 for d in ds)


def test_a_mild_drive_stops_the_uniform_factor_at_one_to_one_cueing(setup):
    """The highway keeps inside at any scale up to 1; past 1 the simulator would cue more than
    the vehicle felt (configs/tune_space.yaml): the factor stops where the largest scale is 1,
    and says so, where it went to 4 (every scale 2.0, twice the input's cue cost)."""
    res = worst_case_tune(setup, [drive("comma2k19_highway.csv", setup)])
    w = res.washout
    largest = max(*w.translation.scale, *w.tilt.scale, *w.rotation.scale)
    assert res.at_cap and largest == pytest.approx(1.0)
    assert res.factor == pytest.approx(1.0 / max(*setup.washout.translation.scale, *setup.washout.tilt.scale,
                                                 *setup.washout.rotation.scale))
    assert not worst_case_tune(setup, [drive("monza_qss_lap.csv", setup)]).at_cap


def test_tune_command_writes_a_loadable_washout(tmp_path):
    out = tmp_path / "tuned.yaml"
    assert main(["tune", str(SAMPLES / "monza_qss_lap.csv"), "--out", str(out), "--free", "scale", "-q"]) == 0
    tuned = load_washout(out)
    base = load_washout(ROOT / "configs" / "washout.yaml")
    k = tuned.translation.scale[0] / base.translation.scale[0]
    assert 0.05 < k < 1.0
    assert tuned.tilt.scale[1] == pytest.approx(base.tilt.scale[1] * k)
    assert tuned.rotation.scale[2] == pytest.approx(base.rotation.scale[2] * k)
    assert tuned.translation.cutoff_hz == base.translation.cutoff_hz
    assert "times" in out.read_text().splitlines()[1]


def spooled_run(spool, d):
    """A study run's spooled columns read back whole, as a (block, veh_f_mps2) pair of a result."""
    from types import SimpleNamespace

    from mca_cli.commands.pipeline import spooled_block
    from mca_cli.conventions import specific_force

    return SimpleNamespace(block=spooled_block(np.vstack(list(spool.read()))), veh_f_mps2=specific_force(d.accel_mps2))


def test_study_over_the_sample_drives(setup, tmp_path):
    files = sorted(SAMPLES.glob("*.csv"))
    ds = [drive(p.name, setup) for p in files]
    # every run's lengths, factors and simulator cues, spooled while it streamed
    table, spools = study_table(setup, ds, figures=tmp_path)
    by_source = {d.source: d for d in ds}
    traces = {src: {cfg: spooled_run(spool, by_source[src]) for cfg, spool in runs.items()}
              for src, runs in spools.items()}
    totals = {r["config"]: r for r in table["totals"]}
    assert totals["classical-default"]["length_violation_samples"] > 0
    for cfg in ("classical-worst-case", "adaptive-fresh", "adaptive-after-runin"):
        assert totals[cfg]["length_violation_samples"] == 0 and totals[cfg]["velocity_violation_samples"] == 0
    # the totals' max |e| is the largest of the drives' (not a mean of maxima)
    for cfg, tot in totals.items():
        per_drive = [r["max_excursion"] for r in table["rows"] if r["config"] == cfg]
        assert tot["max_excursion"] == max(per_drive), cfg
        assert tot["drive"] == "all"
    # each reported RMSE against an RMSE computed here from the traces
    for row in table["rows"]:
        res = traces[row["drive"]][row["config"]]
        err = res.block.sim_f_mps2[:, :2] - res.veh_f_mps2[:, :2]
        assert row["sf_rmse_mean_mps2"] == pytest.approx(np.sqrt((err ** 2).mean(axis=0)).mean(), rel=1e-9)
        # the input scale vs the default washout: the tuned washout's own scales over the
        # default's (worst case), or the adaptive factor the unit holds at the end (its target,
        # which the applied factor of the trace follows at a limited rate: restore mode)
        tuned_scale = np.asarray(res.block.scale[-1])
        if row["config"] == "classical-worst-case":
            assert res.block.scale[-1] == 1.0
            tuned_scale = tuned_scale * table["worst_case_factor"]
        if row["config"] == "adaptive-fresh":   # the target the unit holds: the engine's own state
            held = run(setup, by_source[row["drive"]], adaptive=True).latched[0]
            assert row["input_scale_final"] == row["scale_final"] == pytest.approx(held, rel=1e-12)
        if row["config"].startswith("adaptive"):
            assert row["input_scale_final"] == row["scale_final"]
            # the held target is one the run applied, or one the factor was still falling to when
            # the drive ended (it falls at a limited rate)
            falling = res.block.scale[-1] < res.block.scale[-2]
            assert res.block.scale.min() - 1e-12 <= row["scale_final"] <= 1.0 or (
                falling and row["scale_final"] < res.block.scale[-1])
        else:
            assert row["input_scale_final"] == pytest.approx(float(tuned_scale), rel=1e-12)
    # The figure the README quotes: adaptive (fresh on each drive) against worst-case classical.
    assert totals["adaptive-fresh"]["sf_rmse_mean_mps2"] < totals["classical-worst-case"]["sf_rmse_mean_mps2"]
    # on the ordinary drive the adaptive MCA keeps full sensitivity; the worst-case tuning cannot
    hw = {r["config"]: r for r in table["rows"] if r["drive"] == "comma2k19_highway.csv"}
    assert hw["adaptive-fresh"]["sf_rmse_mean_mps2"] < hw["classical-worst-case"]["sf_rmse_mean_mps2"]


def test_study_command_writes_table_and_plots(tmp_path):
    out = tmp_path / "study"
    args = ["study", str(SAMPLES / "comma2k19_highway.csv"), str(SAMPLES / "racekeeper_mettet_r8.csv"),
            "--out", str(out), "--no-tuned", "-q"]
    assert main(args) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["report.html", "specific_force_comma2k19_highway.png", "specific_force_racekeeper_mettet_r8.png",
                     "study.json", "study.md"]
    table = json.loads((out / "study.json").read_text())
    # the optimal bound is in by default, and each causal MCA's share of the gain beside it
    assert [r["config"] for r in table["rows"]] == 2 * ["classical-default", "classical-worst-case",
                                                        "adaptive-fresh", "adaptive-after-runin", "optimal"]
    for drive_rows in (table["rows"][:5], table["rows"][5:]):
        by = {r["config"]: r for r in drive_rows}
        # the share of the achievable gain is on the cue cost
        worst, best = by["classical-worst-case"]["cost_per_s"], by["optimal"]["cost_per_s"]
        share = (worst - by["adaptive-fresh"]["cost_per_s"]) / (worst - best) if worst > best else None
        assert by["adaptive-fresh"]["gain_share"] == pytest.approx(share)
        assert by["optimal"]["gain_share"] is None and by["classical-worst-case"]["gain_share"] is None
        assert by["optimal"]["scale_final"] is None and by["optimal"]["input_scale_final"] is None  # no washout
    assert "share of achievable gain" in (out / "study.md").read_text()
    assert "worst-case" in (out / "study.md").read_text()


def test_regress_passes_on_the_shipped_configs(capsys):
    assert main(["regress", str(SAMPLES), "--baseline", str(BASELINE), "-q"]) == 0
    assert "0 failing" in capsys.readouterr().out


def test_regress_fails_on_a_worsened_washout(tmp_path, capsys):
    cfg = yaml.safe_load((ROOT / "configs" / "washout.yaml").read_text())
    cfg["translation"]["scale"] = [0.9, 0.9, 0.9]      # harsher: new violations
    cfg["tilt"]["rate_limit_degps"] = 2.0               # slower tilt: worse sustained cues
    worse = tmp_path / "worse.yaml"
    worse.write_text(yaml.safe_dump(cfg))
    assert main(["regress", str(SAMPLES), "--baseline", str(BASELINE), "--washout", str(worse), "-q"]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "new violation" in out


def test_regress_fails_on_fidelity_loss_alone(tmp_path, capsys):
    """A washout that stays inside the limits but cues less: only the fidelity check can catch it."""
    cfg = yaml.safe_load((ROOT / "configs" / "washout.yaml").read_text())
    cfg["tilt"]["scale"] = [0.2, 0.2]
    cfg["translation"]["scale"] = [0.2, 0.2, 0.2]
    weak = tmp_path / "weak.yaml"
    weak.write_text(yaml.safe_dump(cfg))
    assert main(["regress", str(SAMPLES / "comma2k19_highway.csv"), "--baseline", str(BASELINE),
                 "--washout", str(weak), "-q"]) == 1
    out = capsys.readouterr().out
    assert re.search(r"^FAIL comma2k19_highway\.csv \[\w+\] sf_rmse_mean_mps2", out, re.M), out
    assert "new violation" not in out
    # the other washout file is a warning, listed first; values at 4 significant digits
    lines = [ln for ln in out.splitlines() if ln.startswith(("FAIL", "WARN", "ok"))]
    assert lines[0].startswith("WARN - [-] washout") and "weak.yaml" in lines[0]
    assert not any(ln.startswith("ok") and "washout" in ln.split("]")[0] for ln in lines)
    assert all(len(x.replace(".", "").lstrip("0")) <= 4 for x in re.findall(r"\d+\.\d+", out)), out


def test_regress_update_round_trip(tmp_path):
    b = tmp_path / "b.json"
    assert main(["regress", str(SAMPLES / "racekeeper_mettet_r8.csv"), "--baseline", str(b), "--update", "-q"]) == 0
    doc = json.loads(b.read_text())
    assert set(doc["drives"]["racekeeper_mettet_r8.csv"]) == {"classical", "adaptive"}
    assert main(["regress", str(SAMPLES / "racekeeper_mettet_r8.csv"), "--baseline", str(b), "-q"]) == 0
    # an update over an existing baseline (read, then rewritten: it is no input of the run)
    assert main(["regress", str(SAMPLES / "racekeeper_mettet_r8.csv"), "--baseline", str(b), "--update", "-q"]) == 0
    assert json.loads(b.read_text()) == doc


def test_drives_that_share_a_file_name_keep_their_own_rows(tmp_path, capsys):
    """ra/lap.csv and rb/lap.csv were one key of the baseline (the second replaced the first, so
    a regression of the first passed) and one figure of a study."""
    from mca_cli.io.drive import write_drive_csv

    d = read_drive(SAMPLES / "racekeeper_mettet_r8.csv")
    for folder in ("ra", "rb"):
        (tmp_path / folder).mkdir()
        write_drive_csv(d, tmp_path / folder / "lap.csv")
    laps = [str(tmp_path / "ra" / "lap.csv"), str(tmp_path / "rb" / "lap.csv")]
    b = tmp_path / "b.json"
    assert main(["regress", *laps, "--baseline", str(b), "--update", "-q"]) == 0
    assert sorted(json.loads(b.read_text())["drives"]) == ["ra/lap.csv", "rb/lap.csv"]
    louder = type(d)(d.time_s, d.accel_mps2 * 4.0, d.omega_radps, d.source, d.notes)
    write_drive_csv(louder, tmp_path / "ra" / "lap.csv")
    capsys.readouterr()
    assert main(["regress", *laps, "--baseline", str(b), "-q"]) == 1
    out = capsys.readouterr().out
    assert "FAIL ra/lap.csv" in out and "rb/lap.csv" not in out, out
    # a baseline of one lap.csv, replayed now beside another lap.csv: which one it was is unknown
    one = tmp_path / "one.json"
    assert main(["regress", laps[1], "--baseline", str(one), "--update", "-q"]) == 0
    assert list(json.loads(one.read_text())["drives"]) == ["lap.csv"]
    assert main(["regress", *laps, "--baseline", str(one), "-q"]) == 1
    out = capsys.readouterr().out
    for lap in ("ra/lap.csv", "rb/lap.csv"):
        assert f"FAIL {lap} [-] drive (the baseline's lap.csv is now one of drives that share the name" in out, out
    assert main(["study", *laps, "--out", str(tmp_path / "st"), "--no-tuned", "--no-optimal", "-q"]) == 0
    assert sorted(p.name for p in (tmp_path / "st").glob("specific_force_*")) == ["specific_force_ra_lap.png",
                                                                                 "specific_force_rb_lap.png"]
    # labels that differ but whose file names would not: each figure still its own
    from mca_cli.commands.common import label_stem, unique_name

    taken: set[str] = set()
    stems = [unique_name(label_stem(x), taken) for x in ("lap.csv", "lap.parquet", "ra/lap.csv", "ra_lap.csv",
                                                          "lap.csv (2)", "lap-2.csv")]
    assert stems == ["lap", "lap-2", "ra_lap", "ra_lap-2", "lap-2-2", "lap-2-3"]


def test_regress_fails_on_a_drive_of_the_baseline_not_given(tmp_path, capsys):
    """A CI line that lost a drive checks less than its baseline holds: that drive fails, named,
    while the drives given pass."""
    b = tmp_path / "b.json"
    both = [str(SAMPLES / "racekeeper_mettet_r8.csv"), str(SAMPLES / "comma2k19_highway.csv")]
    assert main(["regress", *both, "--baseline", str(b), "--update", "-q"]) == 0
    capsys.readouterr()
    assert main(["regress", both[0], "--baseline", str(b), "-q"]) == 1
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith(("FAIL", "WARN", "ok"))]
    assert lines == ["FAIL comma2k19_highway.csv [-] drive (in the baseline but not replayed: give every drive of "
                     "the baseline, or rewrite it with --update)"], lines
    assert main(["regress", *both, "--baseline", str(b), "-q"]) == 0


def test_regress_refuses_a_baseline_of_other_drives(capsys):
    assert main(["regress", str(ROOT / "tests" / "data" / "raw" / "racekeeper_mettet_r8" / "sample_output.csv"),
                 "--profile", str(ROOT / "configs" / "profiles" / "racekeeper_mettet_r8.yaml"),
                 "--baseline", str(BASELINE), "-q"]) == 2
    assert "none of the drives" in capsys.readouterr().err


def test_baseline_written_rounded_so_last_bit_changes_do_not_rewrite_it(setup):
    """--update writes metrics to 10 significant digits: a change in a float's last bits (a
    different rounding order, fused multiply-adds) leaves the baseline file as it was."""
    from mca_cli.commands.regress import baseline_document

    current = json.loads(BASELINE.read_text())["drives"]
    nudged = json.loads(json.dumps(current), parse_float=lambda s: float(s) * (1 + 3e-16))
    assert nudged != current
    assert baseline_document(nudged, setup) == baseline_document(current, setup)
    assert baseline_document(current, setup)["drives"] == current   # the shipped file is written so


def test_regress_holds_the_cue_cost_and_tells_an_input_edited_under_its_name(tmp_path, capsys):
    """The baseline holds each drive's cue cost (the one number of fidelity, docs/fidelity.md)
    with a tolerance, and the inputs' contents: a washout edited in place is named as other
    contents (it was taken for the baseline's), as a renamed one is named by its name."""
    drive = SAMPLES / "racekeeper_mettet_r8.csv"
    shipped = yaml.safe_load((ROOT / "configs" / "washout.yaml").read_text())
    (tmp_path / "a").mkdir()
    washout = tmp_path / "a" / "washout.yaml"
    washout.write_text(yaml.safe_dump(shipped))
    b = tmp_path / "b.json"
    assert main(["regress", str(drive), "--baseline", str(b), "--update", "--washout", str(washout), "-q"]) == 0
    doc = json.loads(b.read_text())
    cost = doc["drives"]["racekeeper_mettet_r8.csv"]["classical"]["cost_per_s"]
    report = tmp_path / "r"
    assert main(["replay", str(drive), "--algorithm", "classical", "--washout", str(washout), "--out", str(report),
                 "-q", "--no-plots"]) == 0
    assert cost == pytest.approx(json.loads((report / "report.json").read_text())["cost"]["per_second"], rel=1e-9)
    assert set(doc["input_contents_sha256"]) == {"geometry", "washout", "map", "cost"}
    # the same file re-read: no change at all
    capsys.readouterr()
    assert main(["regress", str(drive), "--baseline", str(b), "--washout", str(washout)]) == 0
    assert "no metric changed" in capsys.readouterr().out
    # a worse washout under the same name: its cost fails, and the edit is named
    shipped["tilt"]["scale"] = [0.3, 0.3]
    washout.write_text(yaml.safe_dump(shipped))
    assert main(["regress", str(drive), "--baseline", str(b), "--washout", str(washout)]) == 1
    out = capsys.readouterr().out
    assert "washout (baseline made with washout.yaml of other contents (sha256" in out, out
    assert re.search(r"FAIL racekeeper_mettet_r8\.csv \[classical\] cost_per_s: [\d.]+ -> [\d.]+ \(worse by", out), out


def _baseline_with(tmp_path, edit) -> Path:
    doc = json.loads(BASELINE.read_text())
    text = edit(doc) if callable(edit) else edit
    out = tmp_path / "b.json"
    out.write_text(text if isinstance(text, str) else json.dumps(doc))
    return out


HOSTILE_BASELINES = {
    "string metric": (lambda d: d["drives"]["comma2k19_highway.csv"]["adaptive"].update(max_excursion="big"),
                      "drives.comma2k19_highway.csv.adaptive.max_excursion': expected a finite number, got 'big'"),
    "NaN metric": (lambda d: json.dumps(d).replace('"cost_per_s": 11.74609901', '"cost_per_s": NaN'),
                   "NaN is not a number of a baseline"),
    "negative count": (lambda d: d["drives"]["comma2k19_highway.csv"]["classical"].update(
        length_violation_samples=-5), "length_violation_samples': expected a whole number >= 0, got -5"),
    "negative tolerance": (lambda d: d["tolerances"]["max_excursion"].update(abs=-1),
                           "tolerances.max_excursion.abs': expected a number >= 0, got -1"),
    "other kind": (lambda d: d.update(kind="other"), "key 'kind': expected 'mca-regress-baseline', got 'other'"),
    "key twice": (lambda d: json.dumps(d).replace('"kind": ', '"inputs": {}, "kind": ', 1)
                  if '"inputs"' in json.dumps(d) else None, "key 'inputs' given twice"),
    "deep nesting": ("[" * 100000 + "]" * 100000, "not a JSON baseline"),
    "huge integer": ('{"drives": {}, "x": ' + "9" * 5000 + "}", "not a JSON baseline"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_BASELINES))
def test_a_hostile_baseline_is_one_line_and_exit_2(tmp_path, capsys, case):
    """Whatever a baseline file holds, regress answers in one line with exit 2 (before, a string
    metric, a deep nesting or a huge integer was an internal error, and a NaN, a negative count or
    tolerance, another kind or a key given twice passed)."""
    edit, expected = HOSTILE_BASELINES[case]
    b = _baseline_with(tmp_path, edit)
    assert main(["regress", str(SAMPLES / "comma2k19_highway.csv"), "--baseline", str(b), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and len(err) < 400, err


def test_a_baseline_that_is_no_file_is_refused_at_once(tmp_path, capsys):
    """/dev/zero (read without end before) and a FIFO (waited on for a writer) are refused before
    they are opened; a baseline past 64 MB is refused unread."""
    import os

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for path, words in (("/dev/zero", "is a character device"), (str(fifo), "is a FIFO")):
        assert main(["regress", str(SAMPLES / "comma2k19_highway.csv"), "--baseline", path, "-q"]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(65 << 20)
    assert main(["regress", str(SAMPLES / "comma2k19_highway.csv"), "--baseline", str(big), "-q"]) == 2
    assert "larger than any regress baseline (expected at most 64 MB)" in capsys.readouterr().err


def test_update_rewrites_a_baseline_it_cannot_read(tmp_path, capsys):
    """The strict reading's errors point to --update: it rewrites such a file (with a warning and
    the default tolerances) instead of refusing it too."""
    b = tmp_path / "b.json"
    b.write_text('{"drives": {"x.csv": {"adaptive": {"cost_per_s": NaN}}}}')
    assert main(["regress", str(SAMPLES / "racekeeper_mettet_r8.csv"), "--baseline", str(b), "--update", "-q"]) == 0
    assert "NaN is not a number of a baseline); rewritten with the default tolerances" in capsys.readouterr().err
    assert list(json.loads(b.read_text())["drives"]) == ["racekeeper_mettet_r8.csv"]
