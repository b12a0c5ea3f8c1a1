"""The first pass's rows spooled to a temporary file, read back by the second pass."""

from __future__ import annotations

import tempfile

import numpy as np


class Spool:
    """The rows of the first pass, kept in a temporary file of 64-bit floats, so that the
    second pass reads them back instead of parsing the log again (flat memory: a chunk at a
    time). If the file cannot be written, the second pass reads the log again."""

    def __init__(self):
        self.fh = None
        self.complete = False
        self.has_speed = False

    def recording(self, rows):
        """The rows passed on unchanged, each also written to the spool file."""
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
        """The recorded rows read back, as (t, accel, omega, speed or None, lines)."""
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
