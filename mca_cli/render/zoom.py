"""Events worth a closer look and the zoom windows around them, found in one streamed pass.

The events (docs/plots.md): the first violation of a limit, the largest excursion, the moment
the adaptive factor is lowered (its first drop below the value it started from: it latches
there in latch mode) and given back (its first rise: release and restore modes), and the
largest cue error. Each is a score per sample: a "first" event is the first sample whose score is
positive, a "max" event the sample of the largest score (the first one on a tie).

`ZoomTracker` sees the drive block by block and keeps, per event, only the rows within half a
window of its current candidate (a ring of the last half window, and the rows after the
candidate until the window is full), so memory is a few windows whatever the drive's length.
`zooms()` then merges events whose windows overlap into one window and letters them A, B, …
in time order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FIRST, MAX = "first", "max"


@dataclass(frozen=True)
class EventSpec:
    """An event a figure zooms on: the score it watches, its label, FIRST (the first time) or MAX
    (the largest)."""

    key: str          # what the score array is called in add()
    label: str        # how the figure names it, e.g. "first violation"
    kind: str         # FIRST or MAX


@dataclass(frozen=True)
class Event:
    """An event found: when [s] and its score."""

    key: str
    label: str
    time_s: float
    value: float      # the score at the event (for MAX: the largest score)


@dataclass
class Zoom:
    """A window [start_s, stop_s] with the events in it and every row of the drive inside it."""
    letter: str
    start_s: float
    stop_s: float
    events: list[Event]
    time_s: np.ndarray    # (p,)
    rows: np.ndarray      # (p, m)


@dataclass
class _Capture:
    event: Event | None = None
    t: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    missing: int = 0     # rows still to take after the event


class ZoomTracker:
    """Events and the rows around them, from blocks of (time, rows, scores)."""

    def __init__(self, specs: list[EventSpec], rate_hz: float, width_s: float):
        self.specs = list(specs)
        self.half = max(1, int(round(0.5 * width_s * rate_hz)))
        self.width_s = float(width_s)
        self._caps = {s.key: _Capture() for s in self.specs}
        self._hist_t = np.empty(0)
        self._hist_rows: np.ndarray | None = None
        self.t_first: float | None = None
        self.t_last: float | None = None

    def add(self, time_s: np.ndarray, rows: np.ndarray, scores: dict[str, np.ndarray]) -> None:
        """time (n,), rows (n, m), scores[key] (n,) for each spec's key."""
        n = time_s.shape[0]
        if n == 0:
            return
        if self._hist_rows is None:
            self._hist_rows = np.empty((0, rows.shape[1]))
            self.t_first = float(time_s[0])
        self.t_last = float(time_s[-1])
        for spec in self.specs:
            cap = self._caps[spec.key]
            score = np.asarray(scores[spec.key], dtype=float)
            idx = None
            if spec.kind == FIRST:
                if cap.event is None:
                    hits = np.flatnonzero(score > 0.0)
                    idx = int(hits[0]) if hits.size else None
            else:
                k = int(np.argmax(score))
                if np.isfinite(score[k]) and (cap.event is None or score[k] > cap.event.value):
                    idx = k
            if idx is not None:
                cap.event = Event(spec.key, spec.label, float(time_s[idx]), float(score[idx]))
                pre_t = np.concatenate([self._hist_t, time_s[:idx]])[-self.half:]
                pre_r = np.concatenate([self._hist_rows, rows[:idx]])[-self.half:]
                post = slice(idx, min(n, idx + self.half + 1))
                cap.t, cap.rows = [pre_t, time_s[post].copy()], [pre_r, rows[post].copy()]
                cap.missing = self.half + 1 - (post.stop - post.start)
            elif cap.missing > 0:
                take = min(cap.missing, n)
                cap.t.append(time_s[:take].copy())
                cap.rows.append(rows[:take].copy())
                cap.missing -= take
        self._hist_t = np.concatenate([self._hist_t, time_s])[-self.half:]
        self._hist_rows = np.concatenate([self._hist_rows, rows])[-self.half:]

    def events(self) -> list[Event]:
        """The events found, in time order."""
        return sorted((c.event for c in self._caps.values() if c.event is not None), key=lambda e: e.time_s)

    def zooms(self) -> list[Zoom]:
        """One window per group of events whose windows overlap, lettered in time order."""
        groups: list[list[str]] = []
        ends: list[float] = []
        for ev in self.events():
            if groups and ev.time_s - self.width_s / 2.0 <= ends[-1]:
                groups[-1].append(ev.key)
                ends[-1] = ev.time_s + self.width_s / 2.0
            else:
                groups.append([ev.key])
                ends.append(ev.time_s + self.width_s / 2.0)
        out = []
        for g, keys in enumerate(groups):
            caps = [self._caps[k] for k in keys]
            t = np.concatenate([a for c in caps for a in c.t])
            r = np.concatenate([a for c in caps for a in c.rows])
            t, first = np.unique(t, return_index=True)   # sorted, each sample once
            evs = [c.event for c in caps]
            start = max(self.t_first, min(e.time_s for e in evs) - self.width_s / 2.0)
            stop = min(self.t_last, max(e.time_s for e in evs) + self.width_s / 2.0)
            out.append(Zoom(chr(ord("A") + g), start, stop, evs, t, r[first]))
        return out
