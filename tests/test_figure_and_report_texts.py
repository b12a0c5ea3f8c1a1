"""What the figures and reports say (docs/plots.md, docs/fidelity.md): each event named on the
actuator it happened on, styles that stay apart, a map's corridor where its rule puts it, the
page that leads with its numbers, undefined metrics as null, factor sentences that fit the
algorithm, the map's path limits named when they acted, sign checks whose words match their
number. Each against a value computed here."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mca_cli.analysis.fidelity import axis_metrics, fidelity
from mca_cli.analysis.replay_report import Fidelity
from mca_cli.cli import main
from mca_cli.config.scalemap import ScaleMap
from mca_cli.core.engine import Block
from mca_cli.render import timeplots
from mca_cli.render.mpl import COLOURS
from mca_cli.render.zoom import Event
from mca_cli.render.report_markdown import fidelity_table_md
from mca_cli.core.map_lookup import limit_paths

ROOT = Path(__file__).resolve().parents[1]
HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"


# --- Figure 5 and the zooms ---------------------------------------------------------------------

def test_a_zoom_event_on_another_actuator_draws_that_actuator(tmp_path):
    """Classical leaves its stroke first on actuator 2 while Figure 5 shows actuator 5: the
    figure data carries every actuator's e, and the zoom of that event holds l2's (equal to the
    excursion computed here from the lengths)."""
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.render.figuredata import figure5_data
    from mca_cli.render.overview import FigureStyle

    geom = load_setup().geometry
    n, rate = 20_000, 100.0
    t = np.arange(n) / rate
    mid, half = geom.mid_length_m, 0.5 * geom.stroke_m
    e = np.zeros((n, 6))
    e[:, 4] = 0.9 * np.sin(2 * np.pi * t / 40.0)            # l5: the largest |e| overall, inside
    e[:, 1] = np.where((t > 50.0) & (t < 51.0), 1.2, 0.1)   # l2: out of its stroke at 50 s
    lengths = mid + half * e
    z3 = np.zeros((n, 3))
    block = Block(np.zeros((n, 6)), lengths, np.zeros((n, 6)), np.ones(n), np.ones(n), np.zeros(n), z3, z3)
    style = FigureStyle(dpi=40, zoom_beyond_s=60.0)
    data = figure5_data(t, rate, block, block, geom, 4, 1.0, style, mode="latch")
    violation = next(ev for z in data.zooms for ev in z.events if ev.key == "first_violation")
    assert timeplots.event_actuator(violation) == 2
    assert timeplots.event_text(violation) == "first violation (classical): l2 stroke at 50.0 s"
    zoom = next(z for z in data.zooms if violation in z.events)
    col = data.extra["every_e_column"]
    at = np.searchsorted(t, zoom.time_s)
    assert np.allclose(zoom.rows[:, col + 1], e[at, 1], atol=1e-12)       # classical l2
    assert np.allclose(zoom.rows[:, col + 6 + 1], e[at, 1], atol=1e-12)   # adaptive l2
    timeplots.plot_figure5(tmp_path / "f5.png", data, trigger=0.7, actuator=5, title="t", style=style)
    assert (tmp_path / "f5.png").stat().st_size > 5_000


def test_event_lines_and_configurations_keep_distinct_styles():
    """No two events share a colour or a dash, none has an actuator's colour; the zoom window is
    grey (a red span over it stays red, not orange); each study configuration has its own colour,
    dash and marker."""
    from matplotlib.colors import to_rgb

    # "lowered" is the latch in release and restore modes: never in one figure with it, drawn alike
    assert timeplots.EVENT_STYLES["lowered"][:2] == timeplots.EVENT_STYLES["latch"][:2]
    events = [style for key, style in timeplots.EVENT_STYLES.items() if key != "lowered"]
    colours = [to_rgb(c) for c, _, _ in events]
    assert len(set(colours)) == len(colours) and len({str(d) for _, d, _ in events}) == len(events)
    assert not set(colours) & {to_rgb(c) for c in COLOURS}
    assert len({name for _, _, name in events}) == len(events)
    r, g, b = to_rgb(timeplots.WINDOW_FILL)
    assert r == g == b
    styles = [timeplots.config_style(name, k) for k, name in enumerate(timeplots.CONFIG_STYLES)]
    for key in ("color", "marker"):
        assert len({str(s[key]) for s in styles}) == len(styles), key
    assert len({str(s["markevery"]) for s in styles}) == len(styles)


def test_close_events_get_their_names_on_separate_rows(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_xlim(0, 10)
    for k, key in enumerate(("latch", "first_violation")):
        timeplots._event_line(ax, Event(key, key, 5.0 + 0.1 * k, 1.0), tag_row=k)
    tags = [(t.get_text().strip(), t.get_position()[1]) for t in ax.texts]
    assert [n for n, _ in tags] == ["latch", "1st violation"] and tags[0][1] > tags[1][1]
    plt.close(fig)


@pytest.mark.parametrize("width_in", [2.5, 4.0, 12.0])
def test_an_events_name_stays_inside_its_zoom(width_in):
    """Drawn, each event's name lies within its axes (it goes left of its line where the room to
    the right edge is too small for it), whatever the zoom's width."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for t in (0.2, 5.0, 8.5, 9.3, 9.9):
        fig, ax = plt.subplots(figsize=(width_in, 2.0))
        ax.set_xlim(0, 10)
        timeplots._event_line(ax, Event("largest_cue_error", "largest cue error", t, 1.0), tag_row=0)
        fig.canvas.draw()
        box, frame = ax.texts[0].get_window_extent(), ax.get_window_extent()
        assert frame.x0 - 0.5 <= box.x0 and box.x1 <= frame.x1 + 0.5, (width_in, t)
        plt.close(fig)


