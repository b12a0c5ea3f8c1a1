"""A drive log of any shape, read in chunks into the vehicle channels (docs/input-profiles.md).

One pipeline for every log, default form or through a profile, one file or several:

    source files (sources: csv_reader, parquet_reader, mdf_reader; datetimes)
      -> per file: --drop-duplicate-times, the time rules (rules.TimeRules), --repair-nan-gap (sources, repair)
      -> several files merged onto the first's time stamps (merge: linear interpolation)
      -> time from the start (or the profile's offset)
      -> the profile's mapping (mapping: units, signs, time derivatives), earth frame or mount
         rotation (frames)
      -> the range rules
      -> levelling and gravity removal (frames), the input low-pass (filtering), the
         sustained-motion warnings

`DriveLog.scan()` runs it once to the range rules and gathers what the whole log decides
(the gap and plausibility rules, the gravity check, the levelling rotation, the time grid);
`DriveLog.pieces(scan)` runs it again to the end and yields the channels chunk by chunk.
Between the passes the rows wait in a spool file (spool). Memory is that of a few chunks
whatever the log's length; the first bad row is reported when it is read. `read_drive` is `pieces` gathered into one Drive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.conventions import G
from mca_cli.config.profile import CsvLayout, TimeSpec
from mca_cli.errors import InputError
from mca_cli.io import rules
from mca_cli.io.datetimes import Clock
from mca_cli.io.filtering import LowPass, check_lowpass
from mca_cli.io.frames import level_and_check_gravity
from mca_cli.io.mapping import Mapper
from mca_cli.io.merge import merged
from mca_cli.io.repair import Repair
from mca_cli.io.resample import GridPlan
from mca_cli.io.csv_reader import OPTIONAL_COLUMN
from mca_cli.io.sources import DEFAULT_COLUMNS, SPEED_COLUMN, SourceFile, open_sources, timed
from mca_cli.io.spool import Spool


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
    stamp_s: float = 0.0                      # the stamps' magnitude as logged, before the shift (GridPlan)

    def grid(self, rate_hz: float) -> GridPlan:
        """The plan that puts this log onto the grid at rate_hz."""
        t0, t1, n, lo, hi = self.plan_t
        return GridPlan(float(rate_hz), t0, t1, n, lo, hi, self.stamp_s)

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
        """Time from the log's first to its last sample [s]."""
        return self.plan_t[1] - self.plan_t[0]

    @property
    def samples(self) -> int:
        """The log's samples (after the time rules and repairs)."""
        return self.plan_t[2]


# --- the log -----------------------------------------------------------------------------------

