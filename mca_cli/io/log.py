"""A drive log of any shape, read in chunks into the vehicle channels (docs/input-profiles.md).

One pipeline for every log, default form or through a profile, one file or several:

    source files (csv_reader, parquet_reader, mdf_reader)
      -> per file: --drop-duplicate-times, the time rules (rules.TimeRules), --repair-nan-gap
      -> several files merged onto the first's time stamps (linear interpolation)
      -> time from the start (or the profile's offset)
      -> the profile's mapping (units, signs, time derivatives), earth frame or mount rotation
      -> the range rules
      -> levelling and gravity removal, the input low-pass, the sustained-motion warnings

`DriveLog.scan()` runs it once to the range rules and gathers what the whole log decides
(the gap and plausibility rules, the gravity check, the levelling rotation, the time grid);
`DriveLog.pieces(scan)` runs it again to the end and yields the channels chunk by chunk.
Memory is that of a few chunks whatever the log's length; the first bad row is reported
when it is read. `read_drive` is `pieces` gathered into one Drive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.conventions import G
from mca_cli.errors import InputError
from mca_cli.io import rules
from mca_cli.io.csv_reader import Chunk, CsvLayout, CsvSource
from mca_cli.io.resample import GridPlan

DEFAULT_COLUMNS = ("time", "ax", "ay", "az", "wx", "wy", "wz")
ACCEL_AXES = ("ax", "ay", "az")
RATE_AXES = ("wx", "wy", "wz")
PARQUET_SUFFIXES = (".parquet", ".pq")
MDF_SUFFIXES = (".mf4", ".mdf")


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
        return self.nan_gap_s is not None or self.drop_duplicate_times

    def describe(self) -> str:
        parts = []
        if self.nan_gap_s is not None:
            parts.append(f"--repair-nan-gap {self.nan_gap_s:g} s")
        if self.drop_duplicate_times:
            parts.append("--drop-duplicate-times")
        return ", ".join(parts)


@dataclass
class Piece:
    """Consecutive samples of the vehicle channels: time_s (n,) [s] from the drive's start,
    accel_mps2 (n, 3) [m/s², gravity excluded], omega_radps (n, 3) [rad/s], speed_mps (n,)
    [m/s] or None, lines (n,) each sample's row in its (first) file."""

    time_s: np.ndarray
    accel_mps2: np.ndarray
    omega_radps: np.ndarray
    speed_mps: np.ndarray | None
    lines: np.ndarray


@dataclass
class LogScan:
    """What the first pass over a log found (and the second pass needs)."""

    source: str
    plan_t: tuple = ()                        # (t_start, t_end, n, dt_min, dt_max) after the time shift
    notes: list[str] = field(default_factory=list)
    mean_accel: np.ndarray | None = None      # mean of the mapped accel before levelling / gravity
    rotation: np.ndarray | None = None        # levelling rotation (3, 3)
    mean_step_s: float = 0.0
    has_speed: bool = False

    def grid(self, rate_hz: float) -> GridPlan:
        t0, t1, n, lo, hi = self.plan_t
        return GridPlan(float(rate_hz), t0, t1, n, lo, hi)

    def replay_grid(self, rate_hz: float) -> GridPlan:
        """The MCA grid of a log that can be replayed: long enough, and a grid it fits."""
        if self.duration_s < rules.MIN_DURATION_S:
            raise InputError(self.source, None, f"drive lasts {self.duration_s:.3f} s, expected at least "
                             f"{rules.MIN_DURATION_S:g} s (the washout filters need seconds to act)")
        plan = self.grid(rate_hz)
        plan.check(self.source)
        return plan

    @property
    def duration_s(self) -> float:
        return self.plan_t[1] - self.plan_t[0]

    @property
    def samples(self) -> int:
        return self.plan_t[2]


# --- date-time stamps ---------------------------------------------------------------------

class Clock:
    """The reference of a log's date-time stamps, shared by its files: the first stamp read, to
    the second, so that seconds since it in 64-bit floats keep sub-µs steps."""

    ref_ns: int | None = None


