"""Worst-case manoeuvres: the battery a derived map is calibrated against.

Each is a vehicle motion (acceleration without gravity [m/s²] and body rates [rad/s],
vehicle frame, at the MCA rate) that pushes a washout path to its bounds: inputs held at
and far beyond the soft limits, reversals timed to the filters' worst case (the sign of the
impulse response, which reaches its L1 norm: docs/algorithm.md), slaloms, spins, kerbs and a
crash pulse, alone and combined, and all of them chained back to back. They are deliberately
harsher than driving: a map that keeps the platform inside on all of them has a margin on real
drives.
"""

from __future__ import annotations

import math

import numpy as np

from mca_cli.conventions import G


def _worst_sign(response: np.ndarray, n: int) -> np.ndarray:
    """The input pattern (±1, n samples) whose last sample's output is Σ|h|: sign(h) reversed."""
    h = response[:n]
    return np.sign(h[::-1] + 1e-300)


def translation_position_response(w_radps: float, zeta: float, wb_radps: float, rate_hz: float, n: int) -> np.ndarray:
    """Position impulse response of the translation high-pass integrated twice (continuous
    model, sampled): H(s) = s / ((s² + 2ζws + w²)(s + w_b))."""
    from scipy import signal

    t = np.arange(n) / rate_hz
    den = np.polymul([1.0, 2 * zeta * w_radps, w_radps ** 2], [1.0, wb_radps] if wb_radps > 0 else [1.0])
    num = [1.0, 0.0] if wb_radps > 0 else [1.0]
    _, h = signal.impulse(signal.lti(num, den), T=t)
    return h


def battery(washout, rate_hz: float | None = None, chained: bool = True) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """[(name, accel (n, 3) [m/s²], omega (n, 3) [rad/s])] for the washout's paths: each
    manoeuvre alone, then (`chained`) all of them back to back in two orders."""
    b = _Shaper(float(rate_hz or washout.rate_hz))
    alone = (_sustained(b) + _translation_reversals(b, washout.translation) + _slaloms_and_spin(b)
             + _rate_reversals(b) + _kerbs_racing_and_crash(b))
    return alone + _chained(b, alone) if chained else alone


class _Shaper:
    """Blank inputs of a duration, and a manoeuvre padded with 1 s of rest before it and 6 s
    after it (so the washout returns to neutral in the traces)."""

    def __init__(self, rate: float):
        self.rate = rate
        self.lead = int(1.0 * rate)
        self.tail = int(6 * rate)

    def blank(self, seconds: float):
        n = int(seconds * self.rate)
        return np.zeros((n, 3)), np.zeros((n, 3))

    def padded(self, acc, om):
        z = np.zeros((self.lead, 3))
        tail = np.zeros((self.tail, 3))
        return np.concatenate([z, acc, tail]), np.concatenate([z, om, tail])


def _chained(b: _Shaper, alone: list) -> list:
    """Every manoeuvre back to back, 0.5 s apart: in order, and in reverse order mirrored (left
    and right swapped). Alone, each starts from rest; chained, each meets the motion the one
    before stored in the filters, and a factor the map has given back meanwhile (release and
    restore modes give it back while the platform still moves)."""
    gap = np.zeros((int(0.5 * b.rate), 3))
    # each at most its first 15 s: the longest manoeuvres (the 60 s racing sequences) are chains
    # of corners already, and what a chain adds is how each one starts from the one before
    cap = int(15.0 * b.rate)
    cores = [(a[b.lead:-b.tail][:cap], o[b.lead:-b.tail][:cap]) for _, a, o in alone]
    mirror_a, mirror_o = np.array([1.0, -1.0, 1.0]), np.array([-1.0, 1.0, -1.0])   # y → −y: roll and yaw flip
    out = []
    for name, seq, fa, fo in (("the battery chained", cores, 1.0, 1.0),
                              ("the battery chained in reverse, mirrored", cores[::-1], mirror_a, mirror_o)):
        acc = np.concatenate([x for a, _ in seq for x in (a * fa, gap)])
        om = np.concatenate([x for _, o in seq for x in (o * fo, gap)])
        out.append((name, *b.padded(acc, om)))
    return out


