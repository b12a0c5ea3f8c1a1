"""`mca omct`: the frequency-response test against transfer functions built here, independently,
from the washout YAML with scipy.signal (continuous, and their bilinear discretisation), on the
shipped setup and on a seeded family of washouts and a smaller hexapod; adaptive against
classical; the describing function at large amplitudes; the command's files and errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from mca_cli.config import defaults
from mca_cli.analysis.omct import (FREQUENCIES_RADPS, TESTS, Cues, SineInput, active_limits, fit_sinusoid, linear_amplitudes, principal_phase_deg,
                                   run_omct, soft_limit_acting_ratio, soft_limit_gain, washout_response, wrap_deg)
from mca_cli.cli import main
from mca_cli.commands.omct import RunSpec, engine_responder, run, omct_amplitudes
from mca_cli.config.geometry import load_geometry
from mca_cli.config.scalemap import generate_map
from mca_cli.config.loaded_setup import load_setup
from mca_cli.config.washout import RotationParams, TiltParams, TranslationParams, WashoutConfig
from mca_cli.core.map_lookup import limit_paths, tilt_room_on

ROOT = Path(__file__).resolve().parents[1]
G = 9.80665


# --- an independent model: the washout YAML read here, transfer functions by scipy ---------

def model_from_yaml(path: Path) -> dict[str, list[tuple[float, list]]]:
    """Each test's transfer function from the raw YAML (docs/algorithm.md), as a sum of terms
    gain·Π factors, each factor a low-order (numerator, denominator) in s, so that scipy's
    bilinear transform stays well conditioned factor by factor."""
    cfg = yaml.safe_load(Path(path).read_text())
    tr, ti, ro = cfg["translation"], cfg["tilt"], cfg["rotation"]
    two_pi = 2 * math.pi
    wt, zt, wb = two_pi * tr["cutoff_hz"], tr["damping"], two_pi * tr["first_order_cutoff_hz"]
    wk, zk = two_pi * ti["cutoff_hz"], ti["damping"]
    wr, zr = two_pi * ro["cutoff_hz"], ro["damping"]
    hp_t = [([1, 0, 0], [1, 2 * zt * wt, wt * wt]), ([1, 0], [1, wb])]
    lp_k = [([wk * wk], [1, 2 * zk * wk, wk * wk])]
    hp_r = [([1, 0, 0], [1, 2 * zr * wr, wr * wr])]
    integral = [([1], [1, 0])]
    st, sk, sr = tr["scale"], ti["scale"], ro["scale"]
    return {
        "surge": [(st[0], hp_t), (sk[0], lp_k)], "sway": [(st[1], hp_t), (sk[1], lp_k)], "heave": [(st[2], hp_t)],
        "roll": [(sr[0], hp_r)], "pitch": [(sr[1], hp_r)], "yaw": [(sr[2], hp_r)],
        "surge_to_pitch": [(-sk[0] / G, lp_k)], "sway_to_roll": [(sk[1] / G, lp_k)],
        "pitch_to_surge": [(-G * sr[1], hp_r + integral)], "roll_to_sway": [(G * sr[0], hp_r + integral)],
    }


def continuous(terms, w):
    w = np.asarray(w, dtype=float)
    return sum(k * np.prod([signal.freqs(b, a, worN=w)[1] for b, a in factors], axis=0) for k, factors in terms)


def bilinear(terms, w, rate_hz):
    w = np.asarray(w, dtype=float) / rate_hz
    return sum(k * np.prod([signal.freqz(*signal.bilinear(b, a, fs=rate_hz), worN=w)[1] for b, a in factors], axis=0)
               for k, factors in terms)


def deviation(res, h):
    """(largest relative gain error, largest phase error [deg]) of a OmctResult against h."""
    g = np.asarray(res.gain)
    return (float(np.max(np.abs(g / np.abs(h) - 1.0))),
            float(np.max(np.abs(wrap_deg(np.asarray(res.phase_deg) - np.degrees(np.angle(h)))))))


@pytest.fixture(scope="module")
def shipped():
    return load_setup()


@pytest.fixture(scope="module")
def shipped_runs(shipped):
    return run([RunSpec(shipped, "classical"), RunSpec(shipped, "adaptive")])


# --- the pieces ---------------------------------------------------------------------------

def test_frequencies_are_the_omct_set():
    assert FREQUENCIES_RADPS == (0.1, 0.158, 0.251, 0.398, 0.631, 1.0, 1.585, 2.512, 3.981, 6.31, 10.0, 15.849)


def test_fit_recovers_gain_phase_and_offset_on_any_window():
    rng = np.random.default_rng(14)
    for _ in range(200):
        w = 10 ** rng.uniform(-1.2, 1.5)
        amp, phase, offset = rng.uniform(0.01, 5), rng.uniform(-np.pi, np.pi), rng.uniform(-10, 10)
        t = rng.uniform(0, 20) + np.arange(int(rng.integers(300, 5000))) * 0.01  # not whole periods
        if t[-1] - t[0] < 2 * np.pi / w:
            continue
        p, c, rms = fit_sinusoid(t, amp * np.sin(w * t + phase) + offset, w)
        assert abs(p) == pytest.approx(amp, rel=1e-9)
        assert math.remainder(np.angle(p) - phase, 2 * np.pi) == pytest.approx(0.0, abs=1e-9)
        assert c == pytest.approx(offset, abs=1e-8) and rms < 1e-8


def test_every_phase_is_reported_in_one_wrapping():
    """(−180°, 180°] at every frequency (docs/omct.md), whatever branch a phase came on."""
    rng = np.random.default_rng(3)
    true = rng.uniform(-2000.0, 2000.0, 500)
    got = principal_phase_deg(true)
    assert np.all((got > -180.0) & (got <= 180.0))
    assert np.allclose(np.cos(np.radians(got - true)), 1.0, atol=1e-12)
    assert principal_phase_deg(np.array([180.0, -180.0, 540.0, 356.3]))[:3].tolist() == [180.0, 180.0, 180.0]
    assert principal_phase_deg(np.array([356.3]))[0] == pytest.approx(-3.7)


def test_soft_limit_acts_where_its_describing_function_loses_two_percent():
    """The describing function of u/√(1+(u/L)²) against a direct fit of the fundamental of the
    clipped sine, and the "acted" ratio where it is 0.98 (small-amplitude series 1 − 3r²/8 beside)."""
    t = np.linspace(0.0, 2 * np.pi, 20001)[:-1]
    for r in (0.05, 0.2349, 0.5, 2.0):
        y = r * np.sin(t) / np.sqrt(1.0 + (r * np.sin(t)) ** 2)
        fundamental = 2.0 * np.mean(y * np.sin(t)) / r
        assert soft_limit_gain(r) == pytest.approx(fundamental, rel=1e-9)
    assert soft_limit_gain(0.05) == pytest.approx(1 - 3 * 0.05 ** 2 / 8, abs=1e-5)
    r = soft_limit_acting_ratio()
    assert soft_limit_gain(r) == pytest.approx(0.98, abs=1e-9) and 0.2 < r < 0.25


def test_the_limit_marker_is_not_on_every_point_at_four_times_the_amplitude(shipped):
    """At 4× the linear amplitudes the soft limits bend the gains by < 2 %: only the tilt-rate
    limit of surge marks points, so the marker tells where a limit changed the response."""
    classical = run_omct(engine_responder(shipped, adaptive=False), shipped.washout, omct_amplitudes(shipped), label="",
                         algorithm="classical", amplitude_scale=4.0, tests=("surge", "heave", "roll"))
    acted = {n: [bool(a) for a in r.active_limits] for n, r in classical.tests.items()}
    assert not any(acted["heave"]) and not any(acted["roll"])
    assert 0 < sum(acted["surge"]) < len(FREQUENCIES_RADPS)
    for n, r in classical.tests.items():   # what is not marked is within 2 % of the linear gain
        quiet = ~np.array(acted[n])
        assert np.all(np.abs(np.asarray(r.gain)[quiet] / np.asarray(r.linear_gain)[quiet] - 1) < 0.02), n


def test_analytic_module_equals_scipy_from_the_yaml():
    """washout_response (from the loaded config) equals the transfer functions built here from
    the raw YAML: continuous to 1e-12, bilinear against scipy.signal.bilinear to 1e-7."""
    path = defaults.washout_path()
    polys = model_from_yaml(path)
    cfg = load_setup().washout
    w = np.logspace(-2, 2, 57)
    for name, poly in polys.items():
        assert np.allclose(washout_response(cfg, name, w), continuous(poly, w), rtol=1e-12, atol=0), name
        assert np.allclose(washout_response(cfg, name, w, discrete=True), bilinear(poly, w, cfg.rate_hz),
                           rtol=1e-7, atol=0), name


# --- the measured response ----------------------------------------------------------------

def test_classical_matches_the_washout_transfer_functions(shipped_runs, shipped):
    """The issue's criterion: within 2 % and 2° of the continuous transfer functions at every
    frequency up to a tenth of the MCA rate (all twelve at 100 Hz), for every test."""
    polys = model_from_yaml(defaults.washout_path())
    r = shipped_runs[0]
    w = np.asarray(FREQUENCIES_RADPS)
    assert np.all(w <= 2 * np.pi * shipped.washout.rate_hz / 10)
    assert set(r.tests) == set(TESTS)
    for name, res in r.tests.items():
        dg, dp = deviation(res, continuous(polys[name], w))
        assert dg < 0.02 and dp < 2.0, (name, dg, dp)
        assert not any(res.active_limits), name
    # surge, sway and yaw, the named three, much closer than that
    for name in ("surge", "sway", "yaw"):
        dg, dp = deviation(r.tests[name], continuous(polys[name], w))
        assert dg < 0.005 and dp < 0.2, (name, dg, dp)


def test_small_amplitudes_equal_the_bilinear_discretisation(shipped):
    """At 1 % of the test amplitudes (soft limits and asin linear to ~1e-7) the measurement is
    the bilinear transform of the washout to 1e-5: what is left in the 2 % check is the
    discretisation and the soft limit's 0.1 %."""
    polys = model_from_yaml(defaults.washout_path())
    amps = {k: 0.01 * v for k, v in linear_amplitudes(shipped.washout).items()}
    r = run_omct(engine_responder(shipped, adaptive=False), shipped.washout, amps, label="", algorithm="classical")
    for name, res in r.tests.items():
        dg, dp = deviation(res, bilinear(polys[name], FREQUENCIES_RADPS, shipped.washout.rate_hz))
        assert dg < 1e-5 and dp < 1e-3, (name, dg, dp)


