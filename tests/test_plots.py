"""The figures' machinery (docs/plots.md): the display low-pass, the streamed events and zoom
windows, coinciding configurations, report.html — each held to an independent computation —
and the plotting options through the CLI, on the Monza lap and a generated noisy road log."""

from __future__ import annotations

import base64
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from mca_cli.cli import main
from mca_cli.render.lowpass import CentredLowpass, centred_lowpass, cutoff_hz_of, gain, samples_for_cutoff, triangle_taps
from mca_cli.render.overview import (FigureStyle, OverviewReducer, coinciding_groups, max_abs_difference,
                                     reduce_arrays)
from mca_cli.render.zoom import EventSpec, ZoomTracker
from noisy_road import write_noisy_road_log

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"
HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"


def _splits(rng, n):
    """Random block boundaries of 0..n (blocks of 1 to ~n/3 samples, some tiny)."""
    cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(1, 12), replace=False))
    return [0, *cuts.tolist(), n]


# --- display low-pass ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_streamed_lowpass_is_the_whole_array_filter_whatever_the_blocks(seed):
    rng = np.random.default_rng(seed)
    n_box = int(rng.integers(1, 40))
    m = int(rng.integers(5, 400))
    x = rng.normal(size=(m, 4)).cumsum(axis=0)
    t = np.arange(m) * 0.01
    lp = CentredLowpass(n_box, (0, 2))
    outs = []
    cuts = _splits(rng, m) if m > 2 else [0, m]
    for a, b in zip(cuts[:-1], cuts[1:]):
        outs.append(lp.push(t[a:b], x[a:b]))
    outs.append(lp.finish())
    t_out = np.concatenate([o[0] for o in outs])
    raw = np.concatenate([o[1] for o in outs])
    filt = np.concatenate([o[2] for o in outs])
    np.testing.assert_array_equal(t_out, t)
    np.testing.assert_array_equal(raw, x)
    np.testing.assert_allclose(filt, centred_lowpass(x[:, [0, 2]], n_box), rtol=0, atol=1e-12)


