"""Reading a CSV log in chunks: the named columns as float arrays with each row's file line.

The file is read in blocks of whole lines (READ_BLOCK_BYTES), so memory does not grow with
the log. A block is parsed by pyarrow when it is plainly clean (no quote character, no
skipped line, every cell a number; its empty lines dropped first, io/csv_bytes.py); any
other block is parsed by Python's csv module, which finds the exact line and cell of a
problem. Both give the same floats (both
round correctly). Row numbers in messages are line numbers of the file as an editor shows
them (the header of a default-form file is line 1).
"""

from __future__ import annotations

import codecs
import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from mca_cli.config.inputs import open_regular
from mca_cli.config.profile import CsvLayout
from mca_cli.config.yamlio import shown   # a cell as a message shows it: cut at 80 characters
from mca_cli.errors import InputError
from mca_cli.io.compression import open_binary
from mca_cli.io.csv_bytes import binary_hint, without_empty_lines

READ_BLOCK_BYTES = 4 << 20
# The longest line of a log: 1 MB is 50 000 cells of 20 characters, wider than any logger
# writes. A longer line (a file with no line break) is refused as soon as it passes this,
# instead of being gathered whole.
MAX_LINE_BYTES = 1 << 20
csv.field_size_limit(max(csv.field_size_limit(), MAX_LINE_BYTES))   # a cell may be as long as a line
NL = b"\n"
# a wanted column whose value is this is read when the file has it and skipped when not (the
# default form's speed_mps); every other wanted column is required
OPTIONAL_COLUMN = "optional"
MISSING_CELLS = ("", "nan", "NaN", "NAN", "NA", "N/A", "null", "NULL", "None")  # what --repair-nan-gap fills


@dataclass
class Chunk:
    """Consecutive rows of a log: column -> (n,) float values, and each row's place (file line)."""

    columns: dict[str, np.ndarray]
    lines: np.ndarray

    @property
    def n(self) -> int:
        """The number of rows."""
        return int(self.lines.size)

    def subset(self, keep) -> "Chunk":
        """The rows picked by `keep` (a mask or a slice)."""
        return Chunk({k: v[keep] for k, v in self.columns.items()}, self.lines[keep])


