"""Reading a Parquet log in chunks (row groups / record batches): the named columns as float
arrays, each row's place its 1-based row number. The default column names are those of the
CSV form (time, ax … wz)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from mca_cli.config.inputs import open_regular
from mca_cli.config.yamlio import shown
from mca_cli.errors import InputError
from mca_cli.io.compression import seekable_path
from mca_cli.io.csv_reader import OPTIONAL_COLUMN, Chunk

BATCH_ROWS = 1 << 18


@dataclass
class ParquetSource:
    """A Parquet log read in row groups: the wanted columns as floats, each row's 1-based number as
    its place."""

    path: Path
    wanted: Mapping[str, str | None]
    time_column: str = "time"
    parse_time: object = None
    allow_missing: bool = False
    profile_source: str | None = None
    missing_hint: object = None   # as CsvSource's

    @property
    def src(self) -> str:
        """The file's name, as errors name it."""
        return self.path.name

    def _file(self):
        import pyarrow.parquet as pq

        # a regular file (a device or a FIFO is refused without reading it), noted as an input
        open_regular(self.path, "Parquet drive log").close()
        try:
            # a compressed file decompressed first
            return pq.ParquetFile(seekable_path(self.path, (b"PAR1",), "Parquet"))
        except InputError:   # a corrupt or too large compressed file: its own line
            raise
        except Exception as err:  # pyarrow's errors for a file that is not Parquet
            raise InputError(self.src, None, f"not readable as Parquet ({' '.join(str(err).split())[:200]}); "
                             "expected a Parquet drive log") from None

    def chunks(self) -> Iterator[Chunk]:
        """The wanted columns in chunks (a row group at a time)."""
        import pyarrow as pa

        f = self._file()
        names = f.schema_arrow.names
        self.wanted = {c: v for c, v in self.wanted.items() if c in names or v != OPTIONAL_COLUMN}
        missing = [c for c in self.wanted if c not in names]
        if missing:
            shown = ", ".join(repr(n) for n in names[:15])
            need = (f"needed by {self.wanted[missing[0]]} of profile {self.profile_source}"
                    if self.profile_source else f"expected columns {', '.join(self.wanted)}")
            hint = self.missing_hint(names) if (self.missing_hint is not None and not self.profile_source) else ""
            raise InputError(self.src, "columns", f"no column '{missing[0]}' ({need}); found {shown}{hint}")
        twice = next((c for c in self.wanted if names.count(c) > 1), None)
        if twice is not None:
            raise InputError(self.src, "columns", f"column '{twice}' appears {names.count(twice)} times; expected "
                             "unique column names")
        if f.metadata.num_rows < 2:
            raise InputError(self.src, None, f"expected at least 2 data rows, got {f.metadata.num_rows}")
        row = self._row = 1
        for batch in self._batches(f):
            n = batch.num_rows
            lines = np.arange(row, row + n, dtype=np.int64)
            cols = {}
            for c in self.wanted:
                arr = batch.column(c)
                if c == self.time_column and self.parse_time is not None:
                    if pa.types.is_timestamp(arr.type):
                        ns = arr.cast(pa.timestamp("ns")).cast(pa.int64())
                        cols[c] = self.parse_time.from_ns(np.asarray(ns.to_numpy(zero_copy_only=False)), lines, self.src, c)
                    else:
                        cols[c] = self.parse_time([str(v) for v in arr.to_pylist()], lines, self.src)
                    continue
                if pa.types.is_boolean(arr.type):   # cast would read true as 1.0
                    raise InputError(self.src, f"column '{c}'", f"holds {arr.type} values; expected numbers")
                # integers to the nearest float, as a CSV's digits are read: int64 nanosecond
                # stamps (1.7e18) are beyond the 2^53 a "safe" cast allows
                safe = not pa.types.is_integer(arr.type)
                try:
                    values = np.asarray(arr.cast(pa.float64(), safe=safe).to_numpy(zero_copy_only=False), dtype=float)
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError, TypeError):
                    raise self._not_numbers(arr, c, lines) from None
                if arr.null_count:
                    values = values.copy()
                    values[np.asarray(arr.is_null().to_numpy(zero_copy_only=False))] = np.nan
                cols[c] = values
            row += n
            self._row = row
            yield Chunk(cols, lines)

    def _batches(self, f):
        """The file's record batches; a page that cannot be read (the footer intact, the data
        corrupt) is one line naming the file and the row reached (self._row: the next row)."""
        import pyarrow as pa

        batches = f.iter_batches(batch_size=BATCH_ROWS, columns=list(self.wanted))
        while True:
            try:
                batch = next(batches)
            except StopIteration:
                return
            except (pa.ArrowException, OSError) as err:
                raise InputError(self.src, f"row {self._row}", f"not readable as Parquet from here "
                                 f"({' '.join(str(err).split())[:200]}); expected a Parquet drive log") from None
            yield batch

    def _not_numbers(self, arr, column: str, lines: np.ndarray) -> InputError:
        """The error for a column that is not numbers: its first cell that is not one, where
        the column holds text, else its type."""
        import pyarrow as pa

        if pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type):
            for k, cell in enumerate(arr.to_pylist()):
                try:
                    if cell is not None:
                        float(cell)
                except ValueError:
                    return InputError(self.src, f"row {lines[k]}, column '{column}'",
                                      f"expected a number, got {shown(cell)}")
        return InputError(self.src, f"column '{column}'", f"holds {arr.type} values; expected numbers")
