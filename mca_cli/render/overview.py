"""The streamed reducer behind every time figure: a drive of any length, block by block, into
what the figure draws — a min/max envelope of the whole drive (the overview), the events and
the full-resolution rows of the zoom windows around them, and the display low-passed copies of
the noisy columns. Memory: the envelope's two to four points per pixel column of the overview
(1102 columns at the default dpi) per column of rows, and a few windows.

Rows pass the display low-pass first (render/lowpass.py, zero phase, so every column is
delayed alike and stays on one time axis); the event scores are computed from the rows after
it, so that "largest cue error" is the largest error of the drawn, low-passed cues, while the
limit and excursion events use the raw columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from mca_cli.render.lowpass import CentredLowpass, cutoff_hz_of, samples_for_cutoff
from mca_cli.render.style import FigureStyle
from mca_cli.render.envelope import EnvelopeSums
from mca_cli.render.zoom import Event, EventSpec, Zoom, ZoomTracker

FEED_SAMPLES = 65536   # whole arrays are fed in blocks of this many rows, as a stream is

# the events every time figure looks for (docs/plots.md); a figure may use a subset
FIRST_VIOLATION = EventSpec("first_violation", "first violation", "first")
LARGEST_EXCURSION = EventSpec("largest_excursion", "largest excursion", "max")
LATCH = EventSpec("latch", "factor latches", "first")                 # latch mode: it stays down
LOWERED = EventSpec("lowered", "factor lowered", "first")             # release, restore: it may come back
GIVEN_BACK = EventSpec("given_back", "factor given back", "first")   # its first rise
LARGEST_CUE_ERROR = EventSpec("largest_cue_error", "largest cue error", "max")


@dataclass(frozen=True)
class Lowpass:
    """What the display filter did, for the figure's note."""
    samples: int         # n of the n-sample triangle (1: off)
    cutoff_hz: float     # its −3 dB frequency

    @property
    def on(self) -> bool:
        """Whether the display low-pass filters at all (more than one sample in its window)."""
        return self.samples > 1

    def note(self) -> str:
        """The figure's note on the display low-pass."""
        return (f"low-passed for display (centred triangle, −3 dB at {self.cutoff_hz:.2g} Hz), raw faint; "
                "reported numbers use the raw signal")


@dataclass
class FigureData:
    """What a time figure draws. Columns of rows: the input columns, then the low-passed copies
    of the `filtered` ones (in that order)."""
    time_s: np.ndarray             # (p,) envelope of the whole drive
    rows: np.ndarray               # (p, m + k)
    filtered: tuple[int, ...]      # input columns that have a low-passed copy
    lowpass: Lowpass
    events: list[Event]
    zooms: list[Zoom]              # empty when the drive is not longer than zoom_beyond_s
    duration_s: float
    extra: dict = field(default_factory=dict)   # what a figure needs besides (e.g. coincidences)

    def col(self, j: int) -> int:
        """The column of rows holding the low-passed copy of input column j (j itself if none)."""
        return self.rows.shape[1] - len(self.filtered) + self.filtered.index(j) if j in self.filtered else j


class OverviewReducer:
    """add(t, rows) block by block, then finish() -> FigureData.

    score_fn(raw_rows, filtered_rows) -> {spec.key: (n,) scores} for the events in specs."""

    def __init__(self, expected_samples: int, rate_hz: float, style: FigureStyle, *,
                 filtered: tuple[int, ...] = (), specs: list[EventSpec] = (),
                 score_fn: Callable[[np.ndarray, np.ndarray], dict] | None = None):
        n = samples_for_cutoff(style.lowpass_hz, rate_hz) if filtered else 1
        self.lowpass = Lowpass(n, cutoff_hz_of(n, rate_hz))
        self.style, self.filtered = style, tuple(filtered)
        self._lp = CentredLowpass(n, self.filtered)
        self._env = EnvelopeSums(expected_samples, columns=style.overview_columns())
        self._zoom = ZoomTracker(list(specs), rate_hz, style.zoom_width_s)
        self._score = score_fn
        self.rate_hz = float(rate_hz)
        self._span = [None, None]

    def add(self, time_s: np.ndarray, rows: np.ndarray) -> None:
        """Add a block: time_s (n,) [s] and the figure's rows (n, k)."""
        self._take(*self._lp.push(time_s, rows))

    def _take(self, t, raw, filt) -> None:
        if t.shape[0] == 0:
            return
        if self._span[0] is None:
            self._span[0] = float(t[0])
        self._span[1] = float(t[-1])
        both = np.hstack([raw, filt])
        self._env.add(t, both)
        if self._zoom.specs:
            self._zoom.add(t, both, self._score(raw, filt))

    def finish(self, **extra) -> FigureData:
        """The figure's data: the envelope, the events and zoom windows, the duration."""
        self._take(*self._lp.finish())
        t, rows = self._env.arrays()
        duration = (self._span[1] - self._span[0] + 1.0 / self.rate_hz) if self._span[0] is not None else 0.0
        zooms = self._zoom.zooms() if duration > self.style.zoom_beyond_s else []
        return FigureData(t, rows, self.filtered, self.lowpass, self._zoom.events(), zooms, duration, extra)


def reduce_arrays(time_s: np.ndarray, rows: np.ndarray, rate_hz: float, style: FigureStyle, **kw) -> OverviewReducer:
    """Whole arrays through the reducer in stream-sized blocks (one code path for both)."""
    red = OverviewReducer(time_s.shape[0], rate_hz, style, **kw)
    for a in range(0, time_s.shape[0], FEED_SAMPLES):
        red.add(time_s[a:a + FEED_SAMPLES], rows[a:a + FEED_SAMPLES])
    return red


def max_abs_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| (0 for empty arrays)."""
    return float(np.max(np.abs(a - b))) if a.size else 0.0


def coinciding_groups(names: list[str], series: dict[str, np.ndarray] | None, tol: float,
                      difference: Callable[[str, str], float] | None = None) -> list[list[str]]:
    """Configurations whose series never differ by more than tol, grouped in the order named
    (each with the first one it coincides with); a group of one is a configuration on its own.
    difference(a, b): their largest |a − b| (default: from the whole `series`)."""
    difference = difference or (lambda a, b: max_abs_difference(series[a], series[b]))
    groups: list[list[str]] = []
    for name in names:
        for g in groups:
            if difference(g[0], name) <= tol:
                g.append(name)
                break
        else:
            groups.append([name])
    return groups
