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
# the algorithms that read the scale map (adaptive: its factors and path limits; optimal: its start
# poses); classical and mpc read nothing of it, so a map that does not fit them is no warning
MAP_ALGORITHMS = ("adaptive", "optimal")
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
    (release, latch or restore: docs/algorithm.md), and the factors it starts from when they
    are a run-in's; mpc names its preview."""
    if algorithm == "classical" and setup.latched is not None:
        return f"classical from latched factors (scale {setup.latched.scale:.3f})"
    if algorithm == "adaptive":
        start = ("" if setup.latched is None else
                 f", from run-in factors {setup.latched.scale:.3f} / {setup.latched.filter_factor:.3f}")
        return f"adaptive ({setup.washout.adaptive.mode} mode{start})"
    if algorithm.startswith("mpc"):
        m = setup.washout.mpc
        preview = f"preview {m.preview_s:g} s" if m.preview_s > 0 else "causal"
        error = (f", its error {m.preview_error_mps2_per_s:g} m/s² per s"
                 if m.preview_s > 0 and m.preview_error_mps2_per_s else "")
        return f"{algorithm} ({preview}{error})"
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

    drives = [spool_drive(file_blocks(s.log, rate_hz, profile=as_profile(s.profile), repair=repair), folder)
              for s in specs]
    for d, label in zip(drives, drive_labels([s.log for s in specs])):
        d.source = label   # the key of its rows, metrics and figures
    return drives


def drive_labels(paths: list[Path]) -> list[str]:
    """Each drive's name in a command's tables, baselines and figure names: its file name, or
    where drives share one, as much of their paths as tells them apart (ra/lap.csv and
    rb/lap.csv); one file given twice is "lap.csv" and "lap.csv (2)"."""
    import os

    parts = [Path(os.path.abspath(p)).parts for p in paths]
    labels = [p[-1] for p in parts]
    for name in {x for x in labels if labels.count(x) > 1}:
        group = [i for i, x in enumerate(labels) if x == name]
        distinct = {parts[i] for i in group}
        k = 1
        while len({p[-k:] for p in distinct}) < len(distinct):
            k += 1
        for i in group:
            labels[i] = "/".join(parts[i][-k:]).lstrip("/")
    seen: dict[str, int] = {}
    for i, x in enumerate(labels):
        seen[x] = seen.get(x, 0) + 1
        if seen[x] > 1:
            labels[i] = f"{x} ({seen[x]})"
    return labels


def unique_name(name: str, taken: set[str]) -> str:
    """`name`, or name-2, name-3, ... where an earlier one took it (compared as a case-blind file
    system would); added to `taken`."""
    unique, k = name, 1
    while unique.lower() in taken:
        k += 1
        unique = f"{name}-{k}"
    taken.add(unique.lower())
    return unique


def _label_parts(label: str) -> tuple[Path, str | None]:
    """A drive's label (drive_labels) as its path and, for a file given again, its count."""
    import re

    again = re.fullmatch(r"(.*) \((\d+)\)", label)
    return (Path(again.group(1)), again.group(2)) if again else (Path(label), None)


def label_file(label: str) -> str:
    """The file name a drive's label stands for (its label when no other drive shares it):
    ra/lap.csv -> lap.csv, lap.csv (2) -> lap.csv."""
    return _label_parts(label)[0].name


def label_stem(label: str) -> str:
    """A drive's label (drive_labels) as part of a file name: ra/lap.csv -> ra_lap,
    lap.csv (2) -> lap-2."""
    path, again = _label_parts(label)
    stem = "_".join([*path.parent.parts, path.stem]) if path.parent != Path(".") else path.stem
    return f"{stem}-{again}" if again else stem


def factor_note(rep) -> str:
    """The factors in a command's line (replay, compare): the latched scale of adaptive (in release
    and restore mode the applied one at the last sample, with the lowest, so that the two are of
    one trace), and whether the map's path limits acted; the fixed one of classical when it is not
    1; none for the optimal cueing (no washout)."""
    if rep.algorithm == "adaptive":
        acted = ", path limits acted" if rep.path_limits_acted else ""
        if rep.adaptive is None or rep.adaptive.mode == "latch":
            return f", latched scale {rep.scale_final:.3f}{acted}"
        last = rep.adaptive.scale_last if rep.adaptive.scale_last is not None else rep.scale_final
        return (f", final scale {last:.3f} (lowest {rep.scale_min:.3f}, "
                f"given back {rep.adaptive.scale_rises}×){acted}")
    if rep.algorithm == "classical" and rep.scale_final != 1.0:
        return f", fixed scale {rep.scale_final:.3f}"
    return ""
