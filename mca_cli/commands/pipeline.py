"""Running loaded drives through the engine, shared by the commands: one drive in memory
(`run`), or a drive as blocks streamed into its traces, report and plot (`replay_blocks`).

Nothing here prints or exits: progress goes through a callback and errors are the package's
exceptions. The commands themselves (loading their inputs, writing all their outputs) are
the modules beside this one, one per command.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np

from mca_cli.conventions import BLOCK_SAMPLES, specific_force
from mca_cli.io.drive import Drive
from mca_cli.core.engine import Engine, ReplayResult, block_columns, empty_block, run_drive
from mca_cli.config.inputs import note_input
from mca_cli.io.outputs import staged_output
from mca_cli.commands.common import algorithm_label
from mca_cli.commands.options import TraceOptions
from mca_cli.analysis.path_limits import path_limit_watch
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.analysis.report import ReportSums
from mca_cli.config.profile import as_profile
from mca_cli.config.loaded_setup import Setup
from mca_cli.io.stream import Blocks, drive_blocks, file_blocks
from mca_cli.io.traces import TraceWriter, resolve_format
from mca_cli.commands.htmlreport import HTML_NAME, html_image, write_report_html
from mca_cli.render.figuredata import replay_reducer
from mca_cli.render.report_markdown import report_markdown

Progress = Callable[[int, int], None] | None


def run(setup: Setup, drive: Drive, *, adaptive: bool, start: tuple[float, float] | None = None,
        progress: Progress = None, kernel_name: str | None = None) -> ReplayResult:
    """One drive through the engine, starting from `start` factors (default: the setup's)."""
    scale, filt = start if start is not None else setup.start_factors
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                 filter_factor=filt, kernel_name=kernel_name)
    return run_drive(eng, drive.time_s, drive.accel_mps2, drive.omega_radps, progress=progress)


def run_algorithm(setup: Setup, drive: Drive, algorithm: str, *, start: tuple[float, float] | None = None,
                  progress: Progress = None) -> ReplayResult:
    """One drive through `algorithm` (classical, adaptive or optimal), whole arrays kept."""
    if algorithm != "optimal":
        return run(setup, drive, adaptive=algorithm == "adaptive", start=start, progress=progress)
    from mca_cli.core.optimal import OptimalSolveError, optimal_trajectory

    try:
        block, info = optimal_trajectory(setup.geometry, setup.washout.rate_hz, drive.accel_mps2, drive.omega_radps,
                                         optimal_settings(setup), progress=progress, start_poses=_start_poses(setup))
    except OptimalSolveError as err:
        raise _solve_error(drive.source, err) from None
    return ReplayResult(setup.washout.rate_hz, np.asarray(drive.time_s, dtype=float), block,
                        specific_force(drive.accel_mps2), np.asarray(drive.omega_radps, dtype=float),
                        1.0, 1.0, (1.0, 1.0), info.as_dict())


def optimal_settings(setup: Setup):
    """The optimiser's settings for a setup: the false rotation is limited to the washout's tilt rate."""
    from mca_cli.core.optimal import OptimalSettings

    return OptimalSettings(false_rate_limit_radps=setup.washout.tilt.rate_limit_radps)


def _start_poses(setup: Setup):
    """The adaptive MCA's poses, block by block: the feasible trajectory the optimisation starts from."""
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=True)
    return lambda acc, om: eng.step_block(acc, om).pose.copy()


def _solve_error(source: str, err):
    from mca_cli.errors import SolveError

    return SolveError(f"{source}: optimal cueing failed in {err} (docs/optimal.md)")


def _optimal_stream(setup: Setup, blocks: Blocks, solver: dict, progress: Progress):
    """(time, accel, omega, Block) of a drive given as blocks, through the optimal cueing, window
    by window; `solver` receives what the optimiser did."""
    from mca_cli.core.optimal import OptimalCueing, OptimalSolveError

    oc = OptimalCueing(setup.geometry, setup.washout.rate_hz, optimal_settings(setup), progress=progress,
                       expected_samples=blocks.expected_samples, start_poses=_start_poses(setup))
    try:
        for t, acc, om in blocks:
            yield from oc.feed(t, acc, om)
        yield from oc.finish()
    except OptimalSolveError as err:
        raise _solve_error(blocks.source, err) from None
    solver.update(oc.info.as_dict())


def replay(setup: Setup, drive: Drive, out_dir: Path, *, algorithm: str, options: TraceOptions = TraceOptions(),
           progress: Progress = None, profile: Path | None = None) -> ReplayReport:
    """`mca replay`: traces, report.json, report.md, report.html and actuators.png in out_dir.
    Returns the report. profile: the input profile the drive was read with (named in report.html)."""
    return replay_blocks(setup, drive_blocks(drive), out_dir, algorithm=algorithm, options=options,
                         progress=progress, profile=profile)