# --- OMCT ----------------------------------------------------------------------------------------

def _run(label, gains, phases):
    from mca_cli.analysis.omct import OmctResult, OmctRun, TESTS

    test = TESTS["surge"]
    res = OmctResult(test, 1.0, [0.1, 1.0], gain=list(gains), phase_deg=list(phases))
    return OmctRun(label, "x", None, 1.0, 0.0, {}, {"surge": res})


def test_omct_legend_names_a_run_nearly_equal_to_another():
    from mca_cli.render.bode import legend_label

    a = _run("classical", [0.5, 0.2], [-3.7, 179.9])
    same = _run("adaptive", [0.5, 0.2], [-3.7, 179.9])
    near = _run("adaptive", [0.5 * 1.004, 0.2], [-3.7, -179.6])   # 0.4 % and 0.5° (across ±180°)
    far = _run("adaptive", [0.5 * 1.05, 0.2], [-3.7, 179.9])
    assert legend_label([a, same], 1) == "adaptive (= classical)"
    label = legend_label([a, near], 1)
    assert label.startswith("adaptive (≈ classical: gain within 0.4 %") and "phase within 0.5°" in label
    assert legend_label([a, far], 1) == "adaptive"


# --- map show ------------------------------------------------------------------------------------

def _ruled_map(trigger=0.7, c=0.12, slope=3.0):
    """A map by the rule of docs/algorithm.md: 1 while e + c·v² (v toward the limit, v > 0) stays
    below trigger, falling linearly beyond; the velocity limit ±1 at the floor (a wall)."""
    ex = np.linspace(0.0, 1.0, 41)
    vel = np.linspace(-1.0, 1.0, 41)
    e, v = np.meshgrid(ex, vel, indexing="ij")
    pred = e + c * np.clip(v, 0.0, None) ** 2
    scale = np.clip(1.0 - slope * (pred - trigger), 0.1, 1.0)
    scale[:, [0, -1]] = 0.1
    return ScaleMap("ruled", ex, vel, scale, np.clip(scale + 0.2, 0.4, 1.0))


def test_map_corridor_is_where_the_rule_puts_it_not_a_staircase():
    from mca_cli.render.map_plot import corridor_curve, inner_columns

    smap = _ruled_map()
    e_c, v = corridor_curve(smap)
    inner = inner_columns(smap)
    assert not inner[0] and not inner[-1] and inner[1:-1].all()
    want = 0.7 - 0.12 * np.clip(v, 0.0, None) ** 2
    assert np.allclose(e_c[inner], want[inner], atol=1e-9)


