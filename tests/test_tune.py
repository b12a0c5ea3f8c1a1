"""`mca tune` over every washout parameter: the tune space, the spooled drives, the scorer held
to the replay, the constrained search on an analytic problem, and the command end to end on
short generated drives (small budgets: the full measurement is benchmarks/bench_tune.py)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from mca_cli.analysis.drive_score import score_drive
from mca_cli.cli import main
from mca_cli.commands.pipeline import run
from mca_cli.commands.tune import TuneOptions, tune, worst_case_tune
from mca_cli.config.cost import DEFAULT_COST
from mca_cli.config.loaded_setup import load_setup
from mca_cli.config.tune_space import TUNABLE, load_tune_space, tune_space_from_mapping
from mca_cli.config.washout import load_washout
from mca_cli.conventions import specific_force
from mca_cli.core.constrained_search import minimise, penalised
from mca_cli.errors import InputError
from mca_cli.io.drive import Drive
from mca_cli.io.drive_spool import spool_drive
from mca_cli.io.stream import drive_blocks

RATE = 100.0


def cue_cost_here(res, drive: Drive) -> float:
    """The cue cost of a replay over the whole drive (∫c dt), written again from its definition
    (docs/fidelity.md) with the shipped configs/cost.yaml's numbers."""
    thr = np.array([0.17, 0.17, 0.28] + list(np.radians([3.0, 3.6, 2.6])))
    err = np.hstack([res.block.sim_f_mps2 - specific_force(drive.accel_mps2), res.block.sim_w_radps - drive.omega_radps])
    c = ((err / thr) ** 2).sum(axis=1)
    c += 7.0 * np.maximum(np.degrees(np.abs(err[:, 3:5])) - 6.0, 0.0).sum(axis=1)
    return float(c.sum() / RATE)


