"""How figures are drawn: the plotting commands' --dpi, --title, --display-lowpass-hz and
--zoom-beyond (docs/plots.md). Light on purpose: the command options import it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FigureStyle:
    """How figures are drawn (the plotting commands' options)."""
    dpi: int = 120
    title: str | None = None          # put before each automatic title when given
    lowpass_hz: float = 2.0           # display low-pass of noisy signals; 0: off
    zoom_beyond_s: float = 90.0       # drives longer than this get zoom panels
    zoom_width_s: float = 12.0        # each zoom window's width

    def titled(self, automatic: str) -> str:
        """A figure's or a page's title: the user's --title, if any, before the automatic one."""
        return f"{self.title} — {automatic}" if self.title else automatic
