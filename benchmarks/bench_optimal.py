"""Benchmark of `mca replay --algorithm optimal` (issue 13): wall time, CPU time and peak memory.

Targets: a 2-minute drive at 100 Hz in at most 20 s, a 10-minute drive in at most 2 minutes,
memory flat in the drive's length. Each length is replayed in its own process (default
outputs, no plots) from the synthetic drive of benchmarks/synthetic.py written at 100 Hz; its
CPU time (user + system) and peak RSS are read from the process's resource usage. On a shared
machine the wall time grows with the load and the CPU time much less: the targets are judged
on the wall time, the CPU time is printed beside it, and the load average before each run.

    python benchmarks/bench_optimal.py [--minutes 2 10]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench import verdict
from synthetic import write_synthetic_csv

TARGET_S = {2.0: 20.0, 10.0: 120.0}


def run_timed(args) -> tuple[float, float, int]:
    """Wall time [s], CPU time (user + system of the child) [s] and peak RSS [MB] of `args`, run
    from a small wrapper process, so that neither is the benchmark's own."""
    wrapper = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
               "stdout=subprocess.DEVNULL); r = resource.getrusage(resource.RUSAGE_CHILDREN); "
               "print(r.ru_utime + r.ru_stime, r.ru_maxrss)")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", wrapper, *map(str, args)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))} failed: {out.stderr}")
    cpu, rss = out.stdout.split()[-2:]
    return wall, float(cpu), int(rss) // 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[2.0, 10.0])
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mca-bench-optimal-"))
    try:
        rows = []
        for minutes in a.minutes:
            drive = tmp / f"synthetic_{minutes:g}min.csv"
            write_synthetic_csv(drive, minutes * 60.0, rate_hz=100.0)
            load = os.getloadavg()[0]
            wall, cpu, rss = run_timed([sys.executable, "-m", "mca_cli", "replay", drive, "--algorithm", "optimal",
                                        "--no-plots", "-q", "--out", tmp / f"out_{minutes:g}"])
            rows.append((minutes, wall, rss))
            target = TARGET_S.get(minutes)
            print(f"{minutes:g} min at 100 Hz: {wall:.1f} s wall, {cpu:.1f} s CPU, peak RSS {rss} MB, "
                  f"load average before {load:.1f} on {os.cpu_count()} cores"
                  + (f" (target <= {target:g} s: {verdict(wall <= target)})" if target else ""), flush=True)
        if len(rows) > 1:
            (m0, _, r0), (m1, _, r1) = rows[0], rows[-1]
            print(f"peak RSS {m1:g} min / {m0:g} min: {r1 / r0:.2f} (flat memory: close to 1)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
