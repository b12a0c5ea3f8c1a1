"""Synthetic drives for benchmarks and tests: band-limited random vehicle motion.

A sum of sines with random frequencies (0.02–2 Hz) and phases per channel plus white noise,
amplitudes of ordinary driving (±3–4 m/s² longitudinal and lateral, ±0.1–0.3 rad/s), so the
adaptive unit latches partway. Generated in pieces, so a 10-hour 1 kHz log can be written
without holding it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

AMPLITUDE = np.array([2.0, 2.0, 0.4, 0.06, 0.06, 0.15])  # per sine: ax ay az [m/s²], wx wy wz [rad/s]
NOISE = np.array([0.3, 0.3, 0.2, 0.02, 0.02, 0.02])
N_SINES = 4


def synthetic_motion(start: int, n: int, rate_hz: float, seed: int = 0) -> np.ndarray:
    """Samples start … start+n−1 of the synthetic drive → (n, 7): time, ax ay az, wx wy wz."""
    rng = np.random.default_rng(seed)
    freq = rng.uniform(0.02, 2.0, (N_SINES, 6))
    phase = rng.uniform(0, 2 * np.pi, (N_SINES, 6))
    t = (start + np.arange(n)) / rate_hz
    out = np.empty((n, 7))
    out[:, 0] = t
    noise = np.random.default_rng([seed, start]).standard_normal((n, 6)) * NOISE
    for c in range(6):
        out[:, 1 + c] = AMPLITUDE[c] * np.sin(2 * np.pi * freq[:, c][None, :] * t[:, None] + phase[:, c]).sum(axis=1)
    out[:, 1:] += noise
    return out


def write_synthetic_csv(path: Path, duration_s: float, rate_hz: float = 1000.0, seed: int = 0,
                        chunk: int = 1_000_000) -> int:
    """The synthetic drive in the default CSV form; returns the number of samples."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    n = int(round(duration_s * rate_hz))
    names = ["time", "ax", "ay", "az", "wx", "wy", "wz"]
    schema = pa.schema([(c, pa.float64()) for c in names])
    with pacsv.CSVWriter(path, schema, write_options=pacsv.WriteOptions(quoting_style="none")) as w:
        for start in range(0, n, chunk):
            m = min(chunk, n - start)
            data = synthetic_motion(start, m, rate_hz, seed)
            data[:, 0] = np.round(data[:, 0], 6)
            w.write_table(pa.table({c: data[:, i] for i, c in enumerate(names)}, schema=schema))
    return n
