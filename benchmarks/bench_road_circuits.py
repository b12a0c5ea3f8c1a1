"""Circuits driven continuously at road speed: the adaptive MCA's specific-force RMSE against
classical's, on the laps that classical keeps inside the stroke (docs/algorithm.md, "What it
does not do").

    python benchmarks/bench_road_circuits.py [--tracks FOLDER] [--mu 0.3 0.35 0.4 0.45] [--laps 2]
           [--modes restore release latch] [--hexapod SEED …] [--phone AMPLITUDE] [--decompose]

FOLDER holds closed race lines (`# x_m,y_m` CSVs, e.g. the TUMFTM racetrack database, whose ten
circuits docs/algorithm.md measures; by default the repository's sample_drives/racelines/, two).
Each is driven as a QSS lap (sample_drives/tracklap.py) by a road car (the road drives' pedals
and 90 km/h top speed of tests/road_drives.py) at each grip level, `--laps` laps in a row with no
stop between them. `--phone A` records the laps as a phone would (51 Hz, vibration of A m/s² at
8–20 Hz, gyro noise), as tests/road_drives.py does. `--hexapod SEED …` replaces the shipped
platform by the hexapods of those seeds of the test family (tests/hexapods.py), one after the
other (with more than one, only the summaries are printed). Each mode runs with a map derived
for the platform in that mode (the shipped map where it was derived in it). `--decompose` also
runs each map with its factors held at 1 (its path limits alone) and without its path limits
(its factors alone: no longer the map's guarantee, so the summary shows the largest |e|).

Per lap and mode: whether classical stays inside the stroke and the largest |e| of each (leg
lengths by the tests' independent IK), the ratio adaptive / classical of specific-force RMSE
(mean over x, y, z, computed here from the traces), and the adaptive factor's lowest and mean
value. Then per mode, variant and grip level, over the laps classical keeps inside: the largest
and the mean ratio (the target: at most 1.02), and the adaptive MCA's largest |e| on any lap.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "sample_drives")]

from hexapods import random_hexapod  # noqa: E402  (after the sys.path insertion)
from road_drives import ROAD_CAR, as_phone, excursion, sf_rmse  # noqa: E402
from tracklap import CarLimits, lap_drive  # noqa: E402

from mca_cli.config.loaded_setup import load_setup  # noqa: E402
from mca_cli.core.engine import Engine  # noqa: E402
from mca_cli.io.resample import resample_drive  # noqa: E402


def laps(folder: Path, mus, n_laps: int, rate_hz: float, phone: float) -> dict:
    """{(track, mu): Drive on the MCA grid}."""
    rng = np.random.default_rng(0)
    out = {}
    for path in sorted(folder.glob("*.csv")):
        for mu in mus:
            d = lap_drive(path, CarLimits(mu=mu, **ROAD_CAR), 100.0, laps=n_laps)
            if phone > 0:
                d = as_phone(path.stem, d.time_s, d.accel_mps2, d.omega_radps, rng, rate_hz=51.0,
                             amplitude=phone, band_hz=(8.0, 20.0), gyro_noise=0.01, mca_rate=rate_hz)
            else:
                d = resample_drive(d, rate_hz)
            out[(path.stem, mu)] = d
    return out


def map_for(geo, washout, setup, shipped: bool):
    """The map derived for this geometry in the washout's mode (the shipped map where it is that):
    each mode is measured with the map its battery was run in."""
    if shipped and setup.map.derived_mode == washout.adaptive.mode:
        return setup.map
    from mca_cli.core.map_derivation import derive_map

    smap, d = derive_map(geo, washout)
    print(f"{washout.adaptive.mode:8s} map: trigger {d.trigger:g}, velocity trigger {d.velocity_trigger:g}, "
          f"full {d.full:g}, scale floor {d.scale_floor:.3f}")
    return smap


def variants(smap, decompose: bool) -> dict:
    """{name: map}: the map, and with `decompose` the map's path limits alone (its factors held at
    1) and its factors alone (the washout's own path limits)."""
    out = {"": smap}
    if decompose:
        out["paths alone"] = replace(smap, scale=np.ones_like(smap.scale), filter=np.ones_like(smap.filter))
        out["factor alone"] = replace(smap, tilt_angle_limit_rad=None, tilt_rate_limit_radps=None,
                                      translation_limit_mps2=None, rotation_limit_radps=None)
    return out


def measure(label: str, geo, setup, drives: dict, modes, mus, shipped: bool, per_lap: bool,
            decompose: bool = False) -> None:
    """Each mode's adaptive MCA against classical on the laps, on one platform."""
    washout = setup.washout
    classical = {k: Engine(geo, washout, setup.map, adaptive=False).step_block(d.accel_mps2, d.omega_radps)
                 for k, d in drives.items()}
    for mode in modes:
        t0 = time.perf_counter()
        w = replace(washout, adaptive=replace(washout.adaptive, mode=mode))
        for part, smap in variants(map_for(geo, w, setup, shipped), decompose).items():
            rows = []
            for (track, mu), d in drives.items():
                c = classical[(track, mu)]
                a = Engine(geo, w, smap, adaptive=True).step_block(d.accel_mps2, d.omega_radps)
                e_c, e_a = excursion(geo, c), excursion(geo, a)
                ratio = sf_rmse(a, d.accel_mps2) / sf_rmse(c, d.accel_mps2)
                rows.append((mu, e_c < 1.0, ratio, e_a))
                if per_lap and not part:
                    print(f"{mode:8s} {track:14s} {mu:4.2f} {'inside ' if e_c < 1 else 'OUTSIDE'} |e| classical "
                          f"{e_c:.3f} adaptive {e_a:.3f}  ratio {ratio:.4f}  factor min "
                          f"{a.scale.min():.3f} mean {a.scale.mean():.3f}")
            for mu in mus:
                r = [x[2] for x in rows if x[0] == mu and x[1]]
                e = [x[3] for x in rows if x[0] == mu]
                if r:
                    print(f"{label:10s} {mode:8s} {part:12s} mu {mu:4.2f}: {len(r)} laps inside, ratio largest "
                          f"{max(r):.4f} mean {np.mean(r):.4f}; adaptive largest |e| {max(e):.3f}"
                          + (f", {sum(x >= 1.0 for x in e)} laps outside" if max(e) >= 1.0 else ""))
        print(f"{label:10s} {mode:8s} ({time.perf_counter() - t0:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", type=Path, default=ROOT / "sample_drives" / "racelines")
    ap.add_argument("--mu", type=float, nargs="+", default=[0.3, 0.35, 0.4, 0.45])
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--modes", nargs="+", default=["restore", "release", "latch"])
    ap.add_argument("--hexapod", type=int, nargs="+", default=None, metavar="SEED")
    ap.add_argument("--phone", type=float, default=0.0)
    ap.add_argument("--decompose", action="store_true")
    args = ap.parse_args()
    setup = load_setup()
    drives = laps(args.tracks, args.mu, args.laps, setup.washout.rate_hz, args.phone)
    if args.hexapod is None:
        measure("shipped", setup.geometry, setup, drives, args.modes, args.mu, shipped=True, per_lap=True,
                decompose=args.decompose)
        return
    for seed in args.hexapod:
        geo = random_hexapod(np.random.default_rng(seed))
        print(f"hexapod {seed}: stroke {geo.stroke_m:.3f} m")
        measure(f"seed {seed}", geo, setup, drives, args.modes, args.mu, shipped=False,
                per_lap=len(args.hexapod) == 1, decompose=args.decompose)


if __name__ == "__main__":
    main()
