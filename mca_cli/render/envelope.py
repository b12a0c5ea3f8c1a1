"""The streamed min/max envelope: what a figure of a drive of any length is drawn from."""

from __future__ import annotations

import numpy as np

MAX_POINTS = 4000  # per line; longer traces are drawn as a min/max envelope per bucket


class EnvelopeSums:
    """A min/max envelope of several series built block by block, on one time axis, so a
    drive of any length is plotted from ~MAX_POINTS points per line without being held.

    Every `bucket` samples (from the drive's start) give two points: the bucket's first and
    last time, carrying each series' min and max in the order they occurred; peaks and limit
    crossings survive exactly, their time within a bucket. bucket = 1 keeps every sample.
    """

    def __init__(self, expected_samples: int, max_points: int = MAX_POINTS, *, columns: int | None = None):
        """columns: instead of max_points, at least this many buckets and fewer than twice as
        many (a figure's pixel columns: each shows its bucket's extent)."""
        if columns is not None:
            self.bucket = max(1, int(expected_samples) // max(1, int(columns)))
        else:
            self.bucket = max(1, -(-int(expected_samples) // (max_points // 2)))
        self.t: list[np.ndarray] = []
        self.y: list[np.ndarray] = []
        self._rest_t = np.empty(0)
        self._rest_y = None

    def add(self, time_s: np.ndarray, series: np.ndarray) -> None:
        """time_s (n,), series (n, m) of the next block."""
        if self.bucket == 1:
            self.t.append(np.array(time_s, dtype=float))
            self.y.append(np.array(series, dtype=float))
            return
        t = np.concatenate([self._rest_t, time_s])
        y = series if self._rest_y is None else np.concatenate([self._rest_y, series])
        full = (t.shape[0] // self.bucket) * self.bucket
        self._rest_t, self._rest_y = t[full:].copy(), y[full:].copy()
        if full:
            self._reduce(t[:full], y[:full])

    def _reduce(self, t: np.ndarray, y: np.ndarray) -> None:
        b = self.bucket
        k, m = t.shape[0] // b, y.shape[1]
        yb = y.reshape(k, b, m)
        imin, imax = yb.argmin(axis=1), yb.argmax(axis=1)
        lo, hi = yb.min(axis=1), yb.max(axis=1)
        first = np.where(imin <= imax, lo, hi)
        second = np.where(imin <= imax, hi, lo)
        tb = t.reshape(k, b)
        self.t.append(np.stack([tb[:, 0], tb[:, -1]], axis=1).ravel())
        self.y.append(np.stack([first, second], axis=1).reshape(2 * k, m))

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(time (p,), series (p, m)) of the envelope so far, the partial last bucket included."""
        if self._rest_t.shape[0]:
            t, y = self._rest_t, self._rest_y
            self._rest_t, self._rest_y = np.empty(0), None
            b, self.bucket = self.bucket, t.shape[0]
            self._reduce(t, y)
            self.bucket = b
        if not self.t:
            return np.empty(0), np.empty((0, 0))
        return np.concatenate(self.t), np.concatenate(self.y)
