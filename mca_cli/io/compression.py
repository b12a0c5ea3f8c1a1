"""Compressed logs, read as the plain file would be (docs/input-profiles.md): gzip (.gz), bzip2
(.bz2), xz (.xz) and zstd (.zst), known by their magic bytes (a suffix that disagrees with the
content is not trusted) and decompressed as a stream, so memory stays flat in the log's length.

CSV is read straight from the decompressing stream. Parquet and MDF4 readers need to seek, so a
compressed one is first decompressed, streamed, into a temporary file beside the system's other
temporary files (removed when the reading ends or the process exits). That copy is capped, so a
compression bomb cannot fill the disk: at most half the temporary folder's free space when the
copy starts, and never more than MAX_DECOMPRESSED_BYTES (64 GiB), counted while streaming; past
the cap the partial copy is removed and the log refused in one line.

A compression mca does not read (lz4, zip, 7z, rar, compress .Z, lzma-alone, brotli) is named in
one clear line, with the four it does read.
"""

from __future__ import annotations

import atexit
import bz2
import gzip
import lzma
import shutil
import tempfile
import zlib
from pathlib import Path
from typing import BinaryIO

from mca_cli.config.drivelist import COMPRESSION_SUFFIXES
from mca_cli.errors import InputError

MAGIC = ((b"\x1f\x8b", "gzip"), (b"BZh", "bzip2"), (b"\xfd7zXZ\x00", "xz"), (b"\x28\xb5\x2f\xfd", "zstd"))
# what is recognised to be named, not read
UNSUPPORTED_MAGIC = ((b"\x04\x22\x4d\x18", "lz4"), (b"PK\x03\x04", "zip"), (b"7z\xbc\xaf\x27\x1c", "7z"),
                     (b"Rar!\x1a\x07", "rar"), (b"\x1f\x9d", "compress (.Z)"), (b"\x5d\x00\x00", "lzma (alone)"))
UNSUPPORTED_SUFFIXES = {".lz4": "lz4", ".zip": "zip", ".7z": "7z", ".rar": "rar", ".z": "compress (.Z)",
                        ".lzma": "lzma (alone)", ".br": "brotli", ".tgz": "tar+gzip", ".tar": "tar"}
READ = "gzip (.gz), bzip2 (.bz2), xz (.xz) and zstd (.zst)"
COPY_BUFFER = 1 << 20   # bytes per step of a streamed copy
MAX_DECOMPRESSED_BYTES = 64 << 30   # ceiling on a compressed Parquet or MDF4 log's temporary copy
FREE_SPACE_SHARE = 0.5   # ... and on the share of the temporary folder's free space it may take


def compression_of(path: Path, head: bytes) -> str | None:
    """The compression of a file from its first bytes (None: not compressed); InputError for one
    that is recognised but not read, and for a spreadsheet workbook (a zip or OLE2 file inside)."""
    for magic, name in MAGIC:
        if head.startswith(magic):
            return name
    book = spreadsheet_of(path, head)
    if book is not None:
        raise InputError(str(path), None, f"is {book}, which mca does not read: save the sheet with the log "
                         "as CSV (File > Save As > CSV UTF-8) and replay that")
    for magic, name in UNSUPPORTED_MAGIC:
        if head.startswith(magic):
            raise _unsupported(path, name)
    suffix = Path(path).suffix.lower()
    if suffix in UNSUPPORTED_SUFFIXES:
        raise _unsupported(path, UNSUPPORTED_SUFFIXES[suffix])
    if suffix in COMPRESSION_SUFFIXES:
        raise InputError(str(path), None, f"named {suffix} but not {COMPRESSION_SUFFIXES[suffix]}-compressed "
                         "(its first bytes are not that format's)")
    return None


OLE2_MAGIC = b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1"   # Excel 97–2003 (.xls) and other OLE2 files


