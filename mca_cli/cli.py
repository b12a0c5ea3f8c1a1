"""The `mca` command line: a thin Typer layer over mca_cli.commands.pipeline.

Each command parses its options, calls one plain function and maps the outcome to an exit
code here and only here: 0 success, 1 limits violated with --fail-on-violation, 2 bad input
or usage (one line on stderr, nothing written).
"""

from __future__ import annotations

import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from mca_cli import __version__
from mca_cli.errors import MCAError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None, context_settings={"help_option_names": ["-h", "--help"]},
                  help="Replay vehicle motion through classical and self-adapting motion cueing for a hexapod.")
map_app = typer.Typer(no_args_is_help=True, help="Generate and draw adaptive scale maps.",
                      context_settings={"help_option_names": ["-h", "--help"]})
app.add_typer(map_app, name="map")


class Algorithm(str, Enum):
    classical = "classical"
    adaptive = "adaptive"


class Mode(str, Enum):
    latch = "latch"
    restore = "restore"


class Fmt(str, Enum):
    auto = "auto"
    csv = "csv"
    parquet = "parquet"


Drive = Annotated[Path, typer.Argument(help="Drive log (default CSV form, or any log with --profile).")]
Geometry = Annotated[Optional[Path], typer.Option("--geometry", help="Simulator geometry YAML (default: shipped generic hexapod).")]
Washout = Annotated[Optional[Path], typer.Option("--washout", help="Washout parameters YAML (default: shipped car defaults).")]
MapOpt = Annotated[Optional[Path], typer.Option("--map", help="Adaptive scale map YAML (default: shipped map).")]
Params = Annotated[Optional[Path], typer.Option("--params", help="Latched parameters from `mca runin` to start from.")]
ForceParams = Annotated[bool, typer.Option("--force-params", help="Accept a latched file made for another geometry.")]
Profile = Annotated[Optional[Path], typer.Option("--profile", help="Input profile YAML mapping the log onto the default form.")]
Rate = Annotated[Optional[float], typer.Option("--rate-hz", help="MCA rate [Hz], overrides the washout config.")]
ModeOpt = Annotated[Optional[Mode], typer.Option("--mode", help="Adaptive mode, overrides the washout config.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")]
FailOn = Annotated[bool, typer.Option("--fail-on-violation", help="Exit 1 when any actuator limit is violated.")]
FmtOpt = Annotated[Fmt, typer.Option("--format", help="Trace file format; auto: CSV up to 100 000 written rows, Parquet above.")]
Decimate = Annotated[int, typer.Option("--decimate", min=1, help="Write every N-th sample of the traces.")]
Columns = Annotated[Optional[str], typer.Option("--columns", help="Comma-separated trace columns to write (time always).")]
NoPlots = Annotated[bool, typer.Option("--no-plots", help="Skip the plots.")]
PlotFormat = Annotated[str, typer.Option("--plot-format", metavar="SUFFIX",
                                         help="The plots' file format: png, svg, pdf, eps, jpg, tiff, webp or gif.")]
RepairGap = Annotated[Optional[float], typer.Option(
    "--repair-nan-gap", metavar="MAX_S",
    help="Fill runs of missing (NaN/empty) cells bridging at most MAX_S seconds by linear interpolation "
         "(noted in the report). Default: every missing cell is an error.")]
DropDup = Annotated[bool, typer.Option(
    "--drop-duplicate-times", help="Drop rows repeating the previous time stamp, keeping the first "
                                   "(noted in the report). Default: a duplicated stamp is an error.")]


def _repair(nan_gap: Optional[float], drop_duplicates: bool):
    from mca_cli.io.drive import Repair

    return Repair(nan_gap, drop_duplicates)


