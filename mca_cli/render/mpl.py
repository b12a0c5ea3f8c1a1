"""matplotlib for every figure: imported inside the functions only, so that the CLI starts
fast; any format matplotlib writes is chosen by the file suffix."""

from __future__ import annotations

from pathlib import Path

COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
# one colour per algorithm in every figure that sets algorithms side by side (Figure 5, omct.png):
# classical red, adaptive blue, mpc green, optimal pink
ALGORITHM_COLOURS = {"classical": "#d62728", "adaptive": "#1f77b4", "mpc": "#2ca02c", "optimal": "#CC79A7"}


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed), imported when a figure is drawn."""
    import matplotlib

    matplotlib.use("Agg")
    # every text drawn as written: a title or a drive's file name with two $ in it is not
    # matplotlib's maths notation, which refused '$x^$' and drew '$a$' as an italic a
    matplotlib.rcParams["text.parse_math"] = False
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 120) -> None:
    """Write `fig` to `path` in the format of its suffix at `dpi`."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    # PNG: zlib level 1 instead of 6 encodes ~0.1 s faster (lossless either way; the file is
    # ~1.5x larger)
    kw = {"pil_kwargs": {"compress_level": 1}} if fmt == "png" else {}
    fig.savefig(path, dpi=dpi, format=fmt, **kw)
