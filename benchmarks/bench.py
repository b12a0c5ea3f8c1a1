"""Throughput, end-to-end time, start-up and streaming memory of mca (issue 6).

    python benchmarks/bench.py                 # ~2-3 min on 2 cores; 1 h vs 3 h memory
    python benchmarks/bench.py --long-hours 10 # the 10-hour memory run (a 4.7 GB CSV in a temp dir)

All figures are measured in this one run on the same synthetic 1 kHz drive
(benchmarks/synthetic.py). The ratios of issue 6 are taken against tests/reference.py, which we
read as its "straightforward per-sample Python loop of the same algorithm": numpy, one sample
at a time, the filters as state-space systems stepped by a linear solve (the tests hold the
compiled kernel to it to 1e-9). It is not the fastest Python: the kernel's own source run by
the interpreter, a scalar loop written for the compiler, is ~8x faster, and the same ratios
against it are printed beside, with whether the targets would be met. Both slow loops are
timed on the drive's first samples (--reference-samples, --plain-samples), best of 3 like
every path, and their rates extrapolated, as the output says.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the reference loop

import reference
from mca_cli.conventions import BLOCK_SAMPLES
from mca_cli.core.engine import Engine, empty_block, run_drive
from mca_cli.config.loaded_setup import load_setup
from synthetic import synthetic_motion, write_synthetic_csv

RATE = 1000.0
MCA = [sys.executable, "-m", "mca_cli"]


def bare_leg_lengths(poses: np.ndarray, base: np.ndarray, plat: np.ndarray, h0: float) -> np.ndarray:
    """A plain, decent numpy inverse kinematics: R by broadcasting, one matmul, a norm."""
    cf, sf = np.cos(poses[:, 3]), np.sin(poses[:, 3])
    ct, st = np.cos(poses[:, 4]), np.sin(poses[:, 4])
    cp, sp = np.cos(poses[:, 5]), np.sin(poses[:, 5])
    r = np.empty((poses.shape[0], 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -st, ct * sf, ct * cf
    legs = r @ plat.T                                   # (n, 3, 6)
    legs += (poses[:, :3] + [0.0, 0.0, h0])[:, :, None]
    legs -= base.T[None]
    return np.sqrt(np.einsum("nij,nij->nj", legs, legs))


def streamed(engine: Engine, acc: np.ndarray, om: np.ndarray) -> float:
    """The engine over the drive in blocks into one reused buffer (as `mca replay` runs it)."""
    buf = empty_block(BLOCK_SAMPLES)
    t0 = time.perf_counter()
    for a in range(0, acc.shape[0], BLOCK_SAMPLES):
        engine.step_block(acc[a:a + BLOCK_SAMPLES], om[a:a + BLOCK_SAMPLES], out=buf)
    return time.perf_counter() - t0


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def best_of(k, fn):
    return min(fn() for _ in range(k))


def run_wall(args, env=None) -> tuple[float, int]:
    """Wall time [s] and peak RSS [MB] of `args`, run from a small wrapper process, so that the
    RSS is not the benchmark's own (a forked child starts with its parent's pages counted)."""
    wrapper = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
               "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", wrapper, *map(str, args)], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))} failed: {out.stderr}")
    return wall, int(out.stdout.split()[-1]) // 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="drive length of the throughput runs")
    ap.add_argument("--reference-samples", type=int, default=5_000)
    ap.add_argument("--plain-samples", type=int, default=20_000)
    ap.add_argument("--long-hours", type=float, default=3.0, help="second streaming-memory run (10 for the issue's case)")
    ap.add_argument("--skip-memory", action="store_true")
    a = ap.parse_args()

    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.processor())
    print(f"machine: {os.cpu_count()} cores, {cpu}, Python {platform.python_version()}")
    setup = load_setup(rate_hz=RATE)
    n = int(a.hours * 3600 * RATE)
    m = synthetic_motion(0, n, RATE)
    acc, om = np.ascontiguousarray(m[:, 1:4]), np.ascontiguousarray(m[:, 4:7])
    del m
    mk = lambda adaptive, k=None: Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive, kernel_name=k)  # noqa: E731
    mk(True).step_block(acc[:10], om[:10])  # load the compiled kernel (cached on disk)

    # every path best of 3, the slow loops included (noise only ever adds time)
    q = a.reference_samples
    ref_block, _ = reference.replay(setup.geometry, setup.washout, setup.map, acc[:q], om[:q], adaptive=True)
    ref_ns = best_of(3, lambda: timed(lambda: reference.replay(setup.geometry, setup.washout, setup.map, acc[:q],
                                                                 om[:q], adaptive=True))) / q * 1e9
    fast_block = mk(True).step_block(acc[:q], om[:q])
    agree = max(float(np.abs(getattr(fast_block, f) - getattr(ref_block, f)).max()) for f in
                ("pose", "lengths_m", "velocities_mps", "scale", "filter_factor", "sim_f_mps2", "sim_w_radps"))
    p = a.plain_samples
    plain_ns = best_of(3, lambda: timed(lambda: mk(True, "plain").step_block(acc[:p], om[:p]))) / p * 1e9
    t_ad = best_of(3, lambda: streamed(mk(True), acc, om))
    t_cl = best_of(3, lambda: streamed(mk(False), acc, om))
    t0 = time.perf_counter()
    res = run_drive(mk(True), np.arange(n) / RATE, acc, om)
    t_whole = time.perf_counter() - t0
    poses = res.block.pose.copy()
    res = acc = om = None   # free the drive (the lambdas above are done with it)
    g = setup.geometry
    t_ik = best_of(3, lambda: (lambda t: (bare_leg_lengths(poses, g.base_joints_m, g.platform_joints_m, g.neutral_height_m), time.perf_counter() - t)[1])(time.perf_counter()))

    rows = [("reference loop (numpy per sample), adaptive (%d samples)" % q, ref_ns),
            ("kernel source interpreted, adaptive (%d samples)" % p, plain_ns),
            ("compiled, adaptive latch, streamed blocks", t_ad / n * 1e9),
            ("compiled, classical, streamed blocks", t_cl / n * 1e9),
            ("compiled, adaptive, run_drive (whole arrays kept)", t_whole / n * 1e9),
            ("bare vectorised numpy IK (leg lengths only)", t_ik / n * 1e9)]
    print(f"\nthroughput on a {a.hours:g} h 1 kHz synthetic drive ({n} samples):")
    for name, ns in rows:
        print(f"  {name:52s} {1e9 / ns / 1e6:8.3f} M samples/s  ({ns:9.1f} ns/sample)")
    ad_ns, cl_ns = t_ad / n * 1e9, t_cl / n * 1e9
    print(f"  compiled vs reference on the first {q} samples: max |difference| {agree:.1e} (tests: <= 1e-9)")
    print(f"  ratio reference / compiled adaptive           {ref_ns / ad_ns:7.0f}x   target >= 300x: "
          f"{verdict(ref_ns / ad_ns >= 300)}")
    print(f"  ratio interpreted kernel / compiled adaptive  {plain_ns / ad_ns:7.0f}x   against this loop: "
          f"{verdict(plain_ns / ad_ns >= 300)}")
    print(f"  compiled classical / compiled adaptive time   {cl_ns / ad_ns:7.2f}    target <= 1 (classical at least "
          f"as fast): {verdict(cl_ns <= ad_ns)}")
    print(f"  ratio compiled adaptive / bare IK             {t_ad / t_ik:7.2f}x   target <= 4x: {verdict(t_ad <= 4 * t_ik)}")
    poses = None

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        short = tmp / "short.csv"
        write_synthetic_csv(short, 20.0, RATE)
        t_help, _ = run_wall(MCA + ["--help"])
        cold_env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "numba-cold"))
        t_cold, _ = run_wall(MCA + ["replay", short, "--out", tmp / "o", "-q"], env=cold_env)
        t_warm, _ = run_wall(MCA + ["replay", short, "--out", tmp / "o", "-q"], env=cold_env)
        print(f"\nstart-up: mca --help {t_help:.2f} s; mca replay of a 20 s drive: first run {t_cold:.2f} s "
              f"(numba compiles), then {t_warm:.2f} s (cached)")

        ten = tmp / "ten_minutes.csv"
        n10 = write_synthetic_csv(ten, 600.0, RATE)
        t_e2e, rss = run_wall(MCA + ["replay", ten, "--algorithm", "adaptive", "--rate-hz", "1000", "--out", tmp / "e2e", "-q"])
        ref_600k, plain_600k = ref_ns * 1e-9 * n10, plain_ns * 1e-9 * n10
        print(f"\nend to end: mca replay --algorithm adaptive of a 10-min 1 kHz CSV ({n10} samples, default outputs: "
              f"{', '.join(sorted(p.name for p in (tmp / 'e2e').iterdir()))}): {t_e2e:.2f} s wall, {rss} MB peak")
        print(f"  computation alone for {n10} samples (extrapolated from the rates above): reference loop "
              f"{ref_600k:.0f} s, interpreted kernel {plain_600k:.0f} s")
        print(f"  ratio reference computation / end to end          {ref_600k / t_e2e:5.0f}x   target >= 30x: "
              f"{verdict(ref_600k >= 30 * t_e2e)}")
        print(f"  ratio interpreted-kernel computation / end to end {plain_600k / t_e2e:5.0f}x   against this loop: "
              f"{verdict(plain_600k >= 30 * t_e2e)}")

        if not a.skip_memory:
            print("\nstreaming memory (mca replay --algorithm adaptive of a 1 kHz log, plot included, peak RSS of a process):")
            print("  MCA at 1 kHz (--rate-hz 1000, traces decimated 10x) | at the default 100 Hz (the log box-averaged)")
            for hours in (1.0, a.long_hours):
                path = tmp / f"{hours:g}h.csv"
                k = write_synthetic_csv(path, hours * 3600, RATE)
                base = MCA + ["replay", path, "--algorithm", "adaptive", "-q"]
                wall, rss = run_wall(base + ["--rate-hz", "1000", "--decimate", "10", "--out", tmp / f"m{hours:g}"])
                wall_d, rss_d = run_wall(base + ["--out", tmp / f"d{hours:g}"])
                print(f"  {hours:5.1f} h ({k} samples, {path.stat().st_size / 1e9:.2f} GB CSV): {rss} MB, {wall:.1f} s"
                      f" | {rss_d} MB, {wall_d:.1f} s")
                path.unlink()


if __name__ == "__main__":
    main()