def test_signs_follow_the_conventions(shipped_runs):
    """docs/algorithm.md: a forward specific force pitches the platform nose up (pitch < 0) and
    gravity then pushes forward; a leftward one rolls it right side down (roll > 0); a nose-down
    pitch rate gives a backward specific force (−g·sin θ)."""
    t = shipped_runs[0].tests
    in_phase = lambda name, k=0: math.cos(math.radians(t[name].phase_deg[k]))  # noqa: E731
    assert in_phase("surge") > 0.99 and in_phase("sway") > 0.99
    assert in_phase("surge_to_pitch") < -0.99 and in_phase("sway_to_roll") > 0.99
    assert t["surge_to_pitch"].gain[0] == pytest.approx(0.5 / G, rel=0.01)   # tilt scale / g
    # pitch_to_surge: −g·(scaled angle); the angle of a high-passed rate leads by 90° at low ω
    assert math.sin(math.radians(t["pitch_to_surge"].phase_deg[0])) < -0.99
    assert math.sin(math.radians(t["roll_to_sway"].phase_deg[0])) > 0.99


def test_adaptive_equals_classical_at_small_amplitudes(shipped_runs):
    classical, adaptive = shipped_runs
    for name in TESTS:
        c, a = classical.tests[name], adaptive.tests[name]
        # the shipped map's path limits narrow the soft limits the adaptive MCA runs with; the
        # amplitudes keep the input within 5 % of the narrower ones, so each soft limit bends
        # the fundamental by at most 0.1 %: equal to 0.2 % and 0.05° (measured 0.09 %, 0.04°)
        assert np.allclose(a.gain, c.gain, rtol=2e-3)
        assert np.allclose(wrap_deg(np.asarray(a.phase_deg) - np.asarray(c.phase_deg)), 0.0, atol=0.05)
        assert all(s == 1.0 for s in a.scale_min) and not any(a.active_limits)