def test_lowpass_is_two_moving_averages_with_held_edges():
    """A second implementation: two passes of an n-sample mean by cumulative sums, the
    signal's ends repeated."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=500)
    for n in (1, 2, 7, 20):
        pad = np.concatenate([np.full(n - 1, x[0]), x, np.full(n - 1, x[-1])])
        for _ in range(2):
            c = np.concatenate([[0.0], np.cumsum(pad)])
            pad = (c[n:] - c[:-n]) / n   # mean of pad[k : k + n]: the second pass centres the first
        np.testing.assert_allclose(centred_lowpass(x, n), pad, atol=1e-12)


@pytest.mark.parametrize("rate_hz, cutoff_hz", [(100.0, 2.0), (100.0, 0.5), (51.0, 3.0), (1000.0, 2.0)])
def test_the_stated_cutoff_is_where_a_sine_loses_3_dB(rate_hz, cutoff_hz):
    """The cutoff on the figure is the filter's: a sine at the stated frequency, measured in the
    time domain away from the edges, comes out at 1/√2 of its amplitude."""
    n = samples_for_cutoff(cutoff_hz, rate_hz)
    f3 = cutoff_hz_of(n, rate_hz)
    assert abs(f3 - cutoff_hz) / cutoff_hz < 0.2      # the nearest integer box
    t = np.arange(int(40 * rate_hz / f3)) / rate_hz
    y = centred_lowpass(np.sin(2 * np.pi * f3 * t), n)
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    assert np.max(np.abs(y[mid])) == pytest.approx(2 ** -0.5, abs=0.01)
    assert gain(triangle_taps(n), f3, rate_hz)[0] == pytest.approx(2 ** -0.5, abs=1e-9)


def test_lowpass_tames_a_vibration_band_and_keeps_a_manoeuvre():
    """8–20 Hz vibration at 100 Hz drops by > 20 dB at a 2 Hz cutoff; a 0.2 Hz manoeuvre passes."""
    rate = 100.0
    n = samples_for_cutoff(2.0, rate)
    g = gain(triangle_taps(n), np.linspace(8.0, 20.0, 200), rate)
    assert g.max() < 0.1
    assert gain(triangle_taps(n), 0.2, rate)[0] > 0.99


# --- events and zoom windows -----------------------------------------------------------------

SPECS = [EventSpec("first", "first hit", "first"), EventSpec("peak", "peak", "max"),
         EventSpec("late", "never", "first")]


@pytest.mark.parametrize("seed", range(8))
def test_streamed_events_and_windows_equal_the_whole_arrays(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(300, 5000))
    rate, width = 50.0, float(rng.uniform(0.5, 8.0))
    t = np.arange(n) / rate
    rows = rng.normal(size=(n, 3))
    hits = rng.random(n) < 0.002
    scores = {"first": hits.astype(float), "peak": np.abs(rows[:, 0]), "late": np.zeros(n)}
    tr = ZoomTracker(SPECS, rate, width)
    cuts = _splits(rng, n)
    for a, b in zip(cuts[:-1], cuts[1:]):
        tr.add(t[a:b], rows[a:b], {k: v[a:b] for k, v in scores.items()})
    events = {e.key: e for e in tr.events()}
    # independent: first index and argmax of the whole arrays
    assert "late" not in events
    k_peak = int(np.argmax(scores["peak"]))
    assert events["peak"].time_s == t[k_peak] and events["peak"].value == scores["peak"][k_peak]
    if hits.any():
        assert events["first"].time_s == t[int(np.argmax(hits))]
    else:
        assert "first" not in events
    half = int(round(0.5 * width * rate))
    for z in tr.zooms():
        keys = [e.key for e in z.events]
        idx = [int(np.searchsorted(t, e.time_s)) for e in z.events]
        lo, hi = max(0, min(idx) - half), min(n, max(idx) + half + 1)
        np.testing.assert_array_equal(z.time_s, t[lo:hi])      # every row of the window, once
        np.testing.assert_array_equal(z.rows, rows[lo:hi])
        assert z.start_s <= min(e.time_s for e in z.events) <= z.stop_s
        assert keys
    letters = [z.letter for z in tr.zooms()]
    assert letters == [chr(ord("A") + i) for i in range(len(letters))]
    starts = [z.start_s for z in tr.zooms()]
    assert starts == sorted(starts)


def test_the_tracker_keeps_a_few_windows_whatever_the_drive_length():
    """Memory flat in the drive's length: after a million samples the tracker holds at most
    the ring and one window per event."""
    rate, width = 100.0, 4.0
    tr = ZoomTracker(SPECS, rate, width)
    rng = np.random.default_rng(0)
    for k in range(100):
        n = 10_000
        t = (k * n + np.arange(n)) / rate
        rows = rng.normal(size=(n, 2))
        tr.add(t, rows, {"first": (rows[:, 1] > 4.5).astype(float), "peak": np.abs(rows[:, 0]), "late": np.zeros(n)})
    half = int(0.5 * width * rate)
    held = tr._hist_t.size + sum(sum(a.shape[0] for a in c.t) for c in tr._caps.values())
    assert held <= half + len(SPECS) * (2 * half + 1)


def test_zooms_only_beyond_the_chosen_length():
    t = np.arange(0, 60.0, 0.01)
    rows = np.column_stack([np.sin(t), np.cos(t)])
    spec = [EventSpec("peak", "peak", "max")]
    score = lambda raw, filt: {"peak": np.abs(raw[:, 0])}  # noqa: E731
    short = reduce_arrays(t, rows, 100.0, FigureStyle(zoom_beyond_s=90.0), specs=spec, score_fn=score).finish()
    long = reduce_arrays(t, rows, 100.0, FigureStyle(zoom_beyond_s=30.0), specs=spec, score_fn=score).finish()
    assert short.zooms == [] and len(short.events) == 1
    assert len(long.zooms) == 1 and long.zooms[0].events[0].time_s == pytest.approx(t[np.argmax(np.abs(rows[:, 0]))])


def test_reducer_filtered_columns_are_appended_and_the_raw_kept():
    rng = np.random.default_rng(5)
    t = np.arange(2000) / 100.0
    x = rng.normal(size=(2000, 3))
    red = OverviewReducer(2000, 100.0, FigureStyle(lowpass_hz=2.0), filtered=(1,))
    for a in range(0, 2000, 700):
        red.add(t[a:a + 700], x[a:a + 700])
    data = red.finish()
    n = samples_for_cutoff(2.0, 100.0)
    # 2000 samples < twice the 1102 pixel columns at 120 dpi: a bucket of one row, every row kept
    np.testing.assert_array_equal(data.rows[:, :3], x)
    np.testing.assert_allclose(data.rows[:, data.col(1)], centred_lowpass(x[:, 1], n), atol=1e-12)
    assert data.col(0) == 0 and data.lowpass.on and "2 Hz" in data.lowpass.note()


def test_coinciding_configurations_are_grouped():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(500, 3))
    series = {"p": a, "q": a.copy(), "r": a + 0.01, "s": a + 2e-4}
    groups = coinciding_groups(["p", "q", "r", "s"], series, 1e-3)
    assert groups == [["p", "q", "s"], ["r"]]
    assert max_abs_difference(a, a + 0.01) == pytest.approx(0.01)


def test_violation_codes_name_the_first_limit_left():
    from mca_cli.config.defaults import geometry_path
    from mca_cli.config.geometry import load_geometry
    from mca_cli.render.figuredata import violation_flags

    g = load_geometry(geometry_path())
    mid = g.mid_length_m
    lengths = np.full((4, 6), mid)
    vel = np.zeros((4, 6))
    lengths[1, 3] = g.max_length_m + 1e-3                  # l4 out of stroke
    vel[2, 4] = -1.1 * g.max_velocity_mps                 # l5 too fast
    lengths[3, 5], vel[3, 0] = g.min_length_m - 1e-3, 2.0  # l6 stroke wins over l1 velocity
    np.testing.assert_array_equal(violation_flags(lengths, vel, g), [0, 4, 15, 6])


# --- report.html -------------------------------------------------------------------------------

def external_references(page: str) -> list[str]:
    """Every src/href/url() of the page that is not inline data or a fragment."""
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", page)
    refs += re.findall(r"url\(\s*['\"]?([^'\")]*)", page)
    return [r for r in refs if not (r.startswith("data:") or r.startswith("#"))]


def test_markdown_tables_and_text_become_html():
    from mca_cli.render.html import markdown_to_html

    md = ("# Title\n\nA **bold** `code` line\ngoes on.\n\n- one\n- two `x|y`\n\n| a | b \\| c |\n|---|---|\n"
          "| 1 | <2> |\n| 3 | 4 |\n")
    out = markdown_to_html(md)
    assert "<h1>Title</h1>" in out
    assert "<p>A <strong>bold</strong> <code>code</code> line goes on.</p>" in out
    assert "<ul><li>one</li><li>two <code>x|y</code></li></ul>" in out
    assert "<th>b | c</th>" in out and "<td>&lt;2&gt;</td>" in out and out.count("<tr>") == 3


def test_replay_report_html_is_self_contained(tmp_path):
    out = tmp_path / "r"
    assert main(["replay", str(LAP), "--out", str(out), "-q", "--title", "Lab <3> run", "--actuator-plots"]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert external_references(page) == []
    assert "<script" not in page.lower() and "@import" not in page
    imgs = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert [base64.b64decode(i) for i in imgs] == [(out / "actuators.png").read_bytes(),
                                                   (out / "actuators_each.png").read_bytes()]
    assert "<title>Lab &lt;3&gt; run — mca replay — monza_qss_lap.csv</title>" in page
    # the report's numbers and the configuration with hashes
    rep = json.loads((out / "report.json").read_text())
    assert f"{rep['max_excursion']:.3f}" in page and "Violations per actuator" in page
    from mca_cli.config.defaults import geometry_path, map_path, washout_path
    from mca_cli.config.yamlio import file_sha256

    for p in (geometry_path(), washout_path(), map_path()):
        assert file_sha256(p) in page and p.name in page


def test_reports_in_a_format_browsers_do_not_show_embed_a_png_copy(tmp_path):
    out = tmp_path / "c"
    assert main(["compare", str(HIGHWAY), "--out", str(out), "-q", "--plot-format", "pdf"]) == 0
    assert sorted(p.name for p in out.iterdir() if p.suffix in (".pdf", ".png", ".html")) == [
        "figure5.pdf", "report.html"]
    page = (out / "report.html").read_text(encoding="utf-8")
    png = base64.b64decode(re.findall(r'src="data:image/png;base64,([^"]+)"', page)[0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and external_references(page) == []
    out2 = tmp_path / "s"
    assert main(["compare", str(HIGHWAY), "--out", str(out2), "-q", "--plot-format", "svg"]) == 0
    page = (out2 / "report.html").read_text(encoding="utf-8")
    assert "<svg" in page and "<?xml" not in page and external_references(page) == []


# --- options through the CLI ----------------------------------------------------------------------

def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_dpi_sets_the_resolution_of_every_plotting_command(tmp_path):
    """A 12-inch-wide figure is 12·dpi pixels wide: --dpi reaches every plotting command."""
    assert main(["replay", str(HIGHWAY), "--out", str(tmp_path / "r"), "-q", "--dpi", "50", "--no-html"]) == 0
    assert _png_size(tmp_path / "r" / "actuators.png")[0] == 600
    assert main(["batch", str(HIGHWAY), "--out", str(tmp_path / "b"), "-q", "-j", "1", "--dpi", "40"]) == 0
    assert _png_size(tmp_path / "b" / "comma2k19_highway" / "actuators.png")[0] == 480
    assert main(["map", "show", "--out", str(tmp_path / "m.png"), "--dpi", "30", "--title", "my map"]) == 0
    assert _png_size(tmp_path / "m.png")[0] == 13 * 30
    assert main(["replay", str(HIGHWAY), "--out", str(tmp_path / "x"), "-q", "--dpi", "5000"]) == 2


def test_display_lowpass_never_changes_a_reported_number(tmp_path):
    """Reports come from the raw signals: the display low-pass and the zooms leave them alone."""
    road = write_noisy_road_log(tmp_path / "road.csv", duration_s=120.0)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["compare", str(road), "--out", str(a), "-q", "--display-lowpass-hz", "0", "--zoom-beyond", "1000"]) == 0
    assert main(["compare", str(road), "--out", str(b), "-q", "--display-lowpass-hz", "0.7", "--zoom-beyond", "10"]) == 0
    assert json.loads((a / "comparison.json").read_text()) == json.loads((b / "comparison.json").read_text())


def test_noisy_road_log_figures_have_zooms_and_name_their_events(tmp_path):
    """On a noisy road log longer than --zoom-beyond, the events' zooms are drawn: checked
    through the figure data the plots are drawn from (the PNGs themselves are looked at by
    eye, docs/plots.md)."""
    from mca_cli.commands import pipeline
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive
    from mca_cli.render import timeplots
    from mca_cli.render.figuredata import figure5_data

    road = write_noisy_road_log(tmp_path / "road.csv", duration_s=150.0)
    setup = load_setup()
    drive = load_drive(road, None, setup.washout.rate_hz)
    classical = pipeline.run(setup, drive, adaptive=False, start=(1.0, 1.0))
    adaptive = pipeline.run(setup, drive, adaptive=True)
    style = FigureStyle(zoom_beyond_s=60.0)
    data = figure5_data(drive.time_s, 100.0, classical.block, adaptive.block, setup.geometry, 0, 1.0, style,
                        mode=setup.washout.adaptive.mode)
    keys = {e.key for z in data.zooms for e in z.events}
    assert setup.washout.adaptive.mode == "restore" and {"largest_excursion", "lowered"} <= keys
    lowered = next(e for e in data.events if e.key == "lowered")
    assert lowered.time_s == drive.time_s[np.argmax(adaptive.block.scale < 1.0 - 0.005)]   # visibly lowered
    assert not data.extra["identical"]
    timeplots.plot_figure5(tmp_path / "f5.png", data, trigger=0.6, actuator=1, title="t", style=style)
    assert (tmp_path / "f5.png").stat().st_size > 20_000


def test_the_python_api_checks_the_figure_options(tmp_path):
    """The figure options are checked as the CLI does (one clear InputError naming the option)
    when the Python API's FigureStyle is made, before any work."""
    from mca_cli.commands.options import FigureStyle
    from mca_cli.errors import InputError

    for kw, option in (({"dpi": 5000}, "--dpi"), ({"dpi": 1.5}, "--dpi"), ({"lowpass_hz": -1.0},
                       "--display-lowpass-hz"), ({"zoom_beyond_s": float("nan")}, "--zoom-beyond")):
        with pytest.raises(InputError, match=option):
            FigureStyle(**kw)
    assert FigureStyle(title="  ").title is None and FigureStyle(title=" Lab ").title == "Lab"


