"""Long work reports progress (docs/usage.md): a bar on a terminal, a line at most every few
seconds elsewhere, nothing with --quiet; map generate and batch report it. The option sets that
mean one thing everywhere (docs/plots.md)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
import typer.main

from mca_cli.cli import app, main
from mca_cli.cli_progress import LINE_INTERVAL_S, Progress

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"


class Terminal(io.StringIO):
    def isatty(self):
        return True


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_on_a_terminal_a_bar_redrawn_in_place():
    out = Terminal()
    p = Progress("batch", False, "drives", stream=out)
    for k in range(5):
        p(k, 4)
    text = out.getvalue()
    assert text.count("\r") == 5 and text.endswith("100% (4/4 drives)\n")
    assert "\rbatch: [##############..............]  50% (2/4 drives)" in text


def test_elsewhere_a_line_at_most_every_few_seconds_and_one_at_the_end():
    out, clock = io.StringIO(), Clock()
    p = Progress("map generate", False, "settings", stream=out, clock=clock)
    for k in range(101):           # 100 steps of 0.2 s: 20 s of work
        p(k, 100)
        clock.t += 0.2
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert len(lines) == int(20.0 / LINE_INTERVAL_S)        # at 5, 10, 15 s and the end
    assert lines[-1] == "map generate: 100% (100/100 settings)"
    assert lines[0] == "map generate: 25% (25/100 settings)"


def test_quiet_prints_nothing():
    for stream in (Terminal(), io.StringIO()):
        p = Progress("x", True, stream=stream)
        for k in range(3):
            p(k, 2)
        assert stream.getvalue() == ""


def test_batch_reports_each_finished_drive_off_a_terminal(tmp_path, capsys):
    assert main(["batch", str(SHORT), str(SHORT.with_name("comma2k19_highway.csv")), "--out", str(tmp_path / "b"),
                 "--jobs", "1", "--no-plots", "--no-html"]) == 0
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == "batch: 100% (2/2 drives)"
    assert main(["batch", str(SHORT), "--out", str(tmp_path / "c"), "--jobs", "1", "--no-plots", "-q"]) == 0
    assert "batch:" not in capsys.readouterr().err


def test_map_generate_reports_its_search(tmp_path, capsys, monkeypatch):
    """The CLI hands map generate a progress; the derivation calls it per setting (here the
    search is replaced by one that reports and returns the shipped map's own derivation)."""
    import yaml

    from mca_cli.config.scalemap import load_map
    from mca_cli.core import map_derivation

    shipped = ROOT / "maps" / "default.yaml"
    derived = yaml.safe_load(shipped.read_text())["derivation"]
    calls = []

    class Fake:
        token, scale_floor = False, derived["scale_floor"]

        def to_mapping(self):
            return derived

    def fake(geometry, washout, progress=None, **kw):
        for k in range(4):
            calls.append(k)
            progress(k, 3)
        return load_map(shipped), Fake()

    monkeypatch.setattr(map_derivation, "derive_map", fake)
    assert main(["map", "generate", "--out", str(tmp_path / "m.yaml")]) == 0
    captured = capsys.readouterr()
    assert calls == [0, 1, 2, 3] and captured.err.splitlines()[-1] == "map generate: 100% (3/3 settings)"
    assert "trigger |e| 0.700 (full 1.000; each leg's |e| or its exit's reach)" in captured.out


# --- options ------------------------------------------------------------------------------------

def _params(*path):
    cmd = typer.main.get_command(app)
    for name in path:
        cmd = cmd.commands[name]
    return {p.name: p for p in cmd.params}


def test_every_plotting_command_takes_dpi_and_title_with_one_default():
    for path in (("replay",), ("compare",), ("study",), ("batch",), ("omct",), ("workspace",), ("map", "show")):
        params = _params(*path)
        assert params["dpi"].default == 120, path
        assert "title" in params, path
    for path in (("map", "show"), ("workspace",)):   # no report.html: the help does not promise one
        assert "report.html" not in _params(*path)["title"].help
    assert "report.html" in _params("replay")["title"].help


def test_workspace_takes_quiet_and_lists_the_plot_formats(tmp_path, capsys):
    params = _params("workspace")
    assert {"quiet", "dpi", "title", "plot_format"} <= set(params)
    assert "png, svg, svgz, pdf, ps, eps, jpg, jpeg, tif, tiff, webp or gif" in params["plot_format"].help
    assert main(["workspace", "--out", str(tmp_path / "w"), "--dpi", "40", "--title", "Lab", "-q"]) == 0
    assert capsys.readouterr().out == ""
    png = (tmp_path / "w" / "workspace.png").read_bytes()
    assert int.from_bytes(png[16:20], "big") == 10 * 40     # a 10 in wide figure at 40 dpi


def test_compare_adds_algorithms_with_also():
    params = _params("compare")
    assert "also" in params and params["algorithm"].hidden
    assert "Also run" in params["also"].help
    for path in (("replay",), ("batch",)):
        assert "Also" not in (_params(*path)["algorithm"].help or "")


@pytest.mark.parametrize("option", ["--also", "--algorithm"])
def test_compare_also_runs_optimal_either_way(tmp_path, capsys, option, monkeypatch):
    """--also optimal and the former --algorithm optimal reach compare as the same request (the
    comparison itself is stubbed: the optimal solve is tested in test_optimal.py)."""
    from mca_cli.commands import compare as cmp

    seen = {}

    def fake(drive, out, **kw):
        seen["algorithms"] = kw["algorithms"]
        from mca_cli.commands.common import Outcome

        return Outcome(None, "ok")

    monkeypatch.setattr(cmp, "compare", fake)
    assert main(["compare", str(SHORT), "--out", str(tmp_path / "o"), option, "optimal"]) == 0
    assert seen["algorithms"] == ("optimal",)
    assert ("is now --also" in capsys.readouterr().err) == (option == "--algorithm")


def test_runin_progress_counts_the_samples_of_every_drive(tmp_path):
    """A run-in over two drives reports its progress over both, the drives not read yet at the
    mean length of those read: it ended at the first drive's own count (11480/11480 of 21215
    samples on Monza then Spielberg); each log is read only as it is run (one spool open)."""
    from mca_cli.commands.options import SetupOptions
    from mca_cli.commands.runin import runin
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import file_blocks

    second = ROOT / "sample_drives" / "krp_kart_essay.csv"
    calls = []
    runin([SHORT, second], tmp_path / "l.yaml", setup=SetupOptions(), progress=lambda done, total: calls.append((done, total)))
    rate = load_setup().washout.rate_hz
    first, total = file_blocks(SHORT, rate).expected_samples, sum(file_blocks(p, rate).expected_samples for p in (SHORT, second))
    assert calls[-1] == (total, total)
    assert all(d < t for d, t in calls if d <= first), calls   # no 100 % at the first drive's end
    assert {t for d, t in calls if d <= first} == {2 * first}   # the second drive at the first's length
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)
