"""Writing traces (docs/traces.md): CSV by default, Parquet (--format parquet) for large drives.

Traces are written block by block (`TraceWriter`), so that a long drive never has to be held
in memory: CSV through pyarrow's CSV writer, Parquet as one row group per block (zstd).
`--decimate N` keeps every N-th sample of the drive (counted over the whole drive, not per
block) and `--columns` a subset of the columns (time always first).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.core.engine import TRACE_COLUMNS, ReplayResult
from mca_cli.errors import InputError

FORMATS = ("csv", "parquet")
# --format auto: CSV (readable anywhere) up to this many written rows, Parquet above, where
# CSV text would take most of a replay's time and ~650 bytes a row on disk.
AUTO_CSV_MAX_ROWS = 100_000


def resolve_format(fmt: str, samples: int, decimate: int = 1) -> str:
    """'csv' or 'parquet' for a drive of `samples` samples; 'auto' decides by the rows written."""
    if fmt != "auto":
        return fmt
    return "csv" if -(-samples // max(decimate, 1)) <= AUTO_CSV_MAX_ROWS else "parquet"


def trace_names(columns: list[str] | None = None) -> list[str]:
    """The columns written, checked against TRACE_COLUMNS."""
    names = list(TRACE_COLUMNS) if not columns else ["time"] + [c for c in columns if c != "time"]
    unknown = [c for c in names if c not in TRACE_COLUMNS]
    if unknown:
        raise InputError(None, "--columns", f"unknown trace column '{unknown[0]}' (expected some of {', '.join(TRACE_COLUMNS)})")
    return names


class TraceWriter:
    """Appends blocks of trace columns to one CSV or Parquet file."""

    def __init__(self, path: Path, fmt: str = "csv", decimate: int = 1, columns: list[str] | None = None):
        if fmt not in FORMATS:
            raise InputError(None, "--format", f"expected one of {', '.join(FORMATS)}, got {fmt!r}")
        if decimate < 1:
            raise InputError(None, "--decimate", f"expected a whole number >= 1, got {decimate}")
        import pyarrow as pa

        self.names = trace_names(columns)
        self.path, self.fmt, self.decimate = Path(path), fmt, int(decimate)
        self.schema = pa.schema([(c, pa.int64() if c == "critical" else pa.float64()) for c in self.names])
        self.done = 0        # samples of the drive seen so far
        self._writer = None

    def write(self, cols: dict[str, np.ndarray]) -> None:
        """The next block: every column of TRACE_COLUMNS as (n,) arrays."""
        n = len(cols["time"])
        first = (-self.done) % self.decimate  # index in this block of the next kept sample
        self.done += n
        sl = slice(first, None, self.decimate)
        table = arrow_table({c: cols[c][sl] for c in self.names}, self.schema)
        if self._writer is None:
            if self.fmt == "parquet":
                import pyarrow.parquet as pq

                # floats byte-split then zstd: ~3x faster to write than the dictionary
                # attempts of the defaults, and smaller (dictionaries never pay on cues)
                self._writer = pq.ParquetWriter(
                    self.path, self.schema, compression="zstd", use_dictionary=False,
                    column_encoding={c: "BYTE_STREAM_SPLIT" for c in self.names if c != "critical"})
            else:
                import pyarrow.csv as pacsv

                self._writer = pacsv.CSVWriter(self.path, self.schema,
                                               write_options=pacsv.WriteOptions(quoting_style="none"))
        self._writer.write_table(table)

    def close(self) -> None:
        """Finish the file (a CSV with its header even if no block came)."""
        if self._writer is None:  # no block: an empty file with the header
            self.write({c: np.empty(0) for c in TRACE_COLUMNS})
        self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def arrow_table(cols: dict[str, np.ndarray], schema):
    """(n,) numpy columns as a pyarrow Table of `schema` (float64 / int64 fields), built
    from the arrays' buffers: pa.table() of numpy arrays imports pandas (0.3 s)."""
    import pyarrow as pa

    arrays = []
    for f in schema:
        a = np.ascontiguousarray(cols[f.name], dtype=np.int64 if pa.types.is_int64(f.type) else np.float64)
        arrays.append(pa.Array.from_buffers(f.type, a.shape[0], [None, pa.py_buffer(a)]))
    return pa.Table.from_arrays(arrays, schema=schema)


def write_traces(result: ReplayResult, path: Path, fmt: str = "csv", decimate: int = 1,
                 columns: list[str] | None = None) -> None:
    """A whole replay's traces to `path` (docs/traces.md): CSV or Parquet, every decimate-th sample,
    the columns asked for."""
    with TraceWriter(path, fmt, decimate, columns) as writer:
        writer.write(result.columns())
