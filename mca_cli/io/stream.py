"""Drives as a sequence of blocks on the MCA grid, so a log of any length is replayed with
memory that does not grow with it (DESIGN §2, issue 6).

`file_blocks` reads a default-form CSV log in chunks with pyarrow's streaming CSV reader and
resamples each chunk onto the grid t0 + k/rate_hz as `drive.resample_drive` does the whole
drive, to the bit: linear interpolation carrying the last sample of the chunk before, or,
for a log at least twice the MCA rate, the box average of `BoxAverage`, carrying the
running integral and the few samples the next windows reach. It is a fast path for clean
logs only: on anything the validating reader (`mca_cli.io.drive.read_drive`) would have to
report or repair — a parse problem, a value out of range, time not increasing, a gap,
gravity included, a drive too short, a log whose sampling turns irregular after a uniform
start, or whose whole mean rate decides between averaging and interpolating otherwise than
its first chunk's — it raises `NotStreamable`, and the caller
replays the drive through `setup.load_drive` instead, which reports the exact problem (or
resamples the whole drive in memory). Logs read through a profile take that path too.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from mca_cli.conventions import G
from mca_cli.io.drive import (DEFAULT_COLUMNS, DOWNSAMPLE_FACTOR, GAP_FACTOR, MAX_ABS_ACCEL_MPS2, MAX_ABS_RATE_RADPS, UNIFORM_JITTER,
                    Drive, running_integral, window_means)
from mca_cli.core.engine import BLOCK_SAMPLES

READ_BLOCK_BYTES = 4 << 20
MIN_DURATION_S = 1.0


class NotStreamable(Exception):
    """The log needs the validating whole-file reader (see the module docstring)."""


@dataclass
class Blocks:
    """A drive as blocks (time (n,), accel (n, 3), omega (n, 3)) on the MCA grid.

    `notes` and `samples` are complete once the blocks have been consumed; `expected_samples`
    is an estimate beforehand (for progress and the plot's envelope)."""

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


def drive_blocks(drive: Drive, block_samples: int = BLOCK_SAMPLES) -> Blocks:
    """An in-memory drive (already on the MCA grid) as blocks."""
    def gen():
        for start in range(0, drive.n, block_samples):
            sl = slice(start, start + block_samples)
            yield drive.time_s[sl], drive.accel_mps2[sl], drive.omega_radps[sl]

    rate = 1.0 / float(drive.time_s[1] - drive.time_s[0])
    return Blocks(drive.source, rate, gen(), drive.n, list(drive.notes))


def file_blocks(path: Path, rate_hz: float, block_samples: int = BLOCK_SAMPLES) -> Blocks:
    """A default-form CSV log as blocks on the grid at rate_hz; see the module docstring."""
    path = Path(path)
    try:
        size = path.stat().st_size
        _check_header(path)
        reader = _open(path)
        first = reader.read_next_batch()
    except Exception as err:  # any reading problem: the validating reader words it
        raise NotStreamable(str(err)) from None
    try:
        raw = _columns(first)
    except Exception as err:
        raise NotStreamable(str(err)) from None
    if raw[0].shape[0] < 2:
        raise NotStreamable("fewer than 2 rows in the first chunk")
    rows = raw[0].shape[0]
    rows_total = rows * max(1.0, size / READ_BLOCK_BYTES)  # a chunk is ~READ_BLOCK_BYTES of text
    median_step = float(np.median(np.diff(raw[0])))
    if not (np.isfinite(median_step) and median_step > 0):  # NaN or non-increasing time: the reader says so
        raise NotStreamable("time not increasing in the first chunk")
    expected = rows_total * median_step * rate_hz
    if not expected < 1e15:  # absurd time stamps: the validating reader says what is wrong
        raise NotStreamable("time stamps out of range")
    expected = int(expected)
    out = Blocks(path.name, rate_hz, iter(()), expected)
    out.blocks = _resampled(reader, raw, rate_hz, out, block_samples)
    return out


def _check_header(path: Path) -> None:
    """What pyarrow lets pass and read_drive refuses, in the header: a blank first line, a
    column named twice."""
    with open(path, "rb") as fh:
        line = fh.readline(1 << 16)
    names = [n.strip() for n in line.lstrip(b"\xef\xbb\xbf").decode("utf-8", "replace").strip("\r\n").split(",")]
    if not any(names) or len(set(names)) != len(names):
        raise NotStreamable("blank first line, or a column named twice")


class _NulGuard(io.RawIOBase):
    """The log's bytes for pyarrow, refusing a NUL byte anywhere (read_drive refuses such a
    file as not text; pyarrow would pass one in a column it skips)."""

    def __init__(self, path: Path):
        self._fh = open(path, "rb")

    def readable(self) -> bool:
        return True

    def readinto(self, buf) -> int:
        n = self._fh.readinto(buf)
        if n and memoryview(buf)[:n].tobytes().find(b"\x00") >= 0:
            raise ValueError("contains a NUL byte")
        return n

    def close(self) -> None:
        self._fh.close()
        super().close()


def _open(path: Path):
    import pyarrow as pa
    import pyarrow.csv as pacsv

    return pacsv.open_csv(io.BufferedReader(_NulGuard(path), 1 << 20),
                          read_options=pacsv.ReadOptions(block_size=READ_BLOCK_BYTES),
                          convert_options=pacsv.ConvertOptions(
                              include_columns=list(DEFAULT_COLUMNS),
                              column_types={c: pa.float64() for c in DEFAULT_COLUMNS}))


def _columns(batch) -> list[np.ndarray]:
    return [_float_view(batch.column(c)) for c in DEFAULT_COLUMNS]


def _float_view(arr) -> np.ndarray:
    """A float64 pyarrow array without nulls as a numpy view of its buffer. (Array.to_numpy
    imports pandas, 0.3 s of a replay's start-up.) A missing cell is not streamable."""
    if arr.null_count:
        raise ValueError("a cell is missing")
    return np.frombuffer(arr.buffers()[1], dtype=np.float64, count=len(arr), offset=8 * arr.offset)


def _resampled(reader, raw, rate_hz: float, out: Blocks, block_samples: int):
    step = 1.0 / rate_hz
    # Times are shifted to start at 0 before anything else, as read_drive does, so that the
    # grid and the interpolation are those of the whole drive to the bit.
    t0 = float(raw[0][0])
    dt0 = np.diff(raw[0] - t0)
    if not np.all(dt0 > 0):
        raise NotStreamable("time not increasing")
    median = float(np.median(dt0))
    uniform = bool(np.max(np.abs(dt0 - step)) <= UNIFORM_JITTER * step)
    # resample_drive averages a log at least DOWNSAMPLE_FACTOR times faster than the MCA
    # (anti-alias) and interpolates a slower one, by the whole drive's mean rate: decided
    # here on the first chunk's and checked at the end
    averaging = not uniform and dt0.size / float(raw[0][-1] - t0) >= DOWNSAMPLE_FACTOR * rate_hz
    box = BoxAverage(rate_hz) if averaging else None
    prev = None          # last raw sample (t, a, w) of the chunk before
    k_next = 0           # next grid index to emit
    n_raw, dt_min, dt_max, sum_az = 0, np.inf, -np.inf, 0.0
    steps = StepHistogram()
    pending_t, pending_a, pending_w = [], [], []
    have = 0

    chunk = raw
    while chunk is not None:
        t = chunk[0] - t0
        a = np.column_stack(chunk[1:4])
        w = np.column_stack(chunk[4:7])
        if not (np.all(np.isfinite(t)) and np.all(np.abs(a) <= MAX_ABS_ACCEL_MPS2)
                and np.all(np.abs(w) <= MAX_ABS_RATE_RADPS)):
            raise NotStreamable("a value is missing or out of range")
        tt = t if prev is None else np.concatenate([[prev[0]], t])
        dt = np.diff(tt)
        if dt.size and (not np.all(dt > 0) or np.any(dt > GAP_FACTOR * median)):
            raise NotStreamable("time not increasing, or a gap")
        if dt.size:
            dt_min, dt_max = min(dt_min, float(dt.min())), max(dt_max, float(dt.max()))
            steps.add(dt)
        if uniform and dt.size and np.max(np.abs(dt - step)) > UNIFORM_JITTER * step:
            raise NotStreamable("sampling turns irregular after a uniform start")
        n_raw += t.shape[0]
        sum_az += float(a[:, 2].sum())
        ta = aa = wa = None  # the chunk with the sample before it (linear interpolation)
        if uniform:
            bt, ba, bw = t, a, w
        elif averaging:
            bt, x = box.push(t, np.hstack([a, w]))
            ba, bw = x[:, :3], x[:, 3:]
        else:
            ta = tt
            aa = a if prev is None else np.vstack([prev[1], a])
            wa = w if prev is None else np.vstack([prev[2], w])
            # grid points up to (not including) this chunk's last stamp; the last one of the
            # drive is added at the end
            k_stop = int(np.ceil(ta[-1] * rate_hz)) + 1
            grid = np.arange(k_next, max(k_next, k_stop)) * step
            grid = grid[grid < ta[-1]]
            k_next += grid.shape[0]
            bt = grid
            ba = np.column_stack([np.interp(grid, ta, aa[:, i]) for i in range(3)])
            bw = np.column_stack([np.interp(grid, ta, wa[:, i]) for i in range(3)])
        prev = (t[-1], a[-1].copy(), w[-1].copy(), ta, aa, wa)
        pending_t.append(bt)
        pending_a.append(ba)
        pending_w.append(bw)
        have += bt.shape[0]
        while have >= block_samples:
            yield _take(pending_t, pending_a, pending_w, block_samples)
            have -= block_samples
        try:
            chunk = _columns(reader.read_next_batch())
        except StopIteration:
            chunk = None
        except Exception as err:
            raise NotStreamable(str(err)) from None

    t_end = prev[0]
    if not uniform and ((n_raw - 1) / t_end >= DOWNSAMPLE_FACTOR * rate_hz) != averaging:
        raise NotStreamable("the whole log's rate decides otherwise than its first chunk's")
    # read_drive calls a step above GAP_FACTOR x the whole log's median a gap; the chunks were
    # checked against the first chunk's median only. The whole log's median lies in a known
    # histogram bin: when the largest step is within GAP_FACTOR x of that bin's lower edge
    # there is no gap, whatever the median is inside it; otherwise the validating reader
    # decides (and reports the gap).
    if dt_max > GAP_FACTOR * steps.median_lower_bound():
        raise NotStreamable("a step may be a gap by the whole log's median")
    if averaging:
        grid, x = box.finish()
        pending_t.append(grid)
        pending_a.append(x[:, :3])
        pending_w.append(x[:, 3:])
        have += grid.shape[0]
    elif not uniform:
        n_out = int(np.floor(t_end * rate_hz * (1 + 1e-12) + 1e-9)) + 1
        if n_out > k_next:  # the final grid point(s), at or just before the last stamp
            _, _, _, ta, aa, wa = prev
            grid = np.arange(k_next, n_out) * step
            pending_t.append(grid)
            pending_a.append(np.column_stack([np.interp(grid, ta, aa[:, i]) for i in range(3)]))
            pending_w.append(np.column_stack([np.interp(grid, ta, wa[:, i]) for i in range(3)]))
            have += grid.shape[0]
    # the gravity check of read_drive sums the column in another order: within rounding of
    # its threshold, let it decide
    if t_end < MIN_DURATION_S or abs(sum_az / n_raw) > 0.5 * G * (1 - 1e-9):
        raise NotStreamable("too short, or gravity included (or within rounding of it)")
    if have:
        yield _take(pending_t, pending_a, pending_w, have)
    if t0 != 0:
        out.notes.append(f"time shifted by {-t0:+.6g} s so the drive starts at 0")
    if not uniform:
        mean_rate = (n_raw - 1) / t_end
        kind = ("regular" if (dt_max - dt_min) <= UNIFORM_JITTER * t_end / (n_raw - 1)
                else f"irregular, {dt_min * 1e3:.3g}-{dt_max * 1e3:.3g} ms steps")
        how = f"averaged over each {step * 1e3:.3g} ms step (anti-alias box filter)" if averaging else "linear"
        out.notes.append(f"resampled {mean_rate:.1f} Hz ({kind}) -> {rate_hz:g} Hz, {how}")


class StepHistogram:
    """Counts of time steps in log-spaced bins (1 % wide, 1 ns … 1000 s), enough to bound the
    median of all the steps of a log of any length from below to within a bin."""

    EDGES = np.geomspace(1e-9, 1e3, 12 * 230 + 1)

    def __init__(self):
        self.counts = np.zeros(self.EDGES.size + 1, dtype=np.int64)   # below, bins…, above

    def add(self, dt: np.ndarray) -> None:
        self.counts += np.bincount(np.searchsorted(self.EDGES, dt, side="right"), minlength=self.counts.size)

    def median_lower_bound(self) -> float:
        """A value ≤ np.median of every step added (0 when nothing, or a step < 1 ns, is below it)."""
        n = int(self.counts.sum())
        if n == 0:
            return 0.0
        k = int(np.searchsorted(np.cumsum(self.counts), (n - 1) // 2 + 1))   # bin of the lower middle
        return 0.0 if k == 0 else float(self.EDGES[k - 1])


class BoxAverage:
    """`drive._box_average` (the same `drive.window_means`) over a log that arrives in chunks, to the bit: each grid point
    k·step is the mean of the piecewise-linear signal over [g − step/2, g + step/2] (shrunk
    at the drive's ends), from the running integral, which is carried across chunks and
    summed in the same order as over the whole drive. A grid point is computed once the
    log has gone past its window; the raw samples it may still need are kept (a few)."""

    def __init__(self, rate_hz: float):
        self.rate_hz = float(rate_hz)
        self.step = 1.0 / self.rate_hz
        self.t = np.empty(0)           # kept raw times, values (m, c) and integrals (m, c)
        self.x = None
        self.area = None
        self.k = 0                     # next grid index

    def push(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The next raw samples (times from 0, increasing) → the grid points now complete."""
        if self.x is None:
            self.t, self.x = t, x
            self.area = running_integral(t, x, np.zeros((1, x.shape[1])))
        else:  # on from the last kept sample
            area = running_integral(np.concatenate([self.t[-1:], t]), np.vstack([self.x[-1:], x]),
                                    self.area[-1:])[1:]
            self.t, self.x = np.concatenate([self.t, t]), np.vstack([self.x, x])
            self.area = np.vstack([self.area, area])
        # points whose window ends before the last sample (not at it: there the whole
        # drive's look-up takes the segment after it)
        k_stop = max(self.k, int(np.ceil((self.t[-1] - 0.5 * self.step) / self.step)))
        while k_stop > self.k and (k_stop - 1) * self.step + 0.5 * self.step >= self.t[-1]:
            k_stop -= 1
        return self._emit(k_stop, np.inf)

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid points left at the end of the log (its last time is the drive's end)."""
        t_end = float(self.t[-1])
        n_out = int(np.floor(t_end * self.rate_hz * (1 + 1e-12) + 1e-9)) + 1   # as resample_drive
        return self._emit(n_out, t_end)

    def _emit(self, k_stop: int, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        grid = np.arange(self.k, k_stop) * self.step
        self.k = max(self.k, k_stop)
        t, x, area = self.t, self.x, self.area
        if grid.size:
            half = np.minimum(0.5 * self.step, np.minimum(grid, t_end - grid))
            point = half <= 1e-12 * t[-1] if np.isfinite(t_end) else half == 0.0
            values = window_means(grid, half, point, t, x, area, 0.0, t[-1] if np.isfinite(t_end) else np.inf)
        else:
            values = np.empty((0, x.shape[1]))
        # keep the samples the next windows can reach: from the one at or before k·step − step/2
        keep = max(0, int(np.searchsorted(t, self.k * self.step - 0.5 * self.step, side="right")) - 2)
        self.t, self.x, self.area = t[keep:], x[keep:], area[keep:]
        return grid, values


def _take(pt: list, pa_: list, pw: list, n: int):
    """The first n samples of the pending pieces, removed from them."""
    t, a, w = np.concatenate(pt), np.concatenate(pa_), np.concatenate(pw)
    pt[:] = [t[n:]]
    pa_[:] = [a[n:]]
    pw[:] = [w[n:]]
    return t[:n], a[:n], w[:n]
