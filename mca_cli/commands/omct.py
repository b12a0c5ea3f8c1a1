"""`mca omct`: the frequency-response test of one or more MCA runs, written as omct.json,
omct.md and a Bode figure (docs/omct.md).

load → amplitudes (washout's linear range, fitted to the platform) → run every test → write.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mca_cli.analysis.omct import (Cues, OmctRun, Responder, display_gain, fit_to_platform, linear_amplitudes,
                                   run_omct, wrap_deg, work_problem)
from mca_cli.analysis.report import json_safe
from mca_cli.commands.common import KERNEL_ALGORITHMS, Outcome, Progress, check_algorithm
from mca_cli.commands.options import SetupOptions, TraceOptions
from mca_cli.render.style import FigureStyle
from mca_cli.render.tables import MISSING, cell, formatter, table
from mca_cli.config.loaded_setup import Setup
from mca_cli.core.high_level import safe_box
from mca_cli.core.engine import Engine, initial_state
from mca_cli.core.kinematics import normalised_excursion
from mca_cli.core.map_lookup import limit_paths, tilt_room_on
from mca_cli.errors import InputError
from mca_cli.io.outputs import check_out_dir, staged_output

# With no --algorithm both run: adaptive, the tool's default, and classical beside it, the
# washout the linear model describes (at the test amplitudes the two are equal).
DEFAULT_ALGORITHMS = ("classical", "adaptive")


@dataclass(frozen=True)
class RunSpec:
    """One curve of the figure: an algorithm on a setup at a multiple of the linear amplitudes."""

    setup: Setup
    algorithm: str
    amplitude_scale: float = 1.0
    label: str = ""


def engine_responder(setup: Setup, *, adaptive: bool) -> Responder:
    """Each call replays one test signal through the compiled engine from the neutral pose at
    rest, the factors at 1 (a fresh state, the same parameters)."""
    geo = setup.geometry
    eng = Engine(geo, setup.washout, setup.map, adaptive=adaptive)

    def respond(accel_mps2: np.ndarray, omega_radps: np.ndarray) -> Cues:
        eng.state = initial_state()
        b = eng.step_block(accel_mps2, omega_radps)
        return Cues(b.pose, b.sim_f_mps2, b.sim_w_radps, normalised_excursion(b.lengths_m, geo),
                    b.velocities_mps / geo.max_velocity_mps, b.scale, b.filter_factor)

    return respond


def optimal_responder(setup: Setup, algorithm: str = "optimal") -> Responder:
    """Each call solves the offline optimal cueing (docs/optimal.md), or runs the model-predictive
    cueing (docs/mpc.md), on one test signal, from the neutral pose at rest, as `mca replay
    --algorithm optimal` (or mpc) would."""
    from mca_cli.commands.pipeline import run_algorithm
    from mca_cli.io.drive import Drive

    geo, rate = setup.geometry, setup.washout.rate_hz

    def respond(accel_mps2: np.ndarray, omega_radps: np.ndarray) -> Cues:
        t = np.arange(accel_mps2.shape[0]) / rate
        b = run_algorithm(setup, Drive(t, accel_mps2, omega_radps, "omct test signal"), algorithm).block
        return Cues(b.pose, b.sim_f_mps2, b.sim_w_radps, normalised_excursion(b.lengths_m, geo),
                    b.velocities_mps / geo.max_velocity_mps)

    return respond


def responder(setup: Setup, algorithm: str) -> Responder:
    """The algorithm as a function of the test signal (a new algorithm is one entry here)."""
    if algorithm in KERNEL_ALGORITHMS:
        return engine_responder(setup, adaptive=algorithm == "adaptive")
    if algorithm in ("optimal", "mpc"):
        return optimal_responder(setup, algorithm)
    raise InputError(None, "--algorithm", f"expected classical, adaptive, optimal or mpc, got {algorithm!r}")


def omct_amplitudes(setup: Setup) -> dict[str, float]:
    """The linear-range amplitudes of the tighter of the two washouts, classical's and the
    adaptive MCA's (the map's path limits applied, docs/algorithm.md), lowered where the
    platform needs it: every algorithm on a setup is tested at the same amplitudes."""
    e_safe, v_lo, v_hi = safe_box(setup.map.excursion, setup.map.velocity, setup.map.scale, setup.map.filter)
    e_neutral = float(np.max(np.abs(normalised_excursion(setup.geometry.neutral_leg_lengths_m(), setup.geometry))))
    return fit_to_platform(engine_responder(setup, adaptive=False), setup.washout,
                           linear_amplitudes(limit_paths(setup.map, setup.washout)), e_safe - e_neutral,
                           min(-v_lo, v_hi))


def labels(specs: list[RunSpec]) -> list[str]:
    """What tells the runs apart: the washout file, the algorithm, the amplitude scale."""
    def part(spec, what):
        return {"washout": spec.setup.washout_path.name, "algorithm": spec.algorithm,
                "amplitude": f"{spec.amplitude_scale:g}x amplitude"}[what]

    varying = [w for w in ("algorithm", "washout", "amplitude")
               if len({part(s, w) for s in specs}) > 1] or ["algorithm", "washout"]
    return [s.label or ", ".join(part(s, w) for w in varying) for s in specs]


def run(specs: list[RunSpec], progress=None) -> list[OmctRun]:
    """Every test of every run spec (docs/omct.md), amplitudes fitted to the platform once per
    setup; progress(done, total)."""
    amplitudes: dict[int, dict[str, float]] = {}
    runs = []
    for k, (spec, label) in enumerate(zip(specs, labels(specs))):
        step = None if progress is None else (lambda done, total, k=k: progress(k * total + done, len(specs) * total))
        key = id(spec.setup)
        if key not in amplitudes:
            amplitudes[key] = omct_amplitudes(spec.setup)
        # the washout as the algorithm runs it: its limits decide what `active_limits` reports
        # (with the tilt angle that grows with the factor where the map has it)
        adaptive = spec.algorithm == "adaptive"
        washout = limit_paths(spec.setup.map, spec.setup.washout) if adaptive else spec.setup.washout
        growth = tilt_room_on(spec.setup.map, spec.setup.washout)[1] if adaptive else None
        r = run_omct(responder(spec.setup, spec.algorithm), washout, amplitudes[key], label=label,
                     algorithm=spec.algorithm, amplitude_scale=spec.amplitude_scale,
                     linear_model=spec.algorithm in KERNEL_ALGORITHMS, progress=step, tilt_growth=growth)
        r.inputs = spec.setup.inputs()
        runs.append(r)
    return runs


def omct(out: str | Path, *, algorithm: str | list[str] | None = None, setup: SetupOptions = SetupOptions(),
         washouts: list[str | Path] = (), amplitude_scale: float | list[float] | None = None,
         traces: TraceOptions = TraceOptions(), progress: Progress = None) -> Outcome:
    """`mca omct`: every combination of the algorithms, washouts and amplitude scales given
    (each a value or a list; defaults classical and adaptive, setup's washout (the shipped one),
    1) is one run; writes omct.json, omct.md, report.html and omct.<plot_format> into `out`.
    traces: its plot and report.html. `Outcome.result` is omct.json's content."""
    out = check_out_dir(Path(out))
    setup = setup.only("omct", "geometry", "washout", "scale_map", "rate_hz")
    algorithms = [check_algorithm(getattr(a, "value", a)) for a in _listed(algorithm, DEFAULT_ALGORITHMS)]
    scales = [float(k) for k in _listed(amplitude_scale, (1.0,))]
    for k in scales:
        if not (MIN_AMPLITUDE_SCALE <= k <= MAX_AMPLITUDE_SCALE):
            raise InputError(None, "--amplitude-scale", f"expected a multiple from {MIN_AMPLITUDE_SCALE:g} to "
                             f"{MAX_AMPLITUDE_SCALE:g} (of the linear-range amplitudes), got {k!r}")
    setups = [replace(setup, washout=Path(w)).load() for w in washouts] or [setup.load()]
    for s in setups:
        problem = work_problem(s.washout)
        if problem is not None:
            key, text = problem
            if key == "rate_hz" and setup.rate_hz is not None:
                raise InputError(None, "--rate-hz", text)
            raise InputError(str(s.washout_path), f"key '{key}'", text)
    specs = [RunSpec(s, a, k) for s in setups for a in algorithms for k in scales]
    doc = write_omct(specs, out, plot_format=traces.plot_format, plots=traces.plots, progress=progress,
                     style=traces.style, html=traces.html)
    return Outcome(doc, f"omct: {len(specs)} run(s), 10 tests at 12 frequencies each -> {out}")


