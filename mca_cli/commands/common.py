"""What every command shares: the default algorithm, the drives it reads, and the outcome it
hands back to the CLI.

A command function (commands/<name>.py) takes the CLI's options as keyword arguments, the
shared ones as the typed objects of commands/options.py, does all of the command's work
(loading, running, writing) and returns an `Outcome`; the CLI prints its message and maps it
to an exit code, so the Python API and `mca` do the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from mca_cli.errors import InputError

# The tool's centre is the self-adapting MCA: every command that runs one algorithm runs it
# unless told otherwise (`--algorithm classical`).
DEFAULT_ALGORITHM = "adaptive"
ALGORITHMS = ("classical", "adaptive", "optimal", "mpc")   # optimal: offline, the fidelity bound (docs/optimal.md)
KERNEL_ALGORITHMS = ("classical", "adaptive")   # the ones the compiled kernel runs (optimal and mpc do not)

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


def check_algorithm(algorithm: str) -> str:
    """The algorithm's name, one of ALGORITHMS; InputError (--algorithm) otherwise."""
    if algorithm not in ALGORITHMS:
        raise InputError(None, "--algorithm", f"expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    return algorithm


def algorithm_label(algorithm: str, setup) -> str:
    """How a run is named in its report and plot: a classical run started from latched
    factors (--params) runs at that fixed scale, and says so; an adaptive run names its mode
    (release, latch or restore: docs/algorithm.md)."""
    if algorithm == "classical" and setup.latched is not None:
        return f"classical from latched factors (scale {setup.latched.scale:.3f})"
    if algorithm == "adaptive":
        return f"adaptive ({setup.washout.adaptive.mode} mode)"
    return algorithm


def _path(p) -> Path | None:
    return None if p is None else Path(p)


def drive_specs(paths, profile=None) -> list:
    """The drives of a command (config/drivelist.py): logs, folders (the logs in them, sorted)
    and drive lists (a YAML file naming each log with its own profile); `profile` (--profile)
    for the drives not given one."""
    from mca_cli.config.drivelist import drive_specs as specs

    return specs([paths] if isinstance(paths, (str, Path)) else list(paths), _path(profile))


def drive_files(paths) -> list[Path]:
    """The drive logs of a command (see drive_specs), without their profiles."""
    return [s.log for s in drive_specs(paths)]


def spool_drives(specs: list, rate_hz: float, repair, folder: Path) -> list:
    """Each drive of `specs` (drive_specs) read once onto the MCA grid into a spool in `folder`
    (io/drive_spool.py), which every run of the command replays as blocks: memory independent
    of the drives' lengths. A bad log is refused as it is read, before anything is written."""
    from mca_cli.config.profile import as_profile
    from mca_cli.io.drive_spool import spool_drive
    from mca_cli.io.stream import file_blocks

    return [spool_drive(file_blocks(s.log, rate_hz, profile=as_profile(s.profile), repair=repair), folder)
            for s in specs]
