"""The `mca` command line: a thin Typer layer over mca_cli.commands.

Each option is declared once here (`Annotated[...]`) and shared by the commands that take it;
the shared groups (setup files, repairs, traces and figures) are built into the typed objects
of commands/options.py in one place (`_options`), so a command here receives those objects and
calls the one function of commands/<command>.py that does all of its work with them (the
Python API takes the same objects and does what the CLI does). Outcomes map to exit codes here
and only here: 0 success, 1 limits violated with --fail-on-violation (or a failing `regress`),
2 bad input or usage (one line on stderr, nothing written).
"""

from __future__ import annotations

import inspect
import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Optional, get_type_hints

import typer

from mca_cli import __version__
from mca_cli.cli_options import (PLOT_FORMAT_HELP, PLOTS, REPAIR, REPLAY_TRACES, SETUP, STUDY_TUNING, STYLE, TRACES,
                                 TUNE, Algorithm, AlgorithmOpt, BatchCommand, Drive, Drives, FailOn, Geometry, Holdout,
                                 Insecure, OptionGroup, OutDir, Profile, Quiet, Scheduler)
from mca_cli.cli_progress import Progress as _Progress
from mca_cli.errors import MCAError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None, context_settings={"help_option_names": ["-h", "--help"]},
                  help="Replay vehicle motion through classical and self-adapting motion cueing for a hexapod.")
map_app = typer.Typer(no_args_is_help=True, help="Generate and draw adaptive scale maps.",
                      context_settings={"help_option_names": ["-h", "--help"]})
app.add_typer(map_app, name="map")


def _options(*groups: OptionGroup):
    """A command taking each group's object (its `param`) as a Typer command taking the group's
    options: they are added to the signature Typer reads, and built into the object per call."""
    def wrap(fn):
        hints = get_type_hints(fn, include_extras=True)   # the groups' parameters carry none
        own = [p.replace(annotation=hints[p.name], kind=p.KEYWORD_ONLY)
               for p in inspect.signature(fn).parameters.values() if p.name not in {g.param for g in groups}]
        added = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=decl)
                 for g in groups for name, (decl, default) in g.options.items()]

        def command(**values):
            for g in groups:
                values[g.param] = g.build({name: values.pop(name) for name in g.options})
            return fn(**values)

        params = own + added
        command.__name__, command.__doc__, command.__module__ = fn.__name__, fn.__doc__, fn.__module__
        command.__signature__ = inspect.Signature(params)
        command.__annotations__ = {p.name: p.annotation for p in params}
        return command
    return wrap


