"""Date-time time stamps of a log (ISO 8601, or a strptime pattern) as seconds since a clock
shared by the log's files (docs/input-profiles.md, `time.format`)."""

from __future__ import annotations

import re

import numpy as np

from mca_cli.config.yamlio import shown
from mca_cli.errors import InputError
from mca_cli.io import rules


_OFFSET = re.compile(r"(Z|[+-]\d{2}(:?\d{2})?)$")   # an ISO 8601 stamp's UTC offset


class Clock:
    """The reference of a log's date-time stamps, shared by its files: the first stamp read, to
    the second, so that seconds since it in 64-bit floats keep sub-µs steps. Numeric stamps in
    a unit other than seconds have one too (`seconds_since`)."""

    ref_ns: int | None = None
    offsets: bool | None = None   # whether the stamps read so far carry a UTC offset
    ref_s: float | None = None    # numeric stamps: the whole second subtracted (seconds_since)

    @property
    def origin_s(self) -> float:
        """The seconds subtracted from numeric stamps as logged (0 until one is read)."""
        return self.ref_s or 0.0

    def seconds_since(self, raw: np.ndarray, factor: float) -> np.ndarray:
        """Numeric stamps raw (in a unit of factor seconds) as seconds since the clock's whole
        second: the one at or before the first stamp of the log read, where that stamp is in a
        unit other than seconds. Epoch milliseconds scaled to seconds first keep steps only to
        2.4e-7 s (a 32 ms step read as 0.0320000648 s); their difference in milliseconds first
        is exact. A log whose first file is stamped in seconds is read as it always was."""
        if self.ref_s is None and raw.size:
            first = float(raw[0]) * factor
            self.ref_s = float(np.floor(first)) if factor != 1.0 and np.isfinite(first) else 0.0
        if not self.ref_s:
            return raw * factor
        per_s = round(1.0 / factor)
        whole = int(self.ref_s) * per_s            # the whole second in the stamps' unit
        if abs(per_s * factor - 1.0) <= 1e-12 and float(whole) == whole:
            # two stamps as read differ exactly (Sterbenz) where they lie within a factor of 2
            return (raw - float(whole)) * factor
        return raw * factor - self.ref_s


class DateTimes:
    """Date-time text (ISO 8601, or a strptime pattern) of one file -> seconds since its clock."""

    def __init__(self, fmt: str, column: str, clock: Clock):
        self.fmt, self.column, self.clock = fmt, column, clock

    def __call__(self, cells, lines, src):
        """The stamps `cells` (texts) of the rows `lines` → seconds; InputError at the first one
        that is not a date-time of the format (None, without lines, if any is not)."""
        import pandas as pd

        import warnings

        fmt = "ISO8601" if self.fmt == "iso" else self.fmt
        try:
            # offsets that change within the log (summer time begins: +01:00, then +02:00) are
            # one timeline in UTC; stamps with and without an offset are not. pandas 3 refuses
            # mixed offsets ("Mixed timezones"), pandas 2 returns them as objects with a warning
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FutureWarning)
                try:
                    values = pd.to_datetime(pd.Series(cells, dtype=object), format=fmt)
                    mixed = values.dtype == object
                except ValueError as err:
                    if "Mixed timezones" not in str(err):
                        raise
                    mixed = True
            if mixed:
                if not all(_OFFSET.search(str(c).strip()) for c in cells):
                    raise ValueError("stamps with and without a UTC offset")
                values = pd.to_datetime(pd.Series(cells, dtype=object), format=fmt, utc=True)
            if values.isna().any():
                raise ValueError("a missing stamp")
            aware = getattr(values.dt, "tz", None) is not None
            if aware:
                values = values.dt.tz_convert("UTC").dt.tz_localize(None)
            ns = values.to_numpy(dtype="datetime64[ns]").astype(np.int64)
        except (ValueError, TypeError, OverflowError):
            if lines is None:
                return None
            for cell, line in zip(cells, lines):
                try:
                    v = pd.to_datetime(cell, format=fmt)
                    if pd.isna(v):
                        raise ValueError
                except (ValueError, TypeError, OverflowError):
                    want = "an ISO 8601 date-time such as 2024-05-01T12:00:00.125" if self.fmt == "iso" \
                        else f"a date-time in time.format {self.fmt!r}"
                    raise InputError(src, rules.row_place(line, self.column), f"expected {want}, got {shown(cell)}") from None
            raise InputError(src, f"column '{self.column}'", "expected date-time stamps of one form "
                             "(check time.format)") from None
        if self.clock.offsets is None:
            self.clock.offsets = aware
        elif aware != self.clock.offsets:   # the rows before (this file's or another's) had the other form
            if lines is None:
                return None
            raise InputError(src, rules.row_place(lines[0], self.column), f"a date-time stamp "
                             f"{'with' if aware else 'without'} a UTC offset after stamps "
                             f"{'without' if aware else 'with'} one; expected date-time stamps of one form")
        return self.from_ns(ns, lines, src, self.column)

    def from_ns(self, ns: np.ndarray, lines, src, column):
        """Stamps in ns since the epoch → seconds since the clock's reference (set by the first
        stamp read)."""
        if self.clock.ref_ns is None and ns.size:
            self.clock.ref_ns = int(ns[0]) - int(ns[0]) % 1_000_000_000
        return (ns - self.clock.ref_ns) / 1e9