def test_gain_falls_where_limits_act(shipped):
    """At 12x the linear amplitudes: the tilt-rate limit lowers the low-frequency surge and
    tilt gain, the soft limit the rotation and heave gain; at 30x the adaptive unit lowers the
    gain below classical's where it acts."""
    classical, = run([RunSpec(shipped, "classical", 12.0)])
    w = np.asarray(FREQUENCIES_RADPS)
    for name, band in (("surge", w <= 1.0), ("surge_to_pitch", w <= 1.0), ("roll", w > 0), ("yaw", w > 0),
                       ("heave", w > 0)):
        res = classical.tests[name]
        c, lin = np.asarray(res.gain), np.asarray(res.linear_gain)
        acted = np.array([bool(a) for a in res.active_limits]) & band
        assert acted.sum() >= 3, name
        assert np.all(c[acted] < lin[acted] * 0.99), (name, c / lin)
    assert all({"tilt_rate", "tilt_angle"} & set(a) for a, low in zip(classical.tests["surge"].active_limits, w <= 1.0)
               if low)
    # heave at 45x (pure translation, no saturated tilt): where the adaptive unit acts, it
    # lowers the gain below classical's (the map's path limits taken off, so that only the
    # high-level unit differs between the two)
    bare = replace(shipped, map=replace(shipped.map, tilt_angle_limit_rad=None, tilt_rate_limit_radps=None,
                                        translation_limit_mps2=None, rotation_limit_radps=None))
    classical, adaptive = run([RunSpec(bare, "classical", 45.0), RunSpec(bare, "adaptive", 45.0)])
    a, c = adaptive.tests["heave"], classical.tests["heave"]
    hit = np.array(["adaptive" in x for x in a.active_limits])
    assert hit.sum() >= 3 and min(a.scale_min) < 0.9
    assert np.all(np.asarray(a.gain)[hit] < np.asarray(c.gain)[hit])
    assert np.allclose(np.asarray(a.gain)[~hit], np.asarray(c.gain)[~hit], rtol=1e-12)


