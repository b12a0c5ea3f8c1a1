"""`mca compare`: classical and adaptive on one drive; Figure 5 (the paper's), comparison.md/json,
report.html and both traces in the output folder."""

from __future__ import annotations

import json
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.analysis.report import compile_loops
from mca_cli.commands.common import KERNEL_ALGORITHMS, Outcome, Progress, check_algorithm, factor_note
from mca_cli.commands.htmlreport import HTML_NAME, html_image, write_report_html
from mca_cli.commands.options import Repair, SetupOptions, TraceOptions
from mca_cli.commands.pipeline import (ReportSink, SpoolSink, TraceSink, blocks_of, engine_stage, solver_blocks,
                                       spooled_block, stream)
from mca_cli.config.loaded_setup import Setup
from mca_cli.config.profile import as_profile
from mca_cli.core.engine import start_compiling
from mca_cli.core.map_lookup import trigger_excursion
from mca_cli.errors import InputError
from mca_cli.io.drive_spool import scratch_folder, spool_drive, spool_path
from mca_cli.io.outputs import staged_output
from mca_cli.io.stream import file_blocks
from mca_cli.io.traces import resolve_format
from mca_cli.render.plot_process import plot_worker
from mca_cli.render.tables import cell, degrees, formatter, table


def compare(drive: str | Path, out: str | Path, *, setup: SetupOptions = SetupOptions(),
            profile: str | Path | None = None, repair: Repair = Repair(), traces: TraceOptions = TraceOptions(),
            algorithms: tuple[str, ...] = (), progress: Progress = None) -> Outcome:
    """Compare classical and adaptive on `drive` into the folder `out`. `Outcome.result` is the
    Comparison (`.to_json()` is comparison.json's content); `Outcome.violated`: the adaptive run left a limit.
    `algorithms`: more to run beside them (optimal: the fidelity bound, also in Figure 5);
    setup, profile, repair, traces: as for replay (commands/options.py)."""
    from mca_cli.commands import head_start
    from mca_cli.io.outputs import check_out_dir

    drive, out = Path(drive), Path(out)
    extra = tuple(check_algorithm(getattr(a, "value", a)) for a in algorithms)
    both = [a for a in extra if a in KERNEL_ALGORITHMS]
    if both:   # accepted, it changed nothing: a user who meant another algorithm would not know
        raise InputError(None, "--also", f"{both[0]} always runs in compare; --also adds optimal or mpc")
    setup.check_for(["classical", "adaptive", *extra])
    check_out_dir(out)
    loaded = setup.load()
    # Figure 5 drawn by the plot process the CLI started (it imports matplotlib while the runs go)
    with plot_worker(traces.plots, started=head_start.take()) as plotter:
        c = compare_file(loaded, drive, out, profile=profile, repair=repair, options=traces, progress=progress,
                         extra=extra, plotter=plotter)
    rc, ra = c.rows["classical"], c.rows["adaptive"]
    message = (f"{drive.name}: classical {rc['length_violation_samples']} length / {rc['velocity_violation_samples']} "
               f"velocity violations, max |e| {rc['max_excursion']:.3f}; adaptive {ra['length_violation_samples']} / "
               f"{ra['velocity_violation_samples']}, max |e| {ra['max_excursion']:.3f}{factor_note(c.reports['adaptive'])}"
               + "".join(f"; {name} {r['length_violation_samples']} / {r['velocity_violation_samples']}, "
                         f"max |e| {r['max_excursion']:.3f}" for name, r in c.rows.items()
                         if name not in KERNEL_ALGORITHMS)
               + f" -> {out}")
    return Outcome(c, message, violated=c.reports["adaptive"].violated)


