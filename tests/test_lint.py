"""The code passes the project's lint (ruff, configured in pyproject.toml): no unused import
or name, no undefined name, none of the likely bugs it knows, a docstring on every public
class and function of the package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ("mca_cli", "tests", "benchmarks", "sample_drives", "tools")


def test_ruff_finds_nothing():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                          *CHECKED], cwd=ROOT, capture_output=True, text=True)
    assert "No module named ruff" not in out.stderr, "ruff is part of the test extras: pip install '.[test]'"
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_reads_the_project_rules(tmp_path):
    """The rules apply: a file with an unused import and an undefined name fails."""
    bad = tmp_path / "bad.py"
    bad.write_text('"""A module."""\n\nimport os\n\n\ndef f():\n    return undefined_name\n')
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                          "--config", str(ROOT / "pyproject.toml"), str(bad)], capture_output=True, text=True)
    assert out.returncode == 1
    assert "F401" in out.stdout and "F821" in out.stdout and "D103" in out.stdout
