"""The command line's options, each declared once (`Annotated[...]`), and the groups of them
that become the typed option objects of commands/options.py (setup files, repairs, traces and
figures). cli.py adds a group's options to each command that takes it and builds its object
per call (`cli._options`). Light on purpose: `mca --help` imports it; the option objects are
imported when a command runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Callable, Optional

import typer


class Algorithm(str, Enum):
    """The --algorithm choices."""

    classical = "classical"
    adaptive = "adaptive"
    optimal = "optimal"
    mpc = "mpc"


class Mode(str, Enum):
    """The --mode choices (the adaptive unit's restore, release or latch: docs/algorithm.md)."""

    restore = "restore"
    release = "release"
    latch = "latch"


class Fmt(str, Enum):
    """The --format choices of the traces."""

    auto = "auto"
    csv = "csv"
    parquet = "parquet"


class TuneAlgorithm(str, Enum):
    """The --algorithm choices of `mca tune` (the washout tuned alone, or with the high-level unit on)."""

    classical = "classical"
    adaptive = "adaptive"


class BatchCommand(str, Enum):
    """The --command choices of `mca batch`."""

    replay = "replay"
    compare = "compare"


# --- every option, declared once -------------------------------------------------------------

AlgorithmOpt = Annotated[Algorithm, typer.Option(
    "--algorithm", help="adaptive (the paper's self-adapting MCA: the high-level unit scales the cues down "
                        "before a limit; the default of every command), classical (fixed scale), or optimal "
                        "(offline trajectory optimisation within the limits: the fidelity bound, docs/optimal.md), or mpc "
                        "(model-predictive cueing with --preview, docs/mpc.md).")]
Drive = Annotated[Path, typer.Argument(help="Drive log: default form CSV, Parquet or MDF4, or any log with --profile.")]
Drives = Annotated[list[Path], typer.Argument(
    help="Drives: logs, folders of logs (sorted), drive lists (YAML) with a profile per drive.")]
OutDir = Annotated[Path, typer.Option("--out", help="Output directory.")]
Profile = Annotated[Optional[Path], typer.Option("--profile", help="Input profile YAML mapping the log onto the default form, "
                                                 "or a shipped profile's name (e.g. krp_kart_essay).")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress output.")]
FailOn = Annotated[bool, typer.Option("--fail-on-violation", help="Exit 1 when any actuator limit is violated.")]
Dpi = Annotated[int, typer.Option("--dpi", min=20, max=600, help="The plots' resolution [dots per inch].")]
Title = Annotated[Optional[str], typer.Option("--title", help="A title put before the automatic one of each plot and of report.html.")]
PlotTitle = Annotated[Optional[str], typer.Option("--title", help="A title put before the plot's automatic one.")]
# io/outputs.PLOT_FORMATS, written out: importing it here would load io/ for `mca --help` (a test
# holds the two equal)
PLOT_FORMAT_HELP = "The plots' file format: png, svg, svgz, pdf, ps, eps, jpg, jpeg, tif, tiff, webp or gif."
Scheduler = Annotated[Optional[str], typer.Option(
    "--scheduler", metavar="ADDRESS",
    help="Run the per-drive work on a Dask cluster: tcp://host:8786, tls://host:8786 (certificates from the "
         "Dask configuration), or 'local' for a LocalCluster on this machine. Needs the [dask] extra; drives and "
         "outputs on a file system every worker sees (docs/scaling.md).")]
Insecure = Annotated[bool, typer.Option(
    "--insecure", help="Accept a plain tcp:// scheduler on another machine (unencrypted: whoever reaches the "
                       "scheduler can run code on its workers; docs/scaling.md). Default: tls:// or this machine only.")]
Holdout = Annotated[Optional[list[Path]], typer.Option(
    "--holdout", help="Drives to score the tuned washout on, not tuned on (repeat it; docs/tuning.md).")]
Geometry = Annotated[Optional[Path], typer.Option("--geometry", help="Simulator geometry YAML (default: shipped generic hexapod).")]
Washout = Annotated[Optional[Path], typer.Option("--washout", help="Washout parameters YAML (default: shipped car defaults).")]

# the option groups: parameter name -> (declaration, default)
SETUP_OPTIONS = {
    "geometry": (Geometry, None),
    "washout": (Washout, None),
    "scale_map": (Annotated[Optional[Path], typer.Option("--map", help="Adaptive scale map YAML (default: shipped map).")], None),
    "params": (Annotated[Optional[Path], typer.Option("--params", help="Latched parameters from `mca runin` to start from.")], None),
    "force_params": (Annotated[bool, typer.Option("--force-params", help="Accept a latched file made for another geometry.")], False),
    "rate_hz": (Annotated[Optional[float], typer.Option("--rate-hz", help="MCA rate [Hz], overrides the washout config.")], None),
    "mode": (Annotated[Optional[Mode], typer.Option("--mode", help=(
        "Adaptive mode, overrides the washout config (shipped: restore). restore: follow the map back "
        "up as the legs leave the corridor; release: latch during an event, give the factors back once "
        "the stored motion has settled; latch: the paper's, keep the lowest factor. A derived map covers "
        "the mode it was derived in (the shipped one: restore) and those that give back later."))], None),
    "cost": (Annotated[Optional[Path], typer.Option("--cost", help="Cue cost YAML: thresholds and weights of the "
                                                        "cost every fidelity judgement uses (default: shipped "
                                                        "configs/cost.yaml, docs/fidelity.md).")], None),
    "preview_s": (Annotated[Optional[float], typer.Option(
        "--preview", metavar="S", help="mpc (--algorithm mpc; compare: --also mpc): S seconds of the log's future known to the controller "
                                       "(default 0: causal, the prediction decays toward zero; docs/mpc.md).")], None),
    "preview_error": (Annotated[Optional[float], typer.Option(
        "--preview-error", metavar="RATE", help="mpc: the preview's error grows RATE m/s² (and the "
                                                "matching rad/s) per second of lead, seeded (docs/mpc.md).")], None),
}
REPAIR_OPTIONS = {
    "repair_nan_gap": (Annotated[Optional[float], typer.Option(
        "--repair-nan-gap", metavar="MAX_S",
        help="Fill runs of missing (NaN/empty) cells bridging at most MAX_S seconds by linear interpolation "
             "(noted in the report; check and convert print it). Default: every missing cell is an error.")], None),
    "drop_duplicate_times": (Annotated[bool, typer.Option(
        "--drop-duplicate-times", help="Drop rows repeating the previous time stamp, keeping the first "
                                       "(noted in the report; check and convert print it). Default: a duplicated stamp is an error.")], False),
}
TRACE_OPTIONS = {
    "fmt": (Annotated[Fmt, typer.Option("--format", help="Trace file format; auto: CSV up to 100 000 written rows, "
                                                         "Parquet above.")], Fmt.auto),
    "decimate": (Annotated[int, typer.Option("--decimate", min=1, help="Write every N-th sample of the traces.")], 1),
    "columns": (Annotated[Optional[str], typer.Option("--columns", help="Comma-separated trace columns to write "
                                                                         "(time always).")], None),
    "no_plots": (Annotated[bool, typer.Option("--no-plots", help="Skip the plots.")], False),
    "plot_format": (Annotated[str, typer.Option("--plot-format", metavar="SUFFIX", help=PLOT_FORMAT_HELP)], "png"),
    "dpi": (Dpi, 120),
    "title": (Title, None),
    "display_lowpass_hz": (Annotated[float, typer.Option(
        "--display-lowpass-hz", min=0.0, metavar="HZ",
        help="Draw noisy signals (specific force) low-passed, -3 dB at HZ, the raw signal faint; 0: off. "
             "Display only: every reported number uses the raw signal.")], 2.0),
    "zoom_beyond": (Annotated[float, typer.Option(
        "--zoom-beyond", min=0.0, metavar="S",
        help="Drives longer than S seconds get zoom panels around their events (first violation, largest "
             "excursion, the factor's latch, largest cue error).")], 90.0),
    "no_html": (Annotated[bool, typer.Option("--no-html", help="Skip report.html.")], False),
    "actuator_plots": (Annotated[bool, typer.Option(
        "--actuator-plots", help="Also actuators_each.png: one row per actuator, its length and velocity "
                                 "against the limits.")], False),
}

# what `mca tune` searches and how long (commands/tune.TuneOptions)
TUNE_OPTIONS = {
    "algorithm": (Annotated[TuneAlgorithm, typer.Option(
        "--algorithm", help="classical, or adaptive: tuned with the high-level unit on, a map derived for "
                            "every candidate; writes the map beside the washout (<out>.map.yaml).")],
                  TuneAlgorithm.classical),
    "free": (Annotated[Optional[list[str]], typer.Option(
        "--free", metavar="NAMES", help="Comma-separated parameters (or prefixes: tilt, rotation.scale) to "
                                        "search, the rest as the start has them; 'scale': the uniform "
                                        "worst-case scale alone (bisection). Default: every parameter.")], None),
    "space": (Annotated[Optional[Path], typer.Option(
        "--space", help="Tune space YAML: parameters, units, bounds (default: shipped configs/tune_space.yaml).")],
              None),
    "evaluations": (Annotated[Optional[int], typer.Option(
        "--evaluations", metavar="N", help="Budget: at most N candidates, the start and whole generations of the "
        "search (CMA-ES: 4 + 3 ln n a generation for n free parameters, 13 for all, so at least 14); default 400 "
        "classical, 60 adaptive.")],
                    None),
    "time_s": (Annotated[Optional[float], typer.Option("--time", metavar="S", help="Budget: stop after S seconds.")],
               None),
    "seed": (Annotated[int, typer.Option("--seed", help="Seed of the search (same seed and budget: same result).")], 1),
    "jobs": (Annotated[Optional[int], typer.Option("--jobs", help="Local processes (default: one per core).")], None),
}
# the study's fully tuned rows (commands/study.StudyTuning)
STUDY_TUNING_OPTIONS = {
    "tuned": (Annotated[bool, typer.Option(
        "--tuned/--no-tuned", help="The fully tuned classical and adaptive rows (mca tune over the drives, "
                                   "docs/tuning.md), the baseline of the share of the gain; --no-tuned leaves "
                                   "them out and saves their search.")], True),
    "tune_evaluations": (Annotated[Optional[int], typer.Option(
        "--tune-evaluations", metavar="N", help="Budget of each full tuning (default as mca tune).")], None),
    "tune_time": (Annotated[Optional[float], typer.Option(
        "--tune-time", metavar="S", help="Budget of each full tuning in seconds.")], None),
}


def _setup(values: dict):
    from mca_cli.commands.options import SetupOptions

    return SetupOptions(**values)


def _repair(values: dict):
    from mca_cli.commands.options import Repair

    return Repair(values.get("repair_nan_gap"), values.get("drop_duplicate_times", False))


def _traces(values: dict):
    from mca_cli.commands.options import FigureStyle, TraceOptions

    v = {k: default for k, (_, default) in TRACE_OPTIONS.items()} | values
    style = FigureStyle(dpi=v["dpi"], title=v["title"], lowpass_hz=v["display_lowpass_hz"],
                        zoom_beyond_s=v["zoom_beyond"])
    return TraceOptions(v["fmt"], v["decimate"], v["columns"] or (), not v["no_plots"], v["plot_format"], style,
                        not v["no_html"], v["actuator_plots"])


def _tune(values: dict):
    from mca_cli.commands.tune import TuneOptions

    v = {k: default for k, (_, default) in TUNE_OPTIONS.items()} | values
    return TuneOptions(getattr(v["algorithm"], "value", v["algorithm"]), tuple(v["free"] or ()) or None, v["space"],
                       v["evaluations"], v["time_s"], v["seed"], v["jobs"])


def _study_tuning(values: dict):
    from mca_cli.commands.study import StudyTuning

    v = {k: default for k, (_, default) in STUDY_TUNING_OPTIONS.items()} | values
    return StudyTuning(v["tune_evaluations"], v["tune_time"]) if v["tuned"] else None


def _style(values: dict):
    from mca_cli.commands.options import FigureStyle

    return FigureStyle(dpi=values.get("dpi", 120), title=values.get("title"))


@dataclass(frozen=True)
class OptionGroup:
    """Options that become one object: `param`, the command's parameter that receives it, built
    by `build` from the options' values."""
    param: str
    options: dict[str, tuple[Any, Any]]
    build: Callable[[dict], Any]

    def only(self, *names: str, **defaults) -> OptionGroup:
        """The group with these options alone (and other defaults)."""
        return OptionGroup(self.param, {n: (self.options[n][0], defaults.get(n, self.options[n][1])) for n in names},
                      self.build)

    def but(self, *names: str) -> OptionGroup:
        """The group without these options."""
        return self.only(*(n for n in self.options if n not in names))


SETUP = OptionGroup("setup", SETUP_OPTIONS, _setup)
REPAIR = OptionGroup("repair", REPAIR_OPTIONS, _repair)
REPLAY_TRACES = OptionGroup("traces", TRACE_OPTIONS, _traces)
TRACES = REPLAY_TRACES.but("actuator_plots")
PLOTS = TRACES.only("no_plots", "plot_format", "dpi", "title", "display_lowpass_hz", "zoom_beyond", "no_html")
TUNE = OptionGroup("options", TUNE_OPTIONS, _tune)
STUDY_TUNING = OptionGroup("tuning", STUDY_TUNING_OPTIONS, _study_tuning)
# the style of a command that draws one plot and writes no report.html (map show, workspace)
STYLE = OptionGroup("style", {"dpi": (Dpi, 120), "title": (PlotTitle, None)}, _style)
