"""Whether the scale map's path limits acted on an adaptive replay (docs/algorithm.md: the
adaptive MCA runs the washout with the map's narrower soft limits and tilt limits, so it is not
classical even while both factors stay at 1).

Streamed: `add` takes each block's vehicle input and the platform pose, `acted` names the
limits that changed the motion. A path acted when
- a soft limit: the narrower limit L' takes more than ACTS (2 %) more off the channel-scaled input
  u than the washout's own L does: |u|/√(1+(u/L')²) < 0.98·|u|/√(1+(u/L)²) on some sample
  (the limit is applied before the adaptive factor, core/filters.py, so this holds at any factor);
- the tilt angle or rate: the platform's pitch or roll reaches 0.999 of the narrower limit (of
  the angle, or of its rate between samples), where the washout's own limit is higher. The
  pose also holds the rotation path's (washed-out) angle, so this reads the tilt limiter's
  clip from the pose, as the OMCT does (analysis/omct.py). With the map's tilt speed budget the
  tilt may move faster than the map's rate, up to the washout's, where the legs allow it: its
  rate acted where it is at least the map's and below the washout's (a tilt that follows its
  target there unhindered counts too). Where the map lets the tilt angle grow with the factor, the
  angle acted where the pose reaches the limit at the sample's lagged factor (as the kernel lags
  it: map_lookup.lagged_factor), below the washout's own.
"""

from __future__ import annotations

import numpy as np

from mca_cli.core.map_lookup import grown_tilt_angle_rad, lagged_factor, limit_paths, tilt_room_on

ACTS = 0.02          # a soft limit acted: 2 % more off the input than the washout's own limit
AT_LIMIT = 0.999     # a tilt limit acted: the pose within 0.1 % of it


def _soft(u: np.ndarray, limit) -> np.ndarray:
    return np.abs(u) / np.sqrt(1.0 + (u / np.asarray(limit, dtype=float)) ** 2)


class PathLimitWatch:
    """add(accel (n, 3) [m/s², gravity excluded], omega (n, 3) [rad/s], pose (n, 6)) block by
    block; acted() -> {name of a path limit that acted: the samples it acted on}, in a fixed order."""

    def __init__(self, washout, path_washout, tilt_budget: bool = False, tilt_growth: tuple | None = None):
        self.own, self.path, self.tilt_budget = washout, path_washout, tilt_budget
        self.tilt_growth = tilt_growth   # map_lookup.tilt_room_on's (held, at a factor of 1, floor)
        self.rate_hz = float(washout.rate_hz)
        self._acted: dict[str, int] = {}
        self._last_tilt: np.ndarray | None = None   # (pitch, roll) of the previous sample
        self._lagged: float | None = None   # the factor the tilt angle limit grows with, after the last block

    def add(self, accel_mps2: np.ndarray, omega_radps: np.ndarray, pose: np.ndarray,
            scale: np.ndarray | None = None) -> None:
        """The next block: the vehicle's accel (n, 3) [m/s²] and rates (n, 3) [rad/s] into the
        washout, the platform's pose (n, 6) and the applied scale factor (n,), which sets the tilt
        angle limit where it grows with the factor."""
        if pose.shape[0] == 0:
            return
        for name, own, path, signal in (("translation", self.own.translation, self.path.translation, accel_mps2),
                                        ("rotation", self.own.rotation, self.path.rotation, omega_radps)):
            own_lim = np.asarray(own.limit_mps2 if name == "translation" else own.limit_radps, dtype=float)
            path_lim = np.asarray(path.limit_mps2 if name == "translation" else path.limit_radps, dtype=float)
            for axis in np.flatnonzero(path_lim < own_lim):
                u = own.scale[axis] * signal[:, axis]
                self._count(f"{name} soft limit {'xyz'[axis]}",
                            _soft(u, path_lim[axis]) < (1.0 - ACTS) * _soft(u, own_lim[axis]))
        tilt = pose[:, [4, 3]]
        if self.path.tilt.angle_limit_rad < self.own.tilt.angle_limit_rad:
            limit = np.full(pose.shape[0], self.path.tilt.angle_limit_rad)
            if self.tilt_growth is not None and scale is not None:
                lagged, self._lagged = lagged_factor(scale, self.rate_hz, self._lagged)
                limit = grown_tilt_angle_rad(self.tilt_growth, lagged)
            else:   # no factors this block: the lag starts again from the next block's first one
                self._lagged = None
            self._count("tilt angle", (np.abs(tilt).max(axis=1) >= AT_LIMIT * limit)
                        & (limit < AT_LIMIT * self.own.tilt.angle_limit_rad))
        if self.path.tilt.rate_limit_radps < self.own.tilt.rate_limit_radps:
            seq = tilt if self._last_tilt is None else np.vstack([self._last_tilt, tilt])
            rate = np.abs(np.diff(seq, axis=0)).max(axis=1) * self.rate_hz
            held = rate >= AT_LIMIT * self.path.tilt.rate_limit_radps
            if self.tilt_budget:
                held &= rate < AT_LIMIT * self.own.tilt.rate_limit_radps
            self._count("tilt rate", held)
        self._last_tilt = tilt[-1:].copy()

    def _count(self, name: str, hits: np.ndarray) -> None:
        k = int(np.count_nonzero(hits))
        if k:
            self._acted[name] = self._acted.get(name, 0) + k

    def acted(self) -> dict[str, int]:
        """{path limit that acted: samples it acted on}, in a fixed order."""
        order = [f"{p} soft limit {a}" for p in ("translation", "rotation") for a in "xyz"] + ["tilt angle",
                                                                                               "tilt rate"]
        return {name: self._acted[name] for name in order if name in self._acted}


def path_limit_watch(washout, smap) -> PathLimitWatch | None:
    """The watch of an adaptive run on this washout and map, or None when the map narrows no path."""
    narrowed = limit_paths(smap, washout)
    budget, growth = tilt_room_on(smap, washout)
    return None if narrowed is washout else PathLimitWatch(washout, narrowed, budget is not None, growth)
