"""The one streamed path of every command that replays, in named stages:

    read → engine → sinks

- read: a drive as Blocks on the MCA grid: a log read block by block (io/stream.file_blocks)
  or a drive spooled once and replayed as often as a command needs (io/drive_spool.py);
- engine: the blocks through the MCA (`MCAStage`: classical is the adaptive MCA with the
  adaptation off) or through the optimal cueing (`OptimalStage`, window by window);
- sinks: each takes every block of the run with `add(samples)` and gives its result with
  `finish()`: the report's sums (`ReportSink`), the trace file (`TraceSink`), a figure's
  streamed reducer (`FigureSink`), columns kept on disk for a figure drawn after several runs
  (`SpoolSink`), the violations alone (`ViolationSink`). Anything with those two methods is
  a sink (a cue-cost accumulator is one more).

`stream` runs the stages: each sink in a thread of its own while the engine runs the next
block into the other of two buffers (the kernel, the perception filters and pyarrow release
the GIL), so memory is that of a few blocks whatever the drive's length. Nothing here
prints or exits: progress goes through a callback and errors are the package's exceptions.
`run` and `run_algorithm` keep a whole drive's arrays instead (a ReplayResult: tests, Python API).
"""

from __future__ import annotations

import json
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol

import numpy as np

from mca_cli.analysis.path_limits import path_limit_watch
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.analysis.report import ReportSums, compile_loops
from mca_cli.analysis.violations import ViolationCounter
from mca_cli.commands.common import KERNEL_ALGORITHMS, Progress, algorithm_label
from mca_cli.commands.htmlreport import HTML_NAME, html_image, write_report_html
from mca_cli.commands.options import TraceOptions
from mca_cli.config.inputs import note_input
from mca_cli.config.loaded_setup import Setup
from mca_cli.config.profile import as_profile
from mca_cli.conventions import specific_force
from mca_cli.core.engine import (Block, Engine, ReplayResult, block_columns, compiling, empty_block, run_drive,
                                 start_compiling)
from mca_cli.errors import SolveError
from mca_cli.io.drive import Drive
from mca_cli.io.drive_spool import ColumnSpool
from mca_cli.io.outputs import staged_output
from mca_cli.io.stream import Blocks, drive_blocks, file_blocks
from mca_cli.io.traces import TraceWriter, resolve_format
from mca_cli.render.figuredata import replay_reducer
from mca_cli.render.plot_process import plot_worker
from mca_cli.render.report_markdown import report_markdown


# --- what flows from the engine to the sinks ---------------------------------------------------

@dataclass(frozen=True)
class Samples:
    """One block of a run: the drive's samples and the engine's output for them. The arrays
    may be views of reused buffers: a sink copies what it keeps beyond `add`."""
    time_s: np.ndarray        # (n,) [s]
    veh_f_mps2: np.ndarray    # (n, 3) vehicle specific force f = a − g_vec (rest: 0, 0, +g)
    veh_w_radps: np.ndarray   # (n, 3) vehicle angular rate
    block: Block              # the engine's output (platform frame for sim_*)


class Sink(Protocol):
    """What a replay's blocks go to: `add` each block's samples, `finish` for the result."""

    def add(self, samples: Samples) -> None: ...

    def finish(self) -> Any: ...


@dataclass(frozen=True)
class Run:
    """One streamed run: its sinks' results (in the sinks' order), the factors the high-level
    unit holds at the end, what the optimiser did (optimal cueing, else None)."""
    results: list
    latched: tuple[float, float]
    solver: dict | None
    samples: int


# --- the engine stage ------------------------------------------------------------------------

class _Buffers:
    """Two engine blocks used in turn: the engine fills one while the sinks still read the other."""

    def __init__(self):
        self.blocks: list[Block | None] = [None, None]
        self.pending: list[list[Future]] = [[], []]
        self.k = 0

    def take(self, n: int) -> Block:
        """The buffer for the next block, once the sinks of the block before the last are done."""
        i = self.k % 2
        for f in self.pending[i]:
            f.result()
        if self.blocks[i] is None or self.blocks[i].n < n:
            self.blocks[i] = empty_block(n)
        return self.blocks[i]

    def hold(self, futures: list[Future]) -> None:
        self.pending[self.k % 2] = futures
        self.k += 1

    def drain(self) -> None:
        for fs in self.pending:
            for f in fs:
                f.result()