class DateTimes:
    """Date-time text (ISO 8601, or a strptime pattern) of one file -> seconds since its clock."""

    def __init__(self, fmt: str, column: str, clock: Clock):
        self.fmt, self.column, self.clock = fmt, column, clock

    def __call__(self, cells, lines, src):
        import pandas as pd

        try:
            values = pd.to_datetime(pd.Series(cells, dtype=object), format="ISO8601" if self.fmt == "iso" else self.fmt)
            if values.isna().any():
                raise ValueError("a missing stamp")
            if getattr(values.dt, "tz", None) is not None:
                values = values.dt.tz_convert("UTC").dt.tz_localize(None)
            ns = values.to_numpy(dtype="datetime64[ns]").astype(np.int64)
        except (ValueError, TypeError, OverflowError):
            if lines is None:
                return None
            for cell, line in zip(cells, lines):
                try:
                    v = pd.to_datetime(cell, format="ISO8601" if self.fmt == "iso" else self.fmt)
                    if pd.isna(v):
                        raise ValueError
                except (ValueError, TypeError, OverflowError):
                    want = "an ISO 8601 date-time such as 2024-05-01T12:00:00.125" if self.fmt == "iso" \
                        else f"a date-time in time.format {self.fmt!r}"
                    raise InputError(src, rules.row_place(line, self.column), f"expected {want}, got {cell!r}") from None
            raise InputError(src, f"column '{self.column}'", "expected date-time stamps of one form "
                             "(check time.format)") from None
        return self.from_ns(ns, lines, src, self.column)

    def from_ns(self, ns: np.ndarray, lines, src, column):
        if self.clock.ref_ns is None and ns.size:
            self.clock.ref_ns = int(ns[0]) - int(ns[0]) % 1_000_000_000
        return (ns - self.clock.ref_ns) / 1e9


# --- one source file with its time -----------------------------------------------------------

@dataclass
class _File:
    key: str                   # the resolved path, keying its columns after the merge
    path: Path
    time: object               # profile.TimeSpec
    wanted: dict
    speed_only: bool = False


def _open(f: _File, layout: CsvLayout, profile, repair: Repair, clock: Clock):
    allow = repair.nan_gap_s is not None
    parse = DateTimes(f.time.fmt, f.time.column, clock) if f.time.fmt is not None else None
    suffix = f.path.suffix.lower()
    psrc = profile.source if profile is not None else None
    if suffix in PARQUET_SUFFIXES:
        from mca_cli.io.parquet_reader import ParquetSource

        return [ParquetSource(f.path, f.wanted, f.time.column, parse, allow, psrc)]
    if suffix in MDF_SUFFIXES:
        from mca_cli.io.mdf_reader import MASTER, MdfSource, channel_groups, open_mdf

        mdf = open_mdf(f.path)
        names = [c for c in f.wanted if c != f.time.column]
        groups = channel_groups(mdf, names, f.path.name, psrc)
        return [MdfSource(f.path, mdf, g, {f.time.column: "time", **{c: f.wanted[c] for c in cs}},
                          f.time.column, allow) for g, cs in groups.items()]
    expected = ("a header row time,ax,ay,az,wx,wy,wz and data rows" if profile is None
                else f"the layout of profile {profile.source}")
    return [CsvSource(f.path, layout, f.wanted, f.time.column, parse, allow, expected, psrc)]


