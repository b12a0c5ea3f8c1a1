"""What each command does, as plain functions: load, run the engine, write outputs.

The CLI parses options and calls these; tests call them directly too. Nothing here prints
or exits — progress goes through a callback and errors are the package's exceptions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mca_cli.conventions import specific_force
from mca_cli.io.drive import Drive
from mca_cli.core.engine import BLOCK_SAMPLES, Engine, ReplayResult, block_columns, empty_block, run_drive
from mca_cli.core.kinematics import normalised_excursion
from mca_cli.io.outputs import staged_output
from mca_cli.analysis.report import ReportSums, json_safe, replay_report, report_markdown
from mca_cli.config.setup import Setup, load_drive
from mca_cli.io.stream import Blocks, NotStreamable, drive_blocks, file_blocks
from mca_cli.io.traces import TraceWriter, resolve_format, write_traces

Progress = Callable[[int, int], None] | None


def run(setup: Setup, drive: Drive, *, adaptive: bool, start: tuple[float, float] | None = None,
        progress: Progress = None, kernel_name: str | None = None) -> ReplayResult:
    """One drive through the engine, starting from `start` factors (default: the setup's)."""
    scale, filt = start if start is not None else setup.start_factors
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                 filter_factor=filt, kernel_name=kernel_name)
    return run_drive(eng, drive.time_s, drive.accel_mps2, drive.omega_radps, progress=progress)


@dataclass(frozen=True)
class TraceOptions:
    fmt: str = "auto"    # csv, parquet, or auto (traces.resolve_format)
    decimate: int = 1
    columns: tuple[str, ...] = ()
    plots: bool = True
    plot_format: str = "png"   # the plots' file suffix, any of outputs.PLOT_FORMATS


def replay(setup: Setup, drive: Drive, out_dir: Path, *, algorithm: str, options: TraceOptions = TraceOptions(),
           progress: Progress = None) -> dict:
    """`mca replay`: traces, report.json, report.md and actuators.png in out_dir. Returns the report."""
    return replay_blocks(setup, drive_blocks(drive), out_dir, algorithm=algorithm, options=options,
                         progress=progress)


def replay_file(setup: Setup, path: Path, out_dir: Path, *, algorithm: str, profile: Path | None = None,
                repair=None, options: TraceOptions = TraceOptions(), progress: Progress = None) -> dict:
    """`mca replay` of a log file: streamed block by block when it is a clean default-form log
    (memory independent of its length), otherwise read whole through the validating reader,
    which reports the problem or applies the `repair`s asked for (a clean log needs none).
    A log replayed with repair options goes through that reader too, so that its report
    records the options, as every other report does."""
    if profile is None and not (repair is not None and repair.any):
        try:
            return replay_blocks(setup, file_blocks(path, setup.washout.rate_hz), out_dir, algorithm=algorithm,
                                 options=options, progress=progress)
        except NotStreamable:
            pass
    drive = load_drive(path, profile, setup.washout.rate_hz, repair)
    return replay(setup, drive, out_dir, algorithm=algorithm, options=options, progress=progress)