def test_the_corridor_steps_down_at_the_velocity_trigger():
    """Beyond the velocity trigger the factor is below 1 at every excursion, and the interpolated
    map between that column and the last one below the trigger too: the corridor drawn runs along
    the trigger's velocity down to |e| = 0, not diagonally to the next column (the shipped map:
    velocity trigger 0.75, corridor at 0.63 there), and ends there: beyond it the axis |e| = 0 is no
    edge of the region at 1."""
    from mca_cli.config import defaults
    from mca_cli.config.scalemap import load_map
    from mca_cli.core.map_lookup import lookup
    from mca_cli.render.map_plot import corridor_curve, corridor_line

    smap = load_map(defaults.map_path())
    e, v = corridor_line(*corridor_curve(smap), 0.0)
    k = int(np.flatnonzero(np.isclose(v, 0.75))[0])
    assert e[k] > 0.5 and (e[k + 1], v[k + 1]) == (0.0, 0.75) and k + 2 == e.size
    # the map itself: below 1 just above 0.75 at any excursion under the corridor, 1 just below
    es = np.linspace(0.0, e[k] - 0.01, 50)
    assert (lookup(smap, es, np.full_like(es, 0.751))[0] < 1.0).all()
    assert (lookup(smap, es, np.full_like(es, 0.749))[0] == 1.0).all()
    # and on the side away from the limit the same at -0.75
    j = int(np.flatnonzero(np.isclose(v, -0.75) & (e > 0.5))[0])
    assert (e[j - 1], v[j - 1]) == (0.0, -0.75) and j - 1 == 0 and np.isfinite(e).all()


def test_map_show_draws_inside_the_velocity_limit_and_says_so(tmp_path):
    from mca_cli.render.map_plot import _edge_note, inner_columns, plot_map

    smap = _ruled_map()
    note = _edge_note(smap, inner_columns(smap))
    assert note == ("Shown: |v/v_max| ≤ 0.95. At the velocity limit |v/v_max| = 1 the map holds scale 0.10, "
                    "filter factor 0.40 (its floor).")
    plot_map(tmp_path / "m.png", smap, dpi=40, title="t")
    assert (tmp_path / "m.png").stat().st_size > 5_000


# --- report.html ---------------------------------------------------------------------------------

def test_report_html_leads_with_the_numbers_then_named_figures(tmp_path):
    from mca_cli.render.html import Figure, report_html

    png = tmp_path / "figure5.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"0" * 5000)
    md = "# t\n\nsummary line\n\n## Totals\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    page = report_html("t", md, [Figure("actuator 3's excursion (as the paper's Figure 5)", png)], [])
    assert page.index("summary line") < page.index('href="#fig-figure5"') < page.index("<table") \
        < page.index('<figure id="fig-figure5">')
    assert "<h3><a href=\"#fig-figure5\">figure5.png</a></h3>" in page
    assert "Figure 1:" not in page


# --- fidelity: undefined metrics -----------------------------------------------------------------

def test_a_cue_below_its_threshold_has_no_correlation_gain_or_delay():
    rate, n = 100.0, 4000
    t = np.arange(n) / rate
    veh = 0.5 * np.sin(0.5 * t)
    rng = np.random.default_rng(1)
    faint = 0.01 * veh + 0.001 * rng.normal(size=n)     # peak 0.008: below a 0.17 threshold
    m = axis_metrics(veh, faint, rate, 0.17)
    assert m["pearson"] is None and m["gain"] is None and m["delay_s"] is None
    assert m["rmse"] == pytest.approx(np.sqrt(np.mean((faint - veh) ** 2)))
    full = axis_metrics(veh, 0.5 * veh, rate, 0.17)
    assert full["pearson"] == pytest.approx(1.0) and full["gain"] == pytest.approx(0.5) and full["delay_s"] == 0.0


def test_no_delay_where_no_lag_correlates_at_half_or_more():
    rate = 100.0
    veh = np.linspace(-2.0, 2.0, 3000)           # monotone: ρ[k] = −1 against −veh at every lag
    m = axis_metrics(veh, -veh, rate, 0.1)
    assert m["pearson"] == pytest.approx(-1.0) and m["delay_s"] is None
    # above threshold both, but the simulator follows the vehicle only weakly at any lag
    rng = np.random.default_rng(3)
    noise = np.convolve(rng.normal(size=3000), np.ones(50) / 50, mode="same") * 10
    weak = 0.2 * veh + noise
    r = np.corrcoef(weak, veh)[0, 1]
    w = axis_metrics(veh, weak, rate, 0.1)
    assert abs(w["pearson"] - r) < 1e-9 and abs(r) < 0.5 and w["delay_s"] is None
    assert axis_metrics(veh, np.roll(veh, 30) + 0.1 * noise, rate, 0.1)["delay_s"] == pytest.approx(0.30)


