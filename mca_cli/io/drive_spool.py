"""Rows kept on disk instead of in memory: a drive on the MCA grid read once and replayed as
blocks as often as a command needs (`SpooledDrive`: compare's algorithms, tune's trials,
study's configurations), and the columns a run hands to a figure drawn after it
(`ColumnSpool`). Memory is that of one block whatever the drive's length.

A spool is a file of float64 rows of a fixed width; reading it back in blocks of any size
gives the rows written, bit for bit. It lives in a scratch folder of the command
(`scratch_folder`): in the system's temporary folder, or beside the outputs when workers of
a cluster must see it; the folder goes when the command ends, whatever happens.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.errors import InputError
from mca_cli.io.stream import Blocks

SPOOL_BLOCK = 65536   # rows per block read back (the engine's block)


class ColumnSpool:
    """Rows of `width` float64 columns appended block by block to a file, read back in blocks."""

    def __init__(self, path: Path, width: int):
        self.path, self.width, self.rows = Path(path), int(width), 0
        self._fh = open(self.path, "wb")

    def append(self, rows: np.ndarray) -> None:
        """The next rows, (n, width)."""
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] != self.width:
            raise ValueError(f"expected rows of {self.width} columns, got shape {rows.shape}")
        try:
            self._fh.write(rows.tobytes())
        except OSError as err:
            raise self._no_room(err) from None
        self.rows += rows.shape[0]

    def close(self) -> ColumnSpool:
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError as err:   # the buffer's last write
                raise self._no_room(err) from None
            finally:
                self._fh = None
        return self

    def _no_room(self, err: OSError) -> OSError:
        """A write of the spool refused: named by its folder (the file has a temporary name)
        and, where the folder is the system's temporary one, the variable that moves it."""
        folder = self.path.parent
        if err.errno not in (errno.ENOSPC, errno.EDQUOT):
            return OSError(err.errno, err.strerror, str(folder))
        tmp = Path(tempfile.gettempdir()).resolve()
        where = " (the temporary folder: set TMPDIR to one with room)" if tmp in (folder.resolve(), *folder.resolve().parents) else ""
        return InputError(str(folder), None, f"no room to spool the drives ({err.strerror}){where}; expected room for "
                          "a copy of each drive at the MCA rate")

    def __getstate__(self):   # sent to another process: the file, not the handle
        self.close()
        return {"path": self.path, "width": self.width, "rows": self.rows, "_fh": None}

    def read(self, block_rows: int | None = None) -> Iterator[np.ndarray]:
        """The rows written, (≤ block_rows, width) at a time (default SPOOL_BLOCK), in order."""
        with self.reader() as take:
            while True:
                rows = take(block_rows or SPOOL_BLOCK)
                if rows.shape[0] == 0:
                    return
                yield rows

    @contextmanager
    def reader(self):
        """with spool.reader() as take: take(n) gives the next n rows (fewer at the end)."""
        self.close()
        with open(self.path, "rb") as fh:
            yield lambda n: np.fromfile(fh, dtype=np.float64, count=n * self.width).reshape(-1, self.width)


@dataclass
class SpooledDrive:
    """A drive on the MCA grid (time, accel, omega) spooled to disk, replayed as Blocks any
    number of times, each replay the same rows in the same blocks. `notes`: the reading's."""
    source: str
    rate_hz: float
    spool: ColumnSpool
    notes: tuple[str, ...]

    @property
    def samples(self) -> int:
        return self.spool.rows

    def blocks(self, block_rows: int | None = None) -> Blocks:
        """The drive as Blocks of block_rows (default SPOOL_BLOCK, the engine's), read from the spool."""
        rows = ((r[:, 0], r[:, 1:4], r[:, 4:7]) for r in self.spool.read(block_rows))
        return Blocks(self.source, self.rate_hz, rows, self.samples, list(self.notes))


def spool_drive(blocks: Blocks, folder: Path, name: str = "drive") -> SpooledDrive:
    """Read `blocks` (a log being read: io/stream.file_blocks) once into a spool in `folder`."""
    spool = ColumnSpool(spool_path(folder, name), 7)
    for t, acc, om in blocks:
        spool.append(np.column_stack([t, acc, om]))
    return SpooledDrive(blocks.source, blocks.rate_hz, spool.close(), tuple(blocks.notes))


def spool_path(folder: Path, name: str) -> Path:
    """A new file's name in `folder` for a spool of `name`."""
    fd, path = tempfile.mkstemp(prefix=f"{name}-", suffix=".f64", dir=folder)
    os.close(fd)
    return Path(path)


@contextmanager
def scratch_folder(beside: Path | None = None):
    """A folder for a command's spools, removed at the end: in the system's temporary folder,
    or (beside given) a hidden one beside that path, on its file system."""
    parent = None if beside is None else Path(beside).absolute().parent
    if parent is not None and not parent.is_dir():   # nothing is made for it: the temporary folder
        parent = None
    folder = Path(tempfile.mkdtemp(prefix=".mca-spool-", dir=parent))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