def replay_blocks(setup: Setup, blocks: Blocks, out_dir: Path, *, algorithm: str,
                  options: TraceOptions = TraceOptions(), progress: Progress = None) -> dict:
    """A drive given as blocks through the engine; each block is written, counted into the
    report and into the plot's envelope, then dropped, so memory stays that of a few blocks.

    Two cores are used: the plot is drawn by a second process started first (it imports
    matplotlib meanwhile), and each block's traces are written by a thread (pyarrow releases
    the GIL) while the next block runs through the engine and into the report."""
    from concurrent.futures import ThreadPoolExecutor

    adaptive = algorithm == "adaptive"
    with staged_output(out_dir) as stage:
        plotter = None
        if options.plots:
            import mca_cli.render.plots as plots
            from mca_cli.render.plots import EnvelopeSums, PlotProcess

            plotter = PlotProcess()
        # the plot process writes into the staging folder: on any failure or interrupt it is
        # ended here, before the folder is discarded, so that nothing it writes late is left
        try:
            scale, filt = setup.start_factors
            eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                         filter_factor=filt)
            sums = ReportSums(setup.geometry, setup.washout.rate_hz)
            # two buffers: the engine fills one while the writer thread still reads the other
            bufs = (empty_block(BLOCK_SAMPLES), empty_block(BLOCK_SAMPLES))
            env = EnvelopeSums(blocks.expected_samples) if plotter is not None else None
            fmt = resolve_format(options.fmt, blocks.expected_samples, options.decimate)
            # the pools close first: a write still running ends before the file is closed.
            # One thread writes each block's traces, another adds it into the report's sums
            # (in block order) while the engine runs the next block (the kernel, the
            # perception filters and pyarrow release the GIL).
            with TraceWriter(stage.path(f"traces.{fmt}"), fmt, options.decimate,
                             list(options.columns) or None) as writer, \
                    ThreadPoolExecutor(1) as pool, ThreadPoolExecutor(1) as sum_pool:
                pending = [[], []]

                def add_sums(t, b, veh_f, om):
                    sums.add(t, b, veh_f, om)
                    if env is not None:
                        env.add(t, np.hstack([b.lengths_m, b.velocities_mps, b.scale[:, None]]))

                for k, (t, acc, om) in enumerate(blocks):
                    for f in pending[k % 2]:
                        f.result()
                    b = eng.step_block(acc, om, out=bufs[k % 2])
                    veh_f = specific_force(acc)
                    pending[k % 2] = [pool.submit(writer.write, block_columns(t, b, veh_f, om)),
                                      sum_pool.submit(add_sums, t, b, veh_f, om)]
                    if progress is not None:
                        progress(min(blocks.samples, blocks.expected_samples), blocks.expected_samples)
                for fs in pending:
                    for f in fs:
                        f.result()
            if progress is not None:
                progress(blocks.samples, blocks.samples)
            if plotter is not None:
                te, ye = env.arrays()
                plotter.draw(plots.plot_actuators, stage.path(f"actuators.{options.plot_format}"), te, ye[:, :6], ye[:, 6:12],
                             setup.geometry, title=f"{blocks.source} — {algorithm} — {setup.geometry.name}",
                             scale=ye[:, 12] if adaptive else None)
            rep = json_safe(sums.report(eng.latched, algorithm=algorithm,
                                        inputs={"drive": blocks.source, **setup.inputs()},
                                        notes=tuple(blocks.notes) + setup.notes))
            stage.path("report.json").write_text(json.dumps(rep, indent=2) + "\n", encoding="utf-8")
            stage.path("report.md").write_text(report_markdown(rep, f"mca replay — {blocks.source}"), encoding="utf-8")
            if plotter is not None:
                plotter.wait()
        finally:
            if plotter is not None:
                plotter.close()
    return rep


def violated(rep: dict) -> bool:
    v = rep["violations"]
    return v["length"]["samples"] > 0 or v["velocity"]["samples"] > 0


def runin(setup: Setup, drives: list[Drive], progress: Progress = None) -> tuple[tuple[float, float], list[dict]]:
    """Drives in sequence through the adaptive MCA in latch mode, latched state carried across.

    Returns the final latched (scale, filter factor) and a record per drive.
    """
    start = setup.start_factors
    records = []
    for d in drives:
        res = run(setup, d, adaptive=True, start=start, progress=progress)
        rep = replay_report(res, setup.geometry, algorithm="adaptive", inputs={})
        records.append({"file": d.source, "samples": res.n, "scale_after": round(res.latched[0], 9),
                        "filter_factor_after": round(res.latched[1], 9),
                        "length_violation_samples": rep["violations"]["length"]["samples"],
                        "velocity_violation_samples": rep["violations"]["velocity"]["samples"]})
        start = res.latched
    return start, records


