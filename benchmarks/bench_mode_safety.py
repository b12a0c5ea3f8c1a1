"""The adaptive modes on hexapods the repository's maps were not derived for: each mode with a
map derived for the platform in that mode, on severe drives and random chains of severe pieces
(docs/algorithm.md, "Measured: the three modes").

    python benchmarks/bench_mode_safety.py [--modes restore release] [--seeds 1 2 3 …] [--chains 8]
           [--tracks FOLDER] [--maps-in MODE]

Platforms: the shipped one (its own map where it was derived in the mode), the same on 0.12 m/s
actuators, three fixed shapes (a wide platform, a 0.12 m-stroke compact rig, a 37° wide-spread
one with 0.74 m/s actuators)
and the random hexapods of the test family (tests/hexapods.py) of the given seeds. Drives: the
severe synthetic drives (tests/hexapods.severe_drives), QSS laps of 1.0–1.75 g on the race lines
of FOLDER, two minutes at 2 g, two Monza laps in a row at 1.3 g, the battery with 6 s of calm
after each manoeuvre, and `--chains` random chains of battery and severe pieces (cut, mirrored,
reordered: tests/hexapods.chained_drive, seed 2). Per platform and mode: the largest |e| and
|v|/v_max by the tests' independent IK; at the end, how many runs left a limit. `--maps-in MODE`
runs every mode with the maps derived in MODE (restore: whether its maps cover the later modes).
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

from hexapods import chained_drive, leg_lengths_independent, random_hexapod, severe_drives  # noqa: E402
from tracklap import CarLimits, lap_drive  # noqa: E402

from mca_cli.config.loaded_setup import load_setup  # noqa: E402
from mca_cli.conventions import G  # noqa: E402
from mca_cli.core.engine import Engine  # noqa: E402
from mca_cli.core.manoeuvres import battery  # noqa: E402
from mca_cli.core.map_derivation import derive_map  # noqa: E402

LAPS = (("Spielberg", 1.75), ("Monza", 1.0), ("Spielberg", 1.6), ("Suzuka", 1.3), ("Hockenheim", 1.5))


def drives(washout, tracks: Path, n_chains: int) -> dict:
    """{name: (accel, omega)} at 100 Hz."""
    out = dict(severe_drives(100.0, seed=7))
    for line, mu in LAPS:
        if (tracks / f"{line}.csv").exists():
            d = lap_drive(tracks / f"{line}.csv", CarLimits(mu=mu), 100.0)
            out[f"{line} {mu:g} g"] = (d.accel_mps2, d.omega_radps)
    n = 120 * 100
    acc = np.zeros((n, 3))
    acc[100:, 0], acc[100:, 1] = -2.0 * G, 2.0 * G
    out["held 2 g braking corner"] = (acc, np.zeros((n, 3)))
    d = lap_drive(ROOT / "sample_drives" / "racelines" / "Monza.csv", CarLimits(mu=1.3), 100.0, laps=2)
    out["Monza 1.3 g, two laps"] = (d.accel_mps2, d.omega_radps)
    alone = battery(washout, chained=False)
    calm = np.zeros((600, 3))
    out["battery with calm gaps"] = (np.concatenate([x for _, a, _ in alone for x in (a, calm)]),
                                     np.concatenate([x for _, _, o in alone for x in (o, calm)]))
    pieces = [(a, o) for _, a, o in alone] + list(severe_drives(100.0, seed=3).values())
    rng = np.random.default_rng(2)
    for k in range(n_chains):
        out[f"random chain {k + 1}"] = chained_drive(rng, pieces)
    return out


def platforms(setup, seeds) -> list:
    """[(name, geometry)]: the shipped one, the same on slow (0.12 m/s) actuators, three fixed
    shapes, the family's seeds."""
    rng = np.random.default_rng(5)
    out = [("shipped", setup.geometry), ("shipped, 0.12 m/s", replace(setup.geometry, max_velocity_mps=0.12))]
    for name, fixed in (("wide", {"stroke": 0.3, "base_radius": 1.0, "platform_ratio": 1.0}),
                        ("compact", {"stroke": 0.12, "base_radius": 0.5, "platform_ratio": 0.6}),
                        ("wide-spread fast", {"base_spread": 37.0, "platform_spread": 37.0, "max_velocity": 0.74})):
        out.append((name, random_hexapod(rng, **fixed)))
    return out + [(f"seed {s}", random_hexapod(np.random.default_rng(s))) for s in seeds]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", nargs="+", default=["restore", "release"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7, 8, 11, 12, 13, 20, 30, 31, 32, 40, 41])
    ap.add_argument("--chains", type=int, default=8)
    ap.add_argument("--tracks", type=Path, default=ROOT / "sample_drives" / "racelines")
    ap.add_argument("--maps-in", choices=["restore", "release", "latch"], default=None,
                    help="derive every map in this mode, whatever mode runs (default: the mode that runs)")
    args = ap.parse_args()
    setup = load_setup()
    runs = drives(setup.washout, args.tracks, args.chains)
    plats = platforms(setup, args.seeds)
    for mode in args.modes:
        washout = replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=mode))
        over = total = 0
        t0 = time.perf_counter()
        derive_in = replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode=args.maps_in or mode))
        for name, geo in plats:
            if name == "shipped" and setup.map.derived_mode == derive_in.adaptive.mode:
                smap, corridor = setup.map, "shipped map"
            else:
                smap, d = derive_map(geo, derive_in)
                corridor = f"trigger {d.trigger:g}, velocity trigger {d.velocity_trigger:g}, floor {d.scale_floor:.3f}"
            worst_e = worst_v = 0.0
            for drive, (acc, om) in runs.items():
                lengths = leg_lengths_independent(geo, Engine(geo, washout, smap, adaptive=True).step_block(acc, om).pose)
                e = float(np.abs(lengths - geo.mid_length_m).max() / (0.5 * geo.stroke_m))
                v = float(np.abs(np.diff(lengths, axis=0)).max() * 100.0 / geo.max_velocity_mps)
                worst_e, worst_v = max(worst_e, e), max(worst_v, v)
                total += 1
                if e > 1.0 or v > 1.0:
                    over += 1
                    print(f"  {mode} {name}: {drive} left a limit, |e| {e:.3f}, |v|/v_max {v:.3f}")
            print(f"{mode:8s} {name:18s} stroke {geo.stroke_m:.3f} m, {corridor}: largest |e| {worst_e:.3f}, "
                  f"|v|/v_max {worst_v:.3f}", flush=True)
        print(f"{mode}: {over} of {total} runs left a limit ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