def _version(value: bool):
    if value:
        typer.echo(f"mca {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="Show the version and exit.")] = False):
    pass


class _Progress:
    """A one-line progress display on a terminal; silent otherwise or with --quiet."""

    def __init__(self, label: str, quiet: bool, unit: str = "samples"):
        self.label, self.unit = label, unit
        self.on = not quiet and sys.stderr.isatty()
        self.last = -1

    def __call__(self, done: int, total: int) -> None:
        if not self.on:
            return
        pct = int(100 * done / max(total, 1))
        if pct != self.last:
            self.last = pct
            sys.stderr.write(f"\r{self.label}: {pct:3d}% ({done}/{total} {self.unit})")
            if done >= total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def _plot_format(value: str, option: str = "--plot-format") -> str:
    from mca_cli.errors import InputError
    from mca_cli.io.outputs import PLOT_FORMATS

    suffix = value.strip().lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise InputError(None, option, f"expected a plot format, one of {', '.join(PLOT_FORMATS)}; got {value!r}")
    return suffix


def _options(fmt: Fmt, decimate: int, columns: Optional[str], no_plots: bool, plot_format: str = "png"):
    from mca_cli.commands.pipeline import TraceOptions

    cols = tuple(c.strip() for c in columns.split(",") if c.strip()) if columns else ()
    return TraceOptions(fmt.value, decimate, cols, not no_plots, _plot_format(plot_format))


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        typer.echo(text)


@app.command()
def replay(drive: Drive, out: Annotated[Path, typer.Option("--out", help="Output directory.")],
           algorithm: Annotated[Algorithm, typer.Option("--algorithm", help="classical, or adaptive (the high-level unit on).")] = Algorithm.classical,
           geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, params: Params = None,
           force_params: ForceParams = False, profile: Profile = None, rate_hz: Rate = None,
           mode: ModeOpt = None, fail_on_violation: FailOn = False, fmt: FmtOpt = Fmt.auto,
           decimate: Decimate = 1, columns: Columns = None, no_plots: NoPlots = False, plot_format: PlotFormat = "png", quiet: Quiet = False,
           repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Replay a drive: traces, report.json, report.md and actuators.png in --out."""
    from mca_cli.io.outputs import check_out_dir
    from mca_cli.config.setup import load_setup

    check_out_dir(out)
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    setup = load_setup(geometry, washout, map, params, rate_hz, mode.value if mode else None, force_params)
    from mca_cli.commands import pipeline  # after the configs are validated: bad configs fail without the heavy imports
    # streamed when the log is clean; otherwise read whole, which reports the problem
    rep = pipeline.replay_file(setup, drive, out, algorithm=algorithm.value, profile=profile, repair=repair,
                               options=_options(fmt, decimate, columns, no_plots, plot_format),
                               progress=_Progress(f"replay {drive.name}", quiet))
    v = rep["violations"]
    _say(quiet, f"{drive.name}: {algorithm.value}, {rep['samples']} samples, max |e| {rep['max_excursion']:.3f}, "
                f"length violations {v['length']['samples']}, velocity violations {v['velocity']['samples']}, "
                f"scale {rep['scale_final']:.3f} -> {out}")
    if fail_on_violation and pipeline.violated(rep):
        raise typer.Exit(1)


@app.command()
def runin(drives: Annotated[list[Path], typer.Argument(help="Drives replayed in sequence (a folder: its *.csv, sorted).")],
          out: Annotated[Path, typer.Option("--out", help="Latched parameters YAML to write.")],
          geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, params: Params = None,
          force_params: ForceParams = False, profile: Profile = None, rate_hz: Rate = None,
          quiet: Quiet = False, repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Run-in: adaptive (latch) over the drives in sequence; write the latched factors."""
    from mca_cli.config.latched import Latched, latched_to_mapping, write_latched
    from mca_cli.io.outputs import check_out_file
    from mca_cli.config.setup import load_drive, load_setup
    from mca_cli.config.yamlio import file_sha256

    check_out_file(out)
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    setup = load_setup(geometry, washout, map, params, rate_hz, "latch", force_params)
    drives = _drive_files(drives)
    ds = [load_drive(p, profile, setup.washout.rate_hz, repair) for p in drives]
    import mca_cli.commands.pipeline as pipeline
    (scale, filt), records = pipeline.runin(setup, ds, progress=_Progress("run-in", quiet))
    for rec, p in zip(records, drives):
        rec["file"] = p.name
        rec["sha256"] = file_sha256(p)
    lat = Latched(scale, filt, setup.geometry.name, file_sha256(setup.geometry_path),
                  file_sha256(setup.washout_path), file_sha256(setup.map_path), tuple(p.name for p in drives))
    write_latched(out, latched_to_mapping(lat, geometry_path=setup.geometry_path, washout_path=setup.washout_path,
                                          map_path=setup.map_path, drives=records))
    _say(quiet, f"run-in over {len(drives)} drive(s): latched scale {scale:.3f}, filter factor {filt:.3f} -> {out}")


@app.command()
def compare(drive: Drive, out: Annotated[Path, typer.Option("--out", help="Output directory.")],
            geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, params: Params = None,
            force_params: ForceParams = False, profile: Profile = None, rate_hz: Rate = None,
            mode: ModeOpt = None, fail_on_violation: Annotated[bool, typer.Option(
                "--fail-on-violation", help="Exit 1 when the adaptive run violates a limit.")] = False,
            fmt: FmtOpt = Fmt.auto, decimate: Decimate = 1, columns: Columns = None,
            no_plots: NoPlots = False, plot_format: PlotFormat = "png", quiet: Quiet = False,
            repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Classical vs adaptive on one drive: Figure 5 (figure5.png), comparison.md/json and both traces."""
    from mca_cli.io.outputs import check_out_dir
    from mca_cli.config.setup import load_drive, load_setup

    check_out_dir(out)
    options = _options(fmt, decimate, columns, no_plots, plot_format)   # checked before the drive is read
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    setup = load_setup(geometry, washout, map, params, rate_hz, mode.value if mode else None, force_params)
    d = load_drive(drive, profile, setup.washout.rate_hz, repair)
    import mca_cli.commands.pipeline as pipeline
    c = pipeline.compare(setup, d, out, options=options, progress=_Progress(f"compare {drive.name}", quiet))
    rc, ra = c["rows"]["classical"], c["rows"]["adaptive"]
    _say(quiet, f"{drive.name}: classical {rc['length_violation_samples']} length / {rc['velocity_violation_samples']} "
                f"velocity violations, max |e| {rc['max_excursion']:.3f}; adaptive {ra['length_violation_samples']} / "
                f"{ra['velocity_violation_samples']}, max |e| {ra['max_excursion']:.3f}, scale {ra['scale_final']:.3f} -> {out}")
    if fail_on_violation and pipeline.violated(c["reports"]["adaptive"]):
        raise typer.Exit(1)


def _drive_files(paths: list[Path]) -> list[Path]:
    """Drive paths, with a folder standing for the *.csv files directly in it (sorted)."""
    from mca_cli.errors import InputError

    out = []
    for p in paths:
        if p.is_dir():
            found = sorted(p.glob("*.csv"))
            if not found:
                raise InputError(str(p), None, "folder holds no *.csv drive")
            out += found
        else:
            out.append(p)
    return out


@app.command()
def tune(drives: Annotated[list[Path], typer.Argument(help="Drives (or folders of *.csv) the tuning must fit.")],
         out: Annotated[Path, typer.Option("--out", help="Tuned washout YAML to write.")],
         geometry: Geometry = None, washout: Washout = None, profile: Profile = None, rate_hz: Rate = None,
         cutoff_shift: Annotated[float, typer.Option("--cutoff-shift", help="Multiply the high-pass cut-offs by this before tuning.")] = 1.0,
         quiet: Quiet = False, repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Worst-case tuning: the largest uniform classical scale that keeps every drive inside the limits."""
    import yaml

    from mca_cli.io.outputs import staged_file
    from mca_cli.config.setup import load_drive, load_setup
    from mca_cli.commands.tune import worst_case_tune
    from mca_cli.config.washout import washout_to_mapping

    setup = load_setup(geometry, washout, None, None, rate_hz)
    files = _drive_files(drives)
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    ds = [load_drive(p, profile, setup.washout.rate_hz, repair) for p in files]
    res = worst_case_tune(setup, ds, cutoff_shift=cutoff_shift)
    header = (f"# Worst-case tuned classical washout written by `mca tune`: every input scale of\n"
              f"# {setup.washout_path.name} times {res.factor:.4f} (bisection, {len(res.evaluations)} trials)"
              f"{f', high-pass cut-offs x {cutoff_shift:g}' if cutoff_shift != 1.0 else ''},\n"
              f"# the largest that keeps these drives inside the limits of {setup.geometry_path.name}:\n"
              + "".join(f"#   {p.name}\n" for p in files))
    with staged_file(out) as tmp:
        tmp.write_text(header + yaml.safe_dump(washout_to_mapping(res.washout), sort_keys=False,
                                               default_flow_style=None), encoding="utf-8")
    _say(quiet, f"worst-case factor {res.factor:.4f} over {len(files)} drive(s) -> {out}")


@app.command()
def study(drives: Annotated[list[Path], typer.Argument(help="Drives (or folders of *.csv).")],
          out: Annotated[Path, typer.Option("--out", help="Output directory.")],
          geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, profile: Profile = None,
          rate_hz: Rate = None, no_plots: NoPlots = False, plot_format: PlotFormat = "png", quiet: Quiet = False,
          repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Study table: classical default, classical worst-case tuned, adaptive fresh, adaptive after run-in."""
    import json

    from mca_cli.io.outputs import staged_output
    from mca_cli.config.setup import load_drive, load_setup
    from mca_cli.commands.study import CONFIGS, study as run_study, study_markdown

    suffix = _plot_format(plot_format)
    setup = load_setup(geometry, washout, map, None, rate_hz, "latch")
    files = _drive_files(drives)
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    ds = [load_drive(p, profile, setup.washout.rate_hz, repair) for p in files]
    table, traces = run_study(setup, ds, progress=_Progress("study", quiet))
    with staged_output(out) as stage:
        stage.path("study.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
        stage.path("study.md").write_text(study_markdown(table), encoding="utf-8")
        if not no_plots:
            from mca_cli.render.plots import plot_specific_force

            for d in ds:
                res = traces[d.source]
                first = res[CONFIGS[0]]
                plot_specific_force(stage.path(f"specific_force_{Path(d.source).stem}.{suffix}"), first.time_s,
                                    first.veh_f_mps2, {k: r.block.sim_f_mps2 for k, r in res.items()},
                                    title=f"{d.source}: vehicle vs simulator specific force")
    tot = {r["config"]: r for r in table["totals"]}
    _say(quiet, " | ".join(f"{k}: {tot[k]['length_violation_samples']}+{tot[k]['velocity_violation_samples']} viol., "
                           f"f RMSE {tot[k]['sf_rmse_mean_mps2']:.3f}" for k in CONFIGS) + f" -> {out}")


@app.command()
def regress(drives: Annotated[list[Path], typer.Argument(help="Drives (or folders of *.csv) to replay.")],
            baseline: Annotated[Path, typer.Option("--baseline", help="Baseline JSON of metrics and tolerances.")],
            update: Annotated[bool, typer.Option("--update", help="Rewrite the baseline from this run.")] = False,
            geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, profile: Profile = None,
            rate_hz: Rate = None, quiet: Quiet = False, repair_nan_gap: RepairGap = None,
            drop_duplicate_times: DropDup = False):
    """Regression check: replay, compare with the baseline, exit 1 on a new violation or a fidelity loss."""
    import json

    from mca_cli.io.outputs import staged_file
    from mca_cli.commands.regress import baseline_document, changes_text, compare_with_baseline, load_baseline, measure
    from mca_cli.config.setup import load_drive, load_setup

    setup = load_setup(geometry, washout, map, None, rate_hz)
    files = _drive_files(drives)
    repair = _repair(repair_nan_gap, drop_duplicate_times)
    ds = [load_drive(p, profile, setup.washout.rate_hz, repair) for p in files]
    old = None if update and not baseline.exists() else load_baseline(baseline)
    current = measure(setup, ds, progress=_Progress("regress", quiet))
    if update:
        doc = baseline_document(current, setup, old.get("tolerances") if old else None)
        with staged_file(baseline) as tmp:
            tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        _say(quiet, f"baseline of {len(files)} drive(s) written -> {baseline}")
        return
    if not set(current) & set(old["drives"]):
        from mca_cli.errors import InputError

        raise InputError(str(baseline), "key 'drives'", "holds none of the drives replayed (expected a baseline "
                         "of these drives; write one with --update)")
    changes = compare_with_baseline(current, old, setup.inputs())
    failed = [c for c in changes if c.failed]
    typer.echo(changes_text(changes))
    typer.echo(f"regress: {len(files)} drive(s), {len(changes)} change(s), {len(failed)} failing")
    if failed:
        raise typer.Exit(1)


class BatchCommand(str, Enum):
    replay = "replay"
    compare = "compare"


@app.command()
def batch(drives: Annotated[list[Path], typer.Argument(help="Drives (or folders of *.csv).")],
          out: Annotated[Path, typer.Option("--out", help="Output directory: a folder per drive and summary.csv/.md.")],
          command: Annotated[BatchCommand, typer.Option("--command", help="What to run on each drive.")] = BatchCommand.replay,
          jobs: Annotated[Optional[int], typer.Option("--jobs", "-j", min=1, help="Parallel processes (default: the number of cores).")] = None,
          algorithm: Annotated[Algorithm, typer.Option("--algorithm", help="For --command replay.")] = Algorithm.adaptive,
          geometry: Geometry = None, washout: Washout = None, map: MapOpt = None, params: Params = None,
          force_params: ForceParams = False, profile: Profile = None, rate_hz: Rate = None,
          mode: ModeOpt = None, fail_on_violation: FailOn = False, fmt: FmtOpt = Fmt.auto,
          decimate: Decimate = 1, columns: Columns = None, no_plots: NoPlots = False, plot_format: PlotFormat = "png", quiet: Quiet = False,
          repair_nan_gap: RepairGap = None, drop_duplicate_times: DropDup = False):
    """Many drives in parallel processes: each drive's outputs in its own folder, a summary table.

    Exit 2 if any drive had bad input (the others still run and are written), 1 with
    --fail-on-violation if any run left a limit."""
    from mca_cli.commands.batch import run_batch
    from mca_cli.io.outputs import check_out_dir
    from mca_cli.config.setup import load_setup

    check_out_dir(out)
    setup = load_setup(geometry, washout, map, params, rate_hz, mode.value if mode else None, force_params)
    files = _drive_files(drives)
    rows = run_batch(setup, files, out, command=command.value, algorithm=algorithm.value, profile=profile,
                     repair=_repair(repair_nan_gap, drop_duplicate_times),
                     options=_options(fmt, decimate, columns, no_plots, plot_format), jobs=jobs,
                     progress=_Progress("batch", quiet, "drives"))
    bad = [r for r in rows if r["status"] != "ok"]
    hit = [r for r in rows if r["status"] == "ok" and (r["length_violation_samples"] or r["velocity_violation_samples"])]
    _say(quiet, f"batch: {len(files)} drive(s), {len(bad)} with bad input, {len(hit)} run(s) left a limit -> {out}")
    for r in bad:
        sys.stderr.write(f"mca: error: {r['error']}\n")
    if bad:
        raise typer.Exit(2)
    if fail_on_violation and hit:
        raise typer.Exit(1)


@map_app.command("generate")
def map_generate(out: Annotated[Path, typer.Option("--out", help="Map YAML to write.")],
                 geometry: Geometry = None,
                 a_stop: Annotated[Optional[float], typer.Option("--a-stop", help="Stopping deceleration [m/s²] (default: the geometry's max_acceleration).")] = None,
                 trigger: Annotated[float, typer.Option(help="Predicted |e| where downscaling starts.")] = None,
                 full: Annotated[float, typer.Option(help="Predicted |e| where the factors reach their floors.")] = None,
                 velocity_trigger: Annotated[float, typer.Option(help="|v|/max_velocity where downscaling starts at any excursion (below 1).")] = None,
                 scale_floor: Annotated[float, typer.Option(help="Smallest scale factor.")] = None,
                 filter_floor: Annotated[float, typer.Option(help="Smallest filter factor.")] = None):
    """Derive a scale map from a geometry's actuator limits (stopping distance vs remaining stroke)."""
    import mca_cli.config.defaults as defaults
    from mca_cli.config.geometry import load_geometry
    from mca_cli.commands.maptools import write_generated_map

    gp = geometry or defaults.geometry_path()
    smap = write_generated_map(load_geometry(gp), gp, out, a_stop=a_stop, trigger=trigger, full=full,
                               velocity_trigger=velocity_trigger, scale_floor=scale_floor, filter_floor=filter_floor)
    typer.echo(f"map '{smap.name}' ({smap.excursion.size}x{smap.velocity.size}), corridor |e| = "
               f"{smap.trigger_excursion:.3f} at rest -> {out}")


@map_app.command("show")
def map_show(map_file: Annotated[Optional[Path], typer.Argument(help="Map YAML (default: shipped map).")] = None,
             out: Annotated[Path, typer.Option("--out", help="Image to write (suffix picks the format).")] = Path("map.png")):
    """Draw a map as a surface (the paper's Figure 4) with the trigger corridor marked."""
    import mca_cli.config.defaults as defaults
    from mca_cli.io.outputs import staged_file
    from mca_cli.render.plots import plot_map
    from mca_cli.config.scalemap import load_map

    # the suffix picks the format: one matplotlib cannot write, or none, is a usage error
    _plot_format(out.suffix or "(no suffix)", "--out")
    smap = load_map(map_file or defaults.map_path())
    with staged_file(out) as tmp:
        plot_map(tmp, smap)
    typer.echo(f"{smap.name} -> {out}")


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


def _on_signal(signum, frame):
    raise _Stop(signum)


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


def _main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    try:
        result = app(args=args, prog_name="mca", standalone_mode=False)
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

        from mca_cli.io.outputs import stopped_after_commit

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
