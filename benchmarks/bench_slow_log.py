"""Peak memory of `mca replay` of a slow log: 1 Hz for 40 hours (144 001 rows, about 6 MB of
CSV), streamed onto the 100 Hz grid (14.4 million samples), and with --rate-hz 300.

The target (docs/errors.md): at most 600 MB. Each run is a fresh process; its peak RSS is
read from getrusage of the child. Run:

    python benchmarks/bench_slow_log.py [--mca PATH_TO_MCA ...]

Several --mca executables (e.g. two installations of two revisions) are measured side by
side, alternating, in one run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HOURS = 40.0
RATE_HZ = 1.0


def write_slow_log(path: Path, hours: float = HOURS, rate_hz: float = RATE_HZ, seed: int = 0) -> int:
    """A drive of `hours` at `rate_hz`: slow manoeuvres (sums of sines, under 0.5 g and 0.5
    rad/s) with sensor noise; time in seconds with 3 decimals. Returns the rows."""
    rng = np.random.default_rng(seed)
    n = int(hours * 3600 * rate_hz) + 1
    t = np.arange(n) / rate_hz
    cols = [t]
    for scale in (2.0, 2.0, 0.5, 0.05, 0.05, 0.3):
        f = rng.uniform(0.001, 0.05, 3)
        cols.append(scale * sum(np.sin(2 * np.pi * fi * t + rng.uniform(0, 6)) for fi in f) / 3
                    + 0.05 * scale * rng.standard_normal(n))
    data = np.column_stack(cols)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("time,ax,ay,az,wx,wy,wz\n")
        np.savetxt(fh, data, fmt=["%.3f"] + ["%.5g"] * 6, delimiter=",")
    return n


def measure(mca: str, log: Path, out: Path, extra: list[str]) -> tuple[float, float, int]:
    """Peak RSS of one replay, in a child that measures its own child (so that the maximum
    of earlier runs does not carry over)."""
    code = ("import resource,subprocess,sys,time;t=time.perf_counter();c=subprocess.call(sys.argv[1:],"
            "stdout=subprocess.DEVNULL);print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss/1024,"
            "time.perf_counter()-t,c)")
    shutil.rmtree(out, ignore_errors=True)
    got = subprocess.run([sys.executable, "-c", code, mca, "replay", str(log), "--out", str(out), "--no-plots",
                          "--no-html", *extra], capture_output=True, text=True, check=True).stdout.split()
    return float(got[0]), float(got[1]), int(got[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mca", action="append", help="mca executables to compare (default: this environment's)")
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    mcas = args.mca or [str(Path(sys.executable).parent / "mca")]
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "slow_1hz_40h.csv"
        rows = write_slow_log(log)
        print(f"log: {rows} rows at {RATE_HZ:g} Hz ({HOURS:g} h), {log.stat().st_size / 1e6:.1f} MB; "
              f"load: {os.getloadavg()[0]:.2f}", flush=True)
        for extra in ([], ["--rate-hz", "300"]):
            for _ in range(args.repeat):
                for mca in mcas:
                    rss, wall, code = measure(mca, log, Path(tmp) / "out", extra)
                    print(f"{' '.join(extra) or 'default 100 Hz':>16}  {mca}: peak RSS {rss:7.0f} MB, "
                          f"{wall:6.1f} s, exit {code}", flush=True)


if __name__ == "__main__":
    main()