def compare_file(setup: Setup, path: Path, out_dir: Path, *, profile=None, repair: Repair | None = None,
                 options: TraceOptions = TraceOptions(), progress: Progress = None,
                 extra: tuple[str, ...] = (), plotter=None) -> Comparison:
    """compare_drive of a log file: read once (a bad log is refused before anything is
    written) into a spool on the MCA grid that each algorithm's run replays."""
    compiling = start_compiling()   # a first command: the kernel compiled elsewhere while the log is read
    if compiling and plotter is not None:
        plotter.yield_to_compile()
    blocks = file_blocks(Path(path), setup.washout.rate_hz, profile=as_profile(profile), repair=repair)
    with scratch_folder() as scratch:
        drive = spool_drive(blocks, scratch)
        if compiling:   # and the report's loops here
            compile_loops()
        return compare_drive(setup, drive, out_dir, options=options, progress=progress, extra=extra,
                             profile=profile, scratch=scratch, plotter=plotter)


def compare_drive(setup: Setup, drive, out_dir: Path, *, options: TraceOptions = TraceOptions(),
                  progress: Progress = None, extra: tuple[str, ...] = (), profile=None,
                  scratch: Path | None = None, plotter=None) -> Comparison:
    """Classical and adaptive (and the `extra` algorithms) on one drive (a spooled drive or a
    Drive in memory), each streamed: its traces, its report, and the columns Figure 5 needs
    kept on disk in `scratch` until the critical actuator is known; then Figure 5,
    comparison.json/.md and report.html in out_dir. Returns the Comparison (`.to_json()` is
    comparison.json's content). profile: the input profile the drive was read with (named in
    report.html). plotter: a plot process (render/plot_process.py) that draws Figure 5; without
    one it is drawn here."""
    names = ["classical", "adaptive", *dict.fromkeys(e for e in extra if e not in KERNEL_ALGORITHMS)]
    # the plot process (if any) is ended before the staging folder it writes into is discarded
    with staged_output(out_dir) as stage, (nullcontext(scratch) if scratch else scratch_folder()) as folder, \
            plot_worker(plotter is not None and options.plots, started=plotter) as plotter:
        runs, reports, notes = _compare_runs(setup, drive, names, stage, folder, options, progress)
        inputs = {"drive": reports["classical"].inputs["drive"], **setup.inputs()}
        # the figure's actuator: the largest classical excursion (the report's, exactly)
        actuator = int(np.argmax(runs["classical"].results[0].exc_max))
        comparison = Comparison(inputs["drive"], inputs, notes,
                                f"figure5.{options.plot_format}" if options.plots else None, actuator + 1,
                                trigger_excursion(setup.map), {name: _summary(rep) for name, rep in reports.items()},
                                reports, setup.map.exit_reach)
        stage.path("comparison.json").write_text(json.dumps(comparison.to_json(), indent=2) + "\n",
                                                 encoding="utf-8")
        md = comparison_markdown(comparison)
        stage.path("comparison.md").write_text(md, encoding="utf-8")
        figures = []
        if options.plots:
            figures.append(_figure5(stage, setup, drive, runs, actuator, options, plotter))
            if plotter is not None:
                plotter.wait()
        if options.html:
            write_report_html(stage.path(HTML_NAME), options.style.titled(f"mca compare — {comparison.drive}"), md,
                              figures, setup, profile)
    return comparison


def _compare_runs(setup: Setup, drive, names: list[str], stage, folder: Path, options: TraceOptions,
                  progress: Progress):
    """Each algorithm streamed into its report's sums, its traces and (with plots) a spool of
    Figure 5's columns. The classical baseline is the washout as configured; latched
    parameters (--params) set where the adaptive run starts."""
    runs, reports = {}, {}
    for name in names:
        blocks = blocks_of(drive)
        fmt = resolve_format(options.fmt, blocks.expected_samples, options.decimate)
        sinks = [ReportSink(setup, name == "adaptive"),
                 TraceSink(stage.path(f"{name}_traces.{fmt}"), fmt, options.decimate, options.columns)]
        if options.plots:
            sinks.append(SpoolSink(spool_path(folder, name)))
        start = (1.0, 1.0) if name in ("classical", "optimal") else None
        runs[name] = stream(blocks, engine_stage(setup, name, start=start, expected_samples=blocks.expected_samples,
                                                 progress=progress), sinks, progress)
        notes = tuple(blocks.notes) + setup.notes + options.notes(f"each *_traces.{fmt}")
        r = runs[name]
        reports[name] = r.results[0].report(r.latched, algorithm=name, inputs={"drive": blocks.source, **setup.inputs()},
                                            notes=notes, **solver_blocks(name, r.solver))
    return runs, reports, notes


