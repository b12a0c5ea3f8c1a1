"""Markdown tables of every report (report.md, comparison.md, study.md, summary.md, omct.md,
workspace.md, regress): one cell formatter and one table builder, so that a number, a time
and a missing value look the same in all of them (docs/conventions.md, report.md)."""

from __future__ import annotations

import math
from typing import Callable, Iterable, Sequence

MISSING = "–"   # a value that is missing or undefined (None, or not a finite number)
DEG_PER_RAD = 180.0 / math.pi


def cell(value, decimals: int | None = 3, *, scale: float = 1.0, unit: str = "", significant: int | None = None) -> str:
    """One table cell: `value` × `scale` with `decimals` decimals (None: a whole number or text
    as it is; `significant`: that many significant digits instead), then " unit" if given.
    None or a non-finite number: MISSING."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return MISSING
    if decimals is None and significant is None:
        text = str(value)
    else:
        x = value * scale if scale != 1.0 else value
        if not math.isfinite(x):
            return MISSING
        spec = f".{significant}g" if significant is not None else f".{decimals}f"
        text = format(x, spec)
    return f"{text} {unit}" if unit else text


def seconds(t: float | None, decimals: int = 2) -> str:
    """A time: "12.34 s", or MISSING."""
    return cell(t, decimals, unit="s")


def degrees(rad: float | None, decimals: int = 2) -> str:
    """Radians (or rad/s) shown in degrees (deg/s), no unit."""
    return cell(rad, decimals, scale=DEG_PER_RAD)


def row(cells: Iterable) -> str:
    """One Markdown table row; an empty cell stays one space wide ("| | a |")."""
    return "|" + "|".join(f" {c} " if str(c) else " " for c in cells) + "|"


def table(header: Sequence[str], rows: Iterable[Sequence], align: str | Sequence[str] | None = None) -> list[str]:
    """A Markdown table as lines: the header row, the rule (`align`: one of "l", "r" per column,
    or one letter for all; default left), then the rows, each cells already formatted."""
    n = len(header)
    aligns = [align] * n if isinstance(align, str) or align is None else list(align)
    rule = "|" + "|".join("---:" if a == "r" else "---" for a in aligns) + "|"
    return [row(header), rule, *(row(r) for r in rows)]


def formatter(decimals: int | None = 3, **options) -> Callable[[object], str]:
    """`cell` with these settings, for a table's column spec: formatter(2), formatter(None)."""
    return lambda value: cell(value, decimals, **options)
