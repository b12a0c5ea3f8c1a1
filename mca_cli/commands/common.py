"""What every command shares: the default algorithm, the setup and drives it loads, the trace
options it checks, and the outcome it hands back to the CLI.

A command function (commands/<name>.py) takes the CLI's options as keyword arguments, does
all of the command's work (loading, running, writing) and returns an `Outcome`; the CLI prints
its message and maps it to an exit code, so the Python API and `mca` do the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from mca_cli.errors import InputError
from mca_cli.render.style import FigureStyle

# The tool's centre is the self-adapting MCA: every command that runs one algorithm runs it
# unless told otherwise (`--algorithm classical`).
DEFAULT_ALGORITHM = "adaptive"
ALGORITHMS = ("classical", "adaptive", "optimal")   # optimal: offline, the fidelity bound (docs/optimal.md)

Progress = Callable[[int, int], None] | None


@dataclass(frozen=True)
class Outcome:
    """What a command did: `result` (its report, table, ... as the command documents), the
    one-line `message` the CLI prints, and the exit code it asks for.

    exit_code: 0 done; 1 a check failed (`regress`, or a limit left, see `violated`);
    2 bad input on some drive of a batch (the others were written). `errors`: lines for stderr.
    """
    result: Any
    message: str
    violated: bool = False          # a limit was left (exit 1 with --fail-on-violation)
    exit_code: int = 0
    errors: tuple[str, ...] = ()
    details: str | None = None      # printed before the message, even with --quiet (regress)


@dataclass(frozen=True)
class TraceOptions:
    """What a replay writes besides its report: traces and plots."""
    fmt: str = "auto"    # csv, parquet, or auto (io/traces.resolve_format)
    decimate: int = 1
    columns: tuple[str, ...] = ()
    plots: bool = True
    plot_format: str = "png"   # the plots' file suffix, any of io/outputs.PLOT_FORMATS
    style: FigureStyle = FigureStyle()   # --dpi, --title, display low-pass, zooms
    html: bool = True          # report.html beside the Markdown report
    actuator_plots: bool = False   # replay: actuators_each.png, one row per actuator


def check_algorithm(algorithm: str) -> str:
    if algorithm not in ALGORITHMS:
        raise InputError(None, "--algorithm", f"expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    return algorithm


def algorithm_label(algorithm: str, setup) -> str:
    """How a run is named in its report and plot: a classical run started from latched
    factors (--params) runs at that fixed scale, and says so."""
    if algorithm == "classical" and setup.latched is not None:
        return f"classical from latched factors (scale {setup.latched.scale:.3f})"
    return algorithm


def setup_from(geometry=None, washout=None, map=None, params=None, rate_hz=None, mode=None,
               force_params: bool = False):
    """The loaded setup (config/loaded_setup.py) from the CLI's file options; `mode` may be an Enum."""
    from mca_cli.config.loaded_setup import load_setup

    mode = getattr(mode, "value", mode)
    return load_setup(_path(geometry), _path(washout), _path(map), _path(params), rate_hz, mode, force_params)


def _path(p) -> Path | None:
    return None if p is None else Path(p)


def repair_from(repair_nan_gap: float | None = None, drop_duplicate_times: bool = False):
    from mca_cli.io.repair import Repair

    return Repair(repair_nan_gap, drop_duplicate_times)


def drive_specs(paths, profile=None) -> list:
    """The drives of a command (config/drivelist.py): logs, folders (the logs in them, sorted)
    and drive lists (a YAML file naming each log with its own profile); `profile` (--profile)
    for the drives not given one."""
    from mca_cli.config.drivelist import drive_specs as specs

    return specs([paths] if isinstance(paths, (str, Path)) else list(paths), _path(profile))


def load_drives(files: list, profile, rate_hz: float, repair) -> list:
    """Each drive on the MCA grid, streamed (the raw logs are never held whole). `files`:
    paths (read with `profile`) or drive_specs (each with its own)."""
    from mca_cli.config.drivelist import DriveSpec
    from mca_cli.io.stream import load_drive

    return [load_drive(f.log, f.profile, rate_hz, repair) if isinstance(f, DriveSpec)
            else load_drive(f, _path(profile), rate_hz, repair) for f in files]


def plot_format(value: str, option: str = "--plot-format") -> str:
    """The plots' file suffix, checked: one matplotlib cannot write is a usage error."""
    from mca_cli.io.outputs import PLOT_FORMATS

    suffix = value.strip().lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise InputError(None, option, f"expected a plot format, one of {', '.join(PLOT_FORMATS)}; got {value!r}")
    return suffix


DPI_RANGE = (20, 600)


def figure_style(dpi: int = 120, title: str | None = None, display_lowpass_hz: float = 2.0,
                 zoom_beyond: float = 90.0) -> FigureStyle:
    """FigureStyle from the CLI's --dpi, --title, --display-lowpass-hz, --zoom-beyond, checked."""
    if isinstance(dpi, bool) or not isinstance(dpi, int) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise InputError(None, "--dpi", f"expected a whole number from {DPI_RANGE[0]} to {DPI_RANGE[1]}, got {dpi!r}")
    for option, value in (("--display-lowpass-hz", display_lowpass_hz), ("--zoom-beyond", zoom_beyond)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < float("inf"):
            raise InputError(None, option, f"expected a finite number >= 0, got {value!r}")
    title = title.strip() if isinstance(title, str) else None
    return FigureStyle(dpi=dpi, title=title or None, lowpass_hz=float(display_lowpass_hz),
                       zoom_beyond_s=float(zoom_beyond))


def trace_options(fmt="auto", decimate: int = 1, columns=None, no_plots: bool = False, plot_format_: str = "png",
                  style: FigureStyle | None = None, no_html: bool = False, actuator_plots: bool = False):
    """TraceOptions from the CLI's --format, --decimate, --columns, --no-plots, --plot-format,
    the figure style (figure_style), --no-html and --actuator-plots."""
    fmt = getattr(fmt, "value", fmt)
    if isinstance(columns, str):
        cols = tuple(c.strip() for c in columns.split(",") if c.strip())
    else:
        cols = tuple(columns or ())
    if isinstance(decimate, bool) or not isinstance(decimate, int) or decimate < 1:
        raise InputError(None, "--decimate", f"expected a whole number >= 1, got {decimate!r}")
    return TraceOptions(fmt, decimate, cols, not no_plots, plot_format(plot_format_), style or FigureStyle(),
                        not no_html, bool(actuator_plots))
