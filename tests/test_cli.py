"""The `mca` commands end to end: files written, their content checked against the traces,
exit codes (docs/conventions.md, README.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mca_cli.config import defaults
from mca_cli.cli import main
from mca_cli.core.engine import TRACE_COLUMNS
from mca_cli.config.geometry import load_geometry
from mca_cli.core.map_lookup import trigger_excursion

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"
HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"
TRACK = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"
GEO = load_geometry(defaults.geometry_path())


def mca(*args) -> int:
    return main([str(a) for a in args])


def independent_violations(traces: pd.DataFrame) -> tuple[int, int]:
    L = traces[[f"l{i}" for i in range(1, 7)]].to_numpy()
    V = traces[[f"ldot{i}" for i in range(1, 7)]].to_numpy()
    return (int(((L > GEO.max_length_m) | (L < GEO.min_length_m)).any(axis=1).sum()),
            int((np.abs(V) > GEO.max_velocity_mps).any(axis=1).sum()))


def test_replay_writes_traces_report_and_plot(tmp_path, capsys):
    out = tmp_path / "out"
    assert mca("replay", LAP, "--out", out, "--algorithm", "classical", "--quiet") == 0
    assert sorted(p.name for p in out.iterdir()) == ["actuators.png", "report.html", "report.json", "report.md", "traces.csv"]
    traces = pd.read_csv(out / "traces.csv")
    assert list(traces.columns) == TRACE_COLUMNS
    rep = json.loads((out / "report.json").read_text())
    n_len, n_vel = independent_violations(traces)
    assert n_len > 0
    assert rep["violations"]["length"]["samples"] == n_len
    assert rep["violations"]["velocity"]["samples"] == n_vel
    assert rep["samples"] == len(traces) and rep["rate_hz"] == 100.0
    L = traces[[f"l{i}" for i in range(1, 7)]].to_numpy()
    e = (L - GEO.mid_length_m) / (GEO.stroke_m / 2)
    assert rep["max_excursion"] == pytest.approx(np.abs(e).max(), abs=1e-6)
    over = np.maximum(L - GEO.max_length_m, GEO.min_length_m - L).max()
    assert rep["violations"]["length"]["max_overshoot_m"] == pytest.approx(over, abs=1e-6)
    first = traces["time"][((L > GEO.max_length_m) | (L < GEO.min_length_m)).any(axis=1)].iloc[0]
    assert rep["violations"]["length"]["first_time_s"] == pytest.approx(first, abs=1e-9)
    assert len(rep["violations"]["length"]["per_actuator"]) == 6
    assert rep["scale_final"] == 1.0 and rep["filter_factor_final"] == 1.0
    assert (traces["scale"] == 1.0).all()
    assert set(rep["fidelity"]) >= {"specific_force", "angular_rate", "perceived", "summary"}
    assert "Limits violated" in (out / "report.md").read_text()
    # the vehicle columns are the drive's own data (+g on z)
    drive = pd.read_csv(LAP)
    np.testing.assert_allclose(traces["veh_fx"], drive["ax"], atol=1e-9)
    np.testing.assert_allclose(traces["veh_fz"], drive["az"] + 9.80665, atol=1e-9)


def test_fail_on_violation_exit_codes(tmp_path):
    assert mca("replay", LAP, "--out", tmp_path / "c", "--algorithm", "classical", "--fail-on-violation",
               "-q", "--no-plots") == 1
    assert (tmp_path / "c" / "report.json").exists(), "outputs are complete even when exiting 1"
    assert mca("replay", LAP, "--out", tmp_path / "a", "--algorithm", "adaptive", "--fail-on-violation",
               "-q", "--no-plots") == 0
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    assert rep["violations"]["length"]["samples"] == 0 and rep["scale_min"] < 1.0
    traces = pd.read_csv(tmp_path / "a" / "traces.csv")
    assert independent_violations(traces) == (0, 0)
    assert traces["scale"].max() <= 1.0   # restore (the default): given back, never above the start
    assert traces["critical"].between(1, 6).all()
    assert mca("replay", LAP, "--out", tmp_path / "l", "--mode", "latch", "--fail-on-violation", "-q",
               "--no-plots") == 0
    assert np.all(np.diff(pd.read_csv(tmp_path / "l" / "traces.csv")["scale"]) <= 0), "latch: never rises"


def test_irregular_log_is_resampled_and_the_report_says_so(tmp_path):
    assert mca("replay", TRACK, "--out", tmp_path / "o", "-q", "--no-plots") == 0
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert any("resampled" in n and "100 Hz" in n for n in rep["notes"])
    assert "resampled" in (tmp_path / "o" / "report.md").read_text()


def test_compare_writes_figure5_and_comparison(tmp_path):
    out = tmp_path / "cmp"
    assert mca("compare", LAP, "--out", out, "-q") == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["adaptive_traces.csv", "classical_traces.csv", "comparison.json", "comparison.md", "figure5.png",
                     "report.html"]
    c = json.loads((out / "comparison.json").read_text())
    assert c["rows"]["classical"]["length_violation_samples"] == independent_violations(
        pd.read_csv(out / "classical_traces.csv"))[0] > 0
    assert c["rows"]["adaptive"]["length_violation_samples"] == 0
    assert c["rows"]["adaptive"]["first_length_violation_s"] is None
    assert c["rows"]["classical"]["first_length_violation_s"] > 0
    assert (out / "figure5.png").stat().st_size > 20_000


def test_runin_then_params_replay_and_geometry_check(tmp_path, capsys):
    lat = tmp_path / "latched.yaml"
    assert mca("runin", LAP, HIGHWAY, "--out", lat, "-q") == 0
    text = lat.read_text()
    for key in ("scale:", "filter_factor:", "made_with:", "sha256:", "monza_qss_lap.csv", "comma2k19_highway.csv"):
        assert key in text
    # a folder stands for its *.csv drives, sorted, as for the other commands
    folder = tmp_path / "drives"
    folder.mkdir()
    for src in (HIGHWAY, LAP):
        (folder / src.name).write_bytes(src.read_bytes())
    lat_f = tmp_path / "latched_folder.yaml"
    assert mca("runin", folder, "--out", lat_f, "-q") == 0
    import yaml

    by_folder = yaml.safe_load(lat_f.read_text())
    assert [d["file"] for d in by_folder["drives"]] == ["comma2k19_highway.csv", "monza_qss_lap.csv"]
    assert by_folder["scale"] == pytest.approx(yaml.safe_load(text)["scale"], abs=1e-12)  # the lap decides
    assert mca("replay", HIGHWAY, "--params", lat, "--out", tmp_path / "r", "-q", "--no-plots") == 0
    rep = json.loads((tmp_path / "r" / "report.json").read_text())
    import yaml

    scale = yaml.safe_load(text)["scale"]
    assert scale < 1.0 and rep["scale_final"] == pytest.approx(scale)
    # a latched file made for another geometry is refused ...
    other = tmp_path / "other.yaml"
    other.write_text(defaults.geometry_path().read_text().replace("max_velocity: 0.5", "max_velocity: 0.6"))
    capsys.readouterr()
    assert mca("replay", HIGHWAY, "--params", lat, "--geometry", other, "--out", tmp_path / "x", "-q") == 2
    err = capsys.readouterr().err
    assert "latched.yaml" in err and "another geometry" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    # ... unless forced
    assert mca("replay", HIGHWAY, "--params", lat, "--geometry", other, "--force-params", "--out",
               tmp_path / "x", "-q", "--no-plots") == 0
    # the same geometry with a comment added is the same geometry: accepted, without a note
    commented = tmp_path / "commented.yaml"
    commented.write_text("# our rig, as delivered\n" + defaults.geometry_path().read_text())
    capsys.readouterr()
    assert mca("replay", HIGHWAY, "--params", lat, "--geometry", commented, "--out", tmp_path / "y", "-q",
               "--no-plots") == 0
    assert "another" not in capsys.readouterr().err
    assert not [n for n in json.loads((tmp_path / "y" / "report.json").read_text())["notes"] if "latched" in n]


def test_map_generate_and_show(tmp_path):
    m = tmp_path / "m.yaml"
    assert mca("map", "generate", "--out", m, "--trigger", "0.5", "--full", "0.95") == 0
    from mca_cli.config.scalemap import load_map

    smap = load_map(m)
    assert trigger_excursion(smap) == pytest.approx(0.5, abs=0.03)
    assert mca("map", "show", m, "--out", tmp_path / "m.png") == 0
    assert (tmp_path / "m.png").stat().st_size > 20_000
    assert mca("map", "show", m, "--out", tmp_path / "q.png", "-q") == 0   # -q as every command that writes
    # --velocity-trigger: at rest-level excursion (|e| = 0), the factor falls only above it
    assert mca("map", "generate", "--out", m, "--velocity-trigger", "0.9") == 0
    smap = load_map(m)
    row = smap.scale[0]
    assert np.all(row[np.abs(smap.velocity) <= 0.9] == 1.0) and row[-1] == pytest.approx(0.3)
    assert "velocity_trigger=0.9" in smap.rule


def test_version_help_and_usage_errors(capsys):
    assert mca("--version") == 0
    assert "mca" in capsys.readouterr().out
    assert mca("-h") == 0
    assert "replay" in capsys.readouterr().out
    assert mca("replay", LAP, "--out", "x", "--algorithm", "fancy") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "fancy" in err


def test_real_subprocess_replay(tmp_path):
    env = {k: v for k, v in os.environ.items()}
    p = subprocess.run([sys.executable, "-m", "mca_cli", "replay", str(HIGHWAY), "--algorithm", "adaptive",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "comma2k19_highway.csv" in p.stdout
    assert (tmp_path / "o" / "actuators.png").exists()
    p = subprocess.run([sys.executable, "-m", "mca_cli", "replay", str(tmp_path / "missing.csv"), "--out",
                        str(tmp_path / "o2")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "missing.csv" in p.stderr
    assert not (tmp_path / "o2").exists()


def test_compare_with_params_keeps_the_classical_baseline_unscaled(tmp_path):
    lat = tmp_path / "latched.yaml"
    assert mca("runin", LAP, "--out", lat, "-q") == 0
    assert mca("compare", HIGHWAY, "--params", lat, "--out", tmp_path / "c", "-q", "--no-plots") == 0
    c = json.loads((tmp_path / "c" / "comparison.json").read_text())
    import yaml

    scale = yaml.safe_load(lat.read_text())["scale"]
    assert c["rows"]["classical"]["scale_final"] == 1.0
    assert c["rows"]["adaptive"]["scale_final"] == pytest.approx(scale)
    assert (pd.read_csv(tmp_path / "c" / "classical_traces.csv")["scale"] == 1.0).all()


def test_reports_name_a_map_or_latched_file_made_for_other_inputs(tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text(defaults.geometry_path().read_text().replace("max_velocity: 0.5", "max_velocity: 0.4"))
    smap = tmp_path / "small_map.yaml"   # the plain rule: it records its inputs as a derived map does
    assert mca("map", "generate", "--geometry", small, "--out", smap, "--trigger", "0.6") == 0
    assert mca("replay", TRACK, "--map", smap, "--out", tmp_path / "a", "-q", "--no-plots") == 0
    notes = json.loads((tmp_path / "a" / "report.json").read_text())["notes"]
    assert any("small_map.yaml was generated from another geometry" in n for n in notes)
    # with its own geometry: no such note
    assert mca("replay", TRACK, "--map", smap, "--geometry", small, "--out", tmp_path / "b", "-q", "--no-plots") == 0
    assert not any("another" in n for n in json.loads((tmp_path / "b" / "report.json").read_text())["notes"])
    lat = tmp_path / "lat.yaml"
    assert mca("runin", TRACK, "--out", lat, "-q") == 0
    wash = tmp_path / "w.yaml"
    wash.write_text(defaults.washout_path().read_text().replace("cutoff_hz: 0.6", "cutoff_hz: 0.7"))
    assert mca("replay", TRACK, "--params", lat, "--washout", wash, "--out", tmp_path / "c", "-q", "--no-plots") == 0
    notes = json.loads((tmp_path / "c" / "report.json").read_text())["notes"]
    assert any("made with another washout than w.yaml" in n for n in notes)


def test_plot_format_picks_the_plots_suffix(tmp_path, capsys):
    """--plot-format writes the plots in that format (docs/conventions.md: any format matplotlib writes,
    by suffix); a later run in another format leaves no stale plot; a bad one is refused."""
    out = tmp_path / "c"
    assert mca("compare", LAP, "--out", out, "-q", "--plot-format", "svg") == 0
    svg = (out / "figure5.svg").read_text()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    assert "figure5.svg" in (out / "comparison.md").read_text()
    assert json.loads((out / "comparison.json").read_text())["figure5_file"] == "figure5.svg"
    assert mca("compare", LAP, "--out", out, "-q", "--plot-format", "PDF") == 0
    assert (out / "figure5.pdf").read_bytes().startswith(b"%PDF") and not (out / "figure5.svg").exists()
    r = tmp_path / "r"
    assert mca("replay", HIGHWAY, "--out", r, "-q", "--plot-format", "jpg") == 0
    assert (r / "actuators.jpg").read_bytes()[:2] == b"\xff\xd8" and not (r / "actuators.png").exists()
    s = tmp_path / "s"
    assert mca("study", HIGHWAY, "--out", s, "-q", "--plot-format", "eps", "--no-optimal", "--no-tuned") == 0
    assert (s / "specific_force_comma2k19_highway.eps").read_bytes().startswith(b"%!PS")
    capsys.readouterr()
    assert mca("replay", HIGHWAY, "--out", tmp_path / "x", "-q", "--plot-format", "bmp") == 2
    err = capsys.readouterr().err
    assert "--plot-format" in err and "bmp" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()
    # map show: the --out suffix picks the format; one matplotlib cannot write is a usage error
    assert mca("map", "show", "--out", tmp_path / "m.xyz") == 2
    err = capsys.readouterr().err
    assert "--out" in err and ".xyz" in err and err.count("\n") == 1 and not (tmp_path / "m.xyz").exists()
    assert mca("map", "show", "--out", tmp_path / "m") == 2          # no suffix: no format
    assert "--out" in capsys.readouterr().err and not (tmp_path / "m").exists()
    assert mca("map", "show", "--out", tmp_path / "m.gif") == 0
    assert (tmp_path / "m.gif").read_bytes()[:4] == b"GIF8"


@pytest.mark.parametrize("command", ["batch", "study", "tune", "regress"])
def test_repair_options_on_every_command_that_reads_drives(tmp_path, command, capsys):
    """A log with a repeated time stamp is refused (exit 2) unless --drop-duplicate-times."""
    lines = HIGHWAY.read_text().splitlines(keepends=True)
    faulty = tmp_path / "dup.csv"
    faulty.write_text("".join(lines[:100] + [lines[99]] + lines[100:]))
    out = tmp_path / "out"
    tail = {"batch": ["--out", out, "-j", "1", "--no-plots"],
            "study": ["--out", out, "--no-plots", "--no-optimal", "--no-tuned"],
            "tune": ["--out", tmp_path / "tuned.yaml", "--free", "scale"],
            "regress": ["--baseline", tmp_path / "base.json", "--update"]}[command]
    capsys.readouterr()
    assert mca(command, faulty, *tail, "-q") == 2
    assert "dup.csv" in capsys.readouterr().err
    assert mca(command, faulty, *tail, "-q", "--drop-duplicate-times") == 0
    if command == "batch":
        rep = json.loads((out / "dup" / "report.json").read_text())
        assert any("duplicate" in n for n in rep["notes"])


def test_the_plot_format_help_lists_every_format_accepted():
    """--plot-format's help is written out (the CLI's options load nothing of io/): it lists
    exactly the formats the option accepts."""
    import re

    from mca_cli.cli_options import PLOT_FORMAT_HELP
    from mca_cli.io.outputs import PLOT_FORMATS

    listed = re.findall(r"[a-z]+", PLOT_FORMAT_HELP.split(":", 1)[1].replace(" or ", ", "))
    assert tuple(listed) == PLOT_FORMATS


def test_convert_says_what_a_repair_filled(tmp_path, capsys):
    """convert writes no report: the repair's note (what it filled) is printed with its line."""
    d = pd.read_csv(ROOT / "sample_drives" / "racekeeper_mettet_r8.csv")
    d.iloc[100:103, 1] = np.nan
    d.to_csv(tmp_path / "gap.csv", index=False)
    assert main(["convert", str(tmp_path / "gap.csv"), "--repair-nan-gap", "0.5", "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert "\n  note: --repair-nan-gap: filled 3 missing value(s) in 1 run(s)" in out, out
    assert not pd.read_csv(tmp_path / "o.csv").isna().any().any()


def test_a_thinned_or_cut_trace_file_is_named_so_in_the_report(tmp_path):
    """--decimate and --columns write less than the run: report.md and report.json say so, and
    the trace file is what they say."""
    out = tmp_path / "r"
    assert main(["replay", str(ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"), "--decimate", "10",
                 "--columns", "l1,l2,scale", "--out", str(out), "-q", "--no-plots"]) == 0
    notes = json.loads((out / "report.json").read_text())["notes"]
    assert "traces.csv holds every 10th sample (--decimate 10)" in notes
    assert "traces.csv holds the columns time, l1, l2, scale (--columns)" in notes
    assert "- note: traces.csv holds every 10th sample" in (out / "report.md").read_text()
    t = pd.read_csv(out / "traces.csv")
    assert list(t.columns) == ["time", "l1", "l2", "scale"] and np.allclose(np.diff(t["time"]), 0.1)
    assert main(["replay", str(ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"), "--out", str(tmp_path / "w"),
                 "-q", "--no-plots"]) == 0
    assert not any("holds" in n for n in json.loads((tmp_path / "w" / "report.json").read_text())["notes"])