def test_tilt_angle_counts_as_active_only_at_the_limit_of_its_factor(shipped):
    """The shipped map lets the tilt angle grow from its held 9.61° at the scale floor to 10° at a
    factor of 1: a pitch of 9.8° (by hand) is at the limit only where the factor is low enough
    for the limit to be below it (here the floor); at a factor of 1 it is not, and before the
    growth was known to the OMCT every tilt above the held angle counted."""
    held, top, floor = tilt_room_on(shipped.map, shipped.washout)[1]
    assert math.degrees(held) < 9.8 < math.degrees(top)
    n = 50
    sig = SineInput(np.arange(n) / 100.0, np.zeros((n, 3)), np.zeros((n, 3)), 0)
    pose = np.zeros((n, 6))
    pose[:, 4] = math.radians(9.8)
    zeros = np.zeros((n, 6))
    washout = limit_paths(shipped.map, shipped.washout)

    def acted(scale, growth):
        cues = Cues(pose, np.zeros((n, 3)), np.zeros((n, 3)), zeros, zeros, np.full(n, scale), np.ones(n))
        return "tilt_angle" in active_limits(sig, cues, "surge", washout, growth)

    growth = (held, top, floor)
    assert not acted(1.0, growth)
    assert acted(floor, growth)
    # the limit at a factor s is held + (top − held)(s − floor)/(1 − floor), reached within 0.1 %
    s_at = floor + (1.0 - floor) * (math.radians(9.8) / 0.999 - held) / (top - held)
    assert acted(s_at - 1e-3, growth) and not acted(s_at + 1e-2, growth)
    assert acted(1.0, None)


def test_optimal_cueing_reproduces_small_sinusoids(shipped):
    """The offline optimum (docs/optimal.md), non-causal, reproduces a small surge force and yaw
    rate that fit the workspace almost exactly, where the washout passes half or less."""
    from mca_cli.commands.omct import optimal_responder

    w = (0.631, 3.981)
    opt = run_omct(optimal_responder(shipped), shipped.washout, omct_amplitudes(shipped), label="", algorithm="optimal",
                   linear_model=False, frequencies_radps=w, tests=("surge", "yaw"))
    classical = run_omct(engine_responder(shipped, adaptive=False), shipped.washout, omct_amplitudes(shipped),
                         label="", algorithm="classical", frequencies_radps=w, tests=("surge", "yaw"))
    for name in ("surge", "yaw"):
        o, c = opt.tests[name], classical.tests[name]
        assert np.allclose(o.gain, 1.0, atol=0.05) and np.all(np.abs(wrap_deg(o.phase_deg)) < 5.0), (name, o.gain)
        assert np.all(np.abs(np.asarray(o.gain) - 1) < np.abs(np.asarray(c.gain) - 1)), name
        assert o.linear_gain is None and o.scale_min == [None, None] and not any(o.active_limits)
    # omct.md says of it what is true of an algorithm without a washout
    from mca_cli.commands.omct import markdown

    md = markdown([opt])
    assert "No actuator limit acted." in md and "the response is the linear one" not in md
    assert "slowest pole of the washout, which this algorithm does not run" in md
    assert "the response is the linear one" in markdown([classical])


