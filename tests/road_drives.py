"""Road drives recorded as a phone would, for property tests of the adaptive MCA's sensitivity
(docs/algorithm.md, "Release"): race lines under road-car limits, the real comma2k19 highway log
and a synthetic town-and-country drive, each logged at 50–100 Hz with vibration of several
amplitudes and spectra and gyro noise, then put on the MCA grid as a replay reads a log.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from hexapods import leg_lengths_independent
from mca_cli.commands.pipeline import run
from mca_cli.io.drive import Drive, read_drive
from mca_cli.io.resample import resample_drive
from noisy_road import noisy_road_arrays
from tracklap import CarLimits, lap_drive

ROOT = Path(__file__).resolve().parents[1]
GRAVITY = 9.80665
ROAD_CAR = dict(accel_max_mps2=2.5, brake_max_mps2=4.0, v_max_mps=25.0)   # 90 km/h, gentle pedals


def vibration(rng, n, rate_hz, amplitude, band_hz):
    """Band-limited noise on three axes, peaks ±amplitude [m/s²]."""
    f = np.fft.rfftfreq(n, 1.0 / rate_hz)
    keep = (f > band_hz[0]) & (f < band_hz[1])
    out = np.empty((n, 3))
    for a in range(3):
        v = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) * keep, n)
        out[:, a] = amplitude * v / np.abs(v).max()
    return out


def as_phone(name, t, acc, om, rng, *, rate_hz, amplitude, band_hz, gyro_noise, mca_rate):
    """The drive as a phone logs it (its own rate, vibration, gyro noise), read onto the MCA grid."""
    tp = np.arange(0.0, t[-1], 1.0 / rate_hz)
    a = np.column_stack([np.interp(tp, t, acc[:, i]) for i in range(3)])
    o = np.column_stack([np.interp(tp, t, om[:, i]) for i in range(3)])
    a += vibration(rng, tp.size, rate_hz, amplitude, band_hz)
    o += rng.normal(0.0, gyro_noise, o.shape)
    return resample_drive(Drive(tp, a, o, name), mca_rate)


@lru_cache(maxsize=4)
def road_drives(mca_rate: float, seed: int = 0) -> dict[str, Drive]:
    """{name: Drive on the MCA grid} (built once per rate and seed; the drives are read-only)."""
    rng = np.random.default_rng(seed)
    sources = []
    for line, mu in (("Monza", 0.3), ("Spielberg", 0.25)):
        lap = lap_drive(ROOT / "sample_drives" / "racelines" / f"{line}.csv", CarLimits(mu=mu, **ROAD_CAR), 100.0)
        sources.append((f"{line} at road speed ({mu:g} g)", lap.time_s, lap.accel_mps2, lap.omega_radps))
    hw = read_drive(ROOT / "sample_drives" / "comma2k19_highway.csv")
    sources.append(("comma2k19 highway (real)", hw.time_s, hw.accel_mps2, hw.omega_radps))
    t, a, o = noisy_road_arrays(400.0, 100.0, 0.0, seed=seed + 3)
    for f in (0.5, 0.7):   # its hard events at road-car strength
        sources.append((f"town and country x{f:g}", t, f * a, f * o))
    out = {}
    for name, t, a, o in sources:
        for rate, amp, band, gyro in ((51.0, 1.0, (8.0, 20.0), 0.01), (50.0, 3.0, (5.0, 15.0), 0.03),
                                      (100.0, 4.0, (10.0, 40.0), 0.02)):
            key = f"{name}, {rate:g} Hz, vibration {amp:g} m/s² {band[0]:g}-{band[1]:g} Hz"
            out[key] = as_phone(key, t, a, o, rng, rate_hz=rate, amplitude=amp, band_hz=band, gyro_noise=gyro,
                                mca_rate=mca_rate)
    return out


def sf_rmse(block, accel_mps2) -> float:
    """Specific-force RMSE [m/s²], mean over x, y, z, written out here: f = a + (0, 0, g)."""
    veh = accel_mps2 + np.array([0.0, 0.0, GRAVITY])
    return float(np.mean(np.sqrt(np.mean((block.sim_f_mps2 - veh) ** 2, axis=0))))


def excursion(geo, block) -> float:
    """The largest |e| of the pose's legs (independent IK)."""
    lengths = leg_lengths_independent(geo, block.pose)
    return float(np.abs(lengths - geo.mid_length_m).max() / (0.5 * geo.stroke_m))


def judge(setup, drives: dict[str, Drive]) -> list[dict]:
    """Per drive: classical and adaptive (the setup's own settings) side by side: whether
    classical stays inside the stroke, the adaptive/classical ratio of specific-force RMSE, the
    adaptive factor's lowest value and the largest |e| of each, all by the computations here."""
    rows = []
    for name, d in drives.items():
        c, a = run(setup, d, adaptive=False), run(setup, d, adaptive=True)
        e_c, e_a = excursion(setup.geometry, c.block), excursion(setup.geometry, a.block)
        rows.append({"drive": name, "inside": e_c < 1.0, "e_classical": e_c, "e_adaptive": e_a,
                     "ratio": sf_rmse(a.block, d.accel_mps2) / sf_rmse(c.block, d.accel_mps2),
                     "scale_min": float(a.block.scale.min())})
    return rows
