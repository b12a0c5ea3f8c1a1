"""How the tests run `mca` as a user does: the installed console script beside this
interpreter, else `python -m mca_cli`."""

from __future__ import annotations

import sys
from pathlib import Path


def mca_command() -> list[str]:
    """The command line that starts `mca` (a list to extend with its arguments)."""
    exe = Path(sys.executable).parent / "mca"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "mca_cli"]