class MCAStage:
    """The drive through the MCA, its state carried from block to block; adaptive or not,
    starting from the `start` factors (default: the setup's, latched parameters included)."""
    reports_progress = False
    solver = None

    def __init__(self, setup: Setup, *, adaptive: bool, start: tuple[float, float] | None = None,
                 kernel_name: str | None = None):
        scale, filt = start if start is not None else setup.start_factors
        self.engine = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                             filter_factor=filt, kernel_name=kernel_name)

    def run(self, blocks: Blocks, buffers: _Buffers) -> Iterator[tuple]:
        for t, acc, om in blocks:
            yield t, acc, om, self.engine.step_block(acc, om, out=buffers.take(acc.shape[0]))

    @property
    def latched(self) -> tuple[float, float]:
        return self.engine.latched


class OptimalStage:
    """The drive through the optimal cueing (core/optimal.py), window by window; it reports
    its own progress. `latched`: the factors its report names (it runs no washout)."""
    reports_progress = True

    def __init__(self, setup: Setup, expected_samples: int, progress: Progress = None,
                 latched: tuple[float, float] = (1.0, 1.0)):
        from mca_cli.core.optimal import OptimalCueing

        self.cueing = OptimalCueing(setup.geometry, setup.washout.rate_hz, optimal_settings(setup), progress=progress,
                                    expected_samples=expected_samples, start_poses=_start_poses(setup))
        self.latched, self.solver = latched, None

    def run(self, blocks: Blocks, buffers: _Buffers) -> Iterator[tuple]:
        from mca_cli.core.optimal import OptimalSolveError

        try:
            for t, acc, om in blocks:
                yield from self.cueing.feed(t, acc, om)
            yield from self.cueing.finish()
        except OptimalSolveError as err:
            raise _solve_error(blocks.source, err) from None
        self.solver = self.cueing.info.as_dict()


class MpcStage:
    """The drive through the model-predictive cueing (core/mpc.py), step by step; it reports its
    own progress. `latched`: the factors its report names (it runs no washout)."""
    reports_progress = True

    def __init__(self, setup: Setup, expected_samples: int, progress: Progress = None,
                 latched: tuple[float, float] = (1.0, 1.0)):
        from mca_cli.core.mpc import MpcCueing

        self.cueing = MpcCueing(setup.geometry, setup.washout.rate_hz, setup.washout.mpc, setup.cost,
                                progress=progress, expected_samples=expected_samples)
        self.latched, self.solver = latched, None

    def run(self, blocks: Blocks, buffers: _Buffers) -> Iterator[tuple]:
        for t, acc, om in blocks:
            yield from self.cueing.feed(t, acc, om)
        yield from self.cueing.finish()
        self.solver = self.cueing.info.as_dict()


def engine_stage(setup: Setup, algorithm: str, *, start: tuple[float, float] | None = None,
                 expected_samples: int = 0, progress: Progress = None):
    """The engine stage of `algorithm` (classical, adaptive, optimal or mpc)."""
    if algorithm == "optimal":
        return OptimalStage(setup, expected_samples, progress, latched=start or (1.0, 1.0))
    if algorithm == "mpc":
        return MpcStage(setup, expected_samples, progress, latched=start or (1.0, 1.0))
    return MCAStage(setup, adaptive=algorithm == "adaptive", start=start)


def optimal_settings(setup: Setup):
    """The optimiser's settings for a setup: it minimises the setup's cue cost (config/cost.py)."""
    from mca_cli.core.optimal import OptimalSettings

    return OptimalSettings(cost=setup.cost)


def _start_poses(setup: Setup):
    """The adaptive MCA's poses, block by block: the feasible trajectory the optimisation starts from."""
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=True)
    return lambda acc, om: eng.step_block(acc, om).pose.copy()


def _solve_error(source: str, err):
    return SolveError(f"{source}: optimal cueing failed in {err} (docs/optimal.md)")


# --- running the stages ----------------------------------------------------------------------

def stream(blocks: Blocks, stage, sinks: list, progress: Progress = None) -> Run:
    """read → engine → sinks: every block of `blocks` through the engine `stage` into each sink
    (its own thread, blocks in order), then each sink's `finish()`."""
    buffers = _Buffers()
    pools = [ThreadPoolExecutor(1) for _ in sinks]
    try:
        for t, acc, om, block in stage.run(blocks, buffers):
            samples = Samples(t, specific_force(acc), om, block)
            buffers.hold([pool.submit(sink.add, samples) for pool, sink in zip(pools, sinks)])
            if progress is not None and not stage.reports_progress:
                progress(min(blocks.samples, blocks.expected_samples), blocks.expected_samples)
        buffers.drain()
    finally:
        for pool in pools:
            pool.shutdown(wait=True, cancel_futures=True)
    if progress is not None:
        progress(blocks.samples, blocks.samples)
    return Run([sink.finish() for sink in sinks], stage.latched, stage.solver, blocks.samples)


