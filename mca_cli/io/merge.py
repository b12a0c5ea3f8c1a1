"""Several source files of one log merged onto the first file's time stamps (linear
interpolation), within the time every file covers (docs/input-profiles.md)."""

from __future__ import annotations

from typing import Iterator

import numpy as np


class Follower:
    """A further source, linearly interpolated onto the first source's time stamps."""

    def __init__(self, it, key: str):
        self.it, self.key = it, key
        self.t = np.empty(0)
        self.cols: dict[str, np.ndarray] = {}
        self.done = False
        self.first: float | None = None

    def _pull(self):
        try:
            t, chunk = next(self.it)
        except StopIteration:
            self.done = True
            return
        if self.first is None and t.size:
            self.first = float(t[0])
        self.t = np.concatenate([self.t, t])
        for k, v in chunk.columns.items():
            self.cols[k] = np.concatenate([self.cols[k], v]) if k in self.cols else v

    def covering(self, t_hi: float) -> None:
        """Read on until the source's stamps reach t_hi [s] (or it ends)."""
        while not self.done and (self.t.size == 0 or self.t[-1] < t_hi):
            self._pull()

    def at(self, tp: np.ndarray) -> dict:
        """The source's columns interpolated at stamps tp, keyed (file key, column); what is before
        tp is dropped."""
        out = {(self.key, k): np.interp(tp, self.t, v) for k, v in self.cols.items()}
        keep = max(0, int(np.searchsorted(self.t, tp[-1], side="right")) - 1)
        self.t = self.t[keep:]
        self.cols = {k: v[keep:] for k, v in self.cols.items()}
        return out


def merged(streams: list[tuple[str, Iterator]], notes: list[str], names: list[str],
           spans: list | None = None) -> Iterator[tuple]:
    """(t (n,), columns {(file key, column): (n,)}, lines (n,)) on the first stream's stamps,
    within the time every stream covers. spans: filled with each stream's (name, first stamp,
    last stamp) once they are read, for a message when they do not overlap."""
    key0, first = streams[0]
    followers = [Follower(it, key) for key, it in streams[1:]]
    dropped = 0
    first_t = last_t = None
    for t, chunk in first:
        if t.size:
            first_t = float(t[0]) if first_t is None else first_t
            last_t = float(t[-1])
        cols = {(key0, k): v for k, v in chunk.columns.items()}
        lines = chunk.lines
        keep = np.ones(t.size, dtype=bool)
        for fo in followers:
            fo.covering(t[-1])
            if fo.t.size == 0:
                keep[:] = False
                continue
            keep &= (t >= fo.t[0]) & (t <= fo.t[-1])
        dropped += int(np.count_nonzero(~keep))
        if not keep.all():
            t, lines = t[keep], lines[keep]
            cols = {k: v[keep] for k, v in cols.items()}
        if not t.size:
            continue
        for fo in followers:
            cols.update(fo.at(t))
        yield t, cols, lines
    for fo in followers:   # read the rest, so its time rules see the whole file
        while not fo.done:
            fo._pull()
            fo.t, fo.cols = fo.t[-1:], {k: v[-1:] for k, v in fo.cols.items()}
    if spans is not None:
        spans += [(names[0], first_t, last_t)] + [(name, fo.first, float(fo.t[-1]) if fo.t.size else None)
                                                  for name, fo in zip(names[1:], followers)]
    if followers:
        notes.append(f"merged {', '.join(names)} on the time stamps of {names[0]} (linear interpolation)"
                     + (f"; {dropped} of its rows outside the time the other files cover dropped"
                        if dropped else ""))
