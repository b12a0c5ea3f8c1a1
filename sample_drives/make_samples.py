"""Regenerate every sample drive in this folder from its sources.

    python sample_drives/make_samples.py [--data DIR]

Without --data everything is regenerated from the repository's own copies: the race lines in
racelines/ and the raw real logs in tests/data/raw/ (each with its source and licence).
--data names a folder of the public source data laid out as real/<log folder>/ and
tracks/<race line>.csv (relative to the repository root unless absolute): the race lines and
licence files are copied from it first, and the real logs read from it.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from mca_cli.io.drive import read_drive, write_drive_csv  # noqa: E402
from mca_cli.config.profile import load_profile  # noqa: E402
from tracklap import CarLimits, qss_lap, read_raceline  # noqa: E402

PROFILES = ROOT / "configs" / "profiles"
LAPS = ("Monza", "Spielberg")
REAL = {
    # sample name: (folder under real/, log file, profile, licence file)
    "comma2k19_highway": ("comma2k19_highway", "imu_derived.csv", "comma2k19_highway.yaml",
                          "LICENSE.comma2k19"),
    "racekeeper_mettet_r8": ("racekeeper_mettet_r8", "sample_output.csv", "racekeeper_mettet_r8.yaml",
                             "LICENSE.rkd-telemetry-extractor"),
    "krp_kart_essay": ("krp_kart_essay", "Logdata Essay mini60 2023-10-31.csv", "krp_kart_essay.yaml",
                       "LICENSE.krp_python_telemetry.md"),
}


def copy(src: Path, dst: Path) -> None:
    """Copy the bytes only (sources may be read-only; the copies stay writable)."""
    dst.unlink(missing_ok=True)
    shutil.copyfile(src, dst)


def extra_columns(name: str, log: Path) -> dict[str, np.ndarray]:
    """Traces kept beside the drive for the physics checks in the tests (readers ignore them)."""
    if name == "comma2k19_highway":
        raw = pd.read_csv(log)
        return {"speed_mps": raw["can_speed_interp_mps"].to_numpy()}
    if name == "racekeeper_mettet_r8":
        raw = pd.read_csv(log)
        return {"speed_mps": raw["speed (m/s)"].to_numpy()}
    raw = pd.read_csv(log, skiprows=list(range(13)) + [14, 15], header=0)
    return {"speed_mps": raw["Speed"].to_numpy() / 3.6, "pos_x_m": raw["PosX"].to_numpy(),
            "pos_y_m": raw["PosY"].to_numpy()}


def summary(path: Path) -> str:
    d = read_drive(path)
    return (f"{path.name}: {d.n} samples, {d.duration_s:.2f} s, {d.mean_rate_hz:.1f} Hz, "
            f"peak |ax| {np.abs(d.accel_mps2[:, 0]).max():.2f}, |ay| {np.abs(d.accel_mps2[:, 1]).max():.2f} m/s²")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=None, help="source data folder (default: the repository's copies)")
    args = parser.parse_args(argv)
    data = None if args.data is None else Path(args.data)
    if data is not None and not data.is_absolute():
        data = (ROOT / data).resolve()
    real = ROOT / "tests" / "data" / "raw" if data is None else data / "real"

    tracks = None if data is None else data / "tracks"
    if tracks is not None and tracks.is_dir():
        for name in LAPS:
            copy(tracks / f"{name}.csv", HERE / "racelines" / f"{name}.csv")
        copy(tracks / "LICENSE.racetrack-database", HERE / "racelines" / "LICENSE.racetrack-database")
    car = CarLimits()
    for name in LAPS:
        line = HERE / "racelines" / f"{name}.csv"
        lap = qss_lap(read_raceline(line), car, source=line.name)
        drive = lap.to_drive(rate_hz=100.0)
        out = HERE / f"{name.lower()}_qss_lap.csv"
        write_drive_csv(drive, out, extra=lap.extra_columns(drive))
        print(summary(out))

    for name, (folder, file, profile, licence) in REAL.items():
        log = real / folder / file
        if not log.is_file():
            print(f"skipped {name}: {log} not found", file=sys.stderr)
            continue
        copy(log.parent / licence, HERE / "licenses" / licence)
        drive = read_drive(log, load_profile(PROFILES / profile))
        extra = extra_columns(name, log)
        assert all(v.size == drive.n for v in extra.values()), name
        out = HERE / f"{name}.csv"
        write_drive_csv(drive, out, extra=extra)
        print(summary(out))
        for note in drive.notes:
            print("   ", note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