# --amplitude-scale multiplies the linear-range amplitudes (a fraction of g or of 1 rad/s): at
# 1000 x they pass any vehicle's motion, and far beyond, the kernel's arithmetic overflows; at
# a thousandth they are below a hundredth of every perception threshold (no cue to describe),
# and far below, the response is the arithmetic's rounding divided by the amplitude
MIN_AMPLITUDE_SCALE = 1e-3
MAX_AMPLITUDE_SCALE = 1000.0


def _listed(value, default) -> list:
    if value is None or (isinstance(value, (list, tuple)) and not value):
        return list(default)
    return list(value) if isinstance(value, (list, tuple)) else [value]


def write_omct(specs: list[RunSpec], out_dir: Path, *, plot_format: str = "png", plots: bool = True,
               progress: Progress = None, style: FigureStyle = FigureStyle(), html: bool = True) -> dict:
    """Run the test for every spec and write omct.json, omct.md, report.html and
    omct.<plot_format> into out_dir (all or nothing). Returns the JSON document."""
    runs = run(specs, progress)
    doc = json_safe({"tests": runs[0].to_dict()["tests"], "runs": [r.to_dict() for r in runs]})
    with staged_output(out_dir) as stage:
        stage.path("omct.json").write_text(json.dumps(doc, indent=1) + "\n")
        md = markdown(runs)
        stage.path("omct.md").write_text(md)
        figures = []
        if plots:
            from mca_cli.commands.htmlreport import html_image
            from mca_cli.render.bode import plot_bode

            path = stage.path(f"omct.{plot_format}")
            shown, extra = html_image(path)
            plot_bode(path, runs, dpi=style.dpi, title=style.title, also_png=extra)
            figures.append(("gain and phase of every test, the runs overlaid (Bode)", shown))
        if html:
            from mca_cli.commands.htmlreport import HTML_NAME, write_report_html

            write_report_html(stage.path(HTML_NAME), style.titled("mca omct"), md, figures,
                              [spec.setup for spec in specs])
    return doc