def _timed(source, f: _File, repair: Repair, notes: list[str], numeric_time: bool) -> Iterator[tuple]:
    """(t [s] (n,), Chunk) of one source, through the duplicate-time repair, the time rules
    and the NaN-gap repair."""
    col = f.time.column
    src = source.src
    tr = rules.TimeRules(src, col, speed_only=f.speed_only, factor=f.time.factor if numeric_time else 1.0)
    filler = _GapFiller(repair.nan_gap_s, src, col) if repair.nan_gap_s is not None else None
    last = None
    dropped, dropped_lines = 0, []
    for chunk in source.chunks():
        raw = chunk.columns[col]
        if repair.drop_duplicate_times and chunk.n:
            prev = np.concatenate([[np.nan if last is None else last], raw[:-1]])
            dup = raw == prev
            if dup.any():
                dropped += int(dup.sum())
                dropped_lines += list(chunk.lines[dup][: max(0, 6 - len(dropped_lines))])
                chunk = chunk.subset(~dup)
                raw = chunk.columns[col]
            if raw.size:
                last = raw[-1]
        t = raw * f.time.factor if numeric_time else raw
        tr.add(t, chunk.lines)
        if filler is None:
            for name, v in chunk.columns.items():
                if name != col:
                    rules.check_finite(v, chunk.lines, src, name,
                                       hint="; a short gap of missing values can be filled with --repair-nan-gap MAX_S")
            yield t, chunk
        else:
            for name, v in chunk.columns.items():
                if name != col:
                    rules.check_finite(v, chunk.lines, src, name, allow_nan=True)
            yield from filler.push(t, chunk)
    if repair.drop_duplicate_times:
        if dropped:
            shown = ", ".join(str(r) for r in dropped_lines[:5]) + (", ..." if dropped > 5 else "")
            notes.append(f"--drop-duplicate-times: dropped {dropped} row(s) repeating the previous row's time "
                         f"stamp, kept the first (file lines {shown})")
        else:
            notes.append("--drop-duplicate-times: no duplicated time stamps found")
        if tr.n < 2:
            raise InputError(src, f"column '{col}'", "expected at least 2 rows with distinct time stamps")
    tr.finish()
    if filler is not None:
        yield from filler.finish()
        notes.append(filler.note())


class _GapFiller:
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
        if self.runs:
            return (f"--repair-nan-gap: filled {self.cells} missing value(s) in {self.runs} run(s) by "
                    f"linear interpolation (longest bridged {self.longest:.6g} s, limit {self.max_s:g} s)")
        return "--repair-nan-gap: no missing values found"


# --- several sources merged ------------------------------------------------------------------

class _Follower:
    """A further source, linearly interpolated onto the first source's time stamps."""

    def __init__(self, it, key: str):
        self.it, self.key = it, key
        self.t = np.empty(0)
        self.cols: dict[str, np.ndarray] = {}
        self.done = False
        self.first: float | None = None

    def _pull(self):
        try:
            t, chunk = next(self.it)
        except StopIteration:
            self.done = True
            return
        if self.first is None and t.size:
            self.first = float(t[0])
        self.t = np.concatenate([self.t, t])
        for k, v in chunk.columns.items():
            self.cols[k] = np.concatenate([self.cols[k], v]) if k in self.cols else v

    def covering(self, t_hi: float) -> None:
        while not self.done and (self.t.size == 0 or self.t[-1] < t_hi):
            self._pull()

    def at(self, tp: np.ndarray) -> dict:
        out = {(self.key, k): np.interp(tp, self.t, v) for k, v in self.cols.items()}
        keep = max(0, int(np.searchsorted(self.t, tp[-1], side="right")) - 1)
        self.t = self.t[keep:]
        self.cols = {k: v[keep:] for k, v in self.cols.items()}
        return out


def _merged(streams: list[tuple[str, Iterator]], notes: list[str], names: list[str]) -> Iterator[tuple]:
    """(t (n,), columns {(file key, column): (n,)}, lines (n,)) on the first stream's stamps,
    within the time every stream covers."""
    key0, first = streams[0]
    followers = [_Follower(it, key) for key, it in streams[1:]]
    dropped = 0
    for t, chunk in first:
        cols = {(key0, k): v for k, v in chunk.columns.items()}
        lines = chunk.lines
        keep = np.ones(t.size, dtype=bool)
        for fo in followers:
            fo.covering(t[-1])
            if fo.t.size == 0:
                keep[:] = False
                continue
            keep &= (t >= fo.t[0]) & (t <= fo.t[-1])
        dropped += int(np.count_nonzero(~keep))
        if not keep.all():
            t, lines = t[keep], lines[keep]
            cols = {k: v[keep] for k, v in cols.items()}
        if not t.size:
            continue
        for fo in followers:
            cols.update(fo.at(t))
        yield t, cols, lines
    for fo in followers:   # read the rest, so its time rules see the whole file
        while not fo.done:
            fo._pull()
            fo.t, fo.cols = fo.t[-1:], {k: v[-1:] for k, v in fo.cols.items()}
    if followers:
        notes.append(f"merged {', '.join(names)} on the time stamps of {names[0]} (linear interpolation)"
                     + (f"; {dropped} of its rows outside the time the other files cover dropped"
                        if dropped else ""))


# --- the log -----------------------------------------------------------------------------------

