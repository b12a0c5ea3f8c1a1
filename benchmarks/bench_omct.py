"""`mca omct` wall time: the full ten-test run of the default setup as a user runs it (a fresh
process: imports, the compiled engine from numba's cache, the Bode plot), best of 3.

    python benchmarks/bench_omct.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 10.0


def main() -> None:
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(4):  # the first run may compile and cache the kernel
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mca_cli", "omct", "--out", str(Path(tmp) / f"o{i}"), "--quiet"],
                           check=True)
            times.append(time.perf_counter() - start)
    best = min(times[1:])
    print(f"mca omct (classical and adaptive, ten tests, twelve frequencies): best of 3 {best:.2f} s "
          f"(first run {times[0]:.2f} s); target <= {TARGET_S:g} s: {'met' if best <= TARGET_S else 'NOT met'}")


if __name__ == "__main__":
    main()
