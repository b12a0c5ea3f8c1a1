"""Vehicle drives: the data type, reading the default CSV form (or any log through a profile),
resampling onto the MCA's fixed rate, writing.

Default form (DESIGN §2): a header row, then columns ``time`` [s], ``ax ay az`` [m/s², ISO
8855 vehicle frame x forward / y left / z up, gravity excluded: a vehicle at rest logs
0, 0, 0] and ``wx wy wz`` [rad/s, roll/pitch/yaw rate]. Extra columns are ignored.

Row numbers in messages are line numbers of the file as an editor shows them (the header
of a default-form file is line 1).
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from mca_cli.errors import InputError

from mca_cli.conventions import G, specific_force

if TYPE_CHECKING:
    from mca_cli.config.profile import InputProfile

DEFAULT_COLUMNS = ("time", "ax", "ay", "az", "wx", "wy", "wz")
GAP_FACTOR = 10.0           # a step above GAP_FACTOR x the median step is a gap in the recording
UNIFORM_JITTER = 1e-6       # relative step deviation still counted as uniform
DOWNSAMPLE_FACTOR = 2.0     # a log this many times faster than the MCA rate is averaged, not sampled
# Values beyond these are not vehicle motion but a broken log (and would overflow the
# filters): 1000 g and 1000 rad/s. A 10 g crash pulse or a 6 g kerb strike is far inside.
MAX_ABS_ACCEL_MPS2 = 1000.0 * G
MAX_ABS_RATE_RADPS = 1000.0
MISSING_CELLS = ("", "nan", "NaN", "NAN", "NA", "N/A", "null", "NULL", "None")  # what --repair-nan-gap fills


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


@dataclass(frozen=True)
class Drive:
    """A vehicle motion recording in the vehicle frame (ISO 8855: x forward, y left, z up).

    time_s : (n,) [s], strictly increasing.
    accel_mps2 : (n, 3) [m/s²] acceleration, gravity excluded (at rest 0, 0, 0).
    omega_radps : (n, 3) [rad/s] body rates roll, pitch, yaw.
    source : the file (or generator) the drive came from.
    notes : processing notes for the report (resampling, gravity removal, levelling...).
    The arrays are read-only.
    """

    time_s: np.ndarray
    accel_mps2: np.ndarray
    omega_radps: np.ndarray
    source: str
    notes: tuple[str, ...] = ()

    def __post_init__(self):
        t = np.array(self.time_s, dtype=float).reshape(-1)
        a = np.array(self.accel_mps2, dtype=float)
        w = np.array(self.omega_radps, dtype=float)
        n = t.size
        if n < 2:
            raise ValueError(f"a drive needs at least 2 samples, got {n}")
        if a.shape != (n, 3) or w.shape != (n, 3):
            raise ValueError(f"accel and omega must have shape ({n}, 3), got {a.shape} and {w.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a)) and np.all(np.isfinite(w))):
            raise ValueError("drive arrays must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("drive time must be strictly increasing")
        for name, arr in (("time_s", t), ("accel_mps2", a), ("omega_radps", w)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def mean_rate_hz(self) -> float:
        """(n - 1) / duration [Hz]."""
        return (self.n - 1) / self.duration_s

    @property
    def specific_force_mps2(self) -> np.ndarray:
        """(n, 3) [m/s²] f = a − g_vec (DESIGN §1)."""
        return specific_force(self.accel_mps2)

    def with_notes(self, *notes: str) -> "Drive":
        return Drive(self.time_s, self.accel_mps2, self.omega_radps, self.source, self.notes + notes)


# --- reading ------------------------------------------------------------------------------

def read_drive(path, profile: "InputProfile | None" = None, repair: Repair | None = None) -> Drive:
    """Read a drive log: the default CSV form when profile is None, else through the profile.

    Every problem with the file raises InputError naming the file, the row (file line
    number) or column, and what was expected. `repair` opts in to the documented repairs
    (missing-value gaps, duplicated time stamps); each one applied adds a note.
    """
    from mca_cli.config.profile import CsvLayout, vehicle_channels

    path = Path(path)
    src = path.name
    if profile is None:
        layout = CsvLayout()
        wanted = {c: None for c in DEFAULT_COLUMNS}
    else:
        layout = profile.csv
        wanted = profile.columns()
    repair = repair or Repair()
    time_column = "time" if profile is None else profile.time.column
    table = _read_table(path, src, layout, wanted, profile,
                        allow_missing=repair.nan_gap_s is not None, time_column=time_column)
    notes: list[str] = []
    if repair.any:
        notes.append(f"repair options: {repair.describe()}")
    table = _time_repairs(table, time_column, src, repair, notes)
    lines = table.lines

    if profile is None:
        t = table.columns["time"]
        _check_time(t, lines, src, "time")
        _fill_gaps(table, t, time_column, src, repair, notes)
        if t[0] != 0:
            notes.append(f"time shifted by {-t[0]:+.6g} s so the drive starts at 0")
            t = t - t[0]
        accel = np.column_stack([table.columns[c] for c in ("ax", "ay", "az")])
        omega = np.column_stack([table.columns[c] for c in ("wx", "wy", "wz")])
        mean_az = float(accel[:, 2].mean())
        if abs(mean_az) > 0.5 * G:
            raise InputError(src, "column 'az'",
                             f"mean is {mean_az:.2f} m/s², so gravity looks included; expected gravity "
                             f"excluded (a vehicle at rest logs 0, 0, 0): subtract g or read the log "
                             f"with a profile that says gravity_included: true")
        _check_range(accel, omega, lines, src, [f"column '{c}'" for c in DEFAULT_COLUMNS[1:]])
        return Drive(t, accel, omega, src, tuple(notes))

    spec = profile.time
    t = table.columns[spec.column] * spec.factor
    _check_time(t, lines, src, spec.column)
    _fill_gaps(table, table.columns[spec.column] * spec.factor, spec.column, src, repair, notes)
    if spec.offset is None:
        if t[0] != 0:
            notes.append(f"time from column '{spec.column}' [{spec.unit}]: first stamp "
                         f"{t[0] / spec.factor:.15g} {spec.unit} subtracted so the drive starts at 0")
        t = t - t[0]
    else:
        t = t - spec.offset * spec.factor
        keep = t >= 0
        if not np.any(keep):
            raise InputError(src, f"column '{spec.column}'",
                             f"every time stamp is before time.offset {spec.offset:g} {spec.unit} "
                             f"of profile {profile.source}")
        dropped = int(np.count_nonzero(~keep))
        notes.append(f"time from column '{spec.column}' [{spec.unit}] minus offset {spec.offset:g} "
                     f"{spec.unit}" + (f"; {dropped} rows before it dropped" if dropped else ""))
        if np.count_nonzero(keep) < 2:
            raise InputError(src, f"column '{spec.column}'", "expected at least 2 rows at or after "
                             f"time.offset {spec.offset:g} {spec.unit}")
        t = t[keep]
        table = table.subset(keep)
    notes.insert(0, f"read with input profile '{profile.name}' ({Path(profile.source).name})")
    accel, omega, more = vehicle_channels(profile, t, table.columns, src)
    _check_range(accel, omega, table.lines, src,
                 [f"column '{s.column}' ({s.key})" if s else f"channel {n}"
                  for s, n in zip((*profile.accel, *profile.gyro), (*ACCEL_AXES, *RATE_AXES))])
    return Drive(t, accel, omega, src, tuple(notes + more))


ACCEL_AXES = ("ax", "ay", "az")
RATE_AXES = ("wx", "wy", "wz")


def _check_range(accel: np.ndarray, omega: np.ndarray, lines: np.ndarray, src: str, places) -> None:
    """Refuse values no vehicle produces (a broken log, or a wrong unit in a profile).

    places : the six channels' names for messages (ax, ay, az, wx, wy, wz order)."""
    for arr, names, limit, unit in ((accel, places[:3], MAX_ABS_ACCEL_MPS2, "m/s²"),
                                    (omega, places[3:], MAX_ABS_RATE_RADPS, "rad/s")):
        bad = ~(np.abs(arr) <= limit)
        if np.any(bad):
            k, i = np.argwhere(bad)[0]
            raise InputError(src, f"row {lines[k]}, {names[i]}",
                             f"value {arr[k, i]:.6g} {unit} is beyond any vehicle motion (expected "
                             f"|value| <= {limit:g} {unit}; check the log and the units)")