# --- any washout, any platform --------------------------------------------------------------

def random_washout(rng) -> WashoutConfig:
    return WashoutConfig(
        rate_hz=float(rng.choice([50.0, 100.0, 200.0, 250.0])),
        translation=TranslationParams(scale=tuple(rng.uniform(0.2, 1.0, 3)), limit_mps2=tuple(rng.uniform(2, 8, 3)),
                                      cutoff_hz=rng.uniform(0.2, 1.5), damping=rng.uniform(0.5, 1.5),
                                      first_order_cutoff_hz=float(rng.choice([0.0, rng.uniform(0.05, 0.3)]))),
        tilt=TiltParams(scale=tuple(rng.uniform(0.2, 1.0, 2)), cutoff_hz=rng.uniform(0.2, 1.5),
                        damping=rng.uniform(0.5, 1.5), rate_limit_radps=math.radians(rng.uniform(3, 10)),
                        angle_limit_rad=math.radians(rng.uniform(5, 20))),
        rotation=RotationParams(scale=tuple(rng.uniform(0.2, 1.0, 3)),
                                limit_radps=tuple(np.radians(rng.uniform(10, 40, 3))),
                                cutoff_hz=rng.uniform(0.1, 1.0), damping=rng.uniform(0.5, 1.5)),
        name="random")


def test_family_of_washouts_matches_their_bilinear_response(shipped):
    """Seeded random washouts (rates 50–250 Hz, damping 0.5–1.5, first-order stage on or off):
    within 0.3 % / 0.2° of the bilinear response at every test frequency (what is left: the soft
    limit's 0.1 % and cos θ of the tilted platform on the translational acceleration), inside
    the continuous 2 % / 2° below a tenth of the rate, and no limit acting."""
    rng = np.random.default_rng(1414)
    for _ in range(6):
        wash = random_washout(rng)
        s = replace(shipped, washout=wash)
        r = run_omct(engine_responder(s, adaptive=False), wash, omct_amplitudes(s), label="", algorithm="classical")
        w = np.asarray(FREQUENCIES_RADPS)
        low = w <= 2 * np.pi * wash.rate_hz / 10
        for name, res in r.tests.items():
            assert not any(res.active_limits), (name, wash)
            dg, dp = deviation(res, washout_response(wash, name, w, discrete=True))
            assert dg < 3e-3 and dp < 0.2, (name, dg, dp, wash)
            h = washout_response(wash, name, w[low])
            g = np.asarray(res.gain)[low]
            assert np.all(np.abs(g / np.abs(h) - 1) < 0.02), name
            assert np.all(np.abs(wrap_deg(np.asarray(res.phase_deg)[low] - np.degrees(np.angle(h)))) < 2.0), name


def test_small_hexapod_amplitudes_keep_the_adaptive_unit_off(tmp_path, shipped):
    """On a smaller hexapod the amplitudes are lowered to half the map's safe box, so adaptive
    still equals classical there."""
    geo_file = tmp_path / "small.yaml"
    geo_file.write_text(
        "name: tiny-hexapod\n"
        "base_joints: {radius: 0.5, angles_deg: [345, 15, 105, 135, 225, 255], z: 0.0}\n"
        "platform_joints: {radius: 0.35, angles_deg: [305, 55, 65, 175, 185, 295], z: 0.0}\n"
        "neutral_height: 0.5\n"
        "actuator: {min_length: 0.575, max_length: 0.615, max_velocity: 0.1, max_acceleration: 3.0}\n")
    geo = load_geometry(geo_file)
    small = replace(shipped, geometry=geo, map=generate_map(geo))
    amps, linear = omct_amplitudes(small), linear_amplitudes(small.washout)
    assert any(amps[d] < 0.99 * linear[d] for d in amps)
    classical, adaptive = run([RunSpec(small, "classical"), RunSpec(small, "adaptive")])
    for name in TESTS:
        assert all(s == 1.0 for s in adaptive.tests[name].scale_min), name
        assert np.allclose(adaptive.tests[name].gain, classical.tests[name].gain, rtol=1e-12), name
        # half way from neutral (|e| ≈ 0.01 here) to the generated map's safe box (|e| ≤ 0.55)
        assert max(classical.tests[name].max_excursion) <= 0.01 + 0.5 * 0.55, name