def racing_drive(seed: int, duration_s: float = 20.0, g_peak: float = 1.3) -> Drive:
    """A short drive of random corners and stops (raised-cosine bumps up to g_peak), yaw following
    the lateral acceleration at 30 m/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * RATE)) / RATE
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    k = 1.0
    while k < duration_s - 3.0:
        width = rng.uniform(1.0, 3.0)
        x = (t - k) / width
        bump = np.where(np.abs(x) < 1, 0.5 * (1 + np.cos(np.pi * x)), 0.0)
        acc[:, rng.integers(0, 2)] += rng.choice([-1, 1]) * rng.uniform(0.3, 1.0) * g_peak * 9.80665 * bump
        k += rng.uniform(1.0, 3.0)
    om[:, 2] = acc[:, 1] / 30.0
    return Drive(t, acc, om, f"racing{seed}.csv")


def write_drive(path: Path, d: Drive) -> Path:
    np.savetxt(path, np.column_stack([d.time_s, d.accel_mps2, d.omega_radps]), delimiter=",", fmt="%.9g",
               header="time,ax,ay,az,wx,wy,wz", comments="")
    return path


@pytest.fixture(scope="module")
def setup():
    return load_setup()


# --- the tune space -------------------------------------------------------------------------

def test_shipped_space_has_every_tunable_parameter_with_a_unit():
    space = load_tune_space()
    assert space.names == TUNABLE and len(TUNABLE) == 23
    assert all(p.unit and p.high > p.low for p in space.parameters)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(TUNABLE), st.floats(0.0, 1.0))
def test_normalised_coordinates_round_trip(name, u):
    p = next(q for q in load_tune_space().parameters if q.name == name)
    value = p.to_value(u)
    assert p.low - 1e-12 <= value <= p.high + 1e-12
    assert p.to_unit(value) == pytest.approx(u, abs=1e-9)


def test_applied_values_reach_the_washout_in_its_units(setup):
    space = load_tune_space()
    w = space.applied(setup.washout, {"tilt.angle_limit_deg": 25.0, "rotation.limit_degps.yaw": 40.0,
                                      "translation.scale.y": 0.123456789, "translation.cutoff_hz": 0.8})
    assert w.tilt.angle_limit_rad == pytest.approx(math.radians(25.0))
    assert w.rotation.limit_radps[2] == pytest.approx(math.radians(40.0))
    assert w.rotation.limit_radps[:2] == setup.washout.rotation.limit_radps[:2]
    assert w.translation.scale == (0.5, 0.12346, 0.5)   # rounded to 5 digits: what is written is what was scored
    assert w.translation.cutoff_hz == 0.8 and w.tilt.scale == setup.washout.tilt.scale
    assert space.values_of(w)["tilt.angle_limit_deg"] == pytest.approx(25.0)


def test_free_names_and_prefixes():
    space = load_tune_space()
    assert space.subset(["tilt"]).names == tuple(n for n in TUNABLE if n.startswith("tilt."))
    assert space.subset(["rotation.scale", "tilt.cutoff_hz"]).names == (
        "tilt.cutoff_hz", "rotation.scale.roll", "rotation.scale.pitch", "rotation.scale.yaw")
    with pytest.raises(InputError, match="unknown parameter 'tilt.cut'"):
        space.subset(["tilt.cut"])
    # a name nearly right is answered with the names meant, and every name is listed
    with pytest.raises(InputError, match="did you mean tilt.rate_limit_degps") as err:
        space.subset(["tilt.rate_limit"])
    assert all(name in str(err.value) for name in TUNABLE) and err.value.source is None


@pytest.mark.parametrize("entry, message", [
    ({"tilt.spin": {"unit": "-", "low": 0, "high": 1}}, "not a tunable washout parameter"),
    ({"tilt.damping": {"unit": "-", "low": 1.0, "high": 1.0}}, "expected a number above low"),
    ({"tilt.damping": {"unit": "-", "low": 0.0, "high": 1.0}}, "expected a number > 0"),
    ({"tilt.angle_limit_deg": {"unit": "deg", "low": 1, "high": 90}}, "expected a number <= 60"),
    ({"translation.scale.x": {"unit": "-", "low": 0.0, "high": 1.0, "log": True}}, "logarithmic"),
    ({"tilt.damping": {"unit": "-", "low": 0.5, "high": 2, "step": 1}}, "unknown key"),
])
def test_bad_space_is_refused_with_file_and_key(entry, message):
    with pytest.raises(InputError, match=message) as err:
        tune_space_from_mapping({"parameters": entry}, "space.yaml")
    assert str(err.value).startswith("space.yaml: key 'parameters.")


# --- drives and scores ----------------------------------------------------------------------

@pytest.mark.parametrize("adaptive", [False, True])
def test_score_is_the_replay_counted_independently(setup, tmp_path, adaptive):
    d = racing_drive(1, g_peak=1.6)
    score = score_drive(setup.geometry, setup.washout, setup.map, spool_drive(drive_blocks(d, 700), tmp_path),
                        DEFAULT_COST, adaptive=adaptive, block_samples=700)
    res = run(setup, d, adaptive=adaptive)
    g = setup.geometry
    L, V = res.block.lengths_m, res.block.velocities_mps
    assert score.length_samples == int(((L > g.max_length_m) | (L < g.min_length_m)).any(axis=1).sum())
    assert score.velocity_samples == int((np.abs(V) > g.max_velocity_mps).any(axis=1).sum())
    assert score.max_excursion == pytest.approx(np.abs(L - g.mid_length_m).max() / (0.5 * g.stroke_m), rel=1e-12)
    err = res.block.sim_f_mps2[:, :2] - specific_force(d.accel_mps2)[:, :2]
    assert score.cost == pytest.approx(cue_cost_here(res, d), rel=1e-9)
    assert score.sf_rmse_mps2 == pytest.approx(np.sqrt((err ** 2).mean(axis=0)).mean(), rel=1e-9)
    assert (score.length_samples > 0) == (not adaptive)   # classical leaves the stroke on it, adaptive not


# --- the search -------------------------------------------------------------------------------

def _disc(units):
    """min (x−0.8)² + (y−0.3)² subject to x + y ≤ 0.9: the optimum is (0.7, 0.2) on the edge."""
    return [(float((u[0] - 0.8) ** 2 + (u[1] - 0.3) ** 2), float(max(0.0, u[0] + u[1] - 0.9))) for u in units]


def test_search_finds_the_constrained_optimum_within_its_budget():
    res = minimise(_disc, [0.1, 0.1], seed=3, evaluations=150)
    assert len(res.trials) <= 150 and res.stopped in ("evaluations", "converged")
    assert res.best.feasible
    assert res.best.unit == pytest.approx((0.7, 0.2), abs=0.02)
    again = minimise(_disc, [0.1, 0.1], seed=3, evaluations=150)
    assert [t.unit for t in again.trials] == [t.unit for t in res.trials]   # reproducible


def test_infeasible_candidates_rank_behind_the_feasible_start():
    assert penalised(0.5, 1e-9, 2.0) > 2.0 > penalised(1.9, 0.0, 2.0)
    assert penalised(5.0, 0.1, 2.0) < penalised(5.0, 0.2, 2.0)


def test_time_budget_stops_the_search():
    clock = iter(range(0, 1000, 1)).__next__   # one "second" per call
    res = minimise(_disc, [0.1, 0.1], seed=1, evaluations=None, time_s=6, clock=clock)
    assert res.stopped == "time" and len(res.trials) < 60


# --- the command ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def drive_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("drives")
    train = [write_drive(folder / f"train{i}.csv", racing_drive(10 + i)) for i in range(2)]
    holdout = [write_drive(folder / "hard.csv", racing_drive(20, g_peak=2.2)),
               write_drive(folder / "mild.csv", racing_drive(21, g_peak=0.6))]
    return train, holdout


def test_full_tuning_beats_the_uniform_one_and_keeps_every_limit(setup, drive_files, tmp_path):
    train, holdout = drive_files
    out = tmp_path / "tuned.yaml"
    o = tune(train, out, options=TuneOptions(evaluations=40, seed=2), holdout=holdout)
    report = json.loads((tmp_path / "tuned.tune.json").read_text())
    assert o.result["training"]["cost_ratio_to_uniform"] == report["training"]["cost_ratio_to_uniform"]
    tuned = load_washout(out)
    trained = replace(setup, washout=tuned)
    ds = [racing_drive(10 + i) for i in range(2)]
    costs = []
    for d in ds:   # the written washout, replayed independently: inside every limit
        res = run(trained, d, adaptive=False)
        g = setup.geometry
        assert (res.block.lengths_m <= g.max_length_m).all() and (res.block.lengths_m >= g.min_length_m).all()
        assert (np.abs(res.block.velocities_mps) <= g.max_velocity_mps).all()
        costs.append(cue_cost_here(res, d))
    tot = report["training"]["totals"]
    assert tot["after"]["cost"] == pytest.approx(sum(costs), rel=1e-9)
    assert tot["after"]["cost"] <= tot["uniform"]["cost"]
    assert report["training"]["cost_ratio_to_uniform"] == pytest.approx(tot["after"]["cost"] / tot["uniform"]["cost"])
    # the held-out drive beyond anything trained on is named; the report has all three files
    assert "hard.csv" in report["holdout"]["left_stroke"] and "mild.csv" not in report["holdout"]["left_stroke"]
    assert "hard.csv" in (tmp_path / "tuned.tune.md").read_text() and (tmp_path / "tuned.tune_convergence.png").stat().st_size
    assert report["search"]["evaluations"] == len(report["history"]) <= report["search"]["budget_evaluations"] == 40
    best = [h["best_feasible_cost"] for h in report["history"]]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:])) and best[-1] == pytest.approx(tot["after"]["cost"])
    for p in report["parameters"]:
        assert p["low"] <= p["after"] <= p["high"] or not p["free"]
        assert (p["at_bound"] is not None) == (p["name"] in report["at_bound"])


def test_free_subset_leaves_the_rest_and_is_reproducible(setup, drive_files, tmp_path):
    train, _ = drive_files
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}" / "tuned.yaml"
        tune(train, out, options=TuneOptions(evaluations=20, seed=5, free="tilt"))
        outs.append(out)
    assert outs[0].read_text() == outs[1].read_text()
    base = yaml.safe_load((Path(__file__).parents[1] / "configs" / "washout.yaml").read_text())
    tuned = yaml.safe_load(outs[0].read_text())
    factor = json.loads((outs[0].parent / "tuned.tune.json").read_text())["uniform_factor"]
    # the search starts from the uniform tuning: translation and rotation keep its scales
    assert tuned["translation"]["scale"] == pytest.approx([s * factor for s in base["translation"]["scale"]])
    assert tuned["rotation"]["cutoff_hz"] == base["rotation"]["cutoff_hz"]
    # and tune.json lists every parameter, the fixed ones with the values written
    params = {p["name"]: p for p in json.loads((outs[0].parent / "tuned.tune.json").read_text())["parameters"]}
    assert set(params) == set(TUNABLE) and not params["rotation.scale.roll"]["free"]
    assert params["rotation.scale.roll"]["after"] == pytest.approx(tuned["rotation"]["scale"][0])


def test_free_scale_is_the_bisection(setup, drive_files, tmp_path):
    train, _ = drive_files
    o = tune(train, tmp_path / "w.yaml", options=TuneOptions(free=("scale",)))
    ref = worst_case_tune(setup, [racing_drive(10 + i) for i in range(2)])
    assert o.result["uniform_factor"] == ref.factor
    assert load_washout(tmp_path / "w.yaml").tilt.scale[0] == pytest.approx(0.5 * ref.factor)
    assert (tmp_path / "w.tune.md").exists() and not (tmp_path / "w.tune_convergence.png").exists()  # no search
    # a second tuning into the same folder keeps its own reports beside its own washout
    tune(train[:1], tmp_path / "other.yaml", options=TuneOptions(free=("scale",)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.tune.json", "other.tune.md", "other.yaml",
                                                           "w.tune.json", "w.tune.md", "w.yaml"]
    assert "other.yaml" in (tmp_path / "other.tune.md").read_text()
    assert "other.yaml" not in (tmp_path / "w.tune.md").read_text()


@pytest.mark.parametrize("kw, message", [({"free": "scale,tilt"}, "searched alone"),
                                         ({"free": "scale", "algorithm": "adaptive"}, "without --algorithm adaptive"),
                                         ({"evaluations": 1}, "--evaluations"), ({"time_s": -1}, "--time"),
                                         ({"algorithm": "optimal"}, "--algorithm"), ({"jobs": 0}, "--jobs")])
def test_bad_options_are_refused(kw, message):
    with pytest.raises(InputError, match=message):
        TuneOptions(**kw)


def test_unknown_free_parameter_writes_nothing(drive_files, tmp_path):
    with pytest.raises(InputError, match="unknown parameter 'tilt.spin'"):
        tune(drive_files[0], tmp_path / "w.yaml", options=TuneOptions(free="tilt.spin"))
    assert not list(tmp_path.iterdir())


def test_study_rows_of_the_full_tunings_and_their_baseline(setup):
    from mca_cli.commands.study import StudyTuning, study_table

    ds = [racing_drive(30, duration_s=6.0), racing_drive(31, duration_s=6.0, g_peak=0.8)]
    table, _ = study_table(setup, ds, optimal=True, tuning=StudyTuning(evaluations=14, seed=3,
                                                                                 adaptive_evaluations=2))
    assert table["gain_baseline"] == "classical-tuned"
    # a budget of 2 scores the start alone (1 evaluation): study.md says the row is its start's
    from mca_cli.commands.study import study_markdown

    assert table["tuned"]["adaptive-tuned"]["improved"] is False
    assert "adaptive-tuned 1 evaluation (no candidate beat its start: the row is the start)" in study_markdown(table)
    for drive in table["drives"]:
        by = {r["config"]: r for r in table["rows"] if r["drive"] == drive}
        assert {"classical-tuned", "adaptive-tuned"} <= set(by)
        for name in ("classical-tuned", "adaptive-tuned"):
            assert by[name]["length_violation_samples"] == by[name]["velocity_violation_samples"] == 0
        base, best = by["classical-tuned"]["cost_per_s"], by["optimal"]["cost_per_s"]
        assert by["classical-tuned"]["gain_share"] is None
        for name in ("classical-worst-case", "adaptive-fresh", "adaptive-tuned"):
            assert by[name]["gain_share"] == pytest.approx((base - by[name]["cost_per_s"]) / (base - best))
    # the tuned classical row is the tuning's result: never worse than the uniform one over the set
    tot = {r["config"]: r for r in table["totals"]}
    dur = [d.n / RATE for d in ds]
    cost = {k: sum(r["cost_per_s"] * t for r, t in zip([r for r in table["rows"] if r["config"] == k], dur))
            for k in ("classical-tuned", "classical-worst-case")}
    assert cost["classical-tuned"] <= cost["classical-worst-case"] * (1 + 1e-12)
    assert table["tuned"]["classical-tuned"]["cost"] == pytest.approx(cost["classical-tuned"], rel=1e-9)
    assert tot["classical-tuned"]["length_violation_samples"] == 0


def test_the_tune_report_names_the_maps_tilt_room_and_exit_reach():
    """tune.md's line on the map derived for an adaptive tuning says what the derivation's numbers
    do not: the tilt angle at a factor of 1, the tilt's speed budget and the exit's reach."""
    from mca_cli.render.tune_report import tune_markdown

    side = {"totals": {}, "cost_ratio_to_uniform": 0.8, "per_drive": {}, "drives": [], "left_stroke": []}
    derived = {"scale_floor": 0.107, "trigger": 0.7, "full": 1.0, "velocity_trigger": 0.75,
               "tilt_angle_limit_deg": 9.608, "battery_max_excursion": 0.896, "battery_max_velocity_ratio": 0.916}
    report = {"search": {"method": "CMA-ES", "evaluations": 2}, "algorithm": "adaptive", "objective": "cue cost",
              "uniform_factor": 0.45, "parameters": [], "at_bound": [], "training": side}
    room = dict(derived, tilt_angle_at_full_scale_deg=10.0, tilt_speed_budget=0.55, exit_reach=True)
    text = tune_markdown(dict(report, map=room))
    assert "tilt limit 9.608° at the floor, 10.0° at a factor of 1, its rate beyond the limit within |v|/v_max 0.550" in text
    assert "each leg looked up with its exit's reach" in text
    plain = tune_markdown(dict(report, map=dict(derived, tilt_angle_at_full_scale_deg=None, tilt_speed_budget=None,
                                                exit_reach=False)))
    assert "tilt limit 9.608°;" in plain and "exit's reach" not in plain
    alone = tune_markdown(dict(report, map=dict(derived, tilt_angle_at_full_scale_deg=None, tilt_speed_budget=None,
                                                exit_reach=False, scale_tilt=False, ordinary_loss=0.0181)))
    assert "tilt limit 9.608°, not scaled by the factor (ordinary driving gives up 1.8 % of classical's cue);" in alone


def test_the_report_says_which_washout_and_how_to_replay_it(setup, drive_files, tmp_path, capsys):
    """tune.md names the washout it describes and the replay that uses it; that replay, run as
    written, costs what tune.md says the tuned washout costs on the drive."""
    train, _ = drive_files
    out = tmp_path / "a.yaml"
    o = tune(train[:1], out, options=TuneOptions(evaluations=15, seed=3, free="tilt.scale"))
    md = (tmp_path / "a.tune.md").read_text()
    assert md.startswith("# mca tune — classical: a.yaml")
    command = "mca replay DRIVE.csv --algorithm classical --washout a.yaml"
    assert command in md and "replay with: mca replay DRIVE --algorithm classical --washout " + str(out) in o.message
    argv = command.split()[1:]
    argv[1] = str(train[0])
    argv[argv.index("a.yaml")] = str(out)
    assert main(argv + ["--out", str(tmp_path / "r"), "-q"]) == 0
    assert "derived for another washout" not in capsys.readouterr().err   # classical reads no map
    replayed = json.loads((tmp_path / "r" / "report.json").read_text())["cost"]["per_second"]
    written = o.result["training"]["per_drive"]["after"][0]["cost_per_s"]
    assert replayed == pytest.approx(written, rel=1e-9)


def test_a_budget_that_beats_nothing_says_so(drive_files, tmp_path):
    """A budget too small for the search to find anything better than its start: the washout is
    written (it is the start, feasible) with a warning, and tune.md says so in bold."""
    from mca_cli.errors import MCAWarning

    with pytest.warns(MCAWarning, match="no candidate beat the start"):
        o = tune(drive_files[0][:1], tmp_path / "w.yaml", options=TuneOptions(time_s=1e-6, free="tilt.scale"))
    assert o.result["search"]["improved"] is False
    assert "**No candidate beat the start" in (tmp_path / "w.tune.md").read_text()


@pytest.mark.parametrize("free, least", [("tilt.scale", 7), (None, 14)])
def test_a_budget_below_one_generation_is_refused(drive_files, tmp_path, capsys, free, least):
    """--evaluations that hold the start but not one whole generation (CMA-ES's 4 + 3 ln n for n
    free parameters: 6 for 2, 13 for the shipped space's 23) would score only the start: refused
    in one line that names the least budget, before any drive is replayed; that least one runs."""
    args = ["tune", str(drive_files[0][0]), "--out", str(tmp_path / "w.yaml")] + (["--free", free] if free else [])
    assert main(args + ["--evaluations", str(least - 1)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"so give at least {least}") and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())
    if free:
        assert main(args + ["--evaluations", str(least), "-q"]) == 0
        assert json.loads((tmp_path / "w.tune.json").read_text())["search"]["evaluations"] == least


@pytest.mark.parametrize("where", ["tuned", "tuned.txt", "tuned.yaml/"])
def test_out_must_name_a_yaml_file(drive_files, tmp_path, capsys, where):
    """--out names the washout's file: a folder (a trailing slash, as typed), a name without the
    suffix or another one is refused in one line, through the command line too, and nothing is written."""
    with pytest.raises(InputError, match="ending in .yaml"):
        tune(drive_files[0], str(tmp_path) + "/" + where, options=TuneOptions(free="scale"))
    assert main(["tune", str(drive_files[0][0]), "--out", str(tmp_path) + "/" + where, "--free", "scale"]) == 2
    err = capsys.readouterr().err
    assert "ending in .yaml" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


def test_a_held_out_drive_the_search_sees_is_refused(drive_files, tmp_path):
    train, _ = drive_files
    link = tmp_path / "same.csv"
    link.symlink_to(train[0])
    for held in (train[0], link):
        with pytest.raises(InputError, match="is also a training drive"):
            tune(train, tmp_path / "w.yaml", options=TuneOptions(free="scale"), holdout=[held])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.csv"]


def test_a_scale_at_zero_is_named_as_its_cue_switched_off():
    """tune.md's bound note: a scale at its lower bound of 0 cannot be widened (the cue is off);
    another parameter at a bound is one the space's bound stopped."""
    from mca_cli.render.tune_report import _bound_note

    params = [{"name": "rotation.scale.yaw", "low": 0.0, "at_bound": "low"},
              {"name": "tilt.rate_limit_degps", "low": 1.0, "at_bound": "high"},
              {"name": "translation.scale.x", "low": 0.0, "at_bound": None}]
    note = _bound_note({"at_bound": ["rotation.scale.yaw", "tilt.rate_limit_degps"], "parameters": params})
    assert note == ("At a bound: tilt.rate_limit_degps (the space's bound, not the drives, stopped them: "
                    "docs/tuning.md). At or near a scale of 0 (that cue switched off, or nearly): rotation.scale.yaw.")
    assert _bound_note({"at_bound": [], "parameters": params}) == "No free parameter sits at a bound."


def test_the_convergence_plot_says_how_many_candidates_it_leaves_off(tmp_path, monkeypatch):
    """Candidates far above the uniform tuning are left off the plot's range, and counted on it."""
    from mca_cli.render import tune_report

    hist = [{"evaluation": i, "generation": i // 3, "cost": c, "feasible": True, "best_feasible_cost": 100.0}
            for i, c in enumerate([100.0, 120.0, 5000.0, 9000.0, 110.0])]
    report = {"algorithm": "classical", "history": hist, "training": {"totals": {"uniform": {"cost": 100.0}}}}
    drawn = {}
    monkeypatch.setattr(tune_report, "save_figure", lambda fig, path, dpi: drawn.update(fig=fig))
    tune_report.plot_convergence(tmp_path / "c.png", report)
    ax = drawn["fig"].axes[0]
    assert ax.get_ylim()[1] == pytest.approx(160.0)
    assert [t.get_text() for t in ax.texts] == ["2 candidate(s) above 160, off the plot"]


def test_the_report_shows_the_searched_spaces_bounds_and_the_replay_its_inputs(setup, drive_files, tmp_path):
    """With --space, each free parameter is shown with that space's bounds (and at a bound by them);
    with a geometry and cost other than the shipped ones, the replay line names both."""
    import shutil

    from mca_cli.commands.options import SetupOptions
    from mca_cli.config import defaults

    space = yaml.safe_load((Path(__file__).parents[1] / "configs" / "tune_space.yaml").read_text())
    space["parameters"]["tilt.scale.x"].update(low=0.05, high=0.06)
    (tmp_path / "space.yaml").write_text(yaml.safe_dump(space))
    geometry, cost = tmp_path / "lab geometry.yaml", tmp_path / "cost.yaml"
    shutil.copy(defaults.geometry_path(), geometry)
    shutil.copy(defaults.cost_path(), cost)
    o = tune(drive_files[0][:1], tmp_path / "out" / "w.yaml", setup=SetupOptions(geometry=geometry, cost=cost),
             options=TuneOptions(evaluations=15, free="tilt.scale.x", space=tmp_path / "space.yaml"))
    p = next(p for p in o.result["parameters"] if p["name"] == "tilt.scale.x")
    assert (p["low"], p["high"], p["free"]) == (0.05, 0.06, True) and 0.05 <= p["after"] <= 0.06 and p["at_bound"]
    assert o.result["replay"] == (f"mca replay DRIVE.csv --algorithm classical --washout w.yaml "
                                  f"--geometry '{geometry}' --cost {cost}")


def test_a_missing_training_drive_is_named_by_the_reader(drive_files, tmp_path):
    with pytest.raises(InputError, match="not found"):
        tune([tmp_path / "nowhere.csv"], tmp_path / "w.yaml", options=TuneOptions(free="scale"),
             holdout=[drive_files[1][0]])


def test_study_refuses_a_tuning_budget_below_one_generation(drive_files, tmp_path, capsys):
    """mca study --tune-evaluations 13: refused before any row is run, named as study's option."""
    assert main(["study", str(drive_files[0][0]), "--tune-evaluations", "13", "--out", str(tmp_path / "s")]) == 2
    assert capsys.readouterr().err.strip() == ("mca: error: --tune-evaluations: 13 would score only the start: a "
                                               "generation of the search is 13 candidates for 23 free parameter(s), "
                                               "so give at least 14")
    assert not (tmp_path / "s").exists()
