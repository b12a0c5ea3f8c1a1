"""The compiled kernel of this tree against the kernel of a git revision, side by side in one run.

    python benchmarks/bench_kernel_ab.py --against REV [--rounds 7] [--minutes 10]

A change may not slow the kernel by more than 5 %. The revision's package is exported with
`git archive` into a temporary folder; each round runs one timing process per tree, in
alternating order, each timing the adaptive and the classical engine streamed over the same
synthetic drive at 1 kHz (benchmarks/synthetic.py), best of 3 after a warm-up, in CPU time
(the kernel runs in one thread; on a shared machine the wall clock also counts the time the
process waited for a core). The ratio printed is the median over the rounds of new / old ns
per sample: below 1.05 is within the limit. Alternating the trees spreads the machine's other
load over both.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run in a fresh interpreter with the tree under test first on sys.path; it imports only
# what every revision since the engine's block interface has (Engine.step_block).
TIMER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1]); sys.path.insert(1, sys.argv[2])
import numpy as np
from synthetic import synthetic_motion
from mca_cli.core.engine import Engine, empty_block
try:
    from mca_cli.conventions import BLOCK_SAMPLES
except ImportError:
    from mca_cli.core.engine import BLOCK_SAMPLES
try:
    from mca_cli.config.loaded_setup import load_setup
except ImportError:
    from mca_cli.config.setup import load_setup
setup = load_setup()
n = int(float(sys.argv[3]) * 60 * 1000)
m = synthetic_motion(0, n, 1000.0)
acc, om = np.ascontiguousarray(m[:, 1:4]), np.ascontiguousarray(m[:, 4:7])
out = {}
for name, adaptive in (("adaptive", True), ("classical", False)):
    make = lambda: Engine(setup.geometry, setup.washout, setup.map, adaptive=adaptive)
    make().step_block(acc[:10], om[:10])
    best = float("inf")
    for _ in range(3):
        eng, buf = make(), empty_block(BLOCK_SAMPLES)
        t0 = time.process_time()
        for a in range(0, n, BLOCK_SAMPLES):
            eng.step_block(acc[a:a + BLOCK_SAMPLES], om[a:a + BLOCK_SAMPLES], out=buf)
        best = min(best, time.process_time() - t0)
    out[name] = best / n * 1e9
print(json.dumps(out))
"""


def export(rev: str, into: Path) -> Path:
    """The package of `rev` (mca_cli/, configs/ and maps/) unpacked into `into`; returns the tree's root."""
    archive = into / "rev.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev, "mca_cli", "configs", "maps"], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def time_tree(tree: Path, minutes: float) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", TIMER, str(tree), str(ROOT / "benchmarks"), str(minutes)],
                         capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"timing {tree} failed: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, help="git revision of the kernel to compare with")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--minutes", type=float, default=10.0, help="synthetic drive length at 1 kHz")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mca-bench-ab-") as tmp:
        old = export(a.against, Path(tmp))
        ratios: dict[str, list[float]] = {"adaptive": [], "classical": []}
        for r in range(a.rounds):
            order = [("new", ROOT), ("old", old)]
            times = dict((name, time_tree(tree, a.minutes)) for name, tree in (order if r % 2 == 0 else order[::-1]))
            for k in ratios:
                ratios[k].append(times["new"][k] / times["old"][k])
            print(f"round {r + 1}: " + ", ".join(f"{k} new {times['new'][k]:.1f} / old {times['old'][k]:.1f} ns"
                                                 for k in ratios), flush=True)
        for k, v in ratios.items():
            med = statistics.median(v)
            print(f"{k}: median new/old {med:.3f} over {len(v)} rounds (min {min(v):.3f}, max {max(v):.3f}): "
                  f"{'within' if med <= 1.05 else 'NOT within'} 5 %")


if __name__ == "__main__":
    main()