# --- the command ----------------------------------------------------------------------------

def test_command_writes_its_files_with_the_ten_tests(tmp_path):
    out = tmp_path / "omct"
    assert main(["omct", "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["omct.json", "omct.md", "omct.png", "report.html"]
    doc = json.loads((out / "omct.json").read_text())
    # by default classical (the top-level "tests") and adaptive, equal at the test amplitudes
    assert [r["algorithm"] for r in doc["runs"]] == ["classical", "adaptive"]
    assert doc["runs"][1]["tests"]["surge"]["gain"] == pytest.approx(doc["tests"]["surge"]["gain"], rel=2e-3)
    assert set(doc["tests"]) == set(TESTS)
    for name, t in doc["tests"].items():
        for key in ("input", "output", "frequency_radps", "gain", "phase_deg", "amplitude"):
            assert key in t, (name, key)
        assert t["frequency_radps"] == list(FREQUENCIES_RADPS) and len(t["gain"]) == 12
    assert doc["tests"]["surge"]["input"] == "veh_fx" and doc["tests"]["surge_to_pitch"]["output"] == "pitch"
    md = (out / "omct.md").read_text()
    assert "surge_to_pitch" in md and "Phase [deg]" in md


def test_python_function_writes_what_the_command_writes(tmp_path):
    from mca_cli.commands.omct import omct
    from mca_cli.commands.options import TraceOptions

    outcome = omct(tmp_path / "api", algorithm="classical", amplitude_scale=[1.0, 20.0], traces=TraceOptions(plots=False))
    assert main(["omct", "--out", str(tmp_path / "cli"), "--algorithm", "classical", "--amplitude-scale", "1",
                 "--amplitude-scale", "20", "--no-plots", "--quiet"]) == 0
    for name in ("omct.json", "omct.md"):
        assert (tmp_path / "api" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert [r["label"] for r in outcome.result["runs"]] == ["1x amplitude", "20x amplitude"]


def test_overlay_runs_and_a_subprocess_run(tmp_path):
    """Every combination of the repeated options is a run; four runs in one figure; the
    command as a real subprocess."""
    soft = tmp_path / "soft.yaml"
    soft.write_text("translation: {cutoff_hz: 0.3}\nrotation: {cutoff_hz: 0.15}\n")
    out = tmp_path / "overlay"
    assert main(["omct", "--out", str(out), "--quiet", "--washout", str(defaults.washout_path()),
                 "--washout", str(soft), "--algorithm", "classical", "--algorithm", "adaptive"]) == 0
    doc = json.loads((out / "omct.json").read_text())
    assert [r["label"] for r in doc["runs"]] == ["classical, washout.yaml", "adaptive, washout.yaml",
                                                 "classical, soft.yaml", "adaptive, soft.yaml"]
    # a softer washout passes more at low frequency
    assert doc["runs"][2]["tests"]["yaw"]["gain"][3] > doc["runs"][0]["tests"]["yaw"]["gain"][3]
    # a real subprocess run of the default command (its time is measured in benchmarks/bench_omct.py)
    proc = subprocess.run([sys.executable, "-m", "mca_cli", "omct", "--out", str(tmp_path / "single"), "--quiet"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("args, words", [
    (["--amplitude-scale", "0"], "--amplitude-scale"),
    (["--amplitude-scale", "nan"], "--amplitude-scale"),
    (["--washout", "missing.yaml"], "missing.yaml"),
    (["--plot-format", "docx"], "--plot-format"),
    (["--algorithm", "fancy"], "--algorithm"),
])
def test_bad_options_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, args, words):
    out = tmp_path / "never"
    assert main(["omct", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_each_algorithm_keeps_its_colour_in_any_overlay():
    """omct.png colours a run by its algorithm, in whatever order and company the runs come
    (classical was blue alone and red beside mpc); runs of one algorithm are told apart."""
    from types import SimpleNamespace

    from mca_cli.render.bode import run_colour

    runs = lambda *names: [SimpleNamespace(algorithm=n) for n in names]   # noqa: E731
    alone = run_colour(runs("classical"), 0)
    assert run_colour(runs("mpc", "classical"), 1) == alone == run_colour(runs("adaptive", "classical"), 1)
    assert run_colour(runs("adaptive", "classical"), 0) == run_colour(runs("adaptive"), 0) != alone
    two = runs("classical", "classical")
    assert run_colour(two, 0) != run_colour(two, 1)
