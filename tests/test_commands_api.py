"""Every command's Python function (mca_cli.commands.<command>) does what `mca <command>` does:
the same files, byte for byte, and the same summary line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mca_cli.cli import main
from mca_cli.commands import batch, compare, map as map_cmd, regress, replay, runin, study, tune
from mca_cli.commands.options import SetupOptions, TraceOptions

NO_PLOTS = TraceOptions(plots=False)

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"
TRACK = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"   # irregular: read whole and resampled


@pytest.fixture(scope="module")
def drives(tmp_path_factory) -> tuple[Path, Path]:
    """A 30 s piece of the lap (clean: streamed) and the short irregular track log."""
    d = tmp_path_factory.mktemp("drives")
    lines = LAP.read_text().splitlines(keepends=True)
    piece = d / "lap_piece.csv"
    piece.write_text("".join(lines[:3001]))
    (d / TRACK.name).write_bytes(TRACK.read_bytes())
    return piece, d / TRACK.name


def tree(path: Path) -> dict[str, bytes]:
    """Every file under path (or the file itself) by relative name; a latched file's creation
    time stamp is the one thing two runs may differ in."""
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    out = {}
    for f in files:
        data = f.read_bytes()
        if f.suffix == ".yaml":
            data = b"".join(row for row in data.splitlines(keepends=True) if not row.startswith(b"created:"))
        out[str(f.relative_to(path)) if f != path else f.name] = data
    return out


def both(tmp_path, capsys, cli_args, call):
    """Run the CLI into tmp/cli and the Python function into tmp/py; return both outcomes."""
    cli_out, py_out = tmp_path / "cli", tmp_path / "py"
    capsys.readouterr()
    code = main([str(a) for a in cli_args(cli_out)])
    printed = capsys.readouterr().out
    outcome = call(py_out)
    return code, printed, outcome, cli_out, py_out


CASES = {
    "replay": (lambda d, o: ["replay", d[0], "--out", o, "-q"],
               lambda d, o: replay.replay(d[0], o)),
    "replay-classical-csv": (lambda d, o: ["replay", d[1], "--out", o, "--algorithm", "classical", "--no-plots",
                                           "--decimate", "3", "--columns", "l1,scale", "--format", "csv"],
                             lambda d, o: replay.replay(d[1], o, algorithm="classical",
                                                        traces=TraceOptions(fmt="csv", decimate=3, columns="l1,scale",
                                                                            plots=False))),
    "compare": (lambda d, o: ["compare", d[1], "--out", o, "--no-plots"],
                lambda d, o: compare.compare(d[1], o, traces=NO_PLOTS)),
    "runin": (lambda d, o: ["runin", d[0], d[1], "--out", o / "latched.yaml"],
              lambda d, o: runin.runin([d[0], d[1]], o / "latched.yaml")),
    "tune": (lambda d, o: ["tune", d[1], "--out", o / "tuned.yaml", "--cutoff-shift", "1.5", "--evaluations", "15"],
             lambda d, o: tune.tune([d[1]], o / "tuned.yaml", cutoff_shift=1.5,
                                    options=tune.TuneOptions(evaluations=15))),
    "study": (lambda d, o: ["study", d[1], "--out", o, "--plot-format", "jpg", "--no-tuned"],
              lambda d, o: study.study([d[1]], o, traces=TraceOptions(plot_format="jpg"), tuning=None)),
    "regress-update": (lambda d, o: ["regress", d[1], "--baseline", o / "base.json", "--update"],
                       lambda d, o: regress.regress([d[1]], o / "base.json", update=True)),
    "batch": (lambda d, o: ["batch", d[0], d[1], "--out", o, "-j", "1", "--no-plots", "--command", "compare"],
              lambda d, o: batch.batch([d[0], d[1]], o, jobs=1, traces=NO_PLOTS, command="compare")),
    "map-generate": (lambda d, o: ["map", "generate", "--out", o / "m.yaml", "--trigger", "0.5"],
                     lambda d, o: map_cmd.generate(o / "m.yaml", trigger=0.5)),
    "map-show": (lambda d, o: ["map", "show", "--out", o / "m.png"],
                 lambda d, o: map_cmd.show(None, o / "m.png")),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_python_function_writes_what_the_cli_writes(name, drives, tmp_path, capsys):
    cli_args, call = CASES[name]
    for sub in ("cli", "py"):
        if name in ("runin", "tune", "regress-update", "map-generate", "map-show"):
            (tmp_path / sub).mkdir()
    code, printed, outcome, cli_out, py_out = both(tmp_path, capsys, lambda o: cli_args(drives, o),
                                                   lambda o: call(drives, o))
    assert code == outcome.exit_code == 0
    a, b = tree(cli_out), tree(py_out)
    assert a and sorted(a) == sorted(b)
    for key in a:
        assert a[key] == b[key].replace(str(py_out).encode(), str(cli_out).encode()), key
    if "-q" not in cli_args(drives, cli_out):
        assert printed.strip() == outcome.message.replace(str(py_out), str(cli_out))


def test_regress_check_fails_alike(drives, tmp_path, capsys):
    """A baseline the current run is worse than: exit 1 and the same lines from both."""
    base = tmp_path / "base.json"
    assert regress.regress([drives[1]], base, update=True).exit_code == 0
    doc = json.loads(base.read_text())
    for algs in doc["drives"].values():
        algs["classical"]["sf_rmse_mean_mps2"] *= 0.5
    base.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["regress", str(drives[1]), "--baseline", str(base)]) == 1
    printed = capsys.readouterr().out
    outcome = regress.regress([drives[1]], base)
    assert outcome.exit_code == 1 and any(c.failed for c in outcome.result)
    assert printed.strip() == outcome.details.strip() and "FAIL" in printed


def test_one_default_algorithm_and_it_is_said_in_help(drives, tmp_path, capsys):
    """replay and batch both default to the adaptive MCA, and --help says so."""
    assert replay.replay(drives[1], tmp_path / "r", traces=NO_PLOTS).result.algorithm == "adaptive"
    rows = batch.batch([drives[1]], tmp_path / "b", jobs=1, traces=NO_PLOTS).result
    assert [r["algorithm"] for r in rows] == ["adaptive"]
    assert main(["replay", str(drives[1]), "--out", str(tmp_path / "c"), "-q", "--no-plots"]) == 0
    assert json.loads((tmp_path / "c" / "report.json").read_text())["algorithm"] == "adaptive"
    for command in ("replay", "batch"):
        capsys.readouterr()
        assert main([command, "--help"]) == 0
        assert "default of every command" in " ".join(capsys.readouterr().out.split())


def test_a_classical_replay_from_latched_factors_says_so(drives, tmp_path):
    lat = tmp_path / "latched.yaml"
    scale = runin.runin([drives[0]], lat).result["scale"]
    assert scale < 1.0
    outcome = replay.replay(drives[1], tmp_path / "r", algorithm="classical", setup=SetupOptions(params=lat),
                            traces=NO_PLOTS)
    label = f"classical from latched factors (scale {scale:.3f})"
    assert outcome.result.scale_final == pytest.approx(scale)
    assert f"Algorithm **{label}**" in (tmp_path / "r" / "report.md").read_text()
    assert label in outcome.message
    fresh = replay.replay(drives[1], tmp_path / "f", algorithm="classical", traces=NO_PLOTS)
    assert "Algorithm **classical**," in (tmp_path / "f" / "report.md").read_text()
    assert "latched" not in fresh.message


def test_the_python_api_is_typed_and_shadows_no_builtin():
    """Every parameter of every command function has a type hint, none is named after a
    builtin (`map` was), and the shared options are the typed objects of commands/options.py."""
    import builtins
    import inspect
    from typing import get_type_hints

    from mca_cli.commands import check, convert, omct, workspace
    from mca_cli.commands.options import Repair

    functions = [replay.replay, compare.compare, runin.runin, tune.tune, study.study, regress.regress,
                 batch.batch, omct.omct, check.check, convert.convert, map_cmd.generate, map_cmd.show,
                 workspace.workspace]
    for fn in functions:
        hints = get_type_hints(fn)
        for name in inspect.signature(fn).parameters:
            assert name in hints, f"{fn.__module__}.{fn.__name__}: {name} has no type hint"
            assert not hasattr(builtins, name), f"{fn.__module__}.{fn.__name__}: {name} shadows a builtin"
        for name, kind in (("setup", SetupOptions), ("repair", Repair), ("traces", TraceOptions)):
            if name in hints:
                assert hints[name] is kind, (fn.__name__, name)


def test_an_option_a_command_would_ignore_is_refused(drives, tmp_path):
    """SetupOptions carries every setup option; a command that takes fewer says which one it
    does not take, instead of running without it."""
    from mca_cli.errors import InputError

    with pytest.raises(InputError, match="--params: not an option of mca tune"):
        tune.tune([drives[1]], tmp_path / "t.yaml", setup=SetupOptions(params=tmp_path / "lat.yaml"))
    with pytest.raises(InputError, match="--mode: not an option of mca runin"):
        runin.runin([drives[1]], tmp_path / "l.yaml", setup=SetupOptions(mode="restore"))
    with pytest.raises(InputError, match="--mode"):
        SetupOptions(mode="sometimes")
    with pytest.raises(InputError, match="--format"):
        TraceOptions(fmt="xls")
    assert TraceOptions(columns=" l1, scale ,").columns == ("l1", "scale")