class DriveLog:
    """A drive log (a file, or through a profile one file or several) read in two passes;
    see the module docstring."""

    def __init__(self, path, profile=None, repair: Repair | None = None):
        from mca_cli.config.profile import TimeSpec

        self.path = Path(path)
        self.profile = profile
        self.repair = repair or Repair()
        self.src = self.path.name
        p = profile
        if p is None:
            self.files = [_File(str(self.path), self.path, TimeSpec(), {c: None for c in DEFAULT_COLUMNS})]
            self.group_key = {None: str(self.path)}
            return
        base = self.path if self.path.is_dir() else self.path.parent
        placed = {f.group: f for f in p.files}
        groups = [g for g in ("accel", "gyro", "speed", "orientation")
                  if any(s.file == (g if g in placed else None) for s in p.specs()
                         if _group_of(s) == g)]
        files: dict[str, _File] = {}
        self.group_key: dict[str | None, str] = {}
        order = []
        for g in groups:
            if g in placed:
                path_g, time = base / placed[g].name, placed[g].time
            else:
                if self.path.is_dir():
                    raise InputError(str(self.path), None, f"is a folder, but profile {p.source} names no file "
                                     f"for {g} (expected files.{g}, or the log file itself)")
                path_g, time = self.path, p.time
            key = str(path_g)
            if key not in files:
                files[key] = _File(key, path_g, time, {time.column: "time.column"})
                order.append(key)
            self.group_key[g if g in placed else None] = key
            for s in p.specs():
                if _group_of(s) == g:
                    files[key].wanted.setdefault(s.column, s.key)
        for key in order:
            files[key].speed_only = all(_group_of(s) in ("speed",) for s in p.specs()
                                        if self.group_key[s.file] == key)
        self.files = [files[k] for k in order]
        if self.path.is_dir() and not self.files:
            raise InputError(str(self.path), None, "is a directory (expected a drive log)")

    # the raw rows: every rule up to the range check ------------------------------------------

    def _rows(self, notes: list[str]):
        """(t [s] from the start, sensor accel (n, 3), omega (n, 3), speed (n,) | None, lines)."""
        p = self.profile
        layout = p.csv if p is not None else CsvLayout()
        streams, names = [], []
        clock = Clock()
        for f in self.files:
            for source in _open(f, layout, p, self.repair, clock):
                streams.append((f.key, _timed(source, f, self.repair, notes, f.time.fmt is None)))
                names.append(getattr(source, "label", source.src))
        mapper = self._mapper = _Mapper(p, self.group_key, self.src)
        spec = self.files[0].time
        t0 = None
        first_raw = None
        dropped = 0
        for t, cols, lines in _merged(streams, notes, names):
            if t0 is None:
                first_raw = float(cols[(self.files[0].key, spec.column)][0]) if spec.fmt is None else float(t[0])
                t0 = float(t[0]) if spec.offset is None else spec.offset * spec.factor
            tt = t - t0
            if spec.offset is not None:
                keep = tt >= 0
                if not keep.all():
                    dropped += int(np.count_nonzero(~keep))
                    tt, lines = tt[keep], lines[keep]
                    cols = {k: v[keep] for k, v in cols.items()}
                if not tt.size:
                    continue
            yield from mapper.push(tt, cols, lines)
        yield from mapper.finish()
        if t0 is None:
            raise InputError(self.src, None, "the files do not overlap in time (expected a common stretch "
                             "of at least 2 samples)")
        self._time_note(notes, first_raw, t0, dropped, spec)
        notes.extend(mapper.notes)

    def _time_note(self, notes, first_raw, t0, dropped, spec):
        p = self.profile
        if p is None:
            if t0 != 0:
                notes.append(f"time shifted by {-t0:+.6g} s so the drive starts at 0")
            return
        if spec.fmt is not None:
            notes.append(f"time from column '{spec.column}' (date-time, {spec.fmt}): the first stamp is the "
                         f"drive's start")
        elif spec.offset is None:
            if t0 != 0:
                unit = spec.unit if spec.scale == 1 else f"{spec.unit} x {spec.scale:g}"
                notes.append(f"time from column '{spec.column}' [{unit}]: first stamp "
                             f"{first_raw:.15g} {spec.unit} subtracted so the drive starts at 0")
        else:
            notes.append(f"time from column '{spec.column}' [{spec.unit}] minus offset {spec.offset:g} "
                         f"{spec.unit}" + (f"; {dropped} rows before it dropped" if dropped else ""))

    # pass 1 -------------------------------------------------------------------------------------

    def scan(self) -> LogScan:
        """The first pass: every rule, and what the whole log decides (see the module docstring)."""
        p = self.profile
        notes: list[str] = []
        if self.repair.any:
            notes.append(f"repair options: {self.repair.describe()}")
        sums = rules.ChannelSums(3)
        n, t_start, t_end, dt_min, dt_max = 0, np.nan, np.nan, np.inf, -np.inf
        last_t = None
        has_speed = False
        self._spool = _Spool()
        for t, acc, om, speed, lines in self._spool.recording(self._rows(notes)):
            if last_t is None:
                t_start = float(t[0])
                dt = np.diff(t)
            else:
                dt = np.diff(np.concatenate([[last_t], t]))
            if dt.size:
                dt_min, dt_max = min(dt_min, float(dt.min())), max(dt_max, float(dt.max()))
            n += t.size
            last_t = t_end = float(t[-1])
            sums.add(acc)
            has_speed = speed is not None
        if p is not None and p.time.offset is not None and n < 2:
            spec = p.time
            if n == 0:
                raise InputError(self.src, f"column '{spec.column}'", f"every time stamp is before time.offset "
                                 f"{spec.offset:g} {spec.unit} of profile {p.source}")
            raise InputError(self.src, f"column '{spec.column}'", "expected at least 2 rows at or after "
                             f"time.offset {spec.offset:g} {spec.unit}")
        if n < 2:
            raise InputError(self.src, None, "expected at least 2 samples in the time every file covers")
        scan = LogScan(self.src, (t_start, t_end, n, dt_min, dt_max), notes, sums.mean,
                       mean_step_s=(t_end - t_start) / (n - 1), has_speed=has_speed)
        self._decide(scan)
        return scan

    def _decide(self, scan: LogScan) -> None:
        """The whole-log decisions after pass 1: gravity, levelling, the low-pass."""
        p = self.profile
        mean = scan.mean_accel
        if p is None:
            if abs(mean[2]) > 0.5 * G:
                raise InputError(self.src, "column 'az'",
                                 f"mean is {mean[2]:.2f} m/s², so gravity looks included; expected gravity "
                                 f"excluded (a vehicle at rest logs 0, 0, 0): subtract g or read the log "
                                 f"with a profile that says gravity_included: true")
            return
        scan.notes.insert(0, f"read with input profile '{p.name}' ({Path(p.source).name})")
        if p.level == "mean_gravity":
            from mca_cli.config.profile import rotation_onto_z

            rot, angle_deg = rotation_onto_z(mean)
            scan.rotation = rot
            mean = rot @ mean
            scan.notes.append(f"levelled by the mean gravity direction: rotated {angle_deg:.2f} deg so the mean "
                              f"specific force ({scan.mean_accel[0]:.3f}, {scan.mean_accel[1]:.3f}, "
                              f"{scan.mean_accel[2]:.3f}) m/s² points along +z (assumes the drive's mean "
                              f"longitudinal and lateral acceleration are near zero; mount yaw cannot be "
                              f"corrected this way: use mount.yaw_deg)")
        if p.gravity_included:
            mean_up = float(mean[2])
            if p.frame == "earth":
                mean_up = self._mapper.up_sum / max(self._mapper.up_n, 1)
            z = p.accel[2]
            if mean_up < 0.5 * G:
                raise InputError(self.src, f"column '{z.column}' ({z.key})",
                                 f"with gravity included the mean vertical specific force after mapping is "
                                 f"{mean_up:.2f} m/s²; expected about +{G:.2f} along +z (up): check the "
                                 f"sign of {z.key} in profile {p.source}")
            scan.notes.append(f"gravity removed: g = {G} m/s² subtracted from az (mean vertical specific "
                              f"force was {mean_up:.3f} m/s², so az keeps a mean of {mean_up - G:+.3f} m/s²)")
        rate = 1.0 / scan.mean_step_s
        for hz, group in zip(p.lowpass_hz, ("accel", "gyro")):
            if hz is not None:
                if hz >= 0.5 * rate:
                    raise InputError(p.source, f"key '{group}.lowpass_hz'",
                                     f"{hz:g} Hz is at or above the log's Nyquist frequency {0.5 * rate:.4g} Hz "
                                     f"(expected a corner below half the log's rate {rate:.4g} Hz)")
                scan.notes.append(f"{group} low-passed: Butterworth order {p.lowpass_order} at {hz:g} Hz "
                                  f"(the log's mean rate {rate:.4g} Hz; state carried across chunks)")

    # pass 2 -------------------------------------------------------------------------------------

    def pieces(self, scan: LogScan) -> Iterator[Piece]:
        """The second pass: the vehicle channels chunk by chunk; scan.notes gets the warnings."""
        p = self.profile
        rot = scan.rotation
        gravity = p is not None and p.gravity_included and p.frame != "earth"
        filters = []
        if p is not None:
            rate = 1.0 / scan.mean_step_s
            filters = [(_LowPass(hz, rate, p.lowpass_order) if hz is not None else None) for hz in p.lowpass_hz]
        warn = rules.motion_warnings()
        spool = getattr(self, "_spool", None)
        rows = spool.replay() if spool is not None and spool.complete else self._rows([])
        for t, acc, om, speed, lines in rows:
            if rot is not None:
                acc = acc @ rot.T
                om = om @ rot.T
            if gravity:
                acc = acc.copy()
                acc[:, 2] -= G
            if filters:
                if filters[0] is not None:
                    acc = filters[0].push(acc)
                if filters[1] is not None:
                    om = filters[1].push(om)
            warn.add(t, np.hstack([acc, om]))
            yield Piece(t, acc, om, speed, lines)
        for w in warn.warnings():
            if w not in scan.notes:
                scan.notes.append(w)
                _warn(f"{self.src}: {w[len('warning: '):]}")