def _figure5(stage, setup: Setup, drive, runs: dict, actuator: int, options: TraceOptions,
             plotter=None) -> tuple[str, Path]:
    """figure5.<format> from the runs' spools, read side by side, drawn by `plotter` (a plot
    process; here without one); (caption, file report.html embeds)."""
    import mca_cli.render.timeplots as timeplots
    from mca_cli.render.figuredata import Figure5Agreement, figure5_reducer, figure5_rows

    spools = {name: r.results[2] for name, r in runs.items()}
    blocks = blocks_of(drive)
    red = figure5_reducer(blocks.expected_samples, setup.washout.rate_hz, actuator, setup.start_factors[0],
                          options.style, mode=setup.washout.adaptive.mode)
    others = [n for n in runs if n not in KERNEL_ALGORITHMS]
    agree = Figure5Agreement(setup.geometry, actuator)
    with ExitStack() as files:
        takes = {n: files.enter_context(spools[n].reader()) for n in runs}
        for t, _, _ in blocks:   # each run's rows of the drive's block, side by side
            b = {n: spooled_block(take(t.shape[0])) for n, take in takes.items()}
            agree.add(b["classical"], b["adaptive"])
            red.add(t, figure5_rows(b["classical"], b["adaptive"], [b[n] for n in others], setup.geometry, actuator))
    agreed = agree.finish()
    data = red.finish(identical=agreed["identical"], others=others, every_e_column=5 + len(others),
                      max_abs_de=agreed["max_abs_de"])
    path = stage.path(f"figure5.{options.plot_format}")
    shown, extra_png = html_image(path)
    auto = f"{blocks.source}: actuator {actuator + 1}, {' vs '.join(runs)} ({setup.geometry.name})"
    draw = plotter.draw if plotter is not None else (lambda fn, *a, **kw: fn(*a, **kw))
    draw(timeplots.plot_figure5, path, data, trigger=trigger_excursion(setup.map), actuator=actuator + 1,
         title=options.style.titled(auto), style=options.style, also_png=extra_png)
    return (f"actuator {actuator + 1}'s excursion, {' vs '.join(runs)}, and the adaptive factors "
            "(as the paper's Figure 5)", shown)


@dataclass(frozen=True)
class Comparison:
    """What `mca compare` found (comparison.json): the drive and inputs, Figure 5's file (None
    with --no-plots) and actuator (1..6), the map's trigger |e|, a row of metrics per
    algorithm (`_summary`) and each algorithm's full report."""
    drive: str
    inputs: dict[str, str]
    notes: tuple[str, ...]
    figure5_file: str | None
    figure5_actuator: int
    trigger_excursion: float
    rows: dict[str, dict]
    reports: dict[str, ReplayReport]
    exit_reach: bool = False   # the map looks the legs up with the exit's reach (docs/algorithm.md)

    def to_json(self) -> dict:
        """comparison.json's content."""
        return {"drive": self.drive, "inputs": self.inputs, "notes": list(self.notes),
                "figure5_file": self.figure5_file, "figure5_actuator": self.figure5_actuator,
                "trigger_excursion": self.trigger_excursion, "rows": self.rows,
                "reports": {name: rep.to_json() for name, rep in self.reports.items()}}


