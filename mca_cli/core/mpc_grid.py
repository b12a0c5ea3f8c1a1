"""Model-predictive cueing's time grid and its linear maps (docs/mpc.md, "The plan").

A plan is the pose acceleration u_j (6 coordinates: x, y, z [m/s²], roll, pitch, yaw [rad/s²])
held constant over each interval j of the horizon. Move blocking: the intervals are 1, 2, 4, …
controller steps long (`blocks_per_level` of each), up to `max_block_s`, then repeated to the
horizon. The grid is fixed in lead time, so every linear map from u to the pose, its rate and
its acceleration at the grid's points is built once. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.config.mpc import MpcConfig


LIMIT_MIDPOINT_S = 0.1   # intervals longer than this have their limits checked at the midpoint too


@dataclass(frozen=True)
class Grid:
    """The intervals of a plan, in output samples (h each): `lengths` (N,), `starts` (N,),
    `total` (the horizon); `per_step` output samples per controller step."""
    h: float
    per_step: int
    lengths: np.ndarray
    starts: np.ndarray
    total: int

    @property
    def n(self) -> int:
        return int(self.lengths.size)

    @property
    def durations_s(self) -> np.ndarray:
        return self.lengths * self.h


def block_sizes(cfg: MpcConfig, rate_hz: float) -> list[int]:
    """The interval lengths of the levels, in output samples: the controller step (a whole
    number of output samples: the controller rate is rounded to one that divides the MCA rate)
    doubled per level up to the largest not above `max_block_s`."""
    per_step = max(1, int(round(rate_hz / cfg.controller_rate_hz)))
    sizes = [per_step]
    while sizes[-1] * 2 * (1.0 / rate_hz) <= cfg.max_block_s + 1e-12:
        sizes.append(sizes[-1] * 2)
    return sizes


def make_grid(cfg: MpcConfig, rate_hz: float, phase: int = 0) -> Grid:
    """The move-blocked grid of a step starting at an absolute sample whose remainder by the
    largest interval is `phase`. Every interval of level j is aligned to a multiple of its
    length in absolute samples, and each level ends on a multiple of the next level's: so the
    grid one step later refines this one wherever they overlap, and the last plan, shifted, is
    exactly a plan on the new grid (docs/mpc.md, "Move blocking")."""
    h = 1.0 / float(rate_hz)
    sizes = block_sizes(cfg, rate_hz)
    horizon = max(sizes[0], int(round(cfg.horizon_s / h)))
    final = -(-(phase + horizon) // sizes[-1]) * sizes[-1]   # the plan ends on a multiple of the largest
    lengths, pos, nominal = [], phase, phase
    for j, b in enumerate(sizes):
        nominal += cfg.blocks_per_level * b
        nxt = sizes[min(j + 1, len(sizes) - 1)]
        end = final if j == len(sizes) - 1 else min(-(-nominal // nxt) * nxt, final)
        lengths += [b] * ((end - pos) // b)
        pos = end
        if pos >= final:
            break
    lengths = np.array(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    return Grid(h, sizes[0], lengths, starts, int(lengths.sum()))


@dataclass(frozen=True)
class PointMaps:
    """Pose, rate and acceleration at K points of the horizon as linear maps of u (N, 6), the
    same for each coordinate: q = q0 + v0·s + P·u, q̇ = v0 + V·u, q̈ = S·u."""
    s: np.ndarray      # (K,) the points' lead [s]
    index: np.ndarray  # (K,) the interval each lies in
    P: np.ndarray      # (K, N)
    V: np.ndarray      # (K, N)
    S: np.ndarray      # (K, N)

    def evaluate(self, q0: np.ndarray, v0: np.ndarray, u: np.ndarray):
        """Pose, rate, acceleration (K, 6) of plan u (N, 6) from the state q0, v0 (6,)."""
        return q0 + self.s[:, None] * v0 + self.P @ u, v0 + self.V @ u, self.S @ u


def point_maps(grid: Grid, s: np.ndarray, index: np.ndarray) -> PointMaps:
    """The maps at leads s [s] lying in the intervals `index` (a point on a boundary may be
    given to either side: position and rate are continuous, the acceleration is that interval's)."""
    T = grid.durations_s
    tau = grid.starts * grid.h
    before = np.arange(grid.n)[None, :] < index[:, None]
    at = np.arange(grid.n)[None, :] == index[:, None]
    inside = (s - tau[index])[:, None]
    P = np.where(before, T * (s[:, None] - tau - T / 2), 0.0) + np.where(at, inside ** 2 / 2, 0.0)
    V = np.where(before, T, 0.0) + np.where(at, inside, 0.0)
    return PointMaps(s, index, P, V, at.astype(float))


def grid_maps(grid: Grid):
    """The three sets of points every step uses: the intervals' midpoints (the cost), their
    midpoints and ends (the linearised limits) and every output sample of the horizon with its
    end (the exact check)."""
    T, tau = grid.durations_s, grid.starts * grid.h
    j = np.arange(grid.n)
    mid = point_maps(grid, tau + T / 2, j)
    # the limits at the intervals' ends, and at the midpoints of the long ones (the path is a
    # parabola per coordinate within an interval)
    long = j[T > LIMIT_MIDPOINT_S]
    limits = point_maps(grid, np.concatenate([tau + T, tau[long] + T[long] / 2]), np.concatenate([j, long]))
    m = np.arange(grid.total + 1)
    owner = np.minimum(np.searchsorted(grid.starts, m, side="right") - 1, grid.n - 1)
    samples = point_maps(grid, m * grid.h, owner)
    return mid, limits, samples


def interval_means(grid: Grid, x: np.ndarray) -> np.ndarray:
    """The mean of x (total, m) over each interval: (N, m)."""
    return np.add.reduceat(x, grid.starts, axis=0) / grid.lengths[:, None]