def test_fidelity_table_writes_a_dash_and_says_why():
    rate, n = 100.0, 3000
    t = np.arange(n) / rate
    f = np.c_[np.sin(t), np.cos(t), 9.80665 + 0.5 * np.sin(2 * t)]
    w = np.c_[0.2 * np.sin(t), 0.2 * np.cos(t), 0.3 * np.sin(0.7 * t)]
    sim_w = w.copy()
    sim_w[:, 2] *= 0.01                            # yaw: far below 2.6 deg/s
    fid = fidelity(f, w, f, sim_w, rate)
    assert fid["angular_rate"]["z"]["delay_s"] is None and fid["angular_rate"]["x"]["delay_s"] == 0.0
    json.dumps(fid)
    md = fidelity_table_md(Fidelity.from_json(fid))
    z_row = next(r for r in md.split("**Angular rate**")[1].splitlines() if r.startswith("| z |"))
    assert [c.strip() for c in z_row.split("|")[3:6]] == ["–", "–", "–"]
    assert "–: undefined (docs/fidelity.md)" in md


# --- factors and the map's path limits -----------------------------------------------------------

def test_report_factor_sentences_fit_each_algorithm_and_name_the_path_limits(tmp_path, capsys):
    """The highway: adaptive's factors stay at 1, yet the map's path limits act; report.md says
    so with the samples of each, counted here by the rule of analysis/path_limits.py; the counts
    are zero exactly where adaptive and classical move the same."""
    from mca_cli.commands.pipeline import run
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive

    out = {}
    for alg in ("adaptive", "classical"):
        assert main(["replay", str(HIGHWAY), "--algorithm", alg, "--out", str(tmp_path / alg), "--no-plots",
                     "--no-html"]) == 0
        out[alg] = capsys.readouterr().out
    rep = json.loads((tmp_path / "adaptive" / "report.json").read_text())
    md = (tmp_path / "adaptive" / "report.md").read_text()
    setup = load_setup()
    drive = load_drive(HIGHWAY, None, setup.washout.rate_hz)
    own, path = setup.washout.translation, limit_paths(setup.map, setup.washout).translation
    u = own.scale[0] * drive.accel_mps2[:, 0]
    soft = lambda x, lim: np.abs(x) / np.sqrt(1 + (x / lim) ** 2)  # noqa: E731
    want_x = int(np.sum(soft(u, path.limit_mps2[0]) < 0.98 * soft(u, own.limit_mps2[0])))
    assert rep["scale_final"] == 1.0 and rep["path_limits_acted"]["translation soft limit x"] == want_x > 0
    assert f"translation soft limit x on {want_x} samples" in md and "is not classical's" in md
    assert "the map never lowered the factors" in md and "rose again" not in md   # its scale stayed at 1
    a = run(setup, drive, adaptive=True)
    c = run(setup, drive, adaptive=False, start=(1.0, 1.0))
    assert np.max(np.abs(a.block.lengths_m - c.block.lengths_m)) > 1e-6
    assert "adaptive (restore mode), 6000 samples" in out["adaptive"]
    assert "final scale 1.000 (lowest 1.000, given back 0×), path limits acted" in out["adaptive"]
    assert rep["adaptive"] == {"mode": "restore", "scale_rises": 0, "scale_last": 1.0} and "Mode restore" in md
    cl = (tmp_path / "classical" / "report.md").read_text()
    assert "Fixed factors (no adaptation): scale 1.000, filter 1.000." in cl and "latched" not in cl
    assert "scale" not in out["classical"].split("velocity violations")[1]
    assert "path_limits_acted" not in json.loads((tmp_path / "classical" / "report.json").read_text())


def test_optimal_report_names_no_factor():
    from mca_cli.render.report_markdown import factor_sentence

    rep = SimpleNamespace(algorithm="optimal", scale_final=1.0, filter_factor_final=1.0)
    assert factor_sentence(rep) == "The optimal cueing runs no washout: it has no scale or filter factor."
    rep = SimpleNamespace(algorithm="mpc", scale_final=1.0, filter_factor_final=1.0)
    assert factor_sentence(rep) == "The model-predictive cueing runs no washout: it has no scale or filter factor."


# --- mca check's sign checks ---------------------------------------------------------------------

@pytest.mark.parametrize("r, words", [(0.93, "consistent"), (0.387, "weak"), (-0.2, "weak"),
                                      (-0.8, "strongly negative"), (None, "undefined")])