@dataclass
class CsvSource:
    """One CSV file. wanted : column -> the profile key that needs it (None: the default form).

    time_column : its cells are parsed by `parse_time` (text -> float seconds) when given,
    else as numbers. allow_missing : missing cells in other columns become NaN (for
    --repair-nan-gap) instead of an error. expected : what the file should be, for messages."""

    path: Path
    layout: CsvLayout
    wanted: Mapping[str, str | None]
    time_column: str = "time"
    parse_time: object = None
    allow_missing: bool = False
    expected: str = "a header row time,ax,ay,az,wx,wy,wz and data rows"
    profile_source: str | None = None
    header: list[str] = field(default_factory=list)
    # the default form's missing-column message ends with this of the header (a profile to try)
    missing_hint: object = None

    @property
    def src(self) -> str:
        """The file's name, as errors name it."""
        return self.path.name

    # --- the file and its header ----------------------------------------------------------

    def _open(self):
        # a regular file, judged before reading: a device (/dev/zero) or a FIFO without a
        # writer is refused at once; noted as an input, which no output of this run may replace
        open_regular(self.path, "CSV drive log").close()
        try:
            return open_binary(self.path)   # a compressed log decompressed as it is read (io/compression.py)
        except OSError as err:
            raise InputError(str(self.path), None, f"cannot be read ({err.strerror or err}; expected a readable "
                             "CSV drive log)") from None

    def _utf8(self) -> bool:
        return self.layout.encoding.lower().replace("-", "").replace("_", "") in ("utf8", "utf8sig")

    def _blocks(self, fh) -> Iterator[tuple[str, bytes | None, int, InputError | None, int]]:
        """Text blocks of whole lines: (text, the same as UTF-8 bytes, first line number, the
        decode error in it, its number of newlines)."""
        src, enc = self.src, self.layout.encoding
        utf8 = self._utf8()
        decoder = None if utf8 else codecs.getincrementaldecoder(enc)(errors="surrogateescape")
        line = 1
        rest = b""
        text_rest = ""
        first = True
        head = b""
        while True:
            data = fh.read(READ_BLOCK_BYTES)
            eof = not data
            if first:
                first = False
                head = data[:_SNIFF_BYTES]
                if not data.strip() and len(data) < READ_BLOCK_BYTES:
                    raise InputError(src, None, f"file is empty; expected {self.expected}")
                if utf8:
                    bom = next((name for mark, name in ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
                                                        (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16"))
                                if data.startswith(mark)), None)
                    if bom is not None:
                        raise InputError(src, "line 1", f"the file is {bom} text (it starts with a {bom} byte-order "
                                         f"mark); expected UTF-8 (re-save it as UTF-8, or set csv.encoding: "
                                         f"{bom.lower()} in a profile)")
                    if data.startswith(b"\xef\xbb\xbf"):
                        data = data[3:]
            if utf8:
                buf = rest + data
                k = buf.find(b"\x00")   # before the lines are cut: a file of NULs has none
                if k >= 0:
                    raise InputError(src, f"line {line + buf[:k].count(NL)}", "contains a NUL byte: not a text "
                                     f"file (expected a UTF-8 text CSV drive log){binary_hint(head)}")
                cut = len(buf) if eof else buf.rfind(b"\n") + 1
                if cut == 0 and not eof:
                    self._check_line(len(buf), line)
                    rest = buf
                    continue
                raw, rest = buf[:cut], buf[cut:]
                nl = raw.count(NL)   # the block's newlines, counted once
                self._check_line(len(rest), line + nl)
                if not raw:
                    return
                err = None
                try:
                    text = raw.decode(enc)
                except UnicodeDecodeError as e:
                    err = InputError(src, f"line {line + raw[:e.start].count(NL)}",
                                     f"byte 0x{raw[e.start]:02x} is not {enc} text; expected a UTF-8 text CSV "
                                     f"file (re-save it as UTF-8, or set csv.encoding in a profile)")
                    text, raw = raw.decode(enc, errors="surrogateescape"), None
                yield text, raw, line, err, nl
                line += nl
            else:
                try:
                    buf = text_rest + decoder.decode(data, final=eof)
                except (UnicodeError, LookupError) as e:   # UnicodeError: utf-16 without a byte-order mark
                    raise InputError(src, None, f"not {enc} text ({' '.join(str(e).split())[:200]}); expected a "
                                     "text CSV file") from None
                cut = len(buf) if eof else buf.rfind("\n") + 1
                text, text_rest = buf[:cut], buf[cut:]
                self._check_line(len(text_rest), line + text.count("\n"))
                if text:
                    bad = any("\udc80" <= ch <= "\udcff" for ch in text)
                    err = None
                    if bad:
                        k = next(i for i, ch in enumerate(text) if "\udc80" <= ch <= "\udcff")
                        err = InputError(src, f"line {line + text[:k].count(chr(10))}",
                                         f"a byte is not {enc} text; expected a text CSV file in {enc}")
                    nl = text.count("\n")
                    yield text, (None if bad else text.encode("utf-8")), line, err, nl
                    line += nl
            if eof:
                return

    def _check_line(self, size: int, line: int) -> None:
        """A line not yet ended that is already `size` bytes (or characters) long: refused
        once it passes MAX_LINE_BYTES."""
        if size > MAX_LINE_BYTES:
            raise InputError(self.src, f"line {line}", f"a line longer than {MAX_LINE_BYTES >> 20} MB with no line "
                             "break (expected a CSV drive log of lines)")

    def chunks(self) -> Iterator[Chunk]:
        """The wanted columns, chunk by chunk (InputError on the first problem)."""
        lay = self.layout
        src = self.src
        with self._open() as fh:
            blocks = self._blocks(fh)
            header = None
            pending: list[str] = []        # lines of the first block(s) until the header
            n_rows = 0
            first_rows: list[int] = []
            last_line = 0
            for text, raw, line, err, newlines in blocks:
                if header is None:
                    lines = text.splitlines(keepends=True)
                    if line + len(lines) - 1 < lay.header_line and not (len(lines) and not lines[-1].endswith("\n")):
                        pending += lines
                        continue
                    lines = pending + lines
                    last_line = len(lines)
                    if len(lines) < lay.header_line:
                        raise InputError(src, f"line {lay.header_line}", f"expected the header row, but the file "
                                         f"has only {len(lines)} lines")
                    head_text = lines[lay.header_line - 1]
                    header_err = err if err is not None and _not_text(head_text) else None
                    record = next(csv.reader([head_text.rstrip("\r\n")], delimiter=lay.delimiter,
                                             quotechar=lay.quotechar), [])
                    if not any(f.strip() for f in record):
                        raise InputError(src, f"line {lay.header_line}", "expected the header row of column names, "
                                         "found a blank line")
                    header = [f.strip() for f in record]
                    self._index = self._header_index(header, header_err or err)
                    self.header = header
                    text = "".join(lines[lay.header_line:])
                    line = lay.header_line + 1
                    if err is not None and not _not_text(text):
                        err = None
                    raw = text.encode("utf-8") if err is None else None
                    newlines = text.count("\n")
                if not text:
                    continue
                chunk = self._parse(text, raw, line, err, newlines)
                last_line = line + newlines
                if chunk.n:
                    if n_rows < 2:
                        first_rows += list(chunk.lines[:2])
                    n_rows += chunk.n
                    yield chunk
            if header is None:
                raise InputError(src, f"line {lay.header_line}", f"expected the header row, but the file has only "
                                 f"{max(len(pending), last_line)} lines")
            if n_rows == 0:
                raise InputError(src, None, f"no data rows after the header (line {lay.header_line}); expected "
                                 f"at least 2")
            if n_rows < 2:
                raise InputError(src, f"row {first_rows[0]}", "expected at least 2 data rows, got 1")

    def _header_index(self, header: list[str], decode_error) -> dict[str, int]:
        src, lay, wanted = self.src, self.layout, self.wanted
        default = self.profile_source is None
        where = f"header (line {lay.header_line})"
        if header and all(_is_number(f) for f in header if f):
            raise InputError(src, where, f"the header row holds numbers ({', '.join(header[:3])}, ...), so the "
                             f"column names are missing; expected {self.expected}")
        index: dict[str, int] = {}
        for i, name in enumerate(header):
            if not name:
                continue
            if name in index and (default or name in wanted):
                raise InputError(src, where, f"column '{name}' appears twice (columns {index[name] + 1} "
                                 f"and {i + 1}); expected unique column names")
            index.setdefault(name, i)
        self.wanted = wanted = {c: v for c, v in wanted.items() if c in index or v != OPTIONAL_COLUMN}
        missing = [c for c in wanted if c not in index]
        if decode_error is not None and missing:
            raise decode_error
        if missing:
            if header and header[0].startswith(("#", "//")):   # a logger's comment line above the names
                raise InputError(src, where, f"starts with '{header[0][:2].rstrip()}', a comment, not column names; "
                                 "expected the header row (set csv.header_line to the line of the column names, "
                                 "docs/input-profiles.md)")
            if len(header) == 1 and lay.delimiter not in header[0]:
                found = next((d for d in (";", "\t", "|", " ") if d in header[0]), None)
                if found is not None:
                    sep = {"\t": "tab", " ": "space"}.get(found, f"'{found}'")
                    want = "comma-separated" if lay.delimiter == "," else f"'{lay.delimiter}'-separated"
                    raise InputError(src, where, f"the header is one column split by {sep}; expected "
                                     f"{want} columns (for another delimiter use a profile's csv.delimiter)")
            shown = ", ".join(repr(h) for h in header[:15]) + (", ..." if len(header) > 15 else "")
            if default:
                hint = self.missing_hint(header) if self.missing_hint is not None else ""
                raise InputError(src, where, f"missing column '{missing[0]}'; expected columns "
                                 f"{', '.join(wanted)} (found {shown}){hint}")
            raise InputError(src, where, f"no column '{missing[0]}' (needed by {wanted[missing[0]]} of "
                             f"profile {self.profile_source}); found {shown}")
        return index

    # --- a block of rows -------------------------------------------------------------------

    def _parse(self, text: str, raw: bytes | None, line: int, err, newlines: int) -> Chunk:
        if raw is not None and err is None:
            got = self._fast(raw, line, newlines + (0 if text.endswith("\n") else 1))
            if got is not None:
                return got
        return self._exact(text, line, err)

    def _fast(self, raw: bytes, line: int, n_lines: int) -> Chunk | None:
        """pyarrow on a plainly clean block, else None (the exact parser decides)."""
        import pyarrow as pa
        import pyarrow.csv as pacsv

        lay = self.layout
        if lay.quotechar.encode() in raw or (b"\r" in raw and raw.count(b"\r") != raw.count(b"\r\n")):
            return None
        last = line + n_lines - 1
        if any(line <= s <= last for s in lay.skip_lines):
            return None
        raw, kept = without_empty_lines(raw)
        lines = np.arange(line, line + n_lines, dtype=np.int64) if kept is None else line + kept
        n_lines = lines.size
        if not n_lines:   # nothing but empty lines
            return Chunk({c: np.empty(0) for c in self.wanted}, lines)
        names = [h if self._index.get(h) == i else f"\x00{i}" for i, h in enumerate(self.header)]
        types = {c: (pa.string() if (c == self.time_column and self.parse_time is not None) else pa.float64())
                 for c in self.wanted}
        try:
            table = pacsv.read_csv(io.BytesIO(raw),
                                   read_options=pacsv.ReadOptions(column_names=names, use_threads=False,
                                                                  block_size=max(len(raw), 1 << 16) + 1),
                                   parse_options=pacsv.ParseOptions(delimiter=lay.delimiter, quote_char=False,
                                                                    ignore_empty_lines=False),
                                   convert_options=pacsv.ConvertOptions(include_columns=list(self.wanted),
                                                                        column_types=types,
                                                                        decimal_point=lay.decimal,
                                                                        strings_can_be_null=False,
                                                                        quoted_strings_can_be_null=False))
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, ValueError):
            return None
        if table.num_rows != n_lines:
            return None
        cols = {}
        for c in self.wanted:
            arr = table.column(c).combine_chunks() if table.column(c).num_chunks != 1 else table.column(c).chunk(0)
            if arr.null_count:
                return None
            if c == self.time_column and self.parse_time is not None:
                cols[c] = self.parse_time(arr.to_pylist(), None, self.src)
                if cols[c] is None:
                    return None
            else:
                values = np.frombuffer(arr.buffers()[1], dtype=np.float64, count=len(arr),
                                       offset=8 * arr.offset)
                if not np.all(np.isfinite(values)):   # the exact parser quotes the cell
                    return None
                cols[c] = values
        return Chunk(cols, lines)

    def _exact(self, text: str, line0: int, decode_error) -> Chunk:
        """Python's csv module on the block: the exact line and cell of any problem. The first
        problem in row order is reported: a ragged row, or the first bad cell before it."""
        rows, lines = self._records(text, line0)
        rows, lines, ragged = self._cut_at_ragged(rows, lines)
        first_bad: list[tuple[int, InputError]] = []
        columns: dict[str, np.ndarray] = {}
        for name in self.wanted:
            j = self._index[name]
            values = self._exact_column(name, [r[j] if j < len(r) else "" for r in rows], lines, decode_error,
                                        first_bad)
            if values is not None:
                columns[name] = values
        if first_bad:
            raise min(first_bad, key=lambda e: e[0])[1]
        if ragged is not None:
            raise ragged
        return Chunk(columns, np.asarray(lines, dtype=np.int64))

    def _records(self, text: str, line0: int) -> tuple[list[list[str]], list[int]]:
        """The block's records that are not skipped or blank, and each one's file line."""
        lay = self.layout
        reader = csv.reader(io.StringIO(text, newline=""), delimiter=lay.delimiter, quotechar=lay.quotechar)
        skip = set(lay.skip_lines)
        rows: list[list[str]] = []
        lines: list[int] = []
        start = line0
        try:
            for record in reader:
                line, start = start, line0 + reader.line_num
                if start - line > 1:   # a quoted field with a line break: the lines after it are in it
                    raise InputError(self.src, f"line {line}", f"a quoted field runs on over {start - line - 1} "
                                     f"line break(s), to line {start - 1} (a stray quote?); expected one record "
                                     "per line, each quote closed on its line")
                if line in skip or not any(f.strip() for f in record):
                    continue
                rows.append(record)
                lines.append(line)
        except csv.Error as e:
            if "field larger than field limit" in str(e):   # csv's limit, set to the longest line's
                raise InputError(self.src, f"line {start}", f"a field longer than {MAX_LINE_BYTES >> 20} MB "
                                 "(expected a CSV drive log of lines at most that long)") from None
            raise InputError(self.src, f"line {start}", f"not readable as CSV ({e})") from None
        return rows, lines

    def _cut_at_ragged(self, rows, lines):
        """The rows before the first one of another width than the header, and its error."""
        width = len(self.header)
        for k, (record, line) in enumerate(zip(rows, lines)):
            if len(record) != width and not (len(record) > width and not any(f.strip() for f in record[width:])):
                extra = "" if len(record) < width else " (is a decimal comma splitting numbers?)"
                return rows[:k], lines[:k], InputError(self.src, f"row {line}", f"expected {width} fields as in "
                                                       f"the header, got {len(record)}{extra}")
        return rows, lines, None

    def _exact_column(self, name: str, cells: list[str], lines: list[int], decode_error, first_bad) -> np.ndarray | None:
        """One column's values; None, with (row index, error) added to first_bad, if a cell is bad."""
        src = self.src
        hint = "" if self.allow_missing else "; a short gap of missing values can be filled with --repair-nan-gap MAX_S"
        if name == self.time_column and self.parse_time is not None:
            try:
                return self.parse_time(cells, lines, src)
            except InputError as err:
                first_bad.append((-1, err))
                return None
        fill = self.allow_missing and name != self.time_column
        if fill:
            cells = ["nan" if c.strip() in MISSING_CELLS else c for c in cells]
        comma = self.layout.decimal == ","
        if comma:
            cells = [c.replace(",", ".") for c in cells]
        try:
            values = np.array(cells, dtype=float) if all(map(_NUMBER.match, cells)) else None
        except ValueError:
            values = None
        if values is None:
            values = self._cell_by_cell(name, cells, lines, decode_error, comma, hint, first_bad)
            if values is None:
                return None
        bad = ~np.isfinite(values)
        if fill:
            bad &= ~np.isnan(values)
        if np.any(bad):
            k = int(np.argmax(bad))
            extra = hint if (np.isnan(values[k]) and name != self.time_column) else ""
            first_bad.append((k, InputError(src, f"row {lines[k]}, column '{name}'",
                                            f"expected a finite number, got {shown(cells[k].strip())}{extra}")))
            return None
        return values

    def _cell_by_cell(self, name, cells, lines, decode_error, comma, hint, first_bad) -> np.ndarray | None:
        """The column parsed cell by cell, to name its first cell that is not a number."""
        values = np.empty(len(cells))
        for k, (cell, line) in enumerate(zip(cells, lines)):
            try:
                values[k] = _number(cell)
            except ValueError:
                if decode_error is not None and _not_text(cell):
                    byte = next(ord(ch) - 0xDC00 for ch in cell if "\udc80" <= ch <= "\udcff")
                    first_bad.append((k, InputError(self.src, f"line {line}, column '{name}'", f"byte 0x{byte:02x} "
                                      f"is not {self.layout.encoding} text; expected a UTF-8 text CSV file (re-save "
                                      "it as UTF-8, or set csv.encoding in a profile)")))
                    return None
                got = "an empty cell" if not cell.strip() else shown(cell)
                extra = hint if (not cell.strip() and name != self.time_column) else ""
                if "," in cell and not comma and _THOUSANDS.fullmatch(cell.strip()):
                    extra += (" (a thousands separator, or a decimal comma? remove the separators, or for a decimal "
                              "comma set csv.decimal: \",\" in a profile)")
                elif "," in cell and not comma and _is_number(cell.replace(",", ".")):
                    extra += " (a decimal comma? set csv.decimal: \",\" in a profile)"
                elif line == self.layout.header_line + 1 and _UNIT.fullmatch(cell.strip()):
                    extra += (f" (a row of units under the header? skip it with csv.skip_lines: [{line}] in a "
                              "profile, docs/input-profiles.md)")
                first_bad.append((k, InputError(self.src, f"row {line}, column '{name}'",
                                                f"expected a number, got {got}{extra}")))
                return None
        return values


