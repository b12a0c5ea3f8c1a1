"""Throughput of `mca batch` on a local Dask cluster against the local process pool (issue 15).

    python benchmarks/bench_cluster.py [--copies 4] [--workers 2] [--rounds 3]

The sample drives, each copied `--copies` times, are replayed (adaptive, plots on, the
defaults) by `mca batch --jobs W` and by `mca batch --scheduler tcp://…` on a scheduler and W
single-threaded worker processes started here on 127.0.0.1, in alternation, `--rounds` times
each; then once with `--scheduler local` (its start-up included). Every run's summary.csv is
checked equal to the first one's. Wall times, so quote them with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MCA = [str(Path(sys.executable).parent / "mca")]


def timed(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([*MCA, *args], check=True, capture_output=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--copies", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mca-bench-cluster-"))
    procs = []
    try:
        drives = tmp / "drives"
        drives.mkdir()
        for src in sorted((ROOT / "sample_drives").glob("*.csv")):
            for k in range(a.copies):
                shutil.copy(src, drives / f"{src.stem}-{k}.csv")
        n = len(list(drives.glob("*.csv")))
        sched_file = tmp / "scheduler.json"
        log = open(tmp / "cluster.log", "wb")
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                       "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=log, stderr=log))
        while not sched_file.exists():
            time.sleep(0.1)
        time.sleep(0.3)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(a.workers):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads",
                                           "1", "--no-dashboard", "--host", "127.0.0.1"], stdout=log, stderr=log))
        from distributed import Client

        with Client(address) as c:
            c.wait_for_workers(a.workers, timeout=120)
        timed(["batch", str(drives), "--out", str(tmp / "warm"), "-q", "--scheduler", address])  # kernels warm
        times: dict[str, list[float]] = {"pool": [], "cluster": []}
        for r in range(a.rounds):
            times["pool"].append(timed(["batch", str(drives), "--out", str(tmp / f"pool{r}"), "-q", "-j", str(a.workers)]))
            times["cluster"].append(timed(["batch", str(drives), "--out", str(tmp / f"cluster{r}"), "-q",
                                           "--scheduler", address]))
        local_s = timed(["batch", str(drives), "--out", str(tmp / "local"), "-q", "--scheduler", "local"])
        ref = (tmp / "pool0" / "summary.csv").read_text()
        outs = [f"pool{r}" for r in range(a.rounds)] + [f"cluster{r}" for r in range(a.rounds)] + ["local", "warm"]
        assert all((tmp / o / "summary.csv").read_text() == ref for o in outs), "summaries differ"
        print(f"{n} drives, {a.workers} local processes vs a scheduler and {a.workers} one-thread workers, "
              f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end")
        for name, ts in times.items():
            print(f"  {name:8s} " + "  ".join(f"{t:6.2f}" for t in ts) + f"  s   best {min(ts):.2f} s = "
                  f"{n / min(ts):.2f} drives/s")
        print(f"  --scheduler local (cluster start-up included): {local_s:.2f} s")
        print(f"  cluster / pool, best of {a.rounds}: {min(times['cluster']) / min(times['pool']):.2f}; "
              "every summary.csv identical")
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