def test_omct_writes_report_html_and_takes_dpi_and_title(tmp_path):
    out = tmp_path / "o"
    assert main(["omct", "--out", str(out), "-q", "--algorithm", "classical", "--dpi", "40", "--title", "Lab 3"]) == 0
    assert _png_size(out / "omct.png")[0] == 19 * 40   # the Bode figure is 19 in wide
    page = (out / "report.html").read_text(encoding="utf-8")
    assert external_references(page) == [] and "<script" not in page.lower()
    png = base64.b64decode(re.findall(r'src="data:image/png;base64,([^"]+)"', page)[0])
    assert png == (out / "omct.png").read_bytes()
    assert "<title>Lab 3 — mca omct</title>" in page and "Configuration used" in page


def test_nearly_coinciding_configurations_are_named_once():
    from mca_cli.render.figuredata import near_groups

    rng = np.random.default_rng(2)
    a = rng.normal(size=(2000, 3))
    series = {"p": a, "q": a + 0.02 * rng.normal(size=a.shape), "r": a + 1.0}
    near = near_groups([["p"], ["q"], ["r"]], series, 0.05)
    d = series["p"] - series["q"]
    assert set(near) == {"p"} and near["p"][0] == "q"
    assert near["p"][1] == pytest.approx(np.sqrt(np.mean(d ** 2))) and near["p"][2] == pytest.approx(np.abs(d).max())


