"""Drives resampled once onto the MCA grid and kept on disk, for work that replays them many
times (`mca tune`: hundreds of candidate washouts over the same drives).

A spooled drive is an (n, 6) float64 `.npy` file (accel [m/s², gravity excluded], omega
[rad/s], vehicle frame) written block by block as the log is read, and read back memory-mapped
block by block: neither the reading nor the replays hold more than a few blocks, whatever the
log's length. It pickles as its path, so a task on a local process pool costs no copy of the
drive; `in_memory()` is the form to send to a cluster whose workers do not share the disk.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mca_cli.io.drive import Drive
from mca_cli.io.stream import Blocks


@dataclass(frozen=True)
class SpooledDrive:
    """A drive on the MCA grid in an (n, 6) `.npy` file: columns ax ay az [m/s²], wx wy wz [rad/s]."""

    source: str
    rate_hz: float
    samples: int
    path: str
    notes: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        return self.samples / self.rate_hz

    def blocks(self, block_samples: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(accel (m, 3), omega (m, 3)) blocks of at most block_samples, read from the map."""
        data = np.load(self.path, mmap_mode="r")
        for start in range(0, self.samples, block_samples):
            part = np.asarray(data[start:start + block_samples])
            yield part[:, :3], part[:, 3:]

    def in_memory(self) -> HeldDrive:
        data = np.load(self.path)
        return HeldDrive(self.source, self.rate_hz, self.samples, data, self.notes)


@dataclass(frozen=True)
class HeldDrive:
    """The same drive held in memory (sent whole to remote workers)."""

    source: str
    rate_hz: float
    samples: int
    data: np.ndarray   # (n, 6) as in SpooledDrive
    notes: tuple[str, ...] = ()

    @property
    def duration_s(self) -> float:
        return self.samples / self.rate_hz

    def blocks(self, block_samples: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        for start in range(0, self.samples, block_samples):
            part = self.data[start:start + block_samples]
            yield part[:, :3], part[:, 3:]


def spool_blocks(blocks: Blocks, path: Path) -> SpooledDrive:
    """Write a drive's blocks to `path` (.npy) as they come; the file holds exactly the samples
    read (the grid's length, `Blocks.expected_samples`, is exact for a log read through
    io/stream.file_blocks)."""
    from numpy.lib.format import open_memmap

    path = Path(path)
    expected = max(1, int(blocks.expected_samples))
    out = open_memmap(path, mode="w+", dtype=np.float64, shape=(expected, 6))
    n = 0
    for _, acc, om in blocks:
        m = acc.shape[0]
        if n + m > expected:
            raise RuntimeError(f"{blocks.source}: the stream gave more than its {expected} grid samples")
        out[n:n + m, :3], out[n:n + m, 3:] = acc, om
        n += m
    out.flush()
    del out
    if n < expected:   # the header must say the true length
        np.save(path, np.load(path, mmap_mode="r")[:n].copy())
    return SpooledDrive(blocks.source, blocks.rate_hz, n, str(path), tuple(blocks.notes))


def spool_drive(drive: Drive, path: Path) -> SpooledDrive:
    """An in-memory drive (on the MCA grid) spooled to `path`."""
    from mca_cli.io.stream import drive_blocks

    return spool_blocks(drive_blocks(drive), path)


def held(drive: Drive) -> HeldDrive:
    """An in-memory drive (on the MCA grid) in the form the scorers read (no copy to disk)."""
    data = np.hstack([np.asarray(drive.accel_mps2, dtype=float), np.asarray(drive.omega_radps, dtype=float)])
    rate = 1.0 / float(drive.time_s[1] - drive.time_s[0])
    return HeldDrive(drive.source, rate, drive.n, data, tuple(drive.notes))