def _sustained(b: _Shaper) -> list:
    """Sustained inputs far beyond the soft limits, alone and combined (braking in a corner):
    the tilt path goes to its angle limit and stays there."""
    out = []
    for name, a in (("brake 2.5 g", (-2.5, 0, 0)), ("accelerate 1.5 g", (1.5, 0, 0)),
                    ("corner left 2.5 g", (0, 2.5, 0)), ("corner right 2.5 g", (0, -2.5, 0)),
                    ("brake and corner 1.8 g", (-1.8, 1.8, 0)), ("accelerate and corner 1.5 g", (1.5, -1.5, 0))):
        acc, om = b.blank(15.0)
        acc[:] = np.asarray(a) * G
        om[:, 2] = 0.5 * np.sign(a[1]) if a[1] else 0.0
        out.append((name, *b.padded(acc, om)))
    return out


def _translation_reversals(b: _Shaper, t_cfg) -> list:
    """Reversals timed to the translation filter's worst case (the sign of its position impulse
    response, reversed), at a racing car's extremes (surge 1.5 g, sway 2 g, heave 1 g: past
    the soft limits), each axis alone, and surge with sway at 1 g after a held corner has
    put the tilt at its limit."""
    rate, two_pi = b.rate, 2 * math.pi
    out = []
    n_w = int(4.0 * rate)
    hp = translation_position_response(two_pi * t_cfg.cutoff_hz, t_cfg.damping,
                                       two_pi * t_cfg.first_order_cutoff_hz, rate, n_w)
    pattern = _worst_sign(hp, n_w)
    for axis, name, amp_g in ((0, "surge reversals", 1.5), (1, "sway reversals", 2.0), (2, "heave reversals", 1.0)):
        acc, om = b.blank(2 * n_w / rate)
        acc[:n_w, axis] = amp_g * G * pattern
        acc[n_w:, axis] = -amp_g * G * pattern
        out.append((name, *b.padded(acc, om)))
    hold_acc, hold_om = b.blank(6.0)
    hold_acc[:, 0], hold_acc[:, 1] = -1.5 * G, 1.5 * G
    acc, om = b.blank(2 * n_w / rate)
    for axis in (0, 1):
        acc[:n_w, axis] = 1.0 * G * pattern
        acc[n_w:, axis] = -1.0 * G * pattern
    out.append(("surge and sway reversals after a held corner",
                *b.padded(np.concatenate([hold_acc, acc]), np.concatenate([hold_om, om]))))
    return out


def _slaloms_and_spin(b: _Shaper) -> list:
    """Slaloms: lateral 2 g with the yaw rate of 20 m/s and some roll, at three frequencies;
    a spin: yaw 3 rad/s held, stopped abruptly."""
    rate, two_pi = b.rate, 2 * math.pi
    out = []
    for f_hz in (0.25, 0.5, 1.0):
        acc, om = b.blank(12.0)
        t = np.arange(acc.shape[0]) / rate
        acc[:, 1] = 2 * G * np.sin(two_pi * f_hz * t)
        om[:, 2] = acc[:, 1] / 20.0
        om[:, 0] = -0.3 * np.sin(two_pi * f_hz * t)
        out.append((f"slalom 2 g {f_hz:g} Hz", *b.padded(acc, om)))
    acc, om = b.blank(8.0)
    om[: int(4 * rate), 2] = 3.0
    out.append(("spin", *b.padded(acc, om)))
    return out


def _rate_reversals(b: _Shaper) -> list:
    """Held rates far beyond the soft limit that reverse every 2 s, each axis alone (a reversal
    is a step of twice the limit through the high-pass), and a car's roll with its yaw in a
    violent slalom (0.6 and 1.5 rad/s) together."""
    out = []
    for amp, name in (((2.0, 0, 0), "roll rate reversals"), ((0, 2.0, 0), "pitch rate reversals"),
                      ((0, 0, 3.0), "yaw rate reversals"), ((0.6, 0, 1.5), "roll and yaw rate reversals")):
        acc, om = b.blank(8.0)
        t = np.arange(om.shape[0]) / b.rate
        om[:] = np.where((t % 4.0) < 2.0, 1.0, -1.0)[:, None] * np.asarray(amp)
        out.append((name, *b.padded(acc, om)))
    return out