def spreadsheet_of(path: Path, head: bytes) -> str | None:
    """What kind of spreadsheet workbook the file is (an Excel .xlsx or .xls, an OpenDocument
    .ods), from its first bytes and, for a zip, its member names; None if it is none."""
    if head.startswith(OLE2_MAGIC):
        return "an Excel 97–2003 workbook (.xls) or another OLE2 document"
    if not head.startswith(b"PK\x03\x04"):
        return None
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            kind = ""
            if "mimetype" in names:   # its first bytes only: a member is never decompressed whole here
                with z.open("mimetype") as m:
                    kind = m.read(80).decode("ascii", "replace")
    except (OSError, zipfile.BadZipFile, KeyError, RuntimeError):
        return None
    if "[Content_Types].xml" in names and any(n.startswith("xl/") for n in names):
        return "an Excel workbook (.xlsx)"
    if "opendocument.spreadsheet" in kind:
        return "an OpenDocument spreadsheet (.ods)"
    return None


def _unsupported(path: Path, name: str) -> InputError:
    return InputError(str(path), None, f"is compressed with {name}, which mca does not read (it reads {READ}): "
                      "decompress it first")


def open_binary(path: Path) -> BinaryIO:
    """The file's bytes, decompressed as they are read if the file is compressed. Raises OSError
    as open() does (the readers turn it into their messages)."""
    raw = open(path, "rb")
    try:
        head = raw.read(8)
        raw.seek(0)
        kind = compression_of(path, head)
    except BaseException:
        raw.close()
        raise
    if kind is None:
        return raw
    return _Decompressed(path, raw, kind)