def blocks_of(drive) -> Blocks:
    """A drive as Blocks: a source that makes them (`.blocks()`: a spooled drive) or an
    in-memory Drive on the MCA grid."""
    return drive_blocks(drive) if isinstance(drive, Drive) else drive.blocks()


def report_run(setup: Setup, drive, algorithm: str, *, start: tuple[float, float] | None = None,
               progress: Progress = None, inputs: dict | None = None, notes: tuple[str, ...] = ()):
    """One drive (see blocks_of) through `algorithm` into its report alone: (ReplayReport, Run)."""
    blocks = blocks_of(drive)
    run_ = stream(blocks, engine_stage(setup, algorithm, start=start, expected_samples=blocks.expected_samples,
                                       progress=progress), [ReportSink(setup)], progress)
    rep = run_.results[0].report(run_.latched, algorithm=algorithm, inputs=inputs or {}, notes=notes,
                                 **solver_blocks(algorithm, run_.solver))
    return rep, run_


def solver_blocks(algorithm: str, solver: dict | None) -> dict:
    """The report's block of what the algorithm's solver did: `optimal` or `mpc` (none else)."""
    return {"mpc": solver} if algorithm.startswith("mpc") else {"solver": solver}


def violated(setup: Setup, drive, *, adaptive: bool = False, start: tuple[float, float] | None = None) -> bool:
    """Whether one drive (see blocks_of) leaves a limit through the MCA (tune's trial)."""
    run_ = stream(blocks_of(drive), MCAStage(setup, adaptive=adaptive, start=start), [ViolationSink(setup)])
    return run_.results[0].violated


# --- the sinks -------------------------------------------------------------------------------

class ReportSink:
    """The report's sums (analysis/report.py); finish() gives them (`.report(...)`). adaptive:
    the run is the adaptive MCA's, whose report says whether the map's path limits acted."""

    def __init__(self, setup: Setup, adaptive: bool = False):
        paths, mode = (path_limit_watch(setup.washout, setup.map), setup.washout.adaptive.mode) if adaptive else (None, None)
        self.sums = ReportSums(setup.geometry, setup.washout.rate_hz, setup.cost, paths, mode)

    def add(self, s: Samples) -> None:
        self.sums.add(s.time_s, s.block, s.veh_f_mps2, s.veh_w_radps)

    def finish(self) -> ReportSums:
        return self.sums


class ViolationSink:
    """The limit violations alone (analysis/violations.py); finish() gives the counter."""

    def __init__(self, setup: Setup):
        self.counter = ViolationCounter(setup.geometry, 1.0 / setup.washout.rate_hz)

    def add(self, s: Samples) -> None:
        self.counter.add(s.time_s, s.block.lengths_m, s.block.velocities_mps)

    def finish(self) -> ViolationCounter:
        return self.counter


class TraceSink:
    """The trace file (io/traces.py: CSV or Parquet, decimated, a subset of the columns)."""

    def __init__(self, path: Path, fmt: str, decimate: int = 1, columns: tuple[str, ...] = ()):
        self.writer = TraceWriter(path, fmt, decimate, list(columns) or None)

    def add(self, s: Samples) -> None:
        self.writer.write(block_columns(s.time_s, s.block, s.veh_f_mps2, s.veh_w_radps))

    def finish(self) -> Path:
        self.writer.close()
        return self.writer.path


class FigureSink:
    """A figure's streamed reducer (render/overview.py) fed rows(samples); finish() gives its FigureData."""

    def __init__(self, reducer, rows: Callable[[Samples], np.ndarray]):
        self.reducer, self.rows = reducer, rows

    def add(self, s: Samples) -> None:
        self.reducer.add(s.time_s, self.rows(s))

    def finish(self):
        return self.reducer.finish()


# the columns a run keeps for a figure drawn after several runs (SpoolSink, spooled_block)
SPOOLED = {"lengths_m": slice(0, 6), "velocities_mps": slice(6, 12), "scale": 12, "filter_factor": 13,
           "sim_f_mps2": slice(14, 17)}
