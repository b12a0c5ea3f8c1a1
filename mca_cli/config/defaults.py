"""Where the shipped defaults live.

configs/ and maps/ sit at the top of the repository; an installed wheel carries them inside
the package (pyproject maps them to mca_cli/configs and mca_cli/maps).
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]


def shipped_dir(name: str) -> Path:
    """The shipped folder `name` (configs, maps): in the installed package or beside it in a
    checkout."""
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"shipped folder '{name}' is missing from the installation")


def geometry_path() -> Path:
    """The shipped default geometry (configs/geometry.yaml)."""
    return shipped_dir("configs") / "geometry.yaml"


def washout_path() -> Path:
    """The shipped default washout (configs/washout.yaml)."""
    return shipped_dir("configs") / "washout.yaml"


def map_path() -> Path:
    """The shipped default scale map (maps/default.yaml)."""
    return shipped_dir("maps") / "default.yaml"


def cost_path() -> Path:
    """The shipped cue cost (configs/cost.yaml)."""
    return shipped_dir("configs") / "cost.yaml"


def tune_space_path() -> Path:
    """The shipped tune space (configs/tune_space.yaml)."""
    return shipped_dir("configs") / "tune_space.yaml"
