"""The optimal cueing's fine part (docs/optimal.md, "The fine part"): the plan's remaining
specific-force error above the spline's band, double-integrated without phase, block by block."""

from __future__ import annotations

import math

import numpy as np

from mca_cli.core.optimal_settings import OptimalSettings


def _spectrum(u: np.ndarray, h: float):
    nfft = 1 << max(1, int(2 * u.shape[0] - 1).bit_length())
    return np.fft.rfft(u, nfft, axis=0), np.fft.rfftfreq(nfft, h), nfft


def _high_pass(f: np.ndarray, cutoff_hz: float, order: int = 2) -> np.ndarray:
    r = (f / cutoff_hz) ** (2 * order)
    return (r / (1.0 + r))[:, None]


def split_soft_limited(u: np.ndarray, h: float, split_hz: float, lim_low: float, lim_high: float):
    """u (n, 3) split without phase at split_hz, each part soft-limited per axis (v/√(1 + (v/L)²))
    and summed: the sustained error is held small, the vibration above split_hz passes."""
    spec, f, nfft = _spectrum(u, h)
    high = np.fft.irfft(spec * _high_pass(f, split_hz), nfft, axis=0)[:u.shape[0]]
    low = u - high
    return low / np.sqrt(1.0 + (low / lim_low) ** 2) + high / np.sqrt(1.0 + (high / lim_high) ** 2)


def zero_phase_fine(u: np.ndarray, h: float, cutoff_hz: float, order: int = 2):
    """Displacement, velocity and acceleration (n, 3) whose acceleration is u (n, 3) high-passed
    without phase: A = U·HP, X = −A/(2πf)², V = j2πf·X, HP = r^2k/(1 + r^2k), r = f/cutoff (a
    Butterworth magnitude squared, as a forward-backward Butterworth of order k). Zero-padded to
    twice the length, so that the FFT's wrap-around stays outside the segment."""
    n = u.shape[0]
    spec, f, nfft = _spectrum(u, h)
    w = 2 * math.pi * f
    acc = spec * _high_pass(f, cutoff_hz, order)
    inv = np.zeros_like(w)
    inv[1:] = -1.0 / w[1:] ** 2
    pos = acc * inv[:, None]
    vel = pos * (1j * w)[:, None]
    return [np.fft.irfft(z, nfft, axis=0)[:n] for z in (pos, vel, acc)]


def _taper(n: int, rise: int, fall: int) -> np.ndarray:
    """1 with raised-cosine ramps over the first `rise` and the last `fall` of n samples."""
    w = np.ones(n)
    if rise:
        w[:rise] = 0.5 - 0.5 * np.cos(np.pi * (np.arange(rise) + 0.5) / rise)
    if fall:
        w[n - fall:] = 0.5 + 0.5 * np.cos(np.pi * (np.arange(fall) + 0.5) / fall)
    return w[:, None]


class FineChannel:
    """The fine part block by block (docs/optimal.md, "The fine part"): zero-phase over the kept
    block with margins on both sides — the last `tail_s` of the previous block's input and the
    window's look-ahead — and joined to the previous block's solution, extended into this one,
    over `blend_s`. Memory: the tail and the extension, whatever the drive's length."""

    def __init__(self, settings: OptimalSettings, h: float, tail_s: float = 2.0, blend_s: float = 0.4):
        self.s, self.h = settings, h
        self.n_tail = max(1, round(tail_s / h))
        self.n_blend = max(1, round(blend_s / h))
        self.tail = np.zeros((0, 3))
        self.ext = [np.zeros((0, 3))] * 3   # the previous block's solution over this block's start

    def solve(self, u: np.ndarray, nk: int):
        """u (n, 3): the input over the kept block (first nk) and the look-ahead. → the block's
        x, v, a at gain 1 (kept samples) and the same over the following blend span."""
        s = self.s
        nt, ahead = self.tail.shape[0], u.shape[0] - nk
        seg = split_soft_limited(np.vstack([self.tail, u]), self.h, s.fine_split_hz,
                                 s.fine_input_limit_mps2, s.fine_high_limit_mps2)
        seg = seg * _taper(nt + u.shape[0], nt // 2, ahead // 2)
        out = zero_phase_fine(seg, self.h, s.fine_cutoff_hz)
        m = min(self.n_blend, ahead)
        return [z[nt:nt + nk] for z in out], [z[nt + nk:nt + nk + m] for z in out]

    def joined(self, xva, gain: float | None):
        """gain·xva (None: 0), blended from the previous block's extension over the first
        blend span by β = 1 − smoothstep, its derivative terms in v and a exactly."""
        n = xva[0].shape[0]
        g = 0.0 if gain is None else gain
        x, v, a = (g * z for z in xva)
        b, b1, b2 = _fade(n, self.h, self.n_blend * self.h)
        m = min(self.ext[0].shape[0], n)
        xp, vp, ap = (np.vstack([e[:m], np.zeros((n - m, 3))]) for e in self.ext)
        dx, dv, da = xp - x, vp - v, ap - a
        return x + b * dx, v + b * dv + b1 * dx, a + b * da + 2 * b1 * dv + b2 * dx

    def commit(self, u_kept: np.ndarray, ext, gain: float | None):
        self.tail = np.vstack([self.tail, u_kept])[-self.n_tail:]
        g = 0.0 if gain is None else gain
        self.ext = [g * z for z in ext]


def _fade(n: int, h: float, span_s: float = 0.5):
    """β(t) = 1 − smoothstep(t / span) and its first two time derivatives over n samples."""
    span = max(min(span_s, n * h), h)
    tau = np.clip(np.arange(n) * h / span, 0.0, 1.0)
    inside = (tau < 1.0).astype(float)
    beta = 1.0 - (3 * tau ** 2 - 2 * tau ** 3)
    d1 = -(6 * tau - 6 * tau ** 2) / span * inside
    d2 = -(6 - 12 * tau) / span ** 2 * inside
    return beta[:, None], d1[:, None], d2[:, None]