SPOOLED_WIDTH = 17


class SpoolSink:
    """Each block's lengths, velocities, factors and simulator specific force, kept on disk;
    finish() gives the ColumnSpool (read back with spooled_block)."""

    def __init__(self, path: Path):
        self.spool = ColumnSpool(path, SPOOLED_WIDTH)

    def add(self, s: Samples) -> None:
        b = s.block
        self.spool.append(np.column_stack([b.lengths_m, b.velocities_mps, b.scale, b.filter_factor, b.sim_f_mps2]))

    def finish(self) -> ColumnSpool:
        return self.spool.close()


@dataclass(frozen=True)
class SpooledBlock:
    """Rows of a SpoolSink's spool by name: the parts of a Block a figure uses."""
    lengths_m: np.ndarray
    velocities_mps: np.ndarray
    scale: np.ndarray
    filter_factor: np.ndarray
    sim_f_mps2: np.ndarray


def spooled_block(rows: np.ndarray) -> SpooledBlock:
    """The spool's rows (n, k) as a SpooledBlock of named columns (views)."""
    return SpooledBlock(**{name: rows[:, cols] for name, cols in SPOOLED.items()})


# --- mca replay: the stages with the report, the traces and the actuator figure ----------------

def replay(setup: Setup, drive: Drive, out_dir: Path, *, algorithm: str, options: TraceOptions = TraceOptions(),
           progress: Progress = None, profile: Path | None = None) -> ReplayReport:
    """`mca replay` of a drive in memory (on the MCA grid): see replay_blocks."""
    return replay_blocks(setup, drive_blocks(drive), out_dir, algorithm=algorithm, options=options,
                         progress=progress, profile=profile)


def replay_file(setup: Setup, path: Path, out_dir: Path, *, algorithm: str, profile=None,
                repair=None, options: TraceOptions = TraceOptions(), progress: Progress = None,
                plotter=None) -> ReplayReport:
    """`mca replay` of a log file, streamed block by block whatever its form (default, a
    profile, repairs): memory independent of its length. A bad log is refused by the first
    reading pass, before anything is written. plotter: a plot process already started (else
    one is started here, before the log is read: it imports matplotlib meanwhile)."""
    note_input(path)   # before the outputs are staged: none of them may replace it
    worker = plot_worker(options.plots) if plotter is None else nullcontext(plotter)
    with worker as plotter:
        elsewhere = algorithm in KERNEL_ALGORITHMS and start_compiling()   # a first command: the kernel elsewhere
        if elsewhere and plotter is not None:
            plotter.yield_to_compile()
        blocks = file_blocks(path, setup.washout.rate_hz, profile=as_profile(profile), repair=repair)
        if elsewhere:   # and the report's loops here
            compile_loops()
        return replay_blocks(setup, blocks, out_dir, algorithm=algorithm, options=options, progress=progress,
                             profile=profile, plotter=plotter)


def replay_blocks(setup: Setup, blocks: Blocks, out_dir: Path, *, algorithm: str,
                  options: TraceOptions = TraceOptions(), progress: Progress = None,
                  profile: Path | None = None, plotter=None) -> ReplayReport:
    """A drive given as blocks through `algorithm` into traces, report.json, report.md,
    report.html and actuators.png in out_dir; returns the report. profile: the input profile
    the drive was read with (named in report.html). plotter: a plot process already started."""
    worker = plot_worker(options.plots, compiling()) if plotter is None else nullcontext(plotter)
    with staged_output(out_dir) as stage, worker as plotter:
        sinks = replay_sinks(setup, blocks, stage, algorithm, options)
        trace_name = f"traces.{resolve_format(options.fmt, blocks.expected_samples, options.decimate)}"
        stage_ = engine_stage(setup, algorithm, start=setup.start_factors, expected_samples=blocks.expected_samples,
                              progress=progress)
        run_ = stream(blocks, stage_, sinks, progress)
        rep = run_.results[0].report(run_.latched, algorithm=algorithm,
                                     inputs={"drive": blocks.source, **setup.inputs()},
                                     notes=tuple(blocks.notes) + setup.notes + options.notes(trace_name),
                                     **solver_blocks(algorithm, run_.solver))
        figure = run_.results[2] if plotter is not None else None
        _write_replay(stage, setup, blocks.source, rep, algorithm, figure, options, plotter, profile)
    return rep


