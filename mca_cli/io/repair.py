"""The opt-in repairs of a log (docs/errors.md): which ones were asked for, and short runs of
missing cells bridged by linear interpolation over chunks (`--repair-nan-gap`); the
duplicate-time repair runs in `sources.timed`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.errors import InputError
from mca_cli.io.csv_reader import Chunk


@dataclass(frozen=True)
class Repair:
    """Explicit, opt-in repairs of a drive log (docs/errors.md); each one applied is noted.

    nan_gap_s : fill runs of missing cells (NaN or empty) in a data column by linear
        interpolation when the run bridges at most this many seconds (from the last good
        sample before it to the first good one after); longer runs, and runs at the start
        or end of the log, stay errors. None: no filling (every missing cell is an error).
    drop_duplicate_times : drop rows whose time stamp equals the previous row's, keeping
        the first. Time going backwards stays an error.
    """

    nan_gap_s: float | None = None
    drop_duplicate_times: bool = False

    def __post_init__(self):
        if self.nan_gap_s is not None:
            v = self.nan_gap_s
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                raise InputError(None, "--repair-nan-gap", f"expected a positive number of seconds, got {v!r}")

    @property
    def any(self) -> bool:
        """Whether any repair is asked for."""
        return self.nan_gap_s is not None or self.drop_duplicate_times

    def describe(self) -> str:
        """The repair options as given on the command line."""
        parts = []
        if self.nan_gap_s is not None:
            parts.append(f"--repair-nan-gap {self.nan_gap_s:g} s")
        if self.drop_duplicate_times:
            parts.append("--drop-duplicate-times")
        return ", ".join(parts)


class GapFiller:
    """--repair-nan-gap over chunks: runs of NaN bridged by linear interpolation in time when
    they span at most max_s; the rows of a run not yet ended are held back (a run longer
    than max_s is an error as soon as it is, so what is held stays short)."""

    def __init__(self, max_s: float, src: str, time_column: str):
        self.max_s, self.src, self.col = max_s, src, time_column
        self.t = np.empty(0)
        self.chunk: Chunk | None = None
        self.good: dict[str, tuple[float, float, int]] = {}   # column -> (t, value, line) of its last good sample
        self.runs = self.cells = 0
        self.longest = 0.0
        self.started = False

    def push(self, t, chunk: Chunk):
        """The next chunk with its bridged runs filled; yields (t, chunk) of the rows that are
        complete."""
        if self.chunk is not None and self.chunk.n:
            t = np.concatenate([self.t, t])
            chunk = Chunk({k: np.concatenate([self.chunk.columns[k], v]) for k, v in chunk.columns.items()},
                          np.concatenate([self.chunk.lines, chunk.lines]))
        hold = t.size
        lines = chunk.lines
        for name, values in chunk.columns.items():
            if name == self.col:
                continue
            missing = np.isnan(values)
            if not missing.any():
                continue
            edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
            starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            for a, b in zip(starts, stops):
                before = (t[a - 1], values[a - 1]) if a > 0 else self.good.get(name)
                if before is None:
                    raise InputError(self.src, f"row {lines[a]}, column '{name}'",
                                     f"{b - a} missing value(s) at the start of the log (rows {lines[a]}-"
                                     f"{lines[b - 1]}) cannot be interpolated; expected a good value on both "
                                     f"sides (trim the log)")
                if b == values.size:       # not ended yet: hold it back
                    if t[-1] - before[0] > self.max_s * (1 + 1e-9):
                        raise InputError(self.src, f"row {lines[a]}, column '{name}'",
                                         f"{b - a} or more missing value(s) (rows {lines[a]}-{lines[b - 1]}...) "
                                         f"bridge more than {t[-1] - before[0]:.6g} s; expected at most "
                                         f"--repair-nan-gap {self.max_s:g} s")
                    hold = min(hold, a)
                    continue
                span = float(t[b] - before[0])
                if span > self.max_s * (1 + 1e-9):
                    raise InputError(self.src, f"row {lines[a]}, column '{name}'",
                                     f"{b - a} missing value(s) (rows {lines[a]}-{lines[b - 1]}) bridge "
                                     f"{span:.6g} s; expected at most --repair-nan-gap {self.max_s:g} s")
                self.longest = max(self.longest, span)
                self.runs += 1
                self.cells += b - a
                tt = np.concatenate([[before[0]], t[b:b + 1]])
                vv = np.concatenate([[before[1]], values[b:b + 1]])
                values[a:b] = np.interp(t[a:b], tt, vv)
        out = chunk.subset(slice(0, hold))
        for name, values in out.columns.items():
            good = np.flatnonzero(~np.isnan(values))
            if good.size:
                self.good[name] = (t[good[-1]], values[good[-1]])
        self.t, self.chunk = t[hold:], chunk.subset(slice(hold, None))
        if out.n:
            yield t[:hold], out

    def finish(self):
        """At the end of the log: a run of missing values still open is an error."""
        if self.chunk is not None and self.chunk.n:
            for name, values in self.chunk.columns.items():
                missing = np.isnan(values)
                if name != self.col and missing.any():
                    a = int(np.argmax(missing))
                    lines = self.chunk.lines
                    raise InputError(self.src, f"row {lines[a]}, column '{name}'",
                                     f"{values.size - a} missing value(s) at the end of the log (rows {lines[a]}-"
                                     f"{lines[-1]}) cannot be interpolated; expected a good value on both "
                                     f"sides (trim the log)")
        return iter(())

    def note(self) -> str:
        """The note of what was filled."""
        if self.runs:
            return (f"--repair-nan-gap: filled {self.cells} missing value(s) in {self.runs} run(s) by "
                    f"linear interpolation (longest bridged {self.longest:.6g} s, limit {self.max_s:g} s)")
        return "--repair-nan-gap: no missing values found"
