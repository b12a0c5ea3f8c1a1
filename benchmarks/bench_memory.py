"""Peak memory of the commands that replay, against the log's length (issue 19).

Every command streams its drives (read → engine → sinks, commands/pipeline.py), so its peak
RSS should not grow with the log. This writes synthetic 1 kHz logs (benchmarks/synthetic.py)
of the lengths asked for into a temporary folder (removed at the end) and runs each command on
each with the MCA at 1 kHz (--rate-hz 1000: every sample of the log goes through the engine),
measuring the peak RSS of the command's process and its wall time.

    python benchmarks/bench_memory.py                          # compare: 10, 30, 60 min
    python benchmarks/bench_memory.py --minutes 10 30 --commands compare replay study runin tune regress batch

Traces are decimated 10x (--decimate 10) where a command writes them, so that disk speed
does not decide the wall time; that changes nothing of what is held in memory.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench import run_wall
from synthetic import write_synthetic_csv

MCA = [sys.executable, "-m", "mca_cli"]
RATE = ["--rate-hz", "1000"]
TRACES = ["--decimate", "10"]


def command_args(command: str, log: Path, out: Path) -> list:
    """The command line of `command` on one log, writing into out."""
    return {
        "replay": ["replay", log, "--out", out / "r", *RATE, *TRACES, "-q"],
        "compare": ["compare", log, "--out", out / "c", *RATE, *TRACES, "-q"],
        "study": ["study", log, "--out", out / "s", *RATE, "--no-optimal", "-q"],
        "runin": ["runin", log, "--out", out / "latched.yaml", *RATE, "-q"],
        "tune": ["tune", log, "--out", out / "tuned.yaml", *RATE, "-q"],
        "regress": ["regress", log, "--baseline", out / "base.json", "--update", *RATE, "-q"],
        "batch": ["batch", log, "--out", out / "b", "--command", "compare", "-j", "1", *RATE, *TRACES, "-q"],
    }[command]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[10.0, 30.0, 60.0], help="log lengths [min]")
    ap.add_argument("--commands", nargs="+", default=["compare"],
                    choices=["replay", "compare", "study", "runin", "tune", "regress", "batch"])
    a = ap.parse_args()
    print(f"load: {os.getloadavg()[0]:.1f} (1-min average), {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="mca-bench-memory-") as tmp:
        tmp = Path(tmp)
        logs = {}
        for minutes in a.minutes:
            logs[minutes] = tmp / f"{minutes:g}min.csv"
            n = write_synthetic_csv(logs[minutes], minutes * 60.0, 1000.0)
            print(f"{minutes:g} min: {n} samples, {logs[minutes].stat().st_size / 1e6:.0f} MB CSV")
        # the kernel compiled (numba, cached on disk) before anything is measured
        run_wall(MCA + command_args("replay", logs[a.minutes[0]], tmp / "warm") + ["--no-plots"])
        for command in a.commands:
            peaks = []
            for minutes in a.minutes:
                out = tmp / f"{command}-{minutes:g}"
                out.mkdir()
                wall, rss = run_wall(MCA + command_args(command, logs[minutes], out))
                peaks.append(rss)
                print(f"mca {command:8s} {minutes:5g} min: peak RSS {rss:5d} MB, {wall:6.1f} s wall")
                shutil.rmtree(out)
            ratios = ", ".join(f"{m:g} min {p / peaks[0]:.3f}" for m, p in zip(a.minutes[1:], peaks[1:]))
            print(f"mca {command:8s} peak relative to {a.minutes[0]:g} min: {ratios}")


if __name__ == "__main__":
    main()