# --- omct.md -------------------------------------------------------------------------------

def markdown(runs: list[OmctRun]) -> str:
    """omct.md: gain and phase of each test per run."""
    lines = ["# Objective motion cueing test (frequency response)", "",
             "Gain (output per input) and phase (output's lead over the input) of each test, "
             "measured from the simulator cues; definitions in docs/omct.md.", ""]
    for r in runs:
        lines += [f"## {r.label}", "",
                  f"Algorithm `{r.algorithm}`; inputs " + ", ".join(f"{k} `{v}`" for k, v in r.inputs.items())
                  + f"; MCA rate {r.washout.rate_hz:g} Hz; each frequency replayed from rest, fitted after "
                  f"{r.settle_s:.1f} s (12 time constants of the slowest pole of the washout"
                  + (", which this algorithm does not run" if r.algorithm not in KERNEL_ALGORITHMS else "")
                  + ") on whole periods.", ""]
        lines += ["Input amplitudes: " + ", ".join(
            f"{dof} {_amp(dof, a * r.amplitude_scale)}" for dof, a in r.amplitudes.items())
            + (f" ({r.amplitude_scale:g} x the linear-range amplitudes)" if r.amplitude_scale != 1 else "")
            + ".", ""]
        names = list(r.tests)
        freqs = r.tests[names[0]].frequency_radps
        for title, key, fmt in (("Gain", "gain", formatter(significant=4)), ("Phase [deg]", "phase_deg", formatter(1))):
            head = [f"{n}" + (f" [{display_gain(n)[0]}]" if key == "gain" else "") for n in names]
            rows = [[cell(w), *(fmt(_shown(r.tests[n], n, key, i)) for n in names)] for i, w in enumerate(freqs)]
            lines += [f"### {title}", "", *table(["ω [rad/s]", *head], rows), ""]
        lines += _linear_check(r) + _limits(r)
    return "\n".join(lines) + "\n"


def _shown(test, name: str, key: str, i: int):
    """A test's gain (in its display unit) or phase at the i-th frequency."""
    v = getattr(test, key)[i]
    return v * display_gain(name)[1] if key == "gain" else v


def _amp(dof: str, a: float) -> str:
    return f"{a:.3g} m/s²" if dof in ("surge", "sway", "heave") else f"{math.degrees(a):.3g} deg/s"


def _linear_check(r: OmctRun) -> list[str]:
    """The largest deviation of each test from the linearised washout's transfer function."""
    rows = []
    for n, t in r.tests.items():
        if t.linear_gain is None:
            continue
        g, lg = np.asarray(t.gain), np.asarray(t.linear_gain)
        if not np.all(lg > 0):  # a channel scaled by 0: the model is no response
            rows.append([n, f"none modelled, {'none' if not g.any() else 'some'} measured", MISSING])
            continue
        dg = float(np.max(np.abs(g / lg - 1.0))) * 100
        dp = float(np.nanmax(np.abs(wrap_deg(np.asarray(t.phase_deg) - np.asarray(t.linear_phase_deg)))))
        rows.append([n, cell(dg, 2), cell(dp, 2)])
    if not rows:
        return []
    return ["### Against the washout's transfer functions", "",
            "Largest deviation over the frequencies from the continuous, linearised washout "
            "(docs/omct.md).", "", *table(["test", "gain [%]", "phase [deg]"], rows), ""]


def _limits(r: OmctRun) -> list[str]:
    rows = []
    for n, t in r.tests.items():
        hit = {name for a in t.active_limits for name in a}
        if hit:
            freqs = [f"{w:.3g}" for w, a in zip(t.frequency_radps, t.active_limits) if a]
            rows.append(f"- {n}: {', '.join(sorted(hit))} at ω = {', '.join(freqs)} rad/s")
    if not rows:
        if r.algorithm not in KERNEL_ALGORITHMS:   # no linear model: nothing to say it is the linear one
            return ["No actuator limit acted.", ""]
        return ["No soft limit, tilt limit, actuator limit or adaptive factor acted: the response is "
                "the linear one.", ""]
    return ["### Where limits acted (a describing function there, not the linear response)", "", *rows, ""]