def _summary(rep: ReplayReport) -> dict:
    v, fid = rep.violations, rep.fidelity.summary
    return {"length_violation_samples": v.length.samples,
            "length_violation_s": v.length.duration_s,
            "first_length_violation_s": v.length.first_time_s,
            "velocity_violation_samples": v.velocity.samples,
            "first_velocity_violation_s": v.velocity.first_time_s,
            "max_excursion": rep.max_excursion,
            "max_leg_acceleration_mps2": rep.leg_acceleration.max_mps2 if rep.leg_acceleration else None,
            # the optimal trajectory and the mpc run no washout: they have no factors
            "scale_final": None if rep.algorithm in ("optimal", "mpc") else rep.scale_final,
            # the applied factor at the last sample (the terminal line's final scale): a restore or
            # release run's follows the target at a limited rate
            "scale_last": (None if rep.algorithm in ("optimal", "mpc") else
                           rep.adaptive.scale_last if rep.adaptive is not None and rep.adaptive.scale_last is not None
                           else rep.scale_final),
            "filter_factor_final": None if rep.algorithm in ("optimal", "mpc") else rep.filter_factor_final,
            "sf_rmse_mean_mps2": fid.sf_rmse_mean, "w_rmse_mean_radps": fid.w_rmse_mean,
            "cost_per_s": rep.cost.per_second if rep.cost else None}


# comparison.md, a line per metric: its label, its key in the rows, its cell
SPEC = [("length violations [samples]", "length_violation_samples", formatter(None)),
        ("length violation time [s]", "length_violation_s", formatter(2)),
        ("first length violation [s]", "first_length_violation_s", formatter(2)),
        ("velocity violations [samples]", "velocity_violation_samples", formatter(None)),
        ("first velocity violation [s]", "first_velocity_violation_s", formatter(2)),
        ("largest excursion \\|e\\| [-]", "max_excursion", cell),
        ("largest leg acceleration [m/s²] (between samples)", "max_leg_acceleration_mps2", formatter(2)),
        ("final scale factor, target [-]", "scale_final", cell),
        ("scale factor applied at the end [-]", "scale_last", cell),
        ("final filter factor [-]", "filter_factor_final", cell),
        ("specific force RMSE x,y [m/s²]", "sf_rmse_mean_mps2", cell),
        ("angular rate RMSE [deg/s]", "w_rmse_mean_radps", degrees),
        ("cue cost [per s of drive]", "cost_per_s", cell)]


def comparison_markdown(c: Comparison) -> str:
    """comparison.md: the inputs and notes, a table with a column per algorithm (violations,
    excursion, cue fidelity), and what Figure 5 shows."""
    lines = [f"# mca compare — {c.drive}", ""]
    for k, v in c.inputs.items():
        lines.append(f"- {k}: `{v}`")
    for note in c.notes:
        lines.append(f"- note: {note}")
    names = list(c.rows)
    lines += ["", *table(["", *names], [[label, *(fmt(c.rows[n][key]) for n in names)] for label, key, fmt in SPEC])]
    lines += ["", f"Figure 5 ({c.figure5_file or 'not drawn: --no-plots'}) shows actuator {c.figure5_actuator}, "
              f"the one with the largest classical excursion; the dashed corridor is |e| = "
              f"{c.trigger_excursion:.3f}, where the map starts to scale down an actuator at rest"
              + (" (the map reads the exit's reach too: where the motion stored in the washout would carry "
                 "an actuator past it, the factor falls before the actuator gets there; docs/algorithm.md)"
                 if c.exit_reach else "") + ".", ""]
    violating = [n for n in names if c.reports[n].violated]
    if violating:
        lines += [f"{' and '.join(violating).capitalize()} left the actuators' limits: "
                  f"{'its' if len(violating) == 1 else 'their'} "
                  "cue fidelity is that of motion the platform cannot make, and not comparable with that of a "
                  "run that keeps every limit.", ""]
    acted = c.reports["adaptive"].path_limits_acted if "adaptive" in c.reports else None
    if acted:
        which = ", ".join(f"{k} on {n} samples" for k, n in acted.items())
        lines += [f"The map's path limits acted on the adaptive run ({which}): narrower than the "
                  "washout's own, they make it differ from classical even where its factors stay at 1 "
                  "(docs/algorithm.md).", ""]
    return "\n".join(lines)