def replay_sinks(setup: Setup, blocks: Blocks, stage, algorithm: str, options: TraceOptions) -> list:
    """The report's sums, the trace file and (with plots) the actuator figure's reducer."""
    fmt = resolve_format(options.fmt, blocks.expected_samples, options.decimate)
    sinks = [ReportSink(setup, algorithm == "adaptive"),
             TraceSink(stage.path(f"traces.{fmt}"), fmt, options.decimate, options.columns)]
    if options.plots:
        reducer = replay_reducer(setup.geometry, blocks.expected_samples, blocks.rate_hz, algorithm == "adaptive",
                                 setup.start_factors[0], options.style, mode=setup.washout.adaptive.mode)
        sinks.append(FigureSink(reducer, lambda s: np.hstack([s.block.lengths_m, s.block.velocities_mps,
                                                              s.block.scale[:, None]])))
    return sinks


def _write_replay(stage, setup: Setup, source: str, rep: ReplayReport, algorithm: str, figure,
                  options: TraceOptions, plotter, profile) -> None:
    """report.json, report.md, the figures (drawn meanwhile by the plot process), report.html."""
    label = algorithm_label(algorithm, setup)
    title = f"mca replay — {source}"
    figures = _draw_replay_figures(stage, plotter, setup, f"{source} — {label} — {setup.geometry.name}",
                                   algorithm == "adaptive", figure, rep, options) if plotter is not None else []
    stage.path("report.json").write_text(json.dumps(rep.to_json(), indent=2) + "\n", encoding="utf-8")
    md = report_markdown(rep, title, label)
    stage.path("report.md").write_text(md, encoding="utf-8")
    if plotter is not None:
        plotter.wait()
    if options.html:
        write_report_html(stage.path(HTML_NAME), options.style.titled(title), md, figures, setup, profile)


def _draw_replay_figures(stage, plotter, setup: Setup, auto_title: str, adaptive: bool, data,
                         rep: ReplayReport, options: TraceOptions) -> list:
    """Send actuators.png (and actuators_each.png) to the plot process; returns (caption,
    file report.html embeds) of each."""
    import mca_cli.render.timeplots as timeplots

    figures, jobs = [], []

    def job(name, caption, fn, *args, **kw):
        path = stage.path(f"{name}.{options.plot_format}")
        shown, extra = html_image(path)
        jobs.append((fn, path, args, {"title": options.style.titled(auto_title), "style": options.style,
                                      "also_png": extra, **kw}))
        figures.append((caption, shown))

    job("actuators", "actuator lengths and velocities against their limits"
        + (", the adaptive scale factor" if adaptive else ""), timeplots.plot_actuators, data,
        setup.geometry, adaptive=adaptive)
    if options.actuator_plots:
        job("actuators_each", "each actuator's length and velocity against its limits",
            timeplots.plot_actuator_multiples, data, setup.geometry, rep)
    plotter.draw_many(jobs)
    return figures


# --- whole drives in memory (tests, Python API) ------------------------------------------------

def run(setup: Setup, drive: Drive, *, adaptive: bool, start: tuple[float, float] | None = None,
        progress: Progress = None, kernel_name: str | None = None) -> ReplayResult:
    """One drive through the engine, starting from `start` factors (default: the setup's),
    every sample's arrays kept (ReplayResult; `.to_pandas()` gives the traces)."""
    scale, filt = start if start is not None else setup.start_factors
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, scale=scale,
                 filter_factor=filt, kernel_name=kernel_name)
    return run_drive(eng, drive.time_s, drive.accel_mps2, drive.omega_radps, progress=progress)


def run_algorithm(setup: Setup, drive: Drive, algorithm: str, *, start: tuple[float, float] | None = None,
                  progress: Progress = None) -> ReplayResult:
    """One drive through `algorithm` (classical, adaptive, optimal or mpc), whole arrays kept."""
    if algorithm == "mpc":
        from mca_cli.core.mpc import mpc_trajectory

        block, info = mpc_trajectory(setup.geometry, setup.washout.rate_hz, drive.accel_mps2, drive.omega_radps,
                                     setup.washout.mpc, setup.cost, progress=progress)
        return ReplayResult(setup.washout.rate_hz, np.asarray(drive.time_s, dtype=float), block,
                            specific_force(drive.accel_mps2), np.asarray(drive.omega_radps, dtype=float),
                            1.0, 1.0, (1.0, 1.0), info.as_dict())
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