class _Spool:
    """The rows of the first pass, kept in a temporary file of 64-bit floats, so that the
    second pass reads them back instead of parsing the log again (flat memory: a chunk at a
    time). If the file cannot be written, the second pass reads the log again."""

    def __init__(self):
        self.fh = None
        self.complete = False
        self.has_speed = False

    def recording(self, rows):
        import tempfile

        try:
            self.fh = tempfile.TemporaryFile(prefix="mca-log-")
        except OSError:
            self.fh = None
        for row in rows:
            if self.fh is not None:
                t, acc, om, speed, lines = row
                self.has_speed = speed is not None
                block = np.column_stack([t, acc, om, lines.astype(float)] + ([speed] if self.has_speed else []))
                try:
                    self.fh.write(np.int64(block.shape[0]).tobytes() + np.int64(block.shape[1]).tobytes())
                    self.fh.write(np.ascontiguousarray(block).tobytes())
                except OSError:
                    self.fh.close()
                    self.fh = None
            yield row
        self.complete = self.fh is not None

    def replay(self):
        fh = self.fh
        fh.seek(0)
        while True:
            head = fh.read(16)
            if len(head) < 16:
                return
            n, c = (int(v) for v in np.frombuffer(head, dtype=np.int64))
            block = np.frombuffer(fh.read(8 * n * c), dtype=np.float64).reshape(n, c)
            yield (block[:, 0], block[:, 1:4], block[:, 4:7], block[:, 8] if c > 8 else None,
                   block[:, 7].astype(np.int64))

    def __del__(self):
        if self.fh is not None:
            self.fh.close()


