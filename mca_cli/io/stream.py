"""Drives as a sequence of blocks on the MCA grid, so a log of any length is replayed with
memory that does not grow with it.

`file_blocks` reads any log (default form or through a profile, CSV, Parquet or MDF4, one
file or several) with `log.DriveLog`: a first pass applies every reading rule (the first bad
row is reported when it is read) and gathers what the whole log decides; the second pass
maps the channels and resamples them chunk by chunk onto the grid t0 + k / rate_hz with
`resample.Resampler`, exactly as `resample_drive` does the whole drive. Nothing is ever
held whole but the few samples a resampling window still needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.conventions import BLOCK_SAMPLES
from mca_cli.io.drive import Drive
from mca_cli.io.log import DriveLog
from mca_cli.io.repair import Repair
from mca_cli.io.resample import Resampler, check_rate
from mca_cli.io.speed_checks import SpeedChecks, sign_warnings


@dataclass
class Blocks:
    """A drive as blocks (time (n,), accel (n, 3), omega (n, 3)) on the MCA grid.

    `notes` are complete once the blocks have been consumed (warnings come last);
    `expected_samples` is the grid's length."""

    source: str
    rate_hz: float
    blocks: Iterator
    expected_samples: int
    notes: list[str] = field(default_factory=list)
    samples: int = 0

    def __iter__(self):
        for t, a, w in self.blocks:
            self.samples += t.shape[0]
            yield t, a, w

    def to_drive(self) -> Drive:
        """The blocks gathered into one Drive (the MCA-rate arrays, not the raw log)."""
        parts = list(self)
        t = np.concatenate([p[0] for p in parts])
        return Drive(t, np.vstack([p[1] for p in parts]), np.vstack([p[2] for p in parts]), self.source,
                     tuple(self.notes))


def drive_blocks(drive: Drive, block_samples: int | None = None) -> Blocks:
    """An in-memory drive (already on the MCA grid) as blocks (of the engine's size by default)."""
    block_samples = block_samples or BLOCK_SAMPLES
    def gen():
        for start in range(0, drive.n, block_samples):
            sl = slice(start, start + block_samples)
            yield drive.time_s[sl], drive.accel_mps2[sl], drive.omega_radps[sl]

    rate = 1.0 / float(drive.time_s[1] - drive.time_s[0])
    return Blocks(drive.source, rate, gen(), drive.n, list(drive.notes))


def file_blocks(path: Path, rate_hz: float, block_samples: int | None = None, profile=None,
                repair: Repair | None = None) -> Blocks:
    """A log as blocks on the grid at rate_hz (see the module docstring). The first pass runs
    here, so a bad log raises InputError before anything is written; `profile` is a loaded
    InputProfile (or None for the default form)."""
    rate = check_rate(rate_hz)
    block_samples = block_samples or BLOCK_SAMPLES
    log = DriveLog(path, profile, repair)
    scan = log.scan()
    plan = scan.replay_grid(rate)
    out = Blocks(log.src, rate, iter(()), plan.samples, scan.notes)
    out.blocks = _resampled(log, scan, plan, block_samples, out)
    return out


def _resampled(log: DriveLog, scan, plan, block_samples: int, out: Blocks):
    r = Resampler(plan)
    pending: list[tuple[np.ndarray, np.ndarray]] = []
    have = 0
    # a log with a speed channel: the sign and unit checks of `mca check`, as the replay reads it
    checks = SpeedChecks(scan) if scan.has_speed else None
    for piece in log.pieces(scan):
        if checks is not None:
            checks.push(piece.time_s, np.column_stack([piece.accel_mps2[:, :2], piece.omega_radps[:, 2],
                                                       piece.speed_mps]))
        for t_raw, x_raw in _spans(piece.time_s, np.hstack([piece.accel_mps2, piece.omega_radps]),
                                   block_samples / plan.rate_hz):
            g, x = r.push(t_raw, x_raw)
            if g.size:
                pending.append((g, x))
                have += g.size
            while have >= block_samples:
                t, x = _take(pending, block_samples)
                have -= block_samples
                yield t, x[:, :3], x[:, 3:]
    g, x = r.finish()
    if g.size:
        pending.append((g, x))
        have += g.size
    if checks is not None:   # before the last block: its warnings are the report's with the others
        checks.finish()
        r_ay, r_ax, warned = checks.results()
        for w in warned + sign_warnings(r_ay, r_ax):
            log.add_warning(out.notes, w)
    if have:
        t, x = _take(pending, have)
        yield t, x[:, :3], x[:, 3:]
    note = plan.note()
    if note:   # after the reading notes, before the warnings (which pieces() appended last)
        k = next((i for i, n in enumerate(out.notes) if n.startswith("warning:")), len(out.notes))
        out.notes.insert(k, note)


def _spans(t: np.ndarray, x: np.ndarray, span_s: float):
    """A piece of the log cut into runs of rows spanning at most span_s each (at least one row
    each): a slow log's chunk (a 4 MB chunk of a 1 Hz log spans a day) never becomes more
    grid samples at once than a block. The resampler gives the same for any cut."""
    if t.size < 2 or t[-1] - t[0] <= span_s:
        yield t, x
        return
    edges = np.searchsorted(t, t[0] + span_s * np.arange(1, int((t[-1] - t[0]) / span_s) + 1), side="right")
    start = 0
    for stop in [*edges, t.size]:
        if stop > start:
            yield t[start:stop], x[start:stop]
            start = stop


def _take(pending: list, n: int):
    """The first n samples of the pending pieces, removed from them."""
    t = np.concatenate([p[0] for p in pending])
    x = np.vstack([p[1] for p in pending])
    pending[:] = [(t[n:], x[n:])] if t.size > n else []
    return t[:n], x[:n]


def load_drive(path: Path, profile, rate_hz: float, repair: Repair | None = None) -> Drive:
    """Read (through a profile if given: a path or a loaded InputProfile) onto the MCA grid.

    The log is streamed (`stream.file_blocks`): what is held is the drive at the MCA rate,
    never the raw log. repair : the explicit repairs the user asked for (--repair-nan-gap,
    --drop-duplicate-times); each one applied is noted in the drive's notes, which every
    report carries.
    """
    from mca_cli.config.profile import as_profile

    return file_blocks(path, rate_hz, 1 << 16, profile=as_profile(profile), repair=repair).to_drive()
