"""The options the commands share, as typed frozen values: what to load (`SetupOptions`), which
repairs a faulty log may get (`Repair`), what a replay writes besides its report
(`TraceOptions`) and how its figures are drawn (`FigureStyle`).

The CLI builds them once from its option declarations (cli.py) and the Python API takes the
same objects, so both check a value the same way, when the object is made:

    from mca_cli.commands.options import SetupOptions, TraceOptions, FigureStyle
    replay(lap, "out/", setup=SetupOptions(washout=Path("my.yaml"), rate_hz=200.0),
           traces=TraceOptions(plots=False, style=FigureStyle(dpi=200)))
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

from mca_cli.commands.common import KERNEL_ALGORITHMS
from mca_cli.config.loaded_setup import Setup, load_setup
from mca_cli.config.washout import MODES
from mca_cli.errors import InputError
from mca_cli.io.repair import Repair
from mca_cli.io.outputs import PLOT_FORMATS
from mca_cli.render.style import FigureStyle

__all__ = ["FigureStyle", "Repair", "SetupOptions", "TraceOptions", "check_plot_format"]

TRACE_FORMATS = ("auto", "csv", "parquet")
# SetupOptions' fields by the command-line option that sets them
SETUP_FLAGS = {"geometry": "--geometry", "washout": "--washout", "scale_map": "--map", "params": "--params",
               "force_params": "--force-params", "rate_hz": "--rate-hz", "mode": "--mode", "cost": "--cost",
               "preview_s": "--preview", "preview_error": "--preview-error"}


def _optional_path(value) -> Path | None:
    return None if value is None else Path(value)


@dataclass(frozen=True)
class SetupOptions:
    """The files and overrides a run is set up from (config/loaded_setup.py); None: the shipped
    default (configs/, maps/) or the washout file's own value.

    geometry, washout, scale_map : YAML files (--geometry, --washout, --map)
    params : latched parameters from `mca runin` to start from (--params); force_params accepts
        a latched file made for another geometry
    rate_hz : the MCA rate [Hz] (--rate-hz), overriding the washout's
    mode : 'restore', 'release' or 'latch' (--mode), overriding the washout's adaptive mode
    cost : the cue cost's YAML (--cost; default configs/cost.yaml, docs/fidelity.md)
    preview_s, preview_error : --algorithm mpc's preview [s] and its error's growth [m/s² per s
        of lead] (--preview, --preview-error; docs/mpc.md), overriding the washout's `mpc` section
    """
    geometry: Path | None = None
    washout: Path | None = None
    scale_map: Path | None = None
    params: Path | None = None
    force_params: bool = False
    rate_hz: float | None = None
    mode: str | None = None
    cost: Path | None = None
    preview_s: float | None = None
    preview_error: float | None = None

    def __post_init__(self):
        for name in ("geometry", "washout", "scale_map", "params", "cost"):
            object.__setattr__(self, name, _optional_path(getattr(self, name)))
        mode = getattr(self.mode, "value", self.mode)   # the CLI's Enum
        if mode is not None and mode not in MODES:
            raise InputError(None, "--mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
        object.__setattr__(self, "mode", mode)

    def load(self, *, mode: str | None = None, uses_map: bool = True) -> Setup:
        """The loaded, validated setup; `mode`: forced by the command (run-in latches); uses_map
        False: the run reads nothing of the map (classical), so no warning on whether it fits.
        --preview-error with no preview (none given, and none in the washout's mpc section) would
        change nothing, silently: refused."""
        setup = load_setup(self.geometry, self.washout, self.scale_map, self.params, self.rate_hz,
                           mode or self.mode, self.force_params, self.cost, self.preview_s, self.preview_error,
                           uses_map=uses_map)
        if self.preview_error is not None and setup.washout.mpc.preview_s == 0.0:
            raise InputError(None, "--preview-error", "is the growth of a preview's error, and this run has no "
                             "preview (expected --preview S with S > 0, or preview_s in the washout's mpc section)")
        return setup

    def check_for(self, algorithms) -> None:
        """The options that apply to none of the algorithms run would change nothing, silently:
        --preview and --preview-error are the model-predictive controller's (mpc); --params,
        --force-params and --mode set the washout's factors, which mpc and optimal do not run."""
        if "mpc" not in algorithms:
            for name in ("preview_s", "preview_error"):
                if getattr(self, name) is not None:
                    raise InputError(None, SETUP_FLAGS[name], "is for the model-predictive controller's preview "
                                     "(--algorithm mpc; compare: --also mpc), which this run does not run")
        if not any(a in KERNEL_ALGORITHMS for a in algorithms):
            for name in ("params", "force_params", "mode"):
                if getattr(self, name) not in (None, False):
                    raise InputError(None, SETUP_FLAGS[name], f"sets the washout's factors (classical, adaptive); "
                                     f"--algorithm {'/'.join(algorithms)} runs no washout")

    def only(self, command: str, *names: str) -> SetupOptions:
        """These options, checked to set only the fields `names` the command takes: a value it
        would ignore is a usage error, not a silently different run."""
        for f in fields(self):
            if f.name not in names and getattr(self, f.name) != f.default:
                raise InputError(None, SETUP_FLAGS[f.name], f"not an option of mca {command}")
        return self

    def with_geometry(self, geometry: Path | None) -> SetupOptions:
        """The same options on another geometry file (mca study --geometry A --geometry B)."""
        return replace(self, geometry=geometry)


def check_plot_format(value: str, option: str = "--plot-format") -> str:
    """The plots' file suffix, checked: one matplotlib cannot write is a usage error."""
    suffix = str(value).strip().lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise InputError(None, option, f"expected a plot format, one of {', '.join(PLOT_FORMATS)}; got {value!r}")
    return suffix


@dataclass(frozen=True)
class TraceOptions:
    """What a replay writes besides its report: traces, plots and report.html.

    fmt : 'csv', 'parquet' or 'auto' (--format; io/traces.resolve_format)
    decimate : every N-th sample written (--decimate)
    columns : the trace columns written, time always (--columns; a comma-separated string is split)
    plots, plot_format : draw the plots (not --no-plots), their file suffix (--plot-format)
    style : how figures are drawn (--dpi, --title, --display-lowpass-hz, --zoom-beyond)
    html : report.html beside the Markdown report (not --no-html)
    actuator_plots : replay only: actuators_each.png, one row per actuator (--actuator-plots)
    """
    fmt: str = "auto"
    decimate: int = 1
    columns: tuple[str, ...] = ()
    plots: bool = True
    plot_format: str = "png"
    style: FigureStyle = FigureStyle()
    html: bool = True
    actuator_plots: bool = False

    def __post_init__(self):
        fmt = getattr(self.fmt, "value", self.fmt)
        if fmt not in TRACE_FORMATS:
            raise InputError(None, "--format", f"expected one of {', '.join(TRACE_FORMATS)}, got {fmt!r}")
        d = self.decimate
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise InputError(None, "--decimate", f"expected a whole number >= 1, got {d!r}")
        cols = self.columns
        given = isinstance(cols, str) and cols.strip() != ""
        cols = (tuple(c.strip() for c in cols.split(",") if c.strip()) if isinstance(cols, str)
                else tuple(cols or ()))
        _check_columns(cols, given)
        if not isinstance(self.style, FigureStyle):
            raise InputError(None, "style", f"expected a FigureStyle, got {type(self.style).__name__}")
        object.__setattr__(self, "fmt", fmt)
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "plot_format", check_plot_format(self.plot_format))

    def notes(self, trace_file: str) -> tuple[str, ...]:
        """The report's lines on a trace file that holds less than the whole run: a reader of the
        file alone would take a thinned or cut file for the run."""
        out = []
        if self.decimate > 1:
            out.append(f"{trace_file} holds every {self.decimate}th sample (--decimate {self.decimate})")
        if self.columns:
            out.append(f"{trace_file} holds the columns time, {', '.join(self.columns)} (--columns)")
        return tuple(out)


def _check_columns(cols: tuple[str, ...], given: bool) -> None:
    """--columns before any work: names that exist, each once, and at least one where the
    option was given (",," named none: it would have written every column)."""
    from mca_cli.io.traces import trace_names

    if given and not cols:
        raise InputError(None, "--columns", "names no column (expected trace column names separated by commas)")
    twice = next((c for i, c in enumerate(cols) if c in cols[:i]), None)
    if twice is not None:
        raise InputError(None, "--columns", f"names column '{twice}' twice (expected each column once)")
    trace_names(list(cols))
