"""Model-predictive cueing against the adaptive MCA and the optimal bound, on racetrack laps and
road drives generated from race lines (docs/mpc.md, "Measured").

    python benchmarks/bench_mpc.py --tracks DIR [--seconds 60] [--previews 0,1,3]
                                   [--variant KEY=VALUE[,KEY=VALUE...]]... [NAME ...]

DIR holds race-line CSVs (sample_drives/tracklap.py's format); NAME picks some of them (default:
all). For each line: the QSS lap of a sports car ("race") and of a road car with 5–20 Hz road
vibration ("road"), the first --seconds of each. Per drive: the cue cost per second of drive
(docs/fidelity.md) of the worst-case tuned classical (the baseline), the adaptive MCA, mpc at
each preview and the optimal bound; each one's share of the achievable gain
(C_baseline − C) / (C_baseline − C_optimal); the violating samples (exact IK); mpc's fallbacks,
its step time and its real-time factor (drive duration ÷ the controller's wall time, and ÷ its
CPU time: the machine's load shows as their ratio). Each --variant adds mpc rows at every
preview with those keys of the washout's `mpc` section changed (e.g. the prediction before the
level filter: `--variant prediction_level_filter=false,prediction_decay_s=1`), so a change is
measured side by side with the defaults in one run. State the load (`uptime`) with the numbers.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "sample_drives"))

from tracklap import CarLimits, lap_drive  # noqa: E402  (after the sys.path insertion)

from mca_cli.commands.pipeline import run, run_algorithm  # noqa: E402  (after the sys.path insertion)
from mca_cli.commands.tune import worst_case_tune  # noqa: E402  (after the sys.path insertion)
from mca_cli.config.loaded_setup import load_setup, with_preview  # noqa: E402  (after the sys.path insertion)
from mca_cli.conventions import specific_force  # noqa: E402  (after the sys.path insertion)
from mca_cli.core.cue_cost import cue_cost  # noqa: E402  (after the sys.path insertion)
from mca_cli.io.drive import Drive  # noqa: E402  (after the sys.path insertion)

ROAD = CarLimits(mu=0.35, accel_max_mps2=2.0, brake_max_mps2=3.0, v_max_mps=25.0)


def drives(line: Path, seconds: float):
    for kind, car in (("race", CarLimits()), ("road", ROAD)):
        lap = lap_drive(line, car)
        n = min(int(seconds * 100), lap.time_s.size)
        acc = lap.accel_mps2[:n].copy()
        if kind == "road":   # road texture and engine: 5–20 Hz noise, 0.3 m/s² per axis
            from scipy.signal import butter, sosfiltfilt
            noise = np.random.default_rng(8).standard_normal((n, 3))
            acc += 0.3 * sosfiltfilt(butter(4, [5, 20], "bandpass", fs=100, output="sos"), noise, axis=0) / 0.35
        yield kind, Drive(lap.time_s[:n], acc, lap.omega_radps[:n], f"{line.stem}-{kind}")


def violations(block, geo) -> int:
    bad = ((block.lengths_m > geo.max_length_m) | (block.lengths_m < geo.min_length_m)
           | (np.abs(block.velocities_mps) > geo.max_velocity_mps)).any(axis=1)
    return int(bad.sum())


def parse_variant(text: str) -> dict:
    """'key=value,key=value' → the mpc section's changes (true/false, else numbers)."""
    out = {}
    for item in text.split(","):
        key, _, value = item.partition("=")
        v = value.strip().lower()
        out[key.strip()] = (v == "true") if v in ("true", "false") else float(v)
    return out


def measure(setup, d: Drive, previews, variants=()):
    veh_f = specific_force(d.accel_mps2)
    def cost(b):
        return cue_cost(veh_f, d.omega_radps, b.sim_f_mps2, b.sim_w_radps, setup.cost).per_second
    tuned = worst_case_tune(setup, [d])
    out = {"baseline": run(replace(setup, washout=tuned.washout, latched=None), d, adaptive=False, start=(1.0, 1.0)),
           "adaptive": run(setup, d, adaptive=True, start=(1.0, 1.0)), "optimal": run_algorithm(setup, d, "optimal")}
    extra = {}
    for p in previews:
        for label, changes in [("", {}), *variants]:
            wash = with_preview(setup.washout, p, None)
            s = replace(setup, washout=replace(wash, mpc=replace(wash.mpc, **changes)))
            cpu = time.process_time()
            key = f"mpc {p:g} s{label}"
            out[key] = r = run_algorithm(s, d, "mpc")
            extra[key] = (r.solver, time.process_time() - cpu)
    c = {k: cost(r.block) for k, r in out.items()}
    gain = c["baseline"] - c["optimal"]
    rows = []
    for k, r in out.items():
        info = extra.get(k)
        rtf = "" if info is None else (f"{info[0]['real_time_factor']:.2f} (cpu {d.time_s[-1] / info[1]:.2f}), "
                                       f"{info[0]['fallbacks']}/{info[0]['steps']} fallbacks, "
                                       f"step median {info[0]['step_time_ms']['median']:.1f} ms")
        rows.append(f"  {k:12s} cost {c[k]:9.1f}  share {(c['baseline'] - c[k]) / gain:6.0%}  "
                    f"violating {violations(r.block, setup.geometry)}  {rtf}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*")
    ap.add_argument("--tracks", type=Path, required=True)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--previews", default="0,1,3")
    ap.add_argument("--geometry", type=Path, default=None)
    ap.add_argument("--variant", action="append", default=[], help="KEY=VALUE[,KEY=VALUE...] of the mpc section")
    a = ap.parse_args()
    variants = [(f" [{v}]", parse_variant(v)) for v in a.variant]
    setup = load_setup(a.geometry)
    previews = [float(p) for p in a.previews.split(",")]
    lines = sorted(a.tracks.glob("*.csv"))
    lines = [p for p in lines if not a.names or p.stem in a.names]
    for line in lines:
        for _kind, d in drives(line, a.seconds):
            print(f"{d.source} ({d.time_s[-1]:.0f} s, {setup.geometry.name})", flush=True)
            for row in measure(setup, d, previews, variants):
                print(row, flush=True)


if __name__ == "__main__":
    main()