def test_sign_check_words_match_the_number(r, words):
    from mca_cli.commands.check import sign_verdict

    text = sign_verdict(r, "ay follows v*wz", "one of ay, wz has the wrong sign")
    assert text.startswith(words)
    assert ("wrong sign" in text) == (words == "strongly negative")


def test_check_prints_one_verdict_per_sign_check(tmp_path):
    from mca_cli.commands.check import CheckResult

    res = CheckResult("x.csv", 10, 1.0, 10.0, 0.1, 0.1, 0.0, 100.0, None, corr_ay_vwz=0.387, corr_ax_dvdt=0.95)
    text = res.text()
    line = next(ln for ln in text.splitlines() if "corr(ay, v*wz)" in ln)
    assert re.search(r"= \+0\.387: weak", line) and "strongly" not in line
    assert "corr(ax, dv/dt) = +0.950: consistent" in text


# --- a geometry off mid-stroke at neutral -----------------------------------------------------------

GEOMETRY = """\
name: hand
base_joints: {radius: 1.0, angles_deg: [0, 60, 120, 180, 240, 300], z: 0.0}
platform_joints: {radius: 0.6, angles_deg: [0, 60, 120, 180, 240, 300], z: 0.0}
neutral_height: 0.8
actuator: {min_length: 1.05, max_length: 1.45, max_velocity: 0.5}
"""