def _warn(text: str) -> None:
    """One line on stderr through the CLI (`mca: warning: ...`), every time it is raised."""
    import warnings

    from mca_cli.errors import MCAWarning

    with warnings.catch_warnings():
        warnings.simplefilter("always", MCAWarning)
        warnings.warn(MCAWarning(text), stacklevel=3)


def _group_of(spec) -> str:
    k = spec.key.split(".")[0]
    return {"accel": "accel", "gyro": "gyro", "speed": "speed"}.get(k, "orientation")


class _LowPass:
    """Butterworth low-pass over chunks with its state carried (scipy.signal's zi), started in
    the steady state of the first sample so that a constant input passes unchanged."""

    def __init__(self, hz: float, rate_hz: float, order: int):
        from scipy.signal import butter

        self.sos = butter(order, hz, fs=rate_hz, output="sos")
        self.zi = None

    def push(self, x: np.ndarray) -> np.ndarray:
        from scipy.signal import sosfilt, sosfilt_zi

        if not x.shape[0]:
            return x
        if self.zi is None:
            self.zi = sosfilt_zi(self.sos)[:, :, None] * x[0][None, None, :]
        y, self.zi = sosfilt(self.sos, x, axis=0, zi=self.zi)
        return y


# --- the profile's mapping, chunk by chunk -------------------------------------------------------

