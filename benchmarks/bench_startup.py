"""The first command's wait, a second command's compile, and the end-to-end ratio, in one run.

    python benchmarks/bench_startup.py [--fresh-venv] [--rounds 3] [--drive sample_drives/comma2k19_highway.csv]
                                       [--reference-samples 5000]

Prints, each measured here side by side, with the machine's load before and after:
- a cold `mca replay` of a sample drive (default outputs, an empty numba cache: the compiled
  loops are compiled) against the same command warm (loaded from the cache), in pairs: each
  round a cold run in a new empty cache, then the best of two warm runs in it; the ratio of
  each round and their median, target <= 4x. Wall time (what the user waits), and the CPU
  time of the command with every process it started (the compile and plot processes); the
  cold run's output files against the warm run's, byte for byte;
- `mca compare` of the drive after it: the files of the numba cache before and after (a compile
  writes one), target: nothing compiled;
- `mca replay` of a 10-minute 1 kHz synthetic log with every default output, at the default
  MCA rate and at 1 kHz, against the naive loop's computation (tests/reference.py, timed on the
  log's first samples and extrapolated to the samples the replay computes): target >= 30x;
  beside it the floor, a process that only starts Python, imports numpy, numba and pyarrow and
  parses the log once: what any replay of that log pays before its first sample.

--fresh-venv: the commands run from a new virtual environment made here with `python -m venv`
and the project installed into it as the README says (`pip install .`), from a folder outside
the source tree; without it, from this interpreter (`python -m mca_cli`).

--compile-against REV: instead, the kernel's compile alone (CPU time of `engine.kernel()` in
a fresh process with an empty numba cache, numba imported before the clock starts), this tree
against git revision REV, alternating over --rounds rounds.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import resource
import statistics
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


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


class Runner:
    """Runs `mca` (from this interpreter or a fresh virtual environment) and times it."""

    def __init__(self, mca: list[str], cwd: Path, python: str = sys.executable):
        self.mca, self.cwd, self.python = mca, cwd, python

    def floor(self, log: Path, env) -> tuple[float, float]:
        """(wall, CPU) of a process of this interpreter that imports numpy, numba and pyarrow
        and parses the log once, nothing else: what any replay of it pays before a sample."""
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([self.python, "-c", FLOOR, str(log)], env=env, check=True, cwd=self.cwd)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    def run(self, args, env) -> tuple[float, float]:
        """(wall, CPU) seconds of one command, its child processes included."""
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([*self.mca, *map(str, args)], env=env, check=True, stdout=subprocess.DEVNULL, cwd=self.cwd)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


FLOOR = """
import sys
import numpy, pyarrow.csv
from mca_cli.core.jit import import_numba
import_numba()
pyarrow.csv.read_csv(sys.argv[1])
"""


def fresh_venv(tmp: Path) -> Runner:
    venv = tmp / "venv"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = subprocess.run([str(venv / "bin" / "pip"), "install", "--quiet", str(ROOT)], capture_output=True, text=True)
    if pip.returncode != 0:
        raise SystemExit(f"pip install failed: {pip.stderr.strip()[-2000:]}")
    print(f"fresh virtual environment: python -m venv, pip install . ({time.perf_counter() - t0:.0f} s)")
    return Runner([str(venv / "bin" / "mca")], tmp, str(venv / "bin" / "python"))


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


def first_command(mca: Runner, drive: Path, tmp: Path, rounds: int) -> Path:
    """Cold against warm replays in pairs; returns the last round's (warm) numba cache."""
    ratios = []
    for r in range(rounds):
        cache = tmp / f"numba{r}"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
        cold = mca.run(["replay", drive, "--out", tmp / f"cold{r}", "-q"], env)
        warm = min(mca.run(["replay", drive, "--out", tmp / f"warm{r}-{i}", "-q"], env) for i in range(2))
        ratios.append(cold[0] / warm[0])
        differ = [f.name for f in sorted((tmp / f"cold{r}").iterdir())
                  if not filecmp.cmp(f, tmp / f"warm{r}-0" / f.name, shallow=False)]
        print(f"round {r + 1}: cold {cold[0]:.2f} s wall ({cold[1]:.2f} s CPU), warm {warm[0]:.2f} s "
              f"({warm[1]:.2f} s CPU): {ratios[-1]:.2f}x; outputs cold against warm: "
              f"{'byte-identical' if not differ else 'DIFFER: ' + ', '.join(differ)}", flush=True)
    print(f"mca replay {drive.name}, default outputs, cold / warm: median {statistics.median(ratios):.2f}x "
          f"over {rounds} rounds (min {min(ratios):.2f}, max {max(ratios):.2f}); target <= 4x")
    return cache