def test_the_plot_process_yields_the_cores_to_a_kernel_compile():
    """On a first command (the kernel compiling in a second process) the plot process runs
    at a higher niceness; otherwise at the command's own."""
    import os

    from mca_cli.render.plot_process import BEHIND_COMPILE_NICE, PlotProcess

    own = os.nice(0)
    for behind, expected in ((False, own), (True, min(own + BEHIND_COMPILE_NICE, 19))):
        proc = PlotProcess(behind_compile=behind)
        try:
            for _ in range(200):   # until its first statement has run (it then imports matplotlib)
                nice = int(open(f"/proc/{proc._proc.pid}/stat").read().rsplit(")", 1)[1].split()[16])
                if nice == expected:
                    break
                time.sleep(0.01)
            assert nice == expected, (behind, nice, expected)
        finally:
            proc.close()


def test_a_plot_process_started_first_yields_once_a_compile_starts():
    """`yield_to_compile` raises a running plot process's niceness (the CLI starts it before it
    knows whether the kernel must be compiled)."""
    import os

    from mca_cli.render.plot_process import BEHIND_COMPILE_NICE, PlotProcess

    own = os.nice(0)
    proc = PlotProcess()
    try:
        proc.yield_to_compile()
        nice = int(open(f"/proc/{proc._proc.pid}/stat").read().rsplit(")", 1)[1].split()[16])
        assert nice == min(own + BEHIND_COMPILE_NICE, 19)
    finally:
        proc.close()
    proc.yield_to_compile()   # on an ended process: nothing to do, no error


