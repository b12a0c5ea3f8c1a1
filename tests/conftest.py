"""Development tools the tests use live beside the package, not in it: the synthetic drives in
benchmarks/ and the lap model in sample_drives/ (the reference loop is tests/reference.py)."""

import sys
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
for folder in ("benchmarks", "sample_drives"):
    if str(_ROOT / folder) not in sys.path:
        sys.path.insert(0, str(_ROOT / folder))
