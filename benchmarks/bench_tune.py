"""The full tuning measured (docs/tuning.md): `mca tune` on a training set of generated racetrack
and road drives, scored on held-out drives of the same kinds, against the uniform worst-case
tuning; and the adaptive MCA against classical on a real road log that classical keeps inside.

    python benchmarks/bench_tune.py --tracks FOLDER [--evaluations 400] [--jobs 2]
           [--adaptive-evaluations 40] [--real sample_drives/comma2k19_highway.csv]

FOLDER holds closed race lines (`# x_m,y_m` CSVs, e.g. the TUMFTM racetrack database; the
repository's sample_drives/racelines/ has two). Drives: QSS laps (sample_drives/tracklap.py)
at several grip levels on the race lines, road laps (0.4–0.5 g, road speeds) and a road
drive of random corners and stops; none of them is a sample drive. Prints the ratios of the
done criteria: tuned / uniform cue cost on training (≤ 0.85) and held out (≤ 0.9), the
violations, and the adaptive MCA's loss against classical on the real road drive (≤ 2 %).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "sample_drives")]

from tracklap import CarLimits, lap_drive  # noqa: E402

from mca_cli.io.drive import Drive  # noqa: E402

RATE = 100.0
RACING = CarLimits()                                   # the lap model's sports car, mu set per lap
ROAD = dict(accel_max_mps2=2.0, brake_max_mps2=3.5, v_max_mps=27.0)


def road_drive(seed: int, duration_s: float = 180.0) -> Drive:
    """Ordinary road driving: corners (1–4 m/s²) and stops (1–5 m/s²) as raised-cosine bumps at
    8–25 m/s, yaw rate from the lateral acceleration, 0.2 m/s² of road noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * RATE)) / RATE
    acc, om = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    speed = 16.0 + 8.0 * np.sin(2 * np.pi * t / 150.0 + rng.uniform(0, 6.3))
    k = 2.0
    while k < duration_s - 6.0:
        for axis, lo, hi in ((0, 1.0, 5.0), (1, 1.0, 4.0)):
            width = rng.uniform(1.5, 4.0)
            x = (t - k - rng.uniform(-1.0, 1.0)) / width
            acc[:, axis] += rng.choice([-1, 1]) * rng.uniform(lo, hi) * np.where(
                np.abs(x) < 1, 0.5 * (1 + np.cos(np.pi * x)), 0.0)
        k += rng.uniform(4.0, 10.0)
    om[:, 2] = acc[:, 1] / speed
    acc += rng.normal(0.0, 0.2, acc.shape)
    return Drive(t, acc, om, f"road-drive-{seed}.csv")