def replay_file(setup: Setup, path: Path, out_dir: Path, *, algorithm: str, profile=None,
                repair=None, options: TraceOptions = TraceOptions(), progress: Progress = None) -> ReplayReport:
    """`mca replay` of a log file, streamed block by block whatever its form (default, a
    profile, repairs): memory independent of its length. A bad log is refused by the first
    reading pass, before anything is written."""
    note_input(path)   # before the outputs are staged: none of them may replace it
    blocks = file_blocks(path, setup.washout.rate_hz, profile=as_profile(profile), repair=repair)
    return replay_blocks(setup, blocks, out_dir, algorithm=algorithm, options=options, progress=progress,
                         profile=profile)


def replay_blocks(setup: Setup, blocks: Blocks, out_dir: Path, *, algorithm: str,
                  options: TraceOptions = TraceOptions(), progress: Progress = None,
                  profile: Path | None = None) -> ReplayReport:
    """A drive given as blocks through the engine; each block is written, counted into the
    report and into the plot's envelope, then dropped, so memory stays that of a few blocks.

    Two cores are used: the plot is drawn by a second process started first (it imports
    matplotlib meanwhile), and each block's traces are written by a thread (pyarrow releases
    the GIL) while the next block runs through the engine and into the report."""
    from concurrent.futures import ThreadPoolExecutor

    adaptive = algorithm == "adaptive"
    label = algorithm_label(algorithm, setup)
    with staged_output(out_dir) as stage:
        plotter = None
        if options.plots:
            import mca_cli.render.timeplots as timeplots
            from mca_cli.render.plot_process import PlotProcess

            plotter = PlotProcess()
        # the plot process writes into the staging folder: on any failure or interrupt it is
        # ended here, before the folder is discarded, so that nothing it writes late is left
        try:
            scale, filt = setup.start_factors
            eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                         filter_factor=filt)
            sums = ReportSums(setup.geometry, setup.washout.rate_hz, setup.cost,
                              path_limit_watch(setup.washout, setup.map) if adaptive else None)
            # two buffers: the engine fills one while the writer thread still reads the other
            bufs = (empty_block(BLOCK_SAMPLES), empty_block(BLOCK_SAMPLES))
            figure = (replay_reducer(setup.geometry, blocks.expected_samples, blocks.rate_hz, adaptive, scale,
                                     options.style) if plotter is not None else None)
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
                    if figure is not None:
                        figure.add(t, np.hstack([b.lengths_m, b.velocities_mps, b.scale[:, None]]))

                solver: dict = {}
                source = (_optimal_stream(setup, blocks, solver, progress) if algorithm == "optimal" else
                          ((t, acc, om, None) for t, acc, om in blocks))
                for k, (t, acc, om, b) in enumerate(source):
                    for f in pending[k % 2]:
                        f.result()
                    if b is None:
                        b = eng.step_block(acc, om, out=bufs[k % 2])
                    veh_f = specific_force(acc)
                    pending[k % 2] = [pool.submit(writer.write, block_columns(t, b, veh_f, om)),
                                      sum_pool.submit(add_sums, t, b, veh_f, om)]
                    if progress is not None and algorithm != "optimal":   # the optimiser reports its own
                        progress(min(blocks.samples, blocks.expected_samples), blocks.expected_samples)
                for fs in pending:
                    for f in fs:
                        f.result()
            if progress is not None:
                progress(blocks.samples, blocks.samples)
            rep = sums.report(eng.latched, algorithm=algorithm, inputs={"drive": blocks.source, **setup.inputs()},
                              notes=tuple(blocks.notes) + setup.notes,
                              solver=solver if algorithm == "optimal" else None)
            title = f"mca replay — {blocks.source}"
            figures, jobs = [], []   # (caption, file report.html embeds); (fn, path, args, kwargs) to draw

            def figure_job(name, caption, fn, *args, **kw):
                path = stage.path(f"{name}.{options.plot_format}")
                shown, extra = html_image(path)
                auto = f"{blocks.source} — {label} — {setup.geometry.name}"
                jobs.append((fn, path, args, {"title": options.style.titled(auto), "style": options.style,
                                              "also_png": extra, **kw}))
                figures.append((caption, shown))

            if plotter is not None:
                data = figure.finish()
                figure_job("actuators", "actuator lengths and velocities against their limits"
                           + (", the adaptive scale factor" if adaptive else ""), timeplots.plot_actuators, data,
                           setup.geometry, adaptive=adaptive)
                if options.actuator_plots:
                    figure_job("actuators_each", "each actuator's length and velocity against its limits",
                               timeplots.plot_actuator_multiples, data, setup.geometry, rep)
                plotter.draw_many(jobs)
            stage.path("report.json").write_text(json.dumps(rep.to_json(), indent=2) + "\n", encoding="utf-8")
            md = report_markdown(rep, title, label)
            stage.path("report.md").write_text(md, encoding="utf-8")
            if plotter is not None:
                plotter.wait()
            if options.html:
                write_report_html(stage.path(HTML_NAME), options.style.titled(title), md, figures, setup, profile)
        finally:
            if plotter is not None:
                plotter.close()
    return rep
