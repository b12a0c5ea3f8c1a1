"""A smartphone-like road log for the plot tests: minutes of ordinary driving at 51 Hz with the
phone's ±10 m/s² vibration on every accelerometer axis (and gyro noise), and a few hard
manoeuvres, in the default form (time, ax, ay, az [m/s², gravity excluded], wx, wy, wz [rad/s]).

Generated, not committed: `write_noisy_road_log(path)` writes it in about a second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def noisy_road_arrays(duration_s: float = 600.0, rate_hz: float = 51.0, vibration_mps2: float = 10.0,
                      seed: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """time (n,) [s], accel (n, 3) [m/s²], omega (n, 3) [rad/s] of a plausible road drive.

    The manoeuvres are smooth bumps (raised cosines) of longitudinal and lateral acceleration,
    mostly gentle (±1–3 m/s²), with a hard stop and a fast bend every few minutes; the yaw rate
    follows the lateral acceleration at the drive's speed. The vibration is band-limited noise
    (8–20 Hz) scaled so that its peaks reach ±vibration_mps2.
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz)) + 1
    t = np.arange(n) / rate_hz
    acc = np.zeros((n, 3))
    om = np.zeros((n, 3))
    speed = 14.0 + 6.0 * np.sin(2 * np.pi * t / 180.0)   # [m/s], 29–72 km/h

    def bump(centre, width, height):
        x = (t - centre) / width
        return np.where(np.abs(x) < 1.0, 0.5 * height * (1.0 + np.cos(np.pi * x)), 0.0)

    k = 0.0
    while k < duration_s - 10.0:
        k += rng.uniform(4.0, 12.0)
        hard = rng.random() < 0.06
        ax = rng.choice([-1.0, 1.0]) * (rng.uniform(5.0, 7.5) if hard else rng.uniform(0.5, 2.5))
        acc[:, 0] += bump(k, rng.uniform(1.5, 4.0), ax)
        ay = rng.choice([-1.0, 1.0]) * (rng.uniform(5.0, 7.0) if hard else rng.uniform(0.5, 3.0))
        acc[:, 1] += bump(k + rng.uniform(-2.0, 2.0), rng.uniform(2.0, 5.0), ay)
    om[:, 2] = acc[:, 1] / speed
    # road vibration: white noise band-passed 8–20 Hz in the frequency domain, peaks ±vibration
    spec_f = np.fft.rfftfreq(n, 1.0 / rate_hz)
    band = (spec_f > 8.0) & (spec_f < 20.0)
    for axis in range(3):
        spec = np.fft.rfft(rng.standard_normal(n))
        vib = np.fft.irfft(spec * band, n)
        acc[:, axis] += vibration_mps2 * vib / np.abs(vib).max()
    om += rng.normal(0.0, 0.03, (n, 3))   # gyro noise [rad/s]
    return t, acc, om


def write_noisy_road_log(path: Path, duration_s: float = 600.0, rate_hz: float = 51.0,
                         vibration_mps2: float = 10.0, seed: int = 16) -> Path:
    t, acc, om = noisy_road_arrays(duration_s, rate_hz, vibration_mps2, seed)
    data = np.column_stack([t, acc, om])
    np.savetxt(path, data, delimiter=",", fmt="%.6g", header="time,ax,ay,az,wx,wy,wz", comments="")
    return Path(path)