def _counted_plot_processes(monkeypatch) -> list:
    """Every PlotProcess started from now on (the head start's and any other)."""
    from mca_cli.render import plot_process

    started = []
    init = plot_process.PlotProcess.__init__

    def counting(self, *a, **kw):
        init(self, *a, **kw)
        started.append(self)

    monkeypatch.setattr(plot_process.PlotProcess, "__init__", counting)
    return started


def test_the_cli_starts_one_plot_process_before_the_command_and_the_replay_uses_it(tmp_path, monkeypatch):
    from mca_cli.commands import head_start

    started = _counted_plot_processes(monkeypatch)
    drive = HIGHWAY
    assert main(["replay", str(drive), "--out", str(tmp_path / "out"), "-q", "--no-html"]) == 0
    assert len(started) == 1 and (tmp_path / "out" / "actuators.png").stat().st_size > 10_000
    assert started[0]._proc.poll() is not None and head_start.take() is None
    started.clear()
    assert main(["replay", str(drive), "--out", str(tmp_path / "none"), "-q", "--no-plots"]) == 0
    assert started == [] and not (tmp_path / "none" / "actuators.png").exists()


def test_a_refused_command_leaves_no_plot_process_behind(tmp_path, monkeypatch):
    """The plot process is started before the options and the configuration are checked: a
    command refused then (exit 2) ends it."""
    from mca_cli.commands import head_start

    started = _counted_plot_processes(monkeypatch)
    drive = HIGHWAY
    bad = tmp_path / "washout.yaml"
    bad.write_text("translation: {cutoff_hz: -1}\n")
    assert main(["replay", str(drive), "--out", str(tmp_path / "out"), "--washout", str(bad), "-q"]) == 2
    assert len(started) == 1 and started[0]._proc.poll() is not None
    assert head_start.take() is None and not (tmp_path / "out").exists()