def _version(value: bool):
    if value:
        typer.echo(f"mca {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="Show the version and exit.")] = False):
    pass


def _finish(outcome, quiet: bool = False, fail_on_violation: bool = False) -> None:
    """Print what a command function did and exit with the code it asks for."""
    if outcome.details:
        typer.echo(outcome.details)
    if outcome.message and not quiet:
        typer.echo(outcome.message)
    for line in outcome.errors:
        sys.stderr.write(f"mca: error: {line}\n")
    if outcome.exit_code:
        raise typer.Exit(outcome.exit_code)
    if fail_on_violation and outcome.violated:
        raise typer.Exit(1)


# --- the commands ------------------------------------------------------------------------------

@app.command()
@_options(SETUP, REPAIR, REPLAY_TRACES)
def replay(drive: Drive, out: OutDir, setup, repair, traces, algorithm: AlgorithmOpt = Algorithm.adaptive,
           profile: Profile = None, fail_on_violation: FailOn = False, quiet: Quiet = False):
    """Replay a drive: traces, report.json, report.md, report.html and actuators.png in --out."""
    from mca_cli.commands import head_start

    head_start.begin(traces.plots)   # before the command's imports
    from mca_cli.commands.replay import replay as run

    _finish(run(drive, out, algorithm=algorithm.value, setup=setup, profile=profile, repair=repair, traces=traces,
                progress=_Progress(f"replay {drive.name}", quiet)), quiet, fail_on_violation)


@app.command()
@_options(SETUP.but("mode", "cost", "preview_s", "preview_error"), REPAIR)
def runin(drives: Drives, out: Annotated[Path, typer.Option("--out", help="Latched parameters YAML to write.")],
          setup, repair, profile: Profile = None, quiet: Quiet = False):
    """Run-in: adaptive (latch) over the drives in sequence; write the latched factors."""
    from mca_cli.commands.runin import runin as run

    _finish(run(drives, out, setup=setup, profile=profile, repair=repair, progress=_Progress("run-in", quiet)), quiet)


@app.command()
@_options(SETUP, REPAIR, TRACES)
def compare(drive: Drive, out: OutDir, setup, repair, traces, profile: Profile = None,
            also: Annotated[Optional[list[Algorithm]], typer.Option(
                "--also", help="Also run this algorithm (repeatable): optimal adds the fidelity bound, mpc the "
                               "model-predictive cueing, to the report and Figure 5; classical and adaptive always "
                               "run.")] = None,
            algorithm: Annotated[Optional[list[Algorithm]], typer.Option(
                "--algorithm", hidden=True, help="The former name of --also.")] = None,
            fail_on_violation: Annotated[bool, typer.Option(
                "--fail-on-violation", help="Exit 1 when the adaptive run violates a limit.")] = False,
            quiet: Quiet = False):
    """Classical vs adaptive on one drive: Figure 5 (figure5.png), comparison.md/json, report.html and both traces."""
    from mca_cli.commands import head_start

    head_start.begin(traces.plots)   # before the command's imports
    from mca_cli.commands.compare import compare as run

    if algorithm:   # elsewhere --algorithm chooses the one algorithm run; here both always run
        sys.stderr.write("mca: warning: compare --algorithm is now --also (classical and adaptive always run)\n")
        # the former option's classical or adaptive named what runs anyway: kept working, as before
        algorithm = [a for a in algorithm if a.value not in ("classical", "adaptive")]
    _finish(run(drive, out, setup=setup, profile=profile, repair=repair, traces=traces,
                algorithms=tuple(a.value for a in (also or []) + (algorithm or [])),
                progress=_Progress(f"compare {drive.name}", quiet)),
            quiet, fail_on_violation)


@app.command()
@_options(SETUP.only("geometry", "washout", "rate_hz", "cost"), REPAIR, TUNE)
def tune(drives: Drives, out: Annotated[str, typer.Option("--out", metavar="PATH", help="Tuned washout YAML to write (its "
                                                                         "<name>.tune.md, .tune.json and .tune_convergence.png "
                                                                         "go beside it).")],
         setup, repair, options, profile: Profile = None, holdout: Holdout = None,
         cutoff_shift: Annotated[float, typer.Option("--cutoff-shift", help="Multiply the high-pass cut-offs by this before tuning.")] = 1.0,
         scheduler: Scheduler = None, insecure: Insecure = False, quiet: Quiet = False):
    """Tune the washout: the least cue cost over the drives with no limit left on any (docs/tuning.md)."""
    from mca_cli.commands.tune import tune as run

    _finish(run(drives, out, setup=setup, profile=profile, repair=repair, cutoff_shift=cutoff_shift,
                scheduler=scheduler, insecure=insecure, options=options, holdout=holdout or None,
                progress=_Progress("tune", quiet, "evaluations")), quiet)


@app.command()
@_options(SETUP.only("washout", "scale_map", "rate_hz", "cost"), REPAIR, PLOTS, STUDY_TUNING)
def study(drives: Drives, out: OutDir, setup, repair, traces, tuning,
          geometry: Annotated[Optional[list[Path]], typer.Option(
              "--geometry", help="Simulator geometry YAML (default: shipped generic hexapod); repeat it to "
                                 "compare platforms (hardware sizing).")] = None,
          profile: Profile = None,
          optimal: Annotated[bool, typer.Option("--optimal/--no-optimal", help="The optimal-cueing bound and each MCA's "
                                                "share of the achievable gain; --no-optimal leaves them out and saves "
                                                "the bound's solve, the slowest part (docs/optimal.md).")] = True,
          preview: Annotated[Optional[list[float]], typer.Option(
              "--preview", metavar="S", help="Add a model-predictive cueing row with S seconds of preview; repeat "
                                             "it to see the worth of each preview in one table (docs/mpc.md).")] = None,
          scheduler: Scheduler = None, insecure: Insecure = False, quiet: Quiet = False):
    """Study table: classical default, worst-case and fully tuned, adaptive fresh, after run-in and tuned, and the optimal bound."""
    from mca_cli.commands.study import study as run

    _finish(run(drives, out, setup=setup, geometries=list(geometry or ()), profile=profile, repair=repair,
                traces=traces, optimal=optimal, progress=_Progress("study", quiet, "drives"), scheduler=scheduler,
                insecure=insecure, previews=tuple(preview or ()), tuning=tuning), quiet)


@app.command()
@_options(SETUP.only("geometry", "washout", "scale_map", "rate_hz"), REPAIR)
def regress(drives: Drives, baseline: Annotated[Path, typer.Option("--baseline", help="Baseline JSON of metrics and tolerances.")],
            setup, repair, update: Annotated[bool, typer.Option("--update", help="Rewrite the baseline from this run.")] = False,
            profile: Profile = None, scheduler: Scheduler = None, insecure: Insecure = False, quiet: Quiet = False):
    """Regression check: replay (classical and adaptive), compare with the baseline, exit 1 on a new violation or a fidelity loss."""
    from mca_cli.commands.regress import regress as run

    _finish(run(drives, baseline, update=update, setup=setup, profile=profile, repair=repair,
                progress=_Progress("regress", quiet, "drives"), scheduler=scheduler,
                insecure=insecure), quiet)


@app.command()
@_options(SETUP, REPAIR, TRACES)
def batch(drives: Drives,
          out: Annotated[Path, typer.Option("--out", help="Output directory: a folder per drive and summary.csv/.md.")],
          setup, repair, traces,
          command: Annotated[BatchCommand, typer.Option("--command", help="What to run on each drive.")] = BatchCommand.replay,
          jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", min=1, help="Parallel processes (default: the number of cores).")] = None,
          algorithm: AlgorithmOpt = Algorithm.adaptive, profile: Profile = None, fail_on_violation: FailOn = False,
          scheduler: Scheduler = None, insecure: Insecure = False, quiet: Quiet = False):
    """Many drives in parallel processes (or on a Dask cluster): each drive's outputs in its own folder, a summary table.

    Exit 2 if any drive had bad input (the others still run and are written), 1 with
    --fail-on-violation if any run left a limit."""
    from mca_cli.commands.batch import batch as run

    _finish(run(drives, out, command=command.value, jobs=jobs, algorithm=algorithm.value, setup=setup, profile=profile,
                repair=repair, traces=traces, progress=_Progress("batch", quiet, "drives"), scheduler=scheduler,
                insecure=insecure),
            quiet, fail_on_violation)


@app.command()
@_options(SETUP.only("geometry", "scale_map", "rate_hz"), PLOTS.only("no_plots", "plot_format", "dpi", "title", "no_html"))
def omct(out: Annotated[Path, typer.Option("--out", help="Output directory: omct.json, omct.md, report.html, omct.png.")],
         setup, traces,
         algorithm: Annotated[Optional[list[Algorithm]], typer.Option(
             "--algorithm", metavar="classical|adaptive|optimal|mpc",
             help="MCA to test; repeat to overlay several (default: classical and adaptive, within 0.1 % "
                  "of each other at the test amplitudes; optimal solves 72 offline problems, minutes).")] = None,
         washout: Annotated[Optional[list[Path]], typer.Option(
             "--washout", metavar="<path>",
             help="Washout parameters YAML (repeat to overlay several tunings; default: shipped).")] = None,
         amplitude_scale: Annotated[Optional[list[float]], typer.Option(
             "--amplitude-scale", metavar="K", help="Multiple of the linear-range input amplitudes (repeat to overlay; "
                                                   "above 1 the limits and the adaptive unit bend the response).")] = None,
         quiet: Quiet = False):
    """Frequency response (OMCT-style): gain and phase of ten tests at twelve frequencies, Bode plot.

    Every combination of the --washout, --algorithm and --amplitude-scale given is one run,
    overlaid in one figure (docs/omct.md)."""
    from mca_cli.commands.omct import omct as run

    _finish(run(out, algorithm=[a.value for a in algorithm or ()] or None, setup=setup, washouts=list(washout or ()),
                amplitude_scale=amplitude_scale, traces=traces, progress=_Progress("omct", quiet, "replays")), quiet)


@app.command()
@_options(SETUP.only("washout", "rate_hz"), REPAIR)
def check(log: Drive, setup, repair, profile: Profile = None):
    """Dry run: read the log as a replay would and print its rate, duration, channels, sign checks
    and warnings; writes nothing. Exit 0 if it would replay, 2 if not."""
    from mca_cli.commands.check import check as run

    _finish(run(log, profile=profile, setup=setup, repair=repair))


@app.command()
@_options(REPAIR)
def convert(log: Drive, out: Annotated[Path, typer.Option("--out", help="Default-form file to write: .csv or .parquet.")],
            repair, profile: Profile = None, quiet: Quiet = False):
    """Write a log in the default form (time, ax … wz [, speed]) at its own rate, read through --profile."""
    from mca_cli.commands.convert import convert as run

    _finish(run(log, out, profile=profile, repair=repair), quiet)


@map_app.command("generate")
@_options(SETUP.only("geometry", "washout", "mode"))
def map_generate(out: Annotated[Path, typer.Option("--out", help="Map YAML to write.")], setup,
                 a_stop: Annotated[Optional[float], typer.Option("--a-stop", help="Stopping deceleration [m/s²] (default: the geometry's max_acceleration).")] = None,
                 trigger: Annotated[Optional[float], typer.Option(help="Predicted |e| where downscaling starts.")] = None,
                 full: Annotated[Optional[float], typer.Option(help="Predicted |e| where the factors reach their floors.")] = None,
                 velocity_trigger: Annotated[Optional[float], typer.Option(help="|v|/max_velocity where downscaling starts at any excursion (below 1).")] = None,
                 scale_floor: Annotated[Optional[float], typer.Option(help="Smallest scale factor.")] = None,
                 filter_floor: Annotated[Optional[float], typer.Option(help="Smallest filter factor (derived maps too: their floor is found at it; default 0.4).")] = None,
                 quiet: Quiet = False):
    """Derive a scale map for a geometry and a washout: path limits, floors and trigger corridor
    from the platform's workspace and the washout's worst case (docs/algorithm.md), calibrated
    in the high-level unit's mode (--mode; the map covers that mode and those that give the
    factor back later). Giving
    --trigger, --full, --velocity-trigger or --scale-floor writes the plain stopping-distance
    map with those settings instead; --a-stop and --filter-floor apply to both."""
    from mca_cli.commands.map import generate

    _finish(generate(out, setup=setup, a_stop=a_stop, trigger=trigger, full=full, velocity_trigger=velocity_trigger,
                     scale_floor=scale_floor, filter_floor=filter_floor,
                     progress=_Progress("map generate", quiet, "settings")), quiet)


@app.command()
@_options(STYLE)
def workspace(out: OutDir, style, geometry: Geometry = None,
              plot_format: Annotated[str, typer.Option("--plot-format", metavar="SUFFIX", help=PLOT_FORMAT_HELP)] = "png",
              quiet: Quiet = False):
    """The platform's datasheet: single-DOF excursions and velocities from neutral, and the tilt it
    holds with a stroke reserve (workspace.md, workspace.json, workspace.png)."""
    from mca_cli.commands.workspace import workspace as run

    _finish(run(out, geometry=geometry, plot_format=plot_format, style=style), quiet)


@map_app.command("show")
@_options(STYLE)
def map_show(style, map_file: Annotated[Optional[Path], typer.Argument(help="Map YAML (default: shipped map).")] = None,
             out: Annotated[Path, typer.Option("--out", help="Image to write (suffix picks the format).")] = Path("map.png"),
             quiet: Quiet = False):
    """Draw a map as a surface (the paper's Figure 4) with the trigger corridor marked."""
    from mca_cli.commands.map import show

    _finish(show(map_file, out, style=style), quiet)


# Typer's usage error class (click's, or the copy newer Typer vendors), found without
# importing a private module.
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


class _Stop(BaseException):
    """Ctrl-C (SIGINT) or SIGTERM while a command runs. Not a KeyboardInterrupt, which Typer
    would turn into a silent exit 130: this one reaches main(), and on its way every staged
    output is discarded (outputs.staged_output)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


_show_warning = None  # Python's own warning printer, for warnings that are not the package's


def _on_signal(signum, frame):
    from mca_cli.io.outputs import note_stop

    note_stop(signum)
    raise _Stop(signum)


def run() -> None:
    """The `mca` console script and `python -m mca_cli`: main(), then the process ends at once
    with its exit code. Once the command is done, every output is in place and the streams are
    flushed; ending the process there skips C++ static destructors, where a native thread pool
    (pyarrow's) torn down late could abort a finished run ("terminate called without an active
    exception", exit 134 instead of the command's code). A Dask client's cleanup runs as usual."""
    import os

    code = main()
    if "distributed" in sys.modules:
        sys.exit(code)
    if "mca_cli.io.compression" in sys.modules:   # os._exit skips atexit: the temporaries go now
        sys.modules["mca_cli.io.compression"].remove_temporaries()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    """Console entry point: one line and exit 2 for bad input, never a traceback.

    Ctrl-C and SIGTERM stop the command cleanly (exit 130 / 143, one line, no output)."""
    import signal
    import threading

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(sig) is not signal.SIG_IGN:  # keep `nohup` / background semantics
                previous[sig] = signal.signal(sig, _on_signal)
    try:
        return _main(argv)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        head_start = sys.modules.get("mca_cli.commands.head_start")
        if head_start is not None:   # a plot process started for a command that was refused
            head_start.end()
        jit = sys.modules.get("mca_cli.core.jit")   # loaded only by a command that compiles
        if jit is not None:   # a kernel compile the command started and no longer needs ends with it
            jit.stop_elsewhere()


def _warn(message, category, filename, lineno, file=None, line=None):
    """The package's warnings as one line on stderr; others as Python shows them."""
    from mca_cli.errors import MCAWarning

    if issubclass(category, MCAWarning):
        sys.stderr.write(f"mca: warning: {' '.join(str(message).split())}\n")
    elif issubclass(category, RuntimeWarning):   # numpy's floating-point ones: overflow, invalid value
        sys.stderr.write(f"mca: warning: {filename.rsplit('/', 1)[-1]}:{lineno}: {' '.join(str(message).split())} "
                         "(a computation left the finite numbers: an input at the edge of its range? "
                         "results may hold inf or NaN)\n")
    else:
        _show_warning(message, category, filename, lineno, file, line)


@lru_cache(maxsize=1)
def _command():
    """The Click command Typer builds from `app` (about 0.15 s of introspection of every
    command's options): built once in a process that calls main() many times (the tests)."""
    return typer.main.get_command(app)


def _empty_option(args: list[str]) -> str | None:
    """The first option given an empty value (`--out ''`, `--out=`), or None."""
    for i, arg in enumerate(args):
        if arg == "--":
            return None
        if arg.startswith("--") and arg.endswith("=") and len(arg) > 3:
            return arg[:-1]
        if arg.startswith("--") and "=" not in arg and i + 1 < len(args) and not args[i + 1].strip():
            return arg
    return None


def _main(argv: list[str] | None = None) -> int:
    import warnings

    from mca_cli.config.inputs import clear_inputs
    from mca_cli.io.outputs import clear_stop

    clear_stop()   # a stop of an earlier in-process call is not this command's
    clear_inputs()   # nor are its inputs (no output may replace an input of this run)
    args = sys.argv[1:] if argv is None else argv
    if warnings.showwarning is not _warn:
        global _show_warning
        _show_warning = warnings.showwarning
        warnings.showwarning = _warn
    empty = _empty_option(args)
    if empty is not None:   # Typer would read --out '' as '.', --scheduler '' as no cluster
        sys.stderr.write(f"mca: error: {empty}: is empty (expected a value)\n")
        return 2
    try:
        result = _command()(args=args, prog_name="mca", standalone_mode=False)
    except MCAError as err:
        sys.stderr.write(f"mca: error: {' '.join(str(err).splitlines())}\n")
        return 2
    except _UsageError as err:
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `mca` / `mca map`: help, exit 2
            sys.stderr.write(err.format_message() + "\n")
            return 2
        ctx = getattr(err, "ctx", None)
        cmd = ctx.command_path if ctx is not None else "mca"
        message = " ".join(err.format_message().split())
        sys.stderr.write(f"{cmd}: error: {message} (see '{cmd} --help')\n")
        return 2
    except (_Stop, KeyboardInterrupt, typer.Abort) as err:
        import signal

        from mca_cli.io.outputs import clear_stop, stopped_after_commit

        clear_stop()

        signum = err.signum if isinstance(err, _Stop) else signal.SIGINT
        what = "terminated" if signum == signal.SIGTERM else "interrupted"
        done = ("the outputs were already complete and in place" if stopped_after_commit()
                else "no output was written")
        sys.stderr.write(f"mca: {what}; {done}\n")
        return 128 + int(signum)
    except OSError as err:
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        problem = " ".join(str(err.strerror or err).split())
        sys.stderr.write(f"mca: error: {where}{problem} (no output was written)\n")
        return 2
    except Exception as err:  # a bug: say so in one line, keep the traceback for developers
        if type(err).__name__ == "Exit" and hasattr(err, "exit_code"):
            return int(err.exit_code)
        if os.environ.get("MCA_DEBUG"):
            raise
        sys.stderr.write(f"mca: internal error: {type(err).__name__}: {err} (set MCA_DEBUG=1 for a traceback)\n")
        return 3
    return result if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())