def end_to_end(mca: Runner, env, tmp: Path, reference_samples: int) -> None:
    ten = tmp / "ten_minutes.csv"
    n = write_synthetic_csv(ten, 600.0, 1000.0)
    for label, rate, extra in (("the default 100 Hz", 100.0, []), ("1 kHz", 1000.0, ["--rate-hz", "1000"])):
        runs = [mca.run(["replay", ten, "--out", tmp / f"e2e{rate:g}-{i}", "-q", *extra], env) for i in range(2)]
        t_e2e, cpu = min(runs)
        per = reference_seconds_per_sample(rate, reference_samples)
        computed = int(n * rate / 1000.0)
        naive = per * computed
        print(f"mca replay of a 10-min 1 kHz log ({n} rows), every default output, MCA at {label} "
              f"({computed} samples): {t_e2e:.2f} s wall ({cpu:.2f} s CPU); the naive loop's computation "
              f"{naive:.1f} s ({per * 1e6:.0f} us/sample on {reference_samples}): {naive / t_e2e:.1f}x "
              f"(target >= 30x)", flush=True)
        floor_wall, floor_cpu = min(mca.floor(ten, env) for _ in range(3))
        print(f"  the floor (Python started, numpy, numba and pyarrow imported, the log parsed once, nothing "
              f"else; best of 3): {floor_wall:.2f} s wall ({floor_cpu:.2f} s CPU): the naive loop / the floor "
              f"{naive / floor_wall:.1f}x; 30x asks for the whole command in {naive / 30:.2f} s", flush=True)


COMPILE = r"""
import sys, time
sys.path.insert(0, sys.argv[1])
try:
    from mca_cli.core.jit import import_numba
    import_numba()
except ImportError:
    import numba
from mca_cli.core import engine
t0 = time.process_time()
engine.kernel("fast")
print(time.process_time() - t0)
"""


def compile_against(rev: str, rounds: int) -> None:
    """The kernel's compile, this tree against `rev` (bench_kernel_ab.export), alternating."""
    from bench_kernel_ab import export

    with tempfile.TemporaryDirectory(prefix="mca-bench-compile-") as tmp:
        old = export(rev, Path(tmp))
        times: dict[str, list[float]] = {"new": [], "old": []}
        for r in range(rounds):
            order = [("new", ROOT), ("old", old)]
            for name, tree in order if r % 2 == 0 else order[::-1]:
                env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / f"numba-{name}-{r}"))
                out = subprocess.run([sys.executable, "-c", COMPILE, str(tree)], env=env, check=True,
                                     capture_output=True, text=True)
                times[name].append(float(out.stdout.strip().splitlines()[-1]))
            print(f"round {r + 1}: compile CPU new {times['new'][-1]:.2f} s, old {times['old'][-1]:.2f} s", flush=True)
        med = {k: statistics.median(v) for k, v in times.items()}
        print(f"the kernel's compile, median CPU over {rounds} rounds: new {med['new']:.2f} s, old {med['old']:.2f} s "
              f"({med['new'] / med['old']:.2f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drive", type=Path, default=ROOT / "sample_drives" / "comma2k19_highway.csv")
    ap.add_argument("--reference-samples", type=int, default=5_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--fresh-venv", action="store_true")
    ap.add_argument("--compile-against", metavar="REV")
    a = ap.parse_args()
    print(f"load before: {load()} ({os.cpu_count()} cores)")
    if a.compile_against:
        compile_against(a.compile_against, a.rounds)
        print(f"load after: {load()}")
        return
    with tempfile.TemporaryDirectory(prefix="mca-bench-startup-") as tmp:
        tmp = Path(tmp)
        mca = fresh_venv(tmp) if a.fresh_venv else Runner([sys.executable, "-m", "mca_cli"], ROOT)
        drive = a.drive.resolve()
        cache = first_command(mca, drive, tmp, a.rounds)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
        before = cache_files(cache)
        t_cmp = mca.run(["compare", drive, "--out", tmp / "compare", "-q"], env)[0]
        after = cache_files(cache)
        print(f"mca compare after it: {t_cmp:.2f} s; numba cache files {len(before)} before, {len(after)} after, "
              f"{'unchanged: compiled nothing' if after == before else 'CHANGED: it compiled'}")
        print(f"load: {load()}")
        end_to_end(mca, env, tmp, a.reference_samples)
    print(f"load after: {load()}")


if __name__ == "__main__":
    main()