def test_the_factors_events_follow_the_mode():
    """Restore and release modes lower the factor and may give it back: the figure marks "factor
    lowered" (the first sample below the start) and "factor given back" (the first sample the factor
    rises, if it does),
    found here from the trace itself; latch mode marks "factor latches" and nothing after it."""
    from mca_cli.commands import pipeline
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive
    from mca_cli.render.figuredata import replay_reducer

    for mode in ("restore", "release", "latch"):
        setup = load_setup(mode=mode)
        drive = load_drive(LAP, None, setup.washout.rate_hz)
        run = pipeline.run(setup, drive, adaptive=True)
        b = run.block
        red = replay_reducer(setup.geometry, drive.n, setup.washout.rate_hz, True, 1.0, FigureStyle(), mode=mode)
        for a in range(0, drive.n, 4000):   # in blocks: the rise is found across their edges too
            red.add(drive.time_s[a:a + 4000],
                    np.hstack([b.lengths_m, b.velocities_mps, b.scale[:, None]])[a:a + 4000])
        events = {e.key: e for e in red.finish().events}
        first_low = int(np.argmax(b.scale < 1.0 - 1e-9))
        first_visible = int(np.argmax(b.scale < 1.0 - 0.005))   # a drop one can see on the 0–1 axis
        rises = np.flatnonzero((np.diff(b.scale) > 1e-9) & (b.scale[:-1] < 1.0 - 0.005)) + 1
        if mode == "restore":
            assert rises.size, "restore gives the factor back on the lap"
        if mode != "latch":
            assert "lowered" in events and "latch" not in events and events["lowered"].label == "factor lowered"
            assert events["lowered"].time_s == drive.time_s[first_visible]
            if rises.size:
                assert events["given_back"].time_s == drive.time_s[rises[0]] > events["lowered"].time_s
                assert events["given_back"].label == "factor given back"
            else:
                assert "given_back" not in events
        else:
            assert rises.size == 0 and "given_back" not in events and "lowered" not in events
            assert events["latch"].time_s == drive.time_s[first_low] and events["latch"].label == "factor latches"


@pytest.mark.parametrize("dpi", [60, 120, 300])
def test_the_envelope_has_a_bucket_per_pixel_column_of_the_drawn_overview(tmp_path, monkeypatch, dpi):
    """The overview's envelope is sized to the axes matplotlib draws (their width in pixels at
    the figure's dpi): one min/max bucket per pixel column, at any --dpi."""
    from mca_cli.render import timeplots
    from mca_cli.render.figuredata import replay_reducer

    from mca_cli.config.loaded_setup import load_setup

    geometry = load_setup().geometry
    style = FigureStyle(dpi=dpi)
    n = 360_000   # an hour at 100 Hz
    red = replay_reducer(geometry, n, 100.0, True, 1.0, style, mode="release")
    t = np.arange(n) / 100.0
    rows = np.column_stack([np.full((n, 6), geometry.mid_length_m), np.zeros((n, 6)), np.ones(n)])
    for a in range(0, n, 65536):
        red.add(t[a:a + 65536], rows[a:a + 65536])
    data = red.finish()
    drawn = {}
    monkeypatch.setattr(timeplots, "save", lambda fig, path, style, also_png=None: drawn.update(fig=fig))
    timeplots.plot_actuators(tmp_path / "a.png", data, geometry, title="t", adaptive=True, style=style)
    fig = drawn["fig"]
    width_px = fig.axes[0].get_position().width * fig.get_figwidth() * dpi
    assert abs(style.overview_columns() - width_px) < 1.0
    buckets = data.time_s.size // 2
    assert style.overview_columns() <= buckets < 2 * style.overview_columns()


