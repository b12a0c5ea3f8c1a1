"""The source files of a drive log, the reader each one needs (CSV, Parquet, MDF4), and the
pass over one source that gives it its time: dropped duplicate time stamps, the time rules
(`rules.TimeRules`), the NaN-gap repair; and the columns of the default form
(docs/input-profiles.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.config.drivelist import log_suffix
from mca_cli.errors import InputError
from mca_cli.io.compression import open_binary
from mca_cli.io import rules
from mca_cli.config.profile import CsvLayout
from mca_cli.io.csv_reader import OPTIONAL_COLUMN, CsvSource
from mca_cli.io.datetimes import Clock, DateTimes
from mca_cli.io.repair import GapFiller, Repair

DEFAULT_COLUMNS = ("time", "ax", "ay", "az", "wx", "wy", "wz")
# the default form's optional speed column [m/s]: read by check's sign checks, written by convert
SPEED_COLUMN = "speed_mps"
ACCEL_AXES = ("ax", "ay", "az")
RATE_AXES = ("wx", "wy", "wz")
PARQUET_SUFFIXES = (".parquet", ".pq")
MDF_SUFFIXES = (".mf4", ".mdf")


@dataclass
class SourceFile:
    """A file of the log: its path, its time column, the columns wanted from it (column → channel
    key)."""

    key: str                   # the resolved path, keying its columns after the merge
    path: Path
    time: object               # profile.TimeSpec
    wanted: dict
    speed_only: bool = False


def open_sources(f: SourceFile, layout: CsvLayout, profile, repair: Repair, clock: Clock):
    """The readers of one file by its suffix: a CSV, a Parquet file, or an MDF4 file's channel
    groups."""
    allow = repair.nan_gap_s is not None
    parse = DateTimes(f.time.fmt, f.time.column, clock) if f.time.fmt is not None else None
    suffix = log_suffix(f.path)   # the format under a compression suffix (io/compression.py)
    psrc = profile.source if profile is not None else None
    if suffix in PARQUET_SUFFIXES:
        from mca_cli.io.parquet_reader import ParquetSource

        return [ParquetSource(f.path, f.wanted, f.time.column, parse, allow, psrc,
                              (lambda names: profile_hint(f.path, names)) if profile is None else None)]
    if suffix in MDF_SUFFIXES:
        from mca_cli.io.mdf_reader import MdfSource, channel_groups, open_mdf

        mdf = open_mdf(f.path)
        names = [c for c in f.wanted if c != f.time.column
                 and (f.wanted[c] != OPTIONAL_COLUMN or c in mdf.channels_db)]
        groups = channel_groups(mdf, names, f.path.name, psrc)
        units = mdf_units(profile, f.wanted)
        return [MdfSource(f.path, mdf, g, {f.time.column: "time", **{c: f.wanted[c] for c in cs}},
                          f.time.column, allow, units) for g, cs in groups.items()]
    expected = ("a header row time,ax,ay,az,wx,wy,wz and data rows" if profile is None
                else f"the layout of profile {profile.source}")
    return [CsvSource(f.path, layout, f.wanted, f.time.column, parse, allow, expected, psrc,
                      missing_hint=(lambda names: profile_hint(f.path, names)) if profile is None else None)]


def mdf_units(profile, wanted) -> dict[str, tuple]:
    """channel -> (the unit it is read in, the units of its kind, given by a profile?) for the
    MDF4 reader's unit check (mdf_reader.unit_factor)."""
    from mca_cli.config.profile import ACCEL_UNITS, ANGLE_UNITS, GYRO_UNITS, SPEED_UNITS

    if profile is None:
        return {**{c: ("m/s^2", ACCEL_UNITS, False) for c in ACCEL_AXES},
                **{c: ("rad/s", GYRO_UNITS, False) for c in RATE_AXES}}
    out = {}
    for spec in profile.specs():
        table = next((t for t in (ACCEL_UNITS, GYRO_UNITS, ANGLE_UNITS, SPEED_UNITS) if spec.unit in t), None)
        if table is not None and spec.column in wanted:
            out.setdefault(spec.column, (spec.unit, table, True))
    return out


def timed(source, f: SourceFile, repair: Repair, notes: list[str], numeric_time: bool,
          clock: Clock) -> Iterator[tuple]:
    """(t [s] (n,), Chunk) of one source, through the duplicate-time repair, the time rules
    and the NaN-gap repair; numeric stamps as seconds since the clock's origin."""
    col = f.time.column
    src = source.src
    tr = rules.TimeRules(src, col, speed_only=f.speed_only, factor=f.time.factor if numeric_time else 1.0)
    filler = GapFiller(repair.nan_gap_s, src, col) if repair.nan_gap_s is not None else None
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
        t = clock.seconds_since(raw, f.time.factor) if numeric_time else raw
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
    notes.extend(tr.finish())   # warnings, shown by DriveLog.scan
    if filler is not None:
        yield from filler.finish()
        notes.append(filler.note())


# --- a log not in the default form: the shipped profiles that fit it --------------------------

HEADER_BYTES = 1 << 16   # the most of a file read to find a profile's header row


def fitting_profiles(path: Path, header: list[str]) -> list[Path]:
    """The shipped profiles (configs/profiles/) that can read this log: every column they read
    from the log itself is in its header row, found where each profile says (csv.header_line,
    its delimiter and encoding). `header`: the first line's names (CSV) or the columns (Parquet).
    The default form's own profile is left out: a header that fits it needs no profile."""
    from mca_cli.config.profile import load_profile, shipped_profiles

    try:
        with open_binary(path) as fh:
            head = fh.read(HEADER_BYTES)
    except (OSError, InputError):
        head = b""
    out = []
    for shipped in shipped_profiles().values():
        try:
            prof = load_profile(shipped)
        except (InputError, OSError):   # a shipped file that does not load is no suggestion
            continue
        if prof.name == "default":
            continue
        names = set(header) if prof.csv.header_line == 1 else _header_row(head, prof.csv)
        if names and set(prof.columns(None)) <= {n.strip() for n in names}:
            out.append(shipped)
    return out


def _header_row(head: bytes, layout: CsvLayout) -> set[str]:
    import csv

    lines = head.decode(layout.encoding, errors="replace").splitlines()
    if len(lines) < layout.header_line:
        return set()
    row = next(csv.reader([lines[layout.header_line - 1]], delimiter=layout.delimiter, quotechar=layout.quotechar))
    return {c.strip() for c in row}


def profile_hint(path: Path, header: list[str]) -> str:
    """What a log that is not in the default form should try: --profile, with the shipped
    profiles that fit it."""
    fits = fitting_profiles(path, header)
    if fits:
        return ("; a raw log? read it through an input profile, --profile F: the shipped "
                + ("one that fits this log is " if len(fits) == 1 else "ones that fit this log are ")
                + ", ".join(f"--profile {p.stem} (configs/profiles/{p.name})" for p in fits))
    return ("; a raw log? read it through an input profile, --profile F (none of the shipped profiles fits "
            "this header: write one, docs/input-profiles.md)")