class _Decompressed:
    """A read-only binary stream over a compressed file; a corrupt or truncated file is one
    InputError naming the file and the compression."""

    def __init__(self, path: Path, raw: BinaryIO, kind: str):
        self.path, self.raw, self.kind = path, raw, kind
        if kind == "gzip":
            self.stream = gzip.GzipFile(fileobj=raw, mode="rb")
        elif kind in ("bzip2", "xz"):
            self.stream = _Streams(raw, kind)
        else:
            import zstandard

            # zstandard's stream reader ends quietly where the file ends inside a frame (a
            # logger killed mid-write): the frames' structure is walked first.
            cut = zstd_cut(raw)
            raw.seek(0)
            if cut is not None:
                raw.close()
                raise self._corrupt(cut)
            # read_across_frames: a file of several frames (appended logs) reads to its end
            self.stream = zstandard.ZstdDecompressor().stream_reader(raw, read_across_frames=True)

    def read(self, n: int = -1) -> bytes:
        try:
            return self.stream.read(n)
        except (OSError, EOFError, lzma.LZMAError, zlib.error, ValueError) as err:
            raise self._corrupt(err) from None
        except Exception as err:   # zstandard.ZstdError is not an OSError
            if type(err).__name__ == "ZstdError":
                raise self._corrupt(err) from None
            raise

    def readinto(self, buf) -> int:
        data = self.read(len(buf))
        buf[:len(data)] = data
        return len(data)

    def _corrupt(self, err) -> InputError:
        if "too much memory" in str(err):   # zstd: a window beyond the decoder's default limit (--long=31)
            return InputError(str(self.path), None, f"{self.kind} frame made with a window larger than mca "
                              f"decodes ({err}): decompress it first (zstd -d --long=31), or recompress it "
                              "without --long")
        return InputError(str(self.path), None, f"{self.kind} data is corrupt or truncated ({err})")

    def close(self) -> None:
        try:
            self.stream.close()
        finally:
            self.raw.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Streams:
    """The bzip2 or xz streams of a file one after the other, decompressed as read, as BZ2File and
    LZMAFile read them, except that bytes after a stream that are not another stream are refused,
    not dropped: a log appended to a compressed one, or a second stream damaged in a copy, would
    otherwise lose its end without a word. The xz format's stream padding (zero bytes) is allowed.
    Errors are ValueError and EOFError (_Decompressed names the file)."""

    def __init__(self, raw: BinaryIO, kind: str):
        self.raw, self.kind = raw, kind
        self.magic = b"BZh" if kind == "bzip2" else b"\xfd7zXZ\x00"
        self.what = f"{'an' if kind == 'xz' else 'a'} {kind} stream"   # as messages name one
        self.dec = self._new()
        self.pending = b""   # compressed bytes read from the file, not yet given to a decompressor
        self.fed = 0         # compressed bytes given to the decompressors, less what they gave back
        self.ended = False

    def _new(self):
        return bz2.BZ2Decompressor() if self.kind == "bzip2" else lzma.LZMADecompressor(lzma.FORMAT_XZ)

    def _fill(self, k: int) -> bool:
        """At least k bytes pending, if the file has them."""
        while len(self.pending) < k:
            data = self.raw.read(COPY_BUFFER)
            if not data:
                return False
            self.pending += data
        return True

    def read(self, n: int = -1) -> bytes:
        out = bytearray()
        while not self.ended and (n < 0 or len(out) < n):
            if self.dec.eof:
                self._next_stream()
                continue
            data = b""
            if self.dec.needs_input:
                if not self.pending and not self._fill(1):
                    raise EOFError(f"the file ends inside {self.what}")
                data, self.pending = self.pending, b""
                self.fed += len(data)
            out += self.dec.decompress(data, -1 if n < 0 else n - len(out))
        return bytes(out)

    def _next_stream(self) -> None:
        """After a stream's end: the end of the file, or another stream (xz: after its padding,
        zero bytes in fours)."""
        rest = self.dec.unused_data
        self.pending, self.fed = rest + self.pending, self.fed - len(rest)
        end, padding = self.fed, 0
        while True:
            if self.kind == "xz":
                stripped = self.pending.lstrip(b"\0")
                padding += len(self.pending) - len(stripped)
                self.pending = stripped
            if self.pending or not self._fill(1):
                break
        self.fed += padding
        if padding % 4:
            raise ValueError(f"its {self.kind} stream ends at byte {end} and is followed by {padding} zero bytes, "
                             "not a whole stream padding (expected zero bytes in fours)")
        if not self.pending:
            self.ended = True
            return
        if not self._fill(len(self.magic)) and self.magic.startswith(self.pending):
            raise EOFError(f"the file ends inside {self.what}'s header, at byte {self.fed + len(self.pending)}")
        if not self.pending.startswith(self.magic):
            raise ValueError(f"its {self.kind} stream ends at byte {end} and is followed by bytes that are "
                             f"not another {self.kind} stream; expected nothing, or appended {self.kind} streams")
        self.dec = self._new()

    def close(self) -> None:
        self.ended = True


def zstd_cut(raw: BinaryIO) -> str | None:
    """Where a zstd file ends inside a frame ("the file ends inside frame 2 …"), or None when it
    ends at a frame's end (or holds something the decompressor will refuse on its own). Walks the
    frames' headers and block headers (RFC 8878, 3.1), seeking over the blocks' contents."""
    raw.seek(0, 2)
    size = raw.tell()
    pos, frame = 0, 0
    while pos < size:
        frame += 1
        raw.seek(pos)
        head = raw.read(4)
        if len(head) < 4:
            return f"the file ends inside the magic number of frame {frame}"
        magic = int.from_bytes(head, "little")
        if 0x184D2A50 <= magic <= 0x184D2A5F:   # a skippable frame: its length, then its bytes
            n = raw.read(4)
            if len(n) < 4 or pos + 8 + int.from_bytes(n, "little") > size:
                return f"the file ends inside skippable frame {frame}"
            pos += 8 + int.from_bytes(n, "little")
            continue
        if magic != 0xFD2FB528:
            return None   # not a frame: the decompressor names it
        fhd = raw.read(1)
        if not fhd:
            return f"the file ends inside the header of frame {frame}"
        d = fhd[0]
        single = (d >> 5) & 1
        fcs = (0, 2, 4, 8)[d >> 6] or single
        pos += 5 + (1 - single) + (0, 1, 2, 4)[d & 3] + fcs
        while True:   # the blocks: a 3-byte header (last flag, type, size), then the content
            raw.seek(pos)
            bh = raw.read(3)
            if len(bh) < 3:
                return f"the file ends inside frame {frame}, at byte {size} (a block header was expected)"
            h = int.from_bytes(bh, "little")
            kind, length = (h >> 1) & 3, h >> 3
            pos += 3 + (1 if kind == 1 else length)
            if pos > size:
                return f"the file ends inside a block of frame {frame}, at byte {size}"
            if h & 1:
                break
        pos += 4 * ((d >> 2) & 1)   # the content checksum
        if pos > size:
            return f"the file ends inside the checksum of frame {frame}"
    return None