@dataclass
class _Table:
    columns: dict[str, np.ndarray]   # column -> (n,) float
    lines: np.ndarray                # (n,) file line number of each row

    def subset(self, keep: np.ndarray) -> "_Table":
        return _Table({k: v[keep] for k, v in self.columns.items()}, self.lines[keep])


def _read_table(path: Path, src: str, layout, wanted: Mapping[str, str | None],
                profile, *, allow_missing: bool = False, time_column: str = "time") -> _Table:
    """Parse the CSV into float columns for the wanted names, with the file line of every row.

    allow_missing : missing cells (NaN or empty) in columns other than time_column become
        NaN for _fill_gaps instead of an error.
    """
    if path.is_dir():
        raise InputError(str(path), None, "is a directory (expected a CSV drive log)")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(str(path), None, "file not found (expected an existing CSV drive log)") from None
    except IsADirectoryError:
        raise InputError(str(path), None, "is a directory (expected a CSV drive log)") from None
    except OSError as err:
        raise InputError(str(path), None, f"cannot be read ({err.strerror or err}; expected a readable "
                         "CSV drive log)") from None
    expected_header = ("a header row time,ax,ay,az,wx,wy,wz and data rows" if profile is None
                       else f"the layout of profile {profile.source}")
    if not raw.strip():
        raise InputError(src, None, f"file is empty; expected {expected_header}")
    if layout.encoding.lower().replace("-", "").replace("_", "") in ("utf8", "utf8sig"):
        bom = next((name for mark, name in ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
                                            (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16"))
                    if raw.startswith(mark)), None)
        if bom is not None:
            raise InputError(src, "line 1", f"the file is {bom} text (it starts with a {bom} byte-order "
                             f"mark); expected UTF-8 (re-save it as UTF-8, or set csv.encoding: "
                             f"{bom.lower()} in a profile)")
        if b"\x00" in raw:
            k = raw.index(b"\x00")
            line = raw[:k].count(b"\n") + 1
            raise InputError(src, f"line {line}", "contains a NUL byte: not a text file (expected a "
                             "UTF-8 text CSV drive log)")
    # Bytes that are not text in the encoding are an error where they matter: in the header
    # or a cell of a column the drive uses. In an extra column they are ignored like the rest
    # of that column (kept as surrogate escapes while parsing).
    decode_error: InputError | None = None
    try:
        text = raw.decode(layout.encoding)
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        decode_error = InputError(src, f"line {line}",
                                  f"byte 0x{raw[err.start]:02x} is not {layout.encoding} text; expected a "
                                  f"UTF-8 text CSV file (re-save it as UTF-8, or set csv.encoding in a profile)")
        try:
            text = raw.decode(layout.encoding, errors="surrogateescape")
        except (UnicodeDecodeError, LookupError):
            raise decode_error from None
    if text.startswith("\ufeff"):
        text = text[1:]

    reader = csv.reader(io.StringIO(text, newline=""), delimiter=layout.delimiter,
                        quotechar=layout.quotechar)
    header: list[str] | None = None
    header_line = layout.header_line
    skip = set(layout.skip_lines)
    rows: list[list[str]] = []
    lines: list[int] = []
    start = 1
    try:
        for record in reader:
            line, start = start, reader.line_num + 1
            if header is None:
                if line < header_line:
                    continue
                if not any(f.strip() for f in record):
                    raise InputError(src, f"line {line}", "expected the header row of column names, "
                                     "found a blank line")
                header = [f.strip() for f in record]
                continue
            if line in skip or not any(f.strip() for f in record):
                continue
            rows.append(record)
            lines.append(line)
    except csv.Error as err:
        raise InputError(src, f"line {start}", f"not readable as CSV ({err})") from None
    if header is None:
        raise InputError(src, f"line {header_line}", f"expected the header row, but the file has only "
                         f"{start - 1} lines")

    where = f"header (line {header_line})"
    if header and all(_is_number(f) for f in header if f):
        raise InputError(src, where, f"the header row holds numbers ({', '.join(header[:3])}, ...), so the "
                         f"column names are missing; expected {expected_header}")
    index: dict[str, int] = {}
    for i, name in enumerate(header):
        if not name:
            continue
        if name in index and (profile is None or name in wanted):
            raise InputError(src, where, f"column '{name}' appears twice (columns {index[name] + 1} "
                             f"and {i + 1}); expected unique column names")
        index.setdefault(name, i)
    missing = [c for c in wanted if c not in index]
    if decode_error is not None and missing:
        raise decode_error
    if missing:
        if len(header) == 1 and layout.delimiter not in header[0]:
            found = next((d for d in (";", "\t", "|", " ") if d in header[0]), None)
            if found is not None:
                sep = {"\t": "tab", " ": "space"}.get(found, f"'{found}'")
                want = "comma-separated" if layout.delimiter == "," else f"'{layout.delimiter}'-separated"
                raise InputError(src, where, f"the header is one column split by {sep}; expected "
                                 f"{want} columns (for another delimiter use a profile's csv.delimiter)")
        shown = ", ".join(repr(h) for h in header[:15]) + (", ..." if len(header) > 15 else "")
        if profile is None:
            raise InputError(src, where, f"missing column '{missing[0]}'; expected columns "
                             f"{', '.join(DEFAULT_COLUMNS)} (found {shown})")
        raise InputError(src, where, f"no column '{missing[0]}' (needed by {wanted[missing[0]]} of "
                         f"profile {profile.source}); found {shown}")
    if not rows:
        raise InputError(src, None, f"no data rows after the header (line {header_line}); expected "
                         f"at least 2")
    if len(rows) < 2:
        raise InputError(src, f"row {lines[0]}", "expected at least 2 data rows, got 1")

    width = len(header)
    for record, line in zip(rows, lines):
        if len(record) != width and not (len(record) > width and not any(f.strip() for f in record[width:])):
            if len(record) < width:
                raise InputError(src, f"row {line}", f"expected {width} fields as in the header, got "
                                 f"{len(record)}")
            raise InputError(src, f"row {line}", f"expected {width} fields as in the header, got "
                             f"{len(record)} (is a decimal comma splitting numbers?)")

    columns: dict[str, np.ndarray] = {}
    hint = "" if allow_missing else "; a short gap of missing values can be filled with --repair-nan-gap MAX_S"
    for name in wanted:
        j = index[name]
        cells = [r[j] if j < len(r) else "" for r in rows]
        fill = allow_missing and name != time_column
        if fill:
            cells = ["nan" if c.strip() in MISSING_CELLS else c for c in cells]
        try:
            values = np.array(cells, dtype=float)
        except ValueError:
            values = None
        if values is None:
            values = np.empty(len(cells))
            for k, (cell, line) in enumerate(zip(cells, lines)):
                try:
                    values[k] = float(cell)
                except ValueError:
                    if decode_error is not None and _not_text(cell):
                        byte = next(ord(ch) - 0xDC00 for ch in cell if "\udc80" <= ch <= "\udcff")
                        raise InputError(src, f"line {line}, column '{name}'", f"byte 0x{byte:02x} is not "
                                         f"{layout.encoding} text; expected a UTF-8 text CSV file (re-save "
                                         "it as UTF-8, or set csv.encoding in a profile)") from None
                    got = "an empty cell" if not cell.strip() else repr(cell)
                    extra = hint if (not cell.strip() and name != time_column) else ""
                    raise InputError(src, f"row {line}, column '{name}'",
                                     f"expected a number, got {got}{extra}") from None
        bad = ~np.isfinite(values)
        if fill:
            bad &= ~np.isnan(values)
        if np.any(bad):
            k = int(np.argmax(bad))
            extra = hint if (np.isnan(values[k]) and name != time_column) else ""
            raise InputError(src, f"row {lines[k]}, column '{name}'",
                             f"expected a finite number, got {cells[k].strip()!r}{extra}")
        columns[name] = values
    return _Table(columns, np.asarray(lines))


def _time_repairs(table: _Table, column: str, src: str, repair: Repair, notes: list[str]) -> _Table:
    """--drop-duplicate-times: drop rows repeating the previous row's stamp (keep the first)."""
    if not repair.drop_duplicate_times:
        return table
    t = table.columns[column]
    dup = np.zeros(t.size, dtype=bool)
    dup[1:] = t[1:] == t[:-1]
    n = int(np.count_nonzero(dup))
    if n == 0:
        notes.append("--drop-duplicate-times: no duplicated time stamps found")
        return table
    rows = table.lines[dup]
    shown = ", ".join(str(r) for r in rows[:5]) + (", ..." if n > 5 else "")
    notes.append(f"--drop-duplicate-times: dropped {n} row(s) repeating the previous row's time stamp, "
                 f"kept the first (file lines {shown})")
    kept = table.subset(~dup)
    if kept.lines.size < 2:
        raise InputError(src, f"column '{column}'", "expected at least 2 rows with distinct time stamps")
    return kept


def _fill_gaps(table: _Table, t: np.ndarray, time_column: str, src: str, repair: Repair,
               notes: list[str]) -> None:
    """--repair-nan-gap: linear interpolation over short runs of missing values, in place."""
    if repair.nan_gap_s is None:
        return
    lines = table.lines
    filled_runs = filled_cells = 0
    longest = 0.0
    for name, values in table.columns.items():
        if name == time_column:
            continue
        missing = np.isnan(values)
        if not missing.any():
            continue
        edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # run = [start, stop)
        for a, b in zip(starts, stops):
            if a == 0 or b == values.size:
                where = "start" if a == 0 else "end"
                raise InputError(src, f"row {lines[a]}, column '{name}'",
                                 f"{b - a} missing value(s) at the {where} of the log (rows {lines[a]}-"
                                 f"{lines[b - 1]}) cannot be interpolated; expected a good value on both "
                                 f"sides (trim the log)")
            span = float(t[b] - t[a - 1])
            if span > repair.nan_gap_s * (1 + 1e-9):
                raise InputError(src, f"row {lines[a]}, column '{name}'",
                                 f"{b - a} missing value(s) (rows {lines[a]}-{lines[b - 1]}) bridge "
                                 f"{span:.6g} s; expected at most --repair-nan-gap {repair.nan_gap_s:g} s")
            longest = max(longest, span)
            filled_runs += 1
            filled_cells += b - a
        good = ~missing
        values[missing] = np.interp(t[missing], t[good], values[good])
    if filled_runs:
        notes.append(f"--repair-nan-gap: filled {filled_cells} missing value(s) in {filled_runs} run(s) by "
                     f"linear interpolation (longest bridged {longest:.6g} s, limit {repair.nan_gap_s:g} s)")
    else:
        notes.append("--repair-nan-gap: no missing values found")


def _not_text(text: str) -> bool:
    """True when text holds surrogate escapes of undecodable bytes."""
    return any("\udc80" <= ch <= "\udcff" for ch in text)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_time(t: np.ndarray, lines: np.ndarray, src: str, column: str) -> None:
    """Strictly increasing, no duplicated stamps, no gap far above the typical step."""
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        k = int(bad[0])
        if dt[k] == 0:
            raise InputError(src, f"row {lines[k + 1]}, column '{column}'",
                             f"duplicated time stamp {t[k + 1]:.10g} (same as row {lines[k]}); "
                             f"expected strictly increasing time (or pass --drop-duplicate-times "
                             f"to keep the first)")
        raise InputError(src, f"row {lines[k + 1]}, column '{column}'",
                         f"time goes backwards ({t[k + 1]:.10g} after {t[k]:.10g} on row {lines[k]}); "
                         f"expected strictly increasing time")
    median = float(np.median(dt))
    gaps = np.flatnonzero(dt > GAP_FACTOR * median)
    if gaps.size:
        k = int(gaps[0])
        raise InputError(src, f"row {lines[k + 1]}, column '{column}'",
                         f"gap in the recording: a step of {dt[k]:.6g} s after row {lines[k]}, more "
                         f"than {GAP_FACTOR:g}x the median step of {median:.6g} s; expected continuous "
                         f"sampling (split the log at the gap)")


# --- resampling ---------------------------------------------------------------------------

def resample_drive(drive: Drive, rate_hz: float) -> Drive:
    """The drive on the uniform grid t0 + k / rate_hz (k = 0, 1, ...) within the drive. A drive
    already uniform at that rate (steps within 1e-6 relative) is returned unchanged; otherwise
    a note says what was done.

    Up to the same rate (or below twice it) every channel is interpolated linearly. A log at
    least DOWNSAMPLE_FACTOR times faster than rate_hz is averaged instead: each output sample
    is the mean of the linearly interpolated signal over the output step centred on it (a
    box filter, zero at the output rate and its multiples), so vibration above the MCA's
    Nyquist frequency is not folded into the washout's pass band.
    """
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise InputError(None, "rate_hz", f"expected a positive number of Hz, got {rate_hz!r}") from None
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(None, "rate_hz", f"expected a positive number of Hz, got {rate_hz!r}")
    step = 1.0 / rate
    t = drive.time_s
    dt = np.diff(t)
    if np.max(np.abs(dt - step)) <= UNIFORM_JITTER * step:
        return drive
    n_out = int(np.floor((t[-1] - t[0]) * rate * (1 + 1e-12) + 1e-9)) + 1
    if n_out < 2:
        raise InputError(drive.source, None, f"the drive lasts {drive.duration_s:.6g} s, shorter than "
                         f"one step at {rate:g} Hz")
    grid = t[0] + np.arange(n_out) * step
    averaging = drive.mean_rate_hz >= DOWNSAMPLE_FACTOR * rate
    resample = _box_average if averaging else np.interp
    accel = np.column_stack([resample(grid, t, drive.accel_mps2[:, i]) for i in range(3)])
    omega = np.column_stack([resample(grid, t, drive.omega_radps[:, i]) for i in range(3)])
    lo, hi = float(dt.min()), float(dt.max())
    if (hi - lo) <= UNIFORM_JITTER * float(np.mean(dt)):
        kind = "regular"
    else:
        kind = f"irregular, {_ms(lo)}-{_ms(hi)} ms steps"
    how = f"averaged over each {_ms(step)} ms step (anti-alias box filter)" if averaging else "linear"
    note = f"resampled {drive.mean_rate_hz:.1f} Hz ({kind}) -> {rate:g} Hz, {how}"
    return Drive(grid, accel, omega, drive.source, drive.notes + (note,))


def _box_average(grid: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mean of the piecewise-linear signal (t, x) over [g − T/2, g + T/2] for each grid time g
    (T the grid step), exact, from the running integral. Near the drive's ends the window
    shrinks symmetrically (to the sample itself at the first and last grid point), so the
    average stays centred."""
    half = np.minimum(0.5 * (grid[1] - grid[0]), np.minimum(grid - t[0], t[-1] - grid))
    x2 = x[:, None]
    area = running_integral(t, x2, np.zeros((1, 1)))
    point = half <= 1e-12 * (t[-1] - t[0])
    return window_means(grid, half, point, t, x2, area, t[0], t[-1])[:, 0]


def running_integral(t: np.ndarray, x: np.ndarray, start: np.ndarray) -> np.ndarray:
    """∫x dt of the piecewise-linear (t, x (m, c)) from t[0], plus start (1, c): (m, c), summed
    in time order (so a log integrated in chunks, each started from the last value of the one
    before, gives the whole log's integral to the bit)."""
    inc = 0.5 * (x[1:] + x[:-1]) * np.diff(t)[:, None]
    return np.cumsum(np.vstack([start, inc]), axis=0)


def window_means(grid, half, point, t, x, area, t_lo, t_hi) -> np.ndarray:
    """For each g of grid, the mean of the piecewise-linear (t, x (m, c)) over [g − half,
    g + half] from its running integral `area` (m, c), times clipped to [t_lo, t_hi]; where
    `point`, the value at g itself. The core of `_box_average` and of `stream.BoxAverage`."""
    def integral(tau):
        tau = np.clip(tau, t_lo, t_hi)
        i = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 2)
        d = (tau - t[i])[:, None]
        slope = (x[i + 1] - x[i]) / (t[i + 1] - t[i])[:, None]
        return area[i] + x[i] * d + 0.5 * slope * d * d

    width = np.where(point, 1.0, 2.0 * half)[:, None]
    mean = (integral(grid + half) - integral(grid - half)) / width
    at = np.column_stack([np.interp(grid, t, x[:, c]) for c in range(x.shape[1])])
    return np.where(point[:, None], at, mean)


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3g}"


# --- writing ------------------------------------------------------------------------------

def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_drive_csv(drive: Drive, path, extra: Mapping[str, np.ndarray] | None = None) -> None:
    """Write the drive in the default CSV form (time,ax,ay,az,wx,wy,wz), atomically.

    extra : optional further (n,) columns appended after the default ones (readers ignore
    them), e.g. a speed trace for checks.
    """
    path = Path(path)
    names = list(DEFAULT_COLUMNS)
    cols = [drive.time_s, *drive.accel_mps2.T, *drive.omega_radps.T]
    fmts = ["%.9g"] + ["%.7g"] * 6
    for name, values in (extra or {}).items():
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != drive.n:
            raise ValueError(f"extra column {name!r} has {values.size} values, the drive {drive.n}")
        names.append(name)
        cols.append(values)
        fmts.append("%.7g")
    data = np.column_stack(cols)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(",".join(names) + "\n")
            np.savetxt(fh, data, fmt=fmts, delimiter=",")
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
