"""Benchmark of `mca replay --algorithm optimal` (issue 13): wall time and peak memory.

Targets: a 2-minute drive at 100 Hz in at most 20 s, a 10-minute drive in at most 2 minutes,
memory flat in the drive's length. Each length is replayed in its own process (default
outputs, no plots) from the synthetic drive of benchmarks/synthetic.py written at 100 Hz, and
its peak RSS is read from the process's resource usage.

    python benchmarks/bench_optimal.py [--minutes 2 10]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench import run_wall, verdict  # noqa: E402
from synthetic import write_synthetic_csv  # noqa: E402

TARGET_S = {2.0: 20.0, 10.0: 120.0}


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
            wall, rss = run_wall([sys.executable, "-m", "mca_cli", "replay", drive, "--algorithm", "optimal",
                                  "--no-plots", "-q", "--out", tmp / f"out_{minutes:g}"])
            rows.append((minutes, wall, rss))
            target = TARGET_S.get(minutes)
            print(f"{minutes:g} min at 100 Hz: {wall:.1f} s wall, peak RSS {rss} MB"
                  + (f" (target <= {target:g} s: {verdict(wall <= target)})" if target else ""), flush=True)
        if len(rows) > 1:
            (m0, _, r0), (m1, _, r1) = rows[0], rows[-1]
            print(f"peak RSS {m1:g} min / {m0:g} min: {r1 / r0:.2f} (flat memory: close to 1)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