class _Mapper:
    """Source columns -> sensor-frame channels: unit, sign, scale, time derivative (central
    differences as np.gradient over the whole log, to the bit: rows are held back one row so
    that each has both neighbours), an angle unwrapped with its correction carried; then the
    earth-frame or mount rotation and the range rules."""

    def __init__(self, profile, group_key: dict, src: str):
        from mca_cli.config.profile import ANGLE_UNITS

        self.p, self.src = profile, src
        self.notes: list[str] = []
        self.angle_units = ANGLE_UNITS
        if profile is None:
            self.specs = []
            self.lag = False
        else:
            self.specs = list(profile.specs())
            self.key = {s.key: (group_key[s.file], s.column) for s in self.specs}
            self.lag = any(s.differentiate for s in self.specs)
        self.unwrap: dict[str, tuple[float, float]] = {}
        self.held = None      # (t, cols, lines) of the rows held back (lag)
        self.mount = None
        if profile is not None and any(profile.mount_rad):
            from mca_cli.conventions import base_from_platform

            self.mount = base_from_platform(*profile.mount_rad)[0]   # vehicle <- logger
        self.first = True
        self.up_sum, self.up_n = 0.0, 0      # earth-frame vertical specific force, for the gravity check

    def _values(self, cols) -> dict[str, np.ndarray]:
        out = {}
        for s in self.specs:
            v = cols[self.key[s.key]] * s.gain
            if s.differentiate and s.unit in self.angle_units:
                v = self._unwrapped(s.key, v)
            out[s.key] = v
        return out

    def _unwrapped(self, key, v):
        if not v.size:
            return v
        last, carry = self.unwrap.get(key, (v[0], 0.0))
        p = np.concatenate([[last], v])
        dd = np.diff(p)
        ddmod = np.mod(dd + np.pi, 2 * np.pi) - np.pi
        ddmod[(ddmod == -np.pi) & (dd > 0)] = np.pi
        corr = ddmod - dd
        corr[np.abs(dd) < np.pi] = 0
        cum = np.cumsum(np.concatenate([[carry], corr]))[1:]
        self.unwrap[key] = (v[-1], cum[-1])
        return v + cum

    def push(self, t, cols, lines):
        if self.p is None:
            key = next(iter(cols))[0]
            acc = np.column_stack([cols[(key, c)] for c in ACCEL_AXES])
            om = np.column_stack([cols[(key, c)] for c in RATE_AXES])
            rules.check_range(acc, om, lines, self.src, [f"column '{c}'" for c in DEFAULT_COLUMNS[1:]])
            yield t, acc, om, None, lines
            return
        vals = self._values(cols)
        if not self.lag:
            yield self._finish_rows(t, vals, {}, lines)
            return
        if self.held is not None:
            ht, hv, hl, hist = self.held
            t = np.concatenate([ht, t])
            vals = {k: np.concatenate([hv[k], v]) for k, v in vals.items()}
            lines = np.concatenate([hl, lines])
        else:
            hist = None
        # hist: the row before the window (t, values), for the first row's neighbour
        wt = t if hist is None else np.concatenate([hist[0], t])
        off = 0 if hist is None else 1
        if wt.size < 2 or t.size < 2 and hist is None:
            self.held = (t, vals, lines, hist)
            return
        grads = {}
        for s in self.specs:
            if s.differentiate:
                wv = vals[s.key] if hist is None else np.concatenate([hist[1][s.key], vals[s.key]])
                grads[s.key] = np.gradient(wv, wt)[off:]
        # emit all but the last row (it needs the next one); keep it and the one before
        m = t.size - 1
        self.held = (t[m:], {k: v[m:] for k, v in vals.items()}, lines[m:],
                     (t[m - 1:m] if m >= 1 else hist[0], {k: (v[m - 1:m] if m >= 1 else hist[1][k]) for k, v in vals.items()}))
        if m:
            yield self._finish_rows(t[:m], {k: v[:m] for k, v in vals.items()}, {k: g[:m] for k, g in grads.items()},
                                    lines[:m])

    def finish(self):
        if self.p is None or not self.lag or self.held is None:
            return
        t, vals, lines, hist = self.held
        self.held = None
        if hist is None:
            return
        grads = {}
        for s in self.specs:
            if s.differentiate:
                grads[s.key] = np.gradient(np.concatenate([hist[1][s.key], vals[s.key]]),
                                           np.concatenate([hist[0], t]))[1:]
        yield self._finish_rows(t, vals, grads, lines)

    def _finish_rows(self, t, vals, grads, lines):
        p = self.p
        n = t.size
        if self.first:
            self.first = False
            for s in self.specs:
                if s.differentiate:
                    self.notes.append(f"{_channel_name(s)} = {'-' if s.sign < 0 else ''}d/dt of column "
                                      f"'{s.column}' [{s.unit}] (central differences)")
            missing = [name for specs, group in ((p.accel, ACCEL_AXES), (p.gyro, RATE_AXES))
                       for name, spec in zip(group, specs) if spec is None]
            if missing:
                self.notes.append(f"no {', '.join(missing)} channel in the log: set to 0")
            if self.mount is not None:
                r, pi, y = np.degrees(p.mount_rad)
                self.notes.append(f"mount rotation roll {r:g}, pitch {pi:g}, yaw {y:g} deg (logger -> vehicle)")
            if p.frame == "earth":
                o = p.orientation
                how = (f"heading column '{o.heading.column}' ({o.convention})" if o.heading is not None
                       else "quaternion columns " + ", ".join(f"'{q.column}'" for q in o.quaternion))
                self.notes.append(f"earth-frame input rotated into the vehicle frame by the {how}")
        acc = np.zeros((n, 3))
        om = np.zeros((n, 3))
        for out, specs in ((acc, p.accel), (om, p.gyro)):
            for i, s in enumerate(specs):
                if s is not None:
                    out[:, i] = grads[s.key] if s.differentiate else vals[s.key]
        speed = None
        if p.speed is not None:
            speed = grads[p.speed.key] if p.speed.differentiate else vals[p.speed.key]
        if p.frame == "earth":
            if p.gravity_included:   # gravity is along the earth's z: removed before the rotation
                self.up_sum += float(acc[:, 2].sum())
                self.up_n += n
                acc[:, 2] -= G
            rot = _earth_to_vehicle(p.orientation, vals, self.src)
            acc = np.einsum("nji,nj->ni", rot, acc)   # R^T a: vehicle <- earth
            om = np.einsum("nji,nj->ni", rot, om)
        elif self.mount is not None:
            acc = acc @ self.mount.T
            om = om @ self.mount.T
        places = [f"column '{s.column}' ({s.key})" if s else f"channel {nm}"
                  for s, nm in zip((*p.accel, *p.gyro), (*ACCEL_AXES, *RATE_AXES))]
        rules.check_range(acc, om, lines, self.src, places)
        return t, acc, om, speed, lines


def _channel_name(s) -> str:
    group, axis = s.key.split(".")[0], s.key.split(".")[-1]
    if group == "speed":
        return "speed"
    return {"accel": "a", "gyro": "w"}.get(group, "") + axis


def _earth_to_vehicle(o, vals, src) -> np.ndarray:
    """(n, 3, 3) rotations vehicle -> earth from a heading or quaternion; rows as read."""
    if o.heading is not None:
        psi = vals[o.heading.key]
        if o.convention == "compass":
            psi = np.pi / 2 - psi
        c, s = np.cos(psi), np.sin(psi)
        rot = np.zeros((psi.size, 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
        return rot
    w, x, y, z = (vals[q.key] for q in o.quaternion)
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    bad = ~(np.abs(norm - 1.0) <= 0.05)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(src, f"quaternion columns ({o.quaternion[0].column} …)",
                         f"a quaternion of norm {norm[k]:.4g}; expected unit quaternions (w, x, y, z)")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)