def _kerbs_racing_and_crash(b: _Shaper) -> list:
    """Kerbs in a 1.5 g corner (8 Hz vertical and roll bursts of 0.4 s every second); racing:
    corners and straights of random strength (to 2 g) and length, braking into the corners,
    the yaw rate of the speed, kerbs on some corner exits, three seeded sequences; a crash
    pulse: 10 g for 0.1 s."""
    rate, two_pi = b.rate, 2 * math.pi
    acc, om = b.blank(10.0)
    t = np.arange(acc.shape[0]) / rate
    burst = (t % 1.0) < 0.4
    acc[:, 1] = 1.5 * G
    acc[:, 2] = 10.0 * np.sin(two_pi * 8 * t) * burst
    om[:, 0] = 0.8 * np.sin(two_pi * 8 * t) * burst
    om[:, 2] = 1.5 * G / 25.0
    out = [("kerbs in a corner", *b.padded(acc, om))]
    for seed in range(3):
        out.append((f"racing sequence {seed + 1}", *b.padded(*_racing(rate, np.random.default_rng(seed)))))
    acc, om = b.blank(3.0)
    acc[: max(1, int(0.1 * rate)), 0] = -10 * G
    out.append(("crash pulse", *b.padded(acc, om)))
    return out


def _racing(rate: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """60 s of random racing: each segment a straight (accelerate, then brake up to 1.8 g) or
    a corner (up to ±2 g lateral, trail-braking in, accelerating out), edges smoothed over 0.2 s."""
    segments = []
    while sum(d for d, _, _, _ in segments) < 60.0:
        if rng.random() < 0.4:
            segments.append((rng.uniform(1.0, 4.0), 0.0, rng.uniform(0.2, 0.6), 0.0))
            segments.append((rng.uniform(0.8, 2.5), 0.0, -rng.uniform(0.8, 1.8), 0.0))
        else:
            segments.append((rng.uniform(1.0, 5.0), rng.choice([-1, 1]) * rng.uniform(0.8, 2.0),
                             rng.uniform(-0.6, 0.4), float(rng.random() < 0.4)))
    n = int(sum(d for d, _, _, _ in segments) * rate)
    acc, om = np.zeros((n, 3)), np.zeros((n, 3))
    t = np.arange(n) / rate
    i = 0
    for dur, lat, lon, kerb in segments:
        m = min(int(dur * rate), n - i)
        acc[i:i + m, 1], acc[i:i + m, 0] = lat * G, lon * G
        if kerb:
            end = i + m - int(0.5 * rate)
            acc[end:i + m, 2] = 8.0 * np.sin(2 * math.pi * 10 * t[end:i + m])
            om[end:i + m, 0] = 0.5 * np.sin(2 * math.pi * 10 * t[end:i + m] + 0.7)
        i += m
    k = max(1, int(0.2 * rate))
    for a in range(2):
        acc[:, a] = np.convolve(acc[:, a], np.ones(k) / k, mode="same")
    om[:, 2] = acc[:, 1] / 30.0
    return acc, om


def fidelity_drives(washout, rate_hz: float | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Drives a derived map is scored on for fidelity (not safety): two racing sequences and
    a rough road drive (corners to 0.45 g, braking to 0.35 g, vibration), seeds apart from the
    battery's."""
    rate = float(rate_hz or washout.rate_hz)
    out = [(f"racing {seed}", *_racing(rate, np.random.default_rng(100 + seed))) for seed in range(2)]
    rng = np.random.default_rng(200)
    n = int(90 * rate)
    t = np.arange(n) / rate
    acc, om = np.zeros((n, 3)), np.zeros((n, 3))
    # lateral: a sum of slow sines (bends), longitudinal: speed changes; both under 0.4 g
    for f, a, ph in zip(rng.uniform(0.02, 0.15, 6), rng.uniform(0.3, 1.0, 6), rng.uniform(0, 6.3, 6)):
        acc[:, 1] += a * np.sin(2 * math.pi * f * t + ph)
    for f, a, ph in zip(rng.uniform(0.01, 0.08, 4), rng.uniform(0.2, 0.6, 4), rng.uniform(0, 6.3, 4)):
        acc[:, 0] += a * np.sin(2 * math.pi * f * t + ph)
    acc[:, 1] *= 0.45 * G / np.abs(acc[:, 1]).max()
    acc[:, 0] *= 0.35 * G / np.abs(acc[:, 0]).max()
    om[:, 2] = acc[:, 1] / 20.0
    # road roughness and a phone's vibration: 1 m/s² and 0.02 rad/s of white noise
    acc += rng.normal(0, 1.0, (n, 3))
    om += rng.normal(0, 0.02, (n, 3))
    out.append(("road", acc, om))
    return out


def _road_bends(rate: float, rng: np.random.Generator, peak_g: float, seconds: float = 90.0) -> np.ndarray:
    """Lateral and longitudinal acceleration of winding roads: sums of slow sines (bends at
    0.02–0.15 Hz, speed changes at 0.01–0.08 Hz), peaks peak_g and 0.8 peak_g."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    acc = np.zeros((n, 3))
    for axis, (lo, hi, k), share in ((1, (0.02, 0.15, 6), 1.0), (0, (0.01, 0.08, 4), 0.8)):
        for f, a, ph in zip(rng.uniform(lo, hi, k), rng.uniform(0.3, 1.0, k), rng.uniform(0, 2 * math.pi, k)):
            acc[:, axis] += a * np.sin(2 * math.pi * f * t + ph)
        acc[:, axis] *= share * peak_g * G / np.abs(acc[:, axis]).max()
    return acc


def _road_corners(rate: float, rng: np.random.Generator, peak_g: float, seconds: float = 120.0) -> np.ndarray:
    """Corners of a road drive: accelerate on a straight (2–8 s, up to 0.3 g), brake (1–3 s, up to
    0.8 peak_g), hold a corner (2–8 s, 0.3–1 peak_g either way), edges smoothed over 0.6 s."""
    segments = []
    while sum(d for d, _, _ in segments) < seconds:
        segments += [(rng.uniform(2, 8), 0.0, rng.uniform(0.05, 0.3)),
                     (rng.uniform(1, 3), 0.0, -rng.uniform(0.2, 0.8) * peak_g),
                     (rng.uniform(2, 8), rng.choice([-1, 1]) * rng.uniform(0.3, 1.0) * peak_g, 0.0)]
    n = int(sum(d for d, _, _ in segments) * rate)
    acc, i = np.zeros((n, 3)), 0
    for dur, lat, lon in segments:
        m = min(int(dur * rate), n - i)
        acc[i:i + m, 1], acc[i:i + m, 0] = lat * G, lon * G
        i += m
    k = max(1, int(0.6 * rate))
    for a in range(2):
        acc[:, a] = np.convolve(acc[:, a], np.ones(k) / k, mode="same")
    return acc


def _vibration(rng: np.random.Generator, n: int, rate: float, peak_mps2: float, band_hz: tuple) -> np.ndarray:
    """Band-limited noise on three axes with peaks ±peak_mps2 (a car body's and a phone's)."""
    f = np.fft.rfftfreq(n, 1.0 / rate)
    keep = (f > band_hz[0]) & (f < min(band_hz[1], 0.45 * rate))
    out = np.zeros((n, 3))
    if not keep.any():   # a rate too low to carry the band
        return out
    for a in range(3):
        v = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) * keep, n)
        out[:, a] = peak_mps2 * v / np.abs(v).max()
    return out


def ordinary_drives(washout, rate_hz: float | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Ordinary driving, to measure what the adaptive MCA gives up against classical where
    classical needs no help (not safety, not the fidelity score): winding roads and corners of a
    road car at 0.35 and 0.45 g, two seeds each, smooth (a vehicle model's log) and with the
    vibration of a recorded one (4–25 Hz, peaks 3 m/s², gyro noise 0.02 rad/s); yaw rate at 20 m/s.
    Seeds apart from the battery's and the fidelity drives'."""
    rate = float(rate_hz or washout.rate_hz)
    out = []
    for kind, shape in (("winding road", _road_bends), ("road corners", _road_corners)):
        for peak in (0.35, 0.45):
            for seed in range(2):
                acc = shape(rate, np.random.default_rng(300 + seed), peak)
                om = np.zeros_like(acc)
                om[:, 2] = acc[:, 1] / 20.0
                out.append((f"{kind} {peak:g} g {seed}", acc, om))
                rng = np.random.default_rng(400 + seed)
                out.append((f"{kind} {peak:g} g {seed}, vibration",
                            acc + _vibration(rng, len(acc), rate, 3.0, (4.0, 25.0)),
                            om + rng.normal(0.0, 0.02, om.shape)))
    return out
