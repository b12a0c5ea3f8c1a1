"""The display low-pass: what noisy signals are drawn through, never what a report counts.

A centred (zero-phase) triangular moving average: two equal boxes of n samples in cascade,
2n − 1 taps. Zero phase keeps a smoothed peak at the time it happened (a causal filter would
draw it late, next to a raw trace that is not); the triangle's sidelobes (−26 dB) pass far
less of a vibration band than one box's (−13 dB). n is chosen so that the filter's −3 dB
frequency is the cutoff asked for (docs/plots.md).

`CentredLowpass` runs block by block with its state carried: its output is the whole-drive
filter, delayed in the stream by n − 1 samples and flushed at the end, with the first and last
samples held at the edges.
"""

from __future__ import annotations

import numpy as np


def triangle_taps(n: int) -> np.ndarray:
    """The 2n − 1 taps of two n-sample boxes in cascade, summing to 1."""
    box = np.full(n, 1.0 / n)
    return np.convolve(box, box)


def gain(taps: np.ndarray, freq_hz: np.ndarray | float, rate_hz: float) -> np.ndarray:
    """|H(f)| of a symmetric FIR at freq_hz for samples at rate_hz."""
    k = np.arange(taps.shape[0]) - (taps.shape[0] - 1) / 2.0
    w = 2.0 * np.pi * np.atleast_1d(np.asarray(freq_hz, dtype=float))[:, None] / rate_hz
    return np.abs((taps[None, :] * np.cos(w * k[None, :])).sum(axis=1))


def cutoff_hz_of(n: int, rate_hz: float) -> float:
    """The −3 dB frequency [Hz] of the n-sample triangle at rate_hz (bisection on its gain)."""
    if n <= 1:
        return rate_hz / 2.0
    taps = triangle_taps(n)
    lo, hi = 0.0, rate_hz / n   # the first zero of one box: the gain falls through 1/√2 below it
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if gain(taps, mid, rate_hz)[0] > 2 ** -0.5:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def samples_for_cutoff(cutoff_hz: float, rate_hz: float) -> int:
    """The box length n whose triangle has its −3 dB point nearest cutoff_hz (1: no filtering)."""
    if not cutoff_hz or cutoff_hz >= rate_hz / 2.0:
        return 1
    # the triangle's −3 dB point is near 0.3191·rate/n; check the neighbours exactly
    guess = max(1, int(round(0.3191 * rate_hz / cutoff_hz)))
    cands = [n for n in (guess - 1, guess, guess + 1) if n >= 1]
    return min(cands, key=lambda n: abs(cutoff_hz_of(n, rate_hz) - cutoff_hz))


def centred_lowpass(x: np.ndarray, n: int) -> np.ndarray:
    """The whole-array filter: x (m,) or (m, k) along axis 0, edges held; same shape."""
    x = np.asarray(x, dtype=float)
    if n <= 1 or x.shape[0] == 0:
        return x.copy()
    taps = triangle_taps(n)
    half = n - 1
    cols = x.reshape(x.shape[0], -1)
    out = np.empty_like(cols)
    for j in range(cols.shape[1]):
        padded = np.concatenate([np.full(half, cols[0, j]), cols[:, j], np.full(half, cols[-1, j])])
        out[:, j] = np.convolve(padded, taps, mode="valid")
    return out.reshape(x.shape)


class CentredLowpass:
    """The centred triangle applied to chosen columns of a stream of rows.

    push(t, rows) returns (t_out, raw_out, filtered_out) for the rows whose whole window has
    arrived: time (p,), all columns unchanged (p, m), and the filtered columns (p, len(cols)),
    all of the same earlier samples; finish() returns the rest. Concatenated, the outputs are
    the input rows and centred_lowpass of the chosen columns, whatever the block sizes."""

    def __init__(self, n: int, columns: list[int] | tuple[int, ...]):
        self.n = max(1, int(n))
        self.half = self.n - 1
        self.cols = list(columns)
        self.taps = triangle_taps(self.n)
        self._t = np.empty(0)
        self._rows: np.ndarray | None = None
        self._emitted = 0    # rows already returned
        self._held = 0       # samples of the first row held before the start (edge padding)

    def push(self, t: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The next samples → those the centred filter can give now (t, filtered, raw)."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim == 1:
            rows = rows[:, None]
        if self._rows is None:
            if rows.shape[0] == 0:
                return np.empty(0), np.empty((0, rows.shape[1])), np.empty((0, len(self.cols)))
            self._rows = np.repeat(rows[:1], self.half, axis=0)   # the first sample held before the start
            self._t = np.full(self.half, np.nan)
        self._t = np.concatenate([self._t, t])
        self._rows = np.concatenate([self._rows, rows])
        return self._emit()

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The samples left at the end."""
        if self._rows is None:
            return np.empty(0), np.empty((0, 0)), np.empty((0, len(self.cols)))
        self._rows = np.concatenate([self._rows, np.repeat(self._rows[-1:], self.half, axis=0)])
        self._t = np.concatenate([self._t, np.full(self.half, np.nan)])
        return self._emit()

    def _emit(self):
        # buffer: half rows of history (or edge padding), then rows not yet emitted
        span = 2 * self.half + 1
        avail = self._rows.shape[0] - span + 1
        if avail <= 0:
            return np.empty(0), np.empty((0, self._rows.shape[1])), np.empty((0, len(self.cols)))
        centre = slice(self.half, self.half + avail)
        t_out = self._t[centre].copy()
        raw = self._rows[centre].copy()
        filt = np.empty((avail, len(self.cols)))
        for k, j in enumerate(self.cols):
            filt[:, k] = np.convolve(self._rows[:avail + span - 1, j], self.taps, mode="valid")
        self._rows = self._rows[avail:].copy()   # the last 2(n − 1) rows: the next windows' start
        self._t = self._t[avail:].copy()
        # padding rows at the end (finish) have no time: drop what came from them
        ok = ~np.isnan(t_out)
        return t_out[ok], raw[ok], filt[ok]