_SURROGATE = re.compile("[\udc80-\udcff]")
# a unit's name as a logger writes it in the row under the header: s, m/s^2, [deg/s], (g), km/h, %
_UNIT = re.compile(r"[\[(]?[A-Za-zµ°%][A-Za-z0-9µ°%/^*²³ .-]{0,15}[\])]?")


def _not_text(text: str) -> bool:
    """True when text holds surrogate escapes of undecodable bytes."""
    return _SURROGATE.search(text) is not None


# A number cell: what a logger writes (ASCII digits, a point, an exponent, inf, nan). Python's
# float() reads more: '1_000', Arabic-Indic or full-width digits, which are no logger's numbers.
_NUMBER = re.compile(r"\s*[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|inf(?:inity)?|nan)\s*\Z",
                     re.ASCII | re.IGNORECASE)


def _number(text: str) -> float:
    """float(text) for a number cell (_NUMBER); ValueError for anything else."""
    if not _NUMBER.match(text):
        raise ValueError(text)
    return float(text)


def _is_number(text: str) -> bool:
    return _NUMBER.match(text) is not None


_THOUSANDS = re.compile(r"[+-]?\d{1,3}(,\d{3})+(\.\d*)?")   # 1,000 or 12,345.6: thousands, or a decimal comma
_SNIFF_BYTES = 256   # the first bytes a binary file's kind is told from