def test_an_unreachable_neutral_pose_gives_the_mid_stroke_height(tmp_path, capsys):
    """Joints straight above each other 0.4 m apart horizontally: every leg is √(0.4² + h²),
    at mid-stroke 1.25 m for h = √(1.25² − 0.4²) = 1.18427 m (by hand)."""
    path = tmp_path / "g.yaml"
    path.write_text(GEOMETRY)
    assert main(["workspace", "--geometry", str(path), "--out", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err
    assert "leg 1 is 0.8944 m" in err and "neutral_height 1.1843 m puts the legs at mid-stroke (1.25 m)" in err
    assert f"{np.sqrt(1.25 ** 2 - 0.4 ** 2):.4f}" == "1.1843"


def test_the_mid_stroke_height_balances_the_longest_and_shortest_leg():
    """Random hexapods: at the height found, the longest leg is as far above mid-stroke as the
    shortest is below (the smallest largest |deviation|, checked against a scan of heights)."""
    from mca_cli.config.geometry import mid_stroke_height_m

    rng = np.random.default_rng(8)
    for _ in range(40):
        base = np.c_[rng.uniform(-1.2, 1.2, (6, 2)), rng.uniform(-0.1, 0.1, 6)]
        plat = np.c_[rng.uniform(-0.7, 0.7, (6, 2)), rng.uniform(-0.2, 0.0, 6)]
        mid = rng.uniform(1.0, 2.0)
        h = mid_stroke_height_m(base, plat, mid)
        d = plat - base
        if np.any(np.hypot(d[:, 0], d[:, 1]) >= mid):
            assert h is None
            continue
        ll = np.hypot(np.hypot(d[:, 0], d[:, 1]), d[:, 2] + h)
        assert ll.max() - mid == pytest.approx(mid - ll.min(), abs=1e-9)
        scan = np.linspace(max(-d[:, 2].max(), 0.0), 3.0, 30001)
        worst = np.abs(np.hypot(np.hypot(d[:, 0], d[:, 1])[None, :], d[None, :, 2] + scan[:, None]) - mid).max(axis=1)
        assert np.max(np.abs(ll - mid)) <= worst.min() + 1e-4


def test_map_generate_summary_writes_each_kind_of_number_one_way():
    from mca_cli.commands.map import generate_summary

    d = {"tilt_angle_limit_deg": 9.7712, "scale_floor": 0.0912, "trigger": 0.7, "full": 1.0,
         "velocity_trigger": 0.95, "battery_max_excursion": 0.9051, "battery_max_velocity_ratio": 0.9}
    text = generate_summary("m", d)
    assert "trigger |e| 0.700 (full 1.000)" in text and "velocity trigger |v|/v_max 0.950" in text
    numbers = re.findall(r"(?<![\w.])\d+\.\d+", text.replace("9.77°", ""))
    assert numbers and all(len(x.split(".")[1]) == 3 for x in numbers), numbers
    from mca_cli.config.loaded_setup import load_setup

    shipped = load_setup().map   # it reads the exit's reach, and its line says so
    assert "(full 1.000; each leg's |e| or its exit's reach)" in generate_summary("m", d, shipped)


def test_compare_and_replay_name_one_final_scale(tmp_path, capsys):
    """`mca compare` and `mca replay` of one drive print the adaptive factor the same way: the one
    applied at the last sample (the trace's last scale), with the lowest and the rises; compare.md
    labels its number as the target the applied factor follows."""
    import pandas as pd

    monza = ROOT / "sample_drives" / "monza_qss_lap.csv"
    assert main(["compare", str(monza), "--out", str(tmp_path / "c"), "--no-plots", "--no-html"]) == 0
    compared = capsys.readouterr().out
    assert main(["replay", str(monza), "--out", str(tmp_path / "r"), "--no-plots", "--no-html"]) == 0
    replayed = capsys.readouterr().out
    scale = pd.read_csv(tmp_path / "c" / "adaptive_traces.csv")["scale"]
    rises = int(np.count_nonzero((np.diff(scale) > 0) & ~(np.diff(np.r_[scale[0], scale[:-1]]) > 0)))
    note = f"final scale {scale.iloc[-1]:.3f} (lowest {scale.min():.3f}, given back {rises}×)"
    assert note in compared and note in replayed, (note, compared, replayed)
    md = (tmp_path / "c" / "comparison.md").read_text()
    assert "| final scale factor, target [-] |" in md
    assert "Classical left the actuators' limits: its cue fidelity is that of motion" in md   # adaptive keeps them
    rows = json.loads((tmp_path / "c" / "comparison.json").read_text())["rows"]
    acc = json.loads((tmp_path / "r" / "report.json").read_text())["leg_acceleration"]["max_mps2"]
    assert rows["adaptive"]["max_leg_acceleration_mps2"] == acc > 0   # the replay's own
    assert f"| largest leg acceleration [m/s²] (between samples) | {rows['classical']['max_leg_acceleration_mps2']:.2f} |" in md
    applied = next(line for line in md.splitlines() if line.startswith("| scale factor applied at the end [-] |"))
    assert f"| {scale.iloc[-1]:.3f} |" in applied   # the adaptive column: the trace's last scale


def test_a_run_is_named_with_what_sets_it_apart():
    """The line, report and plot title of a run say what sets it apart from a fresh one: the
    run-in factors an adaptive run starts from, the preview of an mpc run (both were titled as
    the plain run: 'adaptive (restore mode)', 'mpc')."""
    from mca_cli.commands.common import algorithm_label
    from mca_cli.config.latched import Latched
    from mca_cli.config.loaded_setup import load_setup, with_preview

    setup = load_setup()
    assert algorithm_label("adaptive", setup) == "adaptive (restore mode)"
    assert algorithm_label("mpc", setup) == "mpc (causal)"
    ran_in = replace(setup, latched=Latched(0.448, 0.629, "generic-hexapod", "", "", "", ()))
    assert algorithm_label("adaptive", ran_in) == "adaptive (restore mode, from run-in factors 0.448 / 0.629)"
    assert algorithm_label("classical", ran_in) == "classical from latched factors (scale 0.448)"
    previewed = replace(setup, washout=with_preview(setup.washout, 1.5, 2.0))
    assert algorithm_label("mpc", previewed) == "mpc (preview 1.5 s, its error 2 m/s² per s)"


@pytest.mark.parametrize("entries, height_in", [(1, 4.0), (3, 2.5), (5, 3.5)])
def test_a_zoom_legend_sits_below_the_curves(entries, height_in):
    """legend_below puts the legend on a band under the lowest curve: its drawn box (by the
    renderer, not the band's own estimate) ends below every line's smallest value."""
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = Figure(figsize=(6.0, height_in))
    FigureCanvasAgg(fig)
    ax = fig.add_axes([0.1, 0.1, 0.8, 0.8])
    t = np.linspace(0.0, 10.0, 200)
    for k in range(entries):
        ax.plot(t, -1.3 + 0.1 * k + 0.5 * np.sin(t) ** 2, label=f"curve {k}")
    timeplots.legend_below(ax, -1.3, 1.3, fontsize=7)
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent().transformed(ax.transData.inverted())
    assert box.y1 < -1.3 and box.y0 >= ax.get_ylim()[0]
    assert min(ax.get_yticks()) >= -1.3