def test_compare_draws_figure5_in_the_plot_process_the_cli_started(tmp_path, monkeypatch):
    """`mca compare` takes the plot process the CLI started before its imports and draws
    Figure 5 there; the Python API's compare() starts one of its own; compare_drive without
    one (batch) draws it in process, the same file."""
    from mca_cli.commands import head_start
    from mca_cli.commands.compare import compare_drive
    from mca_cli.commands.options import TraceOptions
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive
    from mca_cli.render import plot_process

    started = _counted_plot_processes(monkeypatch)
    sent = []
    draw_many = plot_process.PlotProcess.draw_many
    monkeypatch.setattr(plot_process.PlotProcess, "draw_many",
                        lambda self, jobs: (sent.extend(fn.__name__ for fn, *_ in jobs), draw_many(self, jobs)))
    assert main(["compare", str(LAP), "--out", str(tmp_path / "cli"), "-q", "--no-html"]) == 0
    assert len(started) == 1 and sent == ["plot_figure5"] and started[0]._proc.poll() is not None
    assert head_start.take() is None
    setup = load_setup()
    compare_drive(setup, load_drive(LAP, None, setup.washout.rate_hz), tmp_path / "here",
                  options=TraceOptions(html=False))
    assert len(started) == 1   # without a plot process: drawn in this process
    assert (tmp_path / "cli" / "figure5.png").read_bytes() == (tmp_path / "here" / "figure5.png").read_bytes()
    from mca_cli.commands.compare import compare

    compare(LAP, tmp_path / "api", traces=TraceOptions(html=False))
    assert len(started) == 2 and sent == ["plot_figure5"] * 2 and started[1]._proc.poll() is not None
    assert (tmp_path / "api" / "figure5.png").read_bytes() == (tmp_path / "here" / "figure5.png").read_bytes()


def test_dollar_signs_in_a_title_or_a_file_name_are_drawn_as_written(tmp_path):
    """matplotlib reads text between two $ as maths: '$x^$' failed the whole replay after it had
    run (exit 3), and '$a$' would be drawn as an italic a."""
    import shutil

    log = tmp_path / "lap$x^$.csv"
    shutil.copy(HIGHWAY, log)
    assert main(["replay", str(log), "--out", str(tmp_path / "o"), "--title", "$x^$ and $\\b$", "-q"]) == 0
    assert main(["compare", str(log), "--out", str(tmp_path / "c"), "-q", "--no-html"]) == 0
    assert (tmp_path / "o" / "actuators.png").stat().st_size > 0 and (tmp_path / "c" / "figure5.png").exists()


def test_the_velocity_limit_is_labelled_to_three_digits(tmp_path, monkeypatch):
    """A geometry given with many digits (max_velocity 0.36927667 m/s) is labelled as the limit
    lines are annotated: to three significant digits, ±0.369."""
    from dataclasses import replace

    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.render import timeplots
    from mca_cli.render.figuredata import replay_reducer

    geometry = replace(load_setup().geometry, max_velocity_mps=0.36927667307297224)
    style = FigureStyle(dpi=40)
    n = 2000
    red = replay_reducer(geometry, n, 100.0, True, 1.0, style, mode="restore")
    red.add(np.arange(n) / 100.0, np.column_stack([np.full((n, 6), geometry.mid_length_m), np.zeros((n, 6)), np.ones(n)]))
    data = red.finish()
    drawn = {}
    monkeypatch.setattr(timeplots, "save", lambda fig, path, style, also_png=None: drawn.update(fig=fig))
    timeplots.plot_actuators(tmp_path / "a.png", data, geometry, title="t", adaptive=True, style=style)
    labels = [ax.get_ylabel() for ax in drawn["fig"].axes]
    assert "velocity [m/s]\n(limit ±0.369)" in labels, labels