def drive_sets(tracks: Path) -> tuple[list[Drive], list[Drive]]:
    """(training, held out): laps on different race lines and grips, road laps, road drives."""
    lines = sorted(p for p in tracks.glob("*.csv") if p.stem not in ("Monza", "Spielberg"))   # the samples' circuits
    if len(lines) < 6:
        raise SystemExit(f"{tracks}: expected at least 6 race lines other than Monza and Spielberg")
    grips = (1.0, 1.3, 1.6)
    train, held = [], []
    for i, line in enumerate(lines[:6]):
        target = train if i % 2 == 0 else held
        lap = lap_drive(line, CarLimits(mu=grips[(i // 2) % 3]), RATE)
        target.append(Drive(lap.time_s, lap.accel_mps2, lap.omega_radps, f"{line.stem}-{grips[(i // 2) % 3]:g}g.csv"))
    for i, line in enumerate(lines[6:8] or lines[:2]):
        mu = 0.4 + 0.1 * i
        lap = lap_drive(line, CarLimits(mu=mu, **ROAD), RATE)
        (train if i == 0 else held).append(Drive(lap.time_s, lap.accel_mps2, lap.omega_radps,
                                                 f"{line.stem}-road-{mu:g}g.csv"))
    train.append(road_drive(101))
    held.append(road_drive(202))
    return train, held


def write(folder: Path, drives: list[Drive]) -> list[Path]:
    out = []
    for d in drives:
        path = folder / d.source
        np.savetxt(path, np.column_stack([d.time_s, d.accel_mps2, d.omega_radps]), delimiter=",", fmt="%.9g",
                   header="time,ax,ay,az,wx,wy,wz", comments="")
        out.append(path)
    return out


def real_road(real: Path, profile: Path | None, washout: Path | None, smap: Path | None) -> dict:
    """Classical and adaptive on a real road log: cue cost and f RMSE, the adaptive MCA's loss."""
    from mca_cli.analysis.drive_score import score_drive
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.config.profile import as_profile
    from mca_cli.io.stream import load_drive

    setup = load_setup(washout=washout, smap=smap)
    d = load_drive(real, as_profile(profile), setup.washout.rate_hz)
    c, a = (score_drive(setup.geometry, setup.washout, setup.map, d, setup.cost, adaptive=x) for x in (False, True))
    return {"classical_inside": c.feasible, "classical_max_e": c.max_excursion, "adaptive_scale_final": a.scale_final,
            "cost_loss": a.cost / c.cost - 1.0, "rmse_loss": a.sf_rmse_mps2 / c.sf_rmse_mps2 - 1.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tracks", type=Path, default=ROOT / "sample_drives" / "racelines")
    ap.add_argument("--evaluations", type=int, default=400)
    ap.add_argument("--adaptive-evaluations", type=int, default=0, help="also tune adaptive (0: not)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count())
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--real", type=Path, default=ROOT / "sample_drives" / "comma2k19_highway.csv")
    ap.add_argument("--profile", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None, help="keep the tunings' outputs here")
    args = ap.parse_args()
    from mca_cli.commands.tune import TuneOptions, tune

    print(f"load: {os.getloadavg()[0]:.1f} (1 min), {os.cpu_count()} cores", flush=True)
    train, held_out = drive_sets(args.tracks)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        out = args.out or folder / "out"
        tf, hf = write(folder, train), write(folder, held_out)
        print("training:", ", ".join(d.source for d in train), "\nheld out:", ", ".join(d.source for d in held_out))
        for algorithm, budget in (("classical", args.evaluations), ("adaptive", args.adaptive_evaluations)):
            if not budget:
                continue
            t0 = time.perf_counter()
            o = tune(tf, out / algorithm / "washout.yaml", holdout=hf,
                     options=TuneOptions(algorithm, evaluations=budget, seed=args.seed, jobs=args.jobs))
            r = o.result
            tr, ho = r["training"], r["holdout"]
            viol = {k: sum(t["after"][f"{x}_violation_samples"] for x in ("length", "velocity"))
                    for k, t in (("training", tr["totals"]), ("held out", ho["totals"]))}
            print(f"\n{algorithm}: {r['search']['evaluations']} evaluations in {time.perf_counter() - t0:.0f} s; "
                  f"uniform factor {r['uniform_factor']:.4f}")
            print(f"  training: tuned / uniform cue cost {tr['cost_ratio_to_uniform']:.3f}, violating samples "
                  f"{viol['training']}")
            print(f"  held out: tuned / uniform cue cost {ho['cost_ratio_to_uniform']:.3f}, violating samples "
                  f"{viol['held out']}, left the limits on: {', '.join(ho['left_stroke']) or 'none'}")
            print(f"  at a bound: {', '.join(r['at_bound']) or 'none'}")
            if algorithm == "adaptive":
                w = out / algorithm / "washout.yaml"
                rr = real_road(args.real, args.profile, w, w.with_name("washout.map.yaml"))
                print(f"  real road ({args.real.name}), tuned adaptive vs classical: {rr}")
        rr = real_road(args.real, args.profile, None, None)
        print(f"\nreal road ({args.real.name}), shipped washout and map, adaptive vs classical: {rr}")


if __name__ == "__main__":
    main()
