"""Record mca_cli/core/kernel_signatures.py again: the steps numba compiles for the kernel and the
argument types the loop calls them with, from a compile of the kernel in a fresh process and an
empty cache (mca_cli/core/kernel_steps.record_calls).

    python tools/record_kernel_signatures.py

Run it after a change of the types a step of the kernel is called with;
tests/test_kernel_steps.py says when.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "mca_cli" / "core" / "kernel_signatures.py"


def main() -> None:
    """Compile the kernel in a fresh process and cache, and write what it compiled."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache,
                   PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
        code = "from mca_cli.core import kernel_steps as k; print(repr(k.record_calls()))"
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    calls = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    lines = "".join(f"    {c!r},\n".replace("'", '"') for c in calls)
    TARGET.write_text(
        '"""Recorded by `python tools/record_kernel_signatures.py` from a compile of the kernel: every\n'
        "step numba compiles for it, in the order it compiles them, as (depth, module, function, the\n"
        "argument types the loop calls it with: kernel_steps.numba_type). Depth 1: called by the loop\n"
        'itself. Not to be edited by hand."""\n\n'
        f"CALLS = (\n{lines})\n")
    print(f"{TARGET.relative_to(ROOT)}: {len(calls)} calls recorded")


if __name__ == "__main__":
    main()