def compare(setup: Setup, drive: Drive, out_dir: Path, *, options: TraceOptions = TraceOptions(),
            progress: Progress = None) -> dict:
    """`mca compare`: classical and adaptive on one drive, Figure 5 and a comparison report."""
    # The classical baseline is the washout as configured; latched parameters (--params) set
    # where the adaptive run starts.
    classical = run(setup, drive, adaptive=False, start=(1.0, 1.0), progress=progress)
    adaptive = run(setup, drive, adaptive=True, progress=progress)
    inputs = {"drive": drive.source, **setup.inputs()}
    notes = drive.notes + setup.notes
    reps = {name: json_safe(replay_report(r, setup.geometry, algorithm=name, inputs=inputs, notes=notes))
            for name, r in (("classical", classical), ("adaptive", adaptive))}
    exc_c = normalised_excursion(classical.block.lengths_m, setup.geometry)
    exc_a = normalised_excursion(adaptive.block.lengths_m, setup.geometry)
    actuator = int(np.argmax(np.abs(exc_c).max(axis=0)))
    comparison = {"drive": drive.source, "inputs": inputs, "notes": list(notes),
                  "figure5_file": f"figure5.{options.plot_format}" if options.plots else None,
                  "figure5_actuator": actuator + 1, "trigger_excursion": setup.map.trigger_excursion,
                  "rows": {name: _summary(rep) for name, rep in reps.items()}, "reports": reps}
    with staged_output(out_dir) as stage:
        fmt = resolve_format(options.fmt, classical.n, options.decimate)
        for name, r in (("classical", classical), ("adaptive", adaptive)):
            write_traces(r, stage.path(f"{name}_traces.{fmt}"), fmt, options.decimate,
                         list(options.columns) or None)
        stage.path("comparison.json").write_text(json.dumps(comparison, indent=2) + "\n", encoding="utf-8")
        stage.path("comparison.md").write_text(comparison_markdown(comparison), encoding="utf-8")
        if options.plots:
            from mca_cli.render.plots import plot_figure5

            plot_figure5(stage.path(f"figure5.{options.plot_format}"), drive.time_s, exc_c[:, actuator], exc_a[:, actuator],
                         adaptive.block.scale, adaptive.block.filter_factor,
                         trigger=setup.map.trigger_excursion, actuator=actuator + 1,
                         title=f"{drive.source}: actuator {actuator + 1}, classical vs adaptive "
                               f"({setup.geometry.name})")
    return comparison


def _summary(rep: dict) -> dict:
    v = rep["violations"]
    fid = rep["fidelity"]["summary"]
    return {"length_violation_samples": v["length"]["samples"],
            "length_violation_s": v["length"]["duration_s"],
            "first_length_violation_s": v["length"]["first_time_s"],
            "velocity_violation_samples": v["velocity"]["samples"],
            "first_velocity_violation_s": v["velocity"]["first_time_s"],
            "max_excursion": rep["max_excursion"],
            "scale_final": rep["scale_final"], "filter_factor_final": rep["filter_factor_final"],
            "sf_rmse_mean_mps2": fid.get("sf_rmse_mean"), "w_rmse_mean_radps": fid.get("w_rmse_mean")}


def table_cell(v, fmt="{:.3f}"):
    """A table cell; fmt "deg" shows radians in degrees (as the reports and `mca study` do)."""
    if v is None:
        return "–"
    return f"{np.degrees(v):.2f}" if fmt == "deg" else fmt.format(v)


def comparison_markdown(c: dict) -> str:
    lines = [f"# mca compare — {c['drive']}", ""]
    for k, v in c["inputs"].items():
        lines.append(f"- {k}: `{v}`")
    for note in c["notes"]:
        lines.append(f"- note: {note}")
    lines += ["", "| | classical | adaptive |", "|---|---|---|"]
    rows = c["rows"]
    spec = [("length violations [samples]", "length_violation_samples", "{}"),
            ("length violation time [s]", "length_violation_s", "{:.2f}"),
            ("first length violation [s]", "first_length_violation_s", "{:.2f}"),
            ("velocity violations [samples]", "velocity_violation_samples", "{}"),
            ("first velocity violation [s]", "first_velocity_violation_s", "{:.2f}"),
            ("largest excursion \\|e\\| [-]", "max_excursion", "{:.3f}"),
            ("final scale factor [-]", "scale_final", "{:.3f}"),
            ("final filter factor [-]", "filter_factor_final", "{:.3f}"),
            ("specific force RMSE x,y [m/s²]", "sf_rmse_mean_mps2", "{:.3f}"),
            ("angular rate RMSE [deg/s]", "w_rmse_mean_radps", "deg")]
    for label, key, fmt in spec:
        lines.append(f"| {label} | {table_cell(rows['classical'][key], fmt)} | {table_cell(rows['adaptive'][key], fmt)} |")
    lines += ["", f"Figure 5 ({c.get('figure5_file') or 'not drawn: --no-plots'}) shows actuator {c['figure5_actuator']}, the one with the largest "
              f"classical excursion; the dashed corridor is |e| = {c['trigger_excursion']:.3f}, where the map "
              "starts to scale down an actuator at rest.", ""]
    return "\n".join(lines)