class DriveLog:
    """A drive log (a file, or through a profile one file or several) read in two passes;
    see the module docstring."""

    def __init__(self, path, profile=None, repair: Repair | None = None):
        self.path = Path(path)
        self.profile = profile
        self.repair = repair or Repair()
        self.src = self.path.name
        self.announce = True   # the reading warnings on stderr too (scan(warn=...))
        p = profile
        if p is None:
            self.files = [SourceFile(str(self.path), self.path, TimeSpec(),
                                     {**{c: None for c in DEFAULT_COLUMNS}, SPEED_COLUMN: OPTIONAL_COLUMN})]
            self.group_key = {None: str(self.path)}
            return
        base = self.path if self.path.is_dir() else self.path.parent
        placed = {f.group: f for f in p.files}
        groups = [g for g in ("accel", "gyro", "speed", "orientation")
                  if any(s.file == (g if g in placed else None) for s in p.specs()
                         if _group_of(s) == g)]
        files: dict[str, SourceFile] = {}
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
                files[key] = SourceFile(key, path_g, time, {time.column: "time.column"})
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
            for source in open_sources(f, layout, p, self.repair, clock):
                streams.append((f.key, timed(source, f, self.repair, notes, f.time.fmt is None, clock)))
                names.append(getattr(source, "label", source.src))
        mapper = self._mapper = Mapper(p, self.group_key, self.src)
        spec = self.files[0].time
        t0 = None
        first_raw = None
        dropped = 0
        spans: list = []
        for t, cols, lines in merged(streams, notes, names, spans):
            if t0 is None:
                first_raw = float(cols[(self.files[0].key, spec.column)][0]) if spec.fmt is None else float(t[0])
                t0 = (float(t[0]) if spec.offset is None
                      else float(clock.seconds_since(np.array([spec.offset]), spec.factor)[0]))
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
            o = clock.origin_s   # the stamps as logged
            shown = ", ".join(f"{name} {a + o:.12g} … {b + o:.12g} s" for name, a, b in spans if a is not None)
            raise InputError(self.src, None, f"the files do not overlap in time ({shown}); expected files on one "
                             "clock with a common stretch of at least 2 samples")
        self._t_shift = t0 + clock.origin_s   # the shift of the stamps as logged
        self._time_note(notes, first_raw, self._t_shift, dropped, spec)
        notes.extend(mapper.notes)

    def _time_note(self, notes, first_raw, shift, dropped, spec):
        """The note on how the time stamps were shifted (shift [s]: what was subtracted from them
        as logged) or cut (time.offset)."""
        p = self.profile
        if p is None:
            if shift != 0:
                notes.append(f"time shifted by {-shift:+.6g} s so the drive starts at 0")
            return
        if spec.fmt is not None:
            notes.append(f"time from column '{spec.column}' (date-time, {spec.fmt}): the first stamp is the "
                         f"drive's start")
        elif spec.offset is None:
            if shift != 0:
                unit = spec.unit if spec.scale == 1 else f"{spec.unit} x {spec.scale:g}"
                notes.append(f"time from column '{spec.column}' [{unit}]: first stamp "
                             f"{first_raw:.15g} {spec.unit} subtracted so the drive starts at 0")
        else:
            notes.append(f"time from column '{spec.column}' [{spec.unit}] minus offset {spec.offset:g} "
                         f"{spec.unit}" + (f"; {dropped} rows before it dropped" if dropped else ""))

    # pass 1 -------------------------------------------------------------------------------------

    def scan(self, warn: bool = True) -> LogScan:
        """The first pass: every rule, and what the whole log decides (see the module docstring).
        Its warnings, and the second pass's, are in the scan's notes and, with `warn`, also on
        stderr as they are found (`mca check` lists them in its summary instead, so they are
        said once)."""
        p = self.profile
        self.announce = warn
        notes: list[str] = []
        if self.repair.any:
            notes.append(f"repair options: {self.repair.describe()}")
        sums = rules.ChannelSums(3)
        n, t_start, t_end, dt_min, dt_max = 0, np.nan, np.nan, np.inf, -np.inf
        last_t = None
        has_speed = False
        self._spool = Spool()
        for t, acc, _om, speed, _lines in self._spool.recording(self._rows(notes)):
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
                       mean_step_s=(t_end - t_start) / (n - 1), has_speed=has_speed,
                       stamp_s=abs(self._t_shift) + max(abs(t_start), abs(t_end)))
        self._decide(scan)
        for line in notes if warn else ():   # the reading rules' warnings (rules.TimeRules.finish)
            if line.startswith("warning: "):
                warn_line(f"{self.src}: {line[len('warning: '):]}")
        return scan

    def _decide(self, scan: LogScan) -> None:
        """The whole-log decisions after pass 1: gravity, levelling, the low-pass."""
        level_and_check_gravity(self.profile, scan, self._mapper, self.src)
        if self.profile is not None:
            check_lowpass(self.profile, scan)


    def pieces(self, scan: LogScan) -> Iterator[Piece]:
        """The second pass: the vehicle channels chunk by chunk; scan.notes gets the warnings."""
        p = self.profile
        rot = scan.rotation
        gravity = p is not None and p.gravity_included and p.frame != "earth"
        filters = []
        if p is not None:
            rate = 1.0 / scan.mean_step_s
            filters = [(LowPass(hz, rate, p.lowpass_order) if hz is not None else None) for hz in p.lowpass_hz]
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
            self.add_warning(scan.notes, w)

    def add_warning(self, notes: list[str], w: str) -> None:
        """A reading warning ("warning: …") into `notes` once, and on stderr where this log announces."""
        if w not in notes:
            notes.append(w)
            if self.announce:
                warn_line(f"{self.src}: {w[len('warning: '):]}")


def warn_line(text: str) -> None:
    """One line on stderr through the CLI (`mca: warning: ...`), every time it is raised."""
    import warnings

    from mca_cli.errors import MCAWarning

    with warnings.catch_warnings():
        warnings.simplefilter("always", MCAWarning)
        warnings.warn(MCAWarning(text), stacklevel=3)


def _group_of(spec) -> str:
    k = spec.key.split(".")[0]
    return {"accel": "accel", "gyro": "gyro", "speed": "speed"}.get(k, "orientation")
