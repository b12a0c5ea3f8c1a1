"""The first command's wait, a second command's compile, and the end-to-end ratio, in one run.

    python benchmarks/bench_startup.py [--drive sample_drives/comma2k19_highway.csv] [--reference-samples 5000]

Prints, each measured here side by side, with the machine's load before and after:
- a cold `mca replay` of a sample drive (default outputs, an empty numba cache: the compiled
  loops are compiled) against the same command warm (loaded from the cache): target <= 4x;
- `mca compare` of the drive after it: the files of the numba cache before and after (a compile
  writes one), target: nothing compiled;
- `mca replay` of a 10-minute 1 kHz synthetic log with every default output, at the default
  MCA rate and at 1 kHz, against the naive loop's computation (tests/reference.py, timed on the
  log's first samples and extrapolated to the samples the replay computes): target >= 30x at 1 kHz.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the reference loop

import reference  # noqa: E402
from synthetic import synthetic_motion, write_synthetic_csv  # noqa: E402

MCA = [sys.executable, "-m", "mca_cli"]


def wall(args, env) -> float:
    t0 = time.perf_counter()
    subprocess.run([*map(str, args)], env=env, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0


def cache_files(folder: Path) -> dict[str, float]:
    return {str(p.relative_to(folder)): p.stat().st_mtime for p in folder.rglob("*") if p.is_file()}


def reference_seconds_per_sample(rate_hz: float, samples: int) -> float:
    """The naive loop's time per sample of the adaptive MCA at rate_hz, best of 3."""
    from mca_cli.config.loaded_setup import load_setup

    setup = load_setup(rate_hz=rate_hz)
    m = synthetic_motion(0, samples, rate_hz)
    acc, om = np.ascontiguousarray(m[:, 1:4]), np.ascontiguousarray(m[:, 4:7])
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        reference.replay(setup.geometry, setup.washout, setup.map, acc, om, adaptive=True)
        best = min(best, time.perf_counter() - t0)
    return best / samples


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drive", type=Path, default=ROOT / "sample_drives" / "comma2k19_highway.csv")
    ap.add_argument("--reference-samples", type=int, default=5_000)
    a = ap.parse_args()
    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory(prefix="mca-bench-startup-") as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "numba"))
        cold = wall(MCA + ["replay", a.drive, "--out", tmp / "cold", "-q"], env)
        warm = min(wall(MCA + ["replay", a.drive, "--out", tmp / f"warm{i}", "-q"], env) for i in range(2))
        print(f"mca replay {a.drive.name}, default outputs: cold {cold:.2f} s (compiles), warm {warm:.2f} s: "
              f"{cold / warm:.2f}x (target <= 4x)")
        before = cache_files(tmp / "numba")
        t_cmp = wall(MCA + ["compare", a.drive, "--out", tmp / "compare", "-q"], env)
        after = cache_files(tmp / "numba")
        print(f"mca compare after it: {t_cmp:.2f} s; numba cache files {len(before)} before, {len(after)} after, "
              f"{'unchanged: compiled nothing' if after == before else 'CHANGED: it compiled'}")

        ten = tmp / "ten_minutes.csv"
        n = write_synthetic_csv(ten, 600.0, 1000.0)
        for label, rate, extra in (("the default 100 Hz", 100.0, []), ("1 kHz", 1000.0, ["--rate-hz", "1000"])):
            t_e2e = min(wall(MCA + ["replay", ten, "--out", tmp / f"e2e{i}", "-q", *extra], env) for i in range(2))
            per = reference_seconds_per_sample(rate, a.reference_samples)
            computed = int(n * rate / 1000.0)
            naive = per * computed
            print(f"mca replay of a 10-min 1 kHz log ({n} rows), every default output, MCA at {label} "
                  f"({computed} samples): {t_e2e:.2f} s; the naive loop's computation {naive:.1f} s "
                  f"({per * 1e6:.0f} us/sample on {a.reference_samples}): {naive / t_e2e:.1f}x")
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