_TEMP: list[tempfile.TemporaryDirectory] = []


def temporary_folder() -> Path:
    """This process's own temporary folder (decompressed copies, and what a reader library
    writes while it reads): removed by remove_temporaries, which the command line calls before
    it ends the process (os._exit skips atexit), at exit otherwise, and in a pool's worker
    process when the worker ends."""
    if not _TEMP:
        import multiprocessing.util

        _TEMP.append(tempfile.TemporaryDirectory(prefix="mca-decompressed-"))
        atexit.register(remove_temporaries)
        # a worker of a process pool ends without atexit, after running these finalizers
        multiprocessing.util.Finalize(None, remove_temporaries, exitpriority=10)
    return Path(_TEMP[0].name)


def remove_temporaries() -> None:
    """The temporary folder removed with all it holds."""
    while _TEMP:
        _TEMP.pop().cleanup()


def seekable_path(path: Path, magics: tuple[bytes, ...] = (), what: str = "") -> Path:
    """A path a seeking reader (Parquet, MDF4) can open: the file itself if it is not compressed,
    else its content decompressed, streamed, into a temporary file. `magics`: the bytes the
    content may start with, any of them (`what` names the format): checked on the first block,
    so that a compressed file of something else is refused before it is decompressed whole."""
    with open(path, "rb") as fh:
        kind = compression_of(path, fh.read(8))
    if kind is None:
        return Path(path)
    name = Path(path).name
    out = Path(tempfile.mkdtemp(dir=temporary_folder())) / name[: -len(Path(name).suffix)]
    cap = min(MAX_DECOMPRESSED_BYTES, int(shutil.disk_usage(out.parent).free * FREE_SPACE_SHARE))
    try:
        with open_binary(path) as src, open(out, "wb") as dst:
            _capped_copy(src, dst, cap, path, magics, what)
    except BaseException:   # the cap, a corrupt stream, a full disk, Ctrl-C: no partial copy left
        shutil.rmtree(out.parent, ignore_errors=True)
        raise
    return out


def _capped_copy(src, dst, cap: int, path: Path, magics: tuple[bytes, ...] = (), what: str = "") -> None:
    written = 0
    while chunk := src.read(COPY_BUFFER):
        if written == 0 and magics and not any(chunk.startswith(m[:len(chunk)]) for m in magics):
            shown = " or ".join(repr(m) for m in magics)
            raise InputError(str(path), None, f"decompressed, it does not start as {what} does ({shown}); "
                             f"expected a compressed {what} drive log")
        written += len(chunk)
        if written > cap:
            raise InputError(str(path), None, f"decompresses to more than {_size(cap)}, the limit of its temporary "
                             f"copy (at most {FREE_SPACE_SHARE:.0%} of the free temporary space, and "
                             f"{_size(MAX_DECOMPRESSED_BYTES)}): decompress it yourself, or convert it to CSV, "
                             "which is read as a stream")
        dst.write(chunk)


def _size(n_bytes: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes} bytes"
