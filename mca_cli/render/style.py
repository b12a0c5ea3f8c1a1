"""How figures are drawn: the plotting commands' --dpi, --title, --display-lowpass-hz and
--zoom-beyond (docs/plots.md). Light on purpose: the command options import it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from mca_cli.errors import InputError

DPI_RANGE = (20, 600)
# every time figure is this wide, its overview axes span this part of it (the legends' column
# is to the right): what the figure's envelope is sized to (overview_columns)
FIGURE_WIDTH_IN = 12.0
AXES_LEFT, AXES_RIGHT = 0.075, 0.84


def _non_negative(option: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value < math.inf:
        raise InputError(None, option, f"expected a finite number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class FigureStyle:
    """How figures are drawn (the plotting commands' options), checked when made."""
    dpi: int = 120                    # --dpi [dots per inch]
    title: str | None = None          # --title: put before each automatic title when given
    lowpass_hz: float = 2.0           # --display-lowpass-hz: display low-pass of noisy signals; 0: off
    zoom_beyond_s: float = 90.0       # --zoom-beyond: drives longer than this get zoom panels
    zoom_width_s: float = 12.0        # each zoom window's width

    def __post_init__(self):
        dpi = self.dpi
        if isinstance(dpi, bool) or not isinstance(dpi, int) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
            raise InputError(None, "--dpi", f"expected a whole number from {DPI_RANGE[0]} to {DPI_RANGE[1]}, "
                                            f"got {dpi!r}")
        title = self.title.strip() if isinstance(self.title, str) else None
        object.__setattr__(self, "title", title or None)
        object.__setattr__(self, "lowpass_hz", _non_negative("--display-lowpass-hz", self.lowpass_hz))
        object.__setattr__(self, "zoom_beyond_s", _non_negative("--zoom-beyond", self.zoom_beyond_s))

    def overview_columns(self) -> int:
        """The overview axes' width in pixels at this dpi (1102 at the default 120 dpi): the
        envelope keeps at least a bucket's min and max per pixel column, as many as can show."""
        return math.ceil(FIGURE_WIDTH_IN * (AXES_RIGHT - AXES_LEFT) * self.dpi)

    def titled(self, automatic: str) -> str:
        """A figure's or a page's title: the user's --title, if any, before the automatic one."""
        return f"{self.title} — {automatic}" if self.title else automatic
