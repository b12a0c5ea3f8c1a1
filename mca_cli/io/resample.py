"""Resampling a drive onto the MCA's fixed grid t0 + k / rate_hz, whole or chunk by chunk.

Up to twice the MCA rate every channel is interpolated linearly. A log at least
DOWNSAMPLE_FACTOR times faster than the MCA rate is averaged instead: each output sample is
the mean of the linearly interpolated signal over the output step centred on it (a box
filter, zero at the output rate and its multiples), so vibration above the MCA's Nyquist
frequency is not folded into the washout's pass band. A log already uniform at the MCA rate
passes unchanged.

`Resampler` does the same over a log that arrives in chunks, to the bit: the decision
(pass, interpolate, average) and the grid come from the whole log's time statistics,
gathered by the reading pass before it (`rules.TimeRules`, `log.LogScan`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.errors import InputError
from mca_cli.io.rules import DOWNSAMPLE_FACTOR, grid_size, is_uniform, stamp_rounding_s


def check_rate(rate_hz) -> float:
    """The MCA rate as a positive float [Hz]; InputError otherwise."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise InputError(None, "rate_hz", f"expected a positive number of Hz, got {rate_hz!r}") from None
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(None, "rate_hz", f"expected a positive number of Hz, got {rate_hz!r}")
    return rate


@dataclass(frozen=True)
class GridPlan:
    """How a log with these time statistics goes onto the grid at rate_hz.

    t_start, t_end [s] : the log's first and last stamps; n : its samples; dt_min, dt_max [s]:
    its smallest and largest step; stamp_s [s] : the stamps' magnitude as logged, before any
    shift to a start at 0 (their rounding: `rules.grid_size`), 0 to take t_start and t_end's."""

    rate_hz: float
    t_start: float
    t_end: float
    n: int
    dt_min: float
    dt_max: float
    stamp_s: float = 0.0

    @property
    def stamp_magnitude_s(self) -> float:
        """The magnitude whose rounding the stamps carry [s]."""
        return max(self.stamp_s, abs(self.t_start), abs(self.t_end))

    @property
    def step(self) -> float:
        """The grid's step [s]."""
        return 1.0 / self.rate_hz

    @property
    def uniform(self) -> bool:
        """Whether the log is already uniform at the grid's rate (it passes unchanged)."""
        return is_uniform(self.dt_min, self.dt_max, self.step)

    @property
    def mean_rate_hz(self) -> float:
        """The log's mean rate [Hz]."""
        return (self.n - 1) / (self.t_end - self.t_start)

    @property
    def averaging(self) -> bool:
        """Whether the log is averaged over each step (DOWNSAMPLE_FACTOR times faster or more)."""
        return not self.uniform and self.mean_rate_hz >= DOWNSAMPLE_FACTOR * self.rate_hz

    @property
    def samples(self) -> int:
        """Samples on the grid."""
        return self.n if self.uniform else grid_size(self.t_end - self.t_start, self.rate_hz,
                                                      self.stamp_magnitude_s)

    def note(self) -> str | None:
        """What the report says about the resampling (None: passed unchanged)."""
        if self.uniform:
            return None
        spread = self.dt_max - self.dt_min - 2.0 * stamp_rounding_s(self.stamp_magnitude_s)
        if spread <= 1e-6 * (self.t_end - self.t_start) / (self.n - 1):
            kind = "regular"
        else:
            kind = f"irregular, {_ms(self.dt_min)}-{_ms(self.dt_max)} ms steps"
        how = (f"averaged over each {_ms(self.step)} ms step (anti-alias box filter)" if self.averaging
               else "linear")
        return f"resampled {self.mean_rate_hz:.1f} Hz ({kind}) -> {self.rate_hz:g} Hz, {how}"

    def check(self, source: str) -> None:
        """InputError if the log cannot be put onto this grid (`source` names it)."""
        if not self.uniform and self.samples < 2:
            raise InputError(source, None, f"the drive lasts {self.t_end - self.t_start:.6g} s, shorter "
                             f"than one step at {self.rate_hz:g} Hz")


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.3g}"


def resample_drive(drive, rate_hz: float):
    """The drive on the uniform grid t0 + k / rate_hz (k = 0, 1, ...) within the drive (see
    the module docstring). A drive already uniform at that rate (steps within 1e-6 relative)
    is returned unchanged; otherwise a note says what was done."""
    rate = check_rate(rate_hz)
    t = drive.time_s
    dt = np.diff(t)
    plan = GridPlan(rate, float(t[0]), float(t[-1]), t.size, float(dt.min()), float(dt.max()), drive.stamp_s)
    if plan.uniform:
        return drive
    plan.check(drive.source)
    r = Resampler(plan)
    x = np.hstack([drive.accel_mps2, drive.omega_radps])
    g1, x1 = r.push(t, x)
    g2, x2 = r.finish()
    grid, xs = np.concatenate([g1, g2]), np.vstack([x1, x2])
    # the resampling note after the reading notes, before the warnings (as the streamed reading orders them)
    k = next((i for i, n in enumerate(drive.notes) if n.startswith("warning:")), len(drive.notes))
    notes = drive.notes[:k] + (plan.note(),) + drive.notes[k:]
    return type(drive)(grid, xs[:, :3], xs[:, 3:], drive.source, notes)


class Resampler:
    """A log (t (m,), x (m, c)) pushed in chunks, in time order, onto the plan's grid: `push`
    returns the grid points now complete, `finish` the rest. The whole log pushed at once
    gives `resample_drive`'s result; any chunking gives the same to the bit."""

    def __init__(self, plan: GridPlan):
        self.plan = plan
        self.box = BoxAverage(plan.rate_hz, plan.t_start, plan.stamp_magnitude_s) if plan.averaging else None
        self.k = 0                    # next grid index (linear)
        self.prev = None              # last sample (t, x) of the chunk before (linear)
        self.last = None              # the last chunk with the sample before it (linear)

    def push(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The next samples of the log → the grid points they complete (t, x)."""
        if not t.size:
            return t, x
        if self.plan.uniform:
            return t, x
        if self.box is not None:
            return self.box.push(t, x)
        ta = t if self.prev is None else np.concatenate([self.prev[0], t])
        xa = x if self.prev is None else np.vstack([self.prev[1], x])
        step = self.plan.step
        # grid points up to (not including) this chunk's last stamp; the last one of the
        # drive is added by finish
        k_stop = int(np.ceil((ta[-1] - self.plan.t_start) * self.plan.rate_hz)) + 1
        grid = self.plan.t_start + np.arange(self.k, max(self.k, k_stop)) * step
        grid = grid[grid < ta[-1]]
        self.k += grid.shape[0]
        self.prev = (t[-1:], x[-1:])
        self.last = (ta, xa)
        return grid, _interp(grid, ta, xa)

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """The grid points left at the end of the log."""
        if self.plan.uniform:
            return np.empty(0), np.empty((0, 0))
        if self.box is not None:
            return self.box.finish(self.plan.t_end)
        n_out = self.plan.samples
        if n_out <= self.k or self.last is None:
            c = 0 if self.last is None else self.last[1].shape[1]
            return np.empty(0), np.empty((0, c))
        ta, xa = self.last   # the final grid point(s), at or just before the last stamp
        grid = self.plan.t_start + np.arange(self.k, n_out) * self.plan.step
        self.k = n_out
        return grid, _interp(grid, ta, xa)


def _interp(grid, t, x):
    return np.column_stack([np.interp(grid, t, x[:, i]) for i in range(x.shape[1])]) if grid.size else \
        np.empty((0, x.shape[1]))


def _box_average(grid: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Mean of the piecewise-linear signal (t, x) over [g − T/2, g + T/2] for each grid time g
    (T the grid step), exact, from the running integral. Near the drive's ends the window
    shrinks symmetrically (to the sample itself at the first and last grid point), so the
    average stays centred."""
    half = np.minimum(0.5 * (grid[1] - grid[0]), np.minimum(grid - t[0], t[-1] - grid))
    x2 = x[:, None]
    area = running_integral(t, x2, np.zeros((1, 1)))
    point = half <= 1e-12 * (t[-1] - t[0])
    return window_means(grid, half, point, t, x2, area, t[0], t[-1])[:, 0]


def running_integral(t: np.ndarray, x: np.ndarray, start: np.ndarray) -> np.ndarray:
    """∫x dt of the piecewise-linear (t, x (m, c)) from t[0], plus start (1, c): (m, c), summed
    in time order (so a log integrated in chunks, each started from the last value of the one
    before, gives the whole log's integral to the bit)."""
    inc = 0.5 * (x[1:] + x[:-1]) * np.diff(t)[:, None]
    return np.cumsum(np.vstack([start, inc]), axis=0)


def window_means(grid, half, point, t, x, area, t_lo, t_hi) -> np.ndarray:
    """For each g of grid, the mean of the piecewise-linear (t, x (m, c)) over [g − half,
    g + half] from its running integral `area` (m, c), times clipped to [t_lo, t_hi]; where
    `point`, the value at g itself. The core of `_box_average` and of `BoxAverage`."""
    def integral(tau):
        tau = np.clip(tau, t_lo, t_hi)
        i = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, t.size - 2)
        d = (tau - t[i])[:, None]
        slope = (x[i + 1] - x[i]) / (t[i + 1] - t[i])[:, None]
        return area[i] + x[i] * d + 0.5 * slope * d * d

    width = np.where(point, 1.0, 2.0 * half)[:, None]
    mean = (integral(grid + half) - integral(grid - half)) / width
    at = np.column_stack([np.interp(grid, t, x[:, c]) for c in range(x.shape[1])])
    return np.where(point[:, None], at, mean)


class BoxAverage:
    """The box average over a log that arrives in chunks, to the bit: each grid point
    t0 + k·step is the mean of the piecewise-linear signal over [g − step/2, g + step/2]
    (shrunk at the drive's ends), from the running integral, which is carried across chunks
    and summed in the same order as over the whole drive. A grid point is computed once the
    log has gone past its window; the raw samples it may still need are kept (a few)."""

    def __init__(self, rate_hz: float, t_start: float = 0.0, stamp_s: float = 0.0):
        self.rate_hz = float(rate_hz)
        self.step = 1.0 / self.rate_hz
        self.t0 = float(t_start)
        self.stamp_s = float(stamp_s)  # the stamps' magnitude (GridPlan.stamp_magnitude_s)
        self.t = np.empty(0)           # kept raw times, values (m, c) and integrals (m, c)
        self.x = None
        self.area = None
        self.k = 0                     # next grid index

    def push(self, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The next raw samples (increasing, from t_start on) → the grid points now complete."""
        if self.x is None:
            self.t, self.x = t, x
            self.area = running_integral(t, x, np.zeros((1, x.shape[1])))
        else:  # on from the last kept sample
            area = running_integral(np.concatenate([self.t[-1:], t]), np.vstack([self.x[-1:], x]),
                                    self.area[-1:])[1:]
            self.t, self.x = np.concatenate([self.t, t]), np.vstack([self.x, x])
            self.area = np.vstack([self.area, area])
        # points whose window ends before the last sample (not at it: there the whole
        # drive's look-up takes the segment after it)
        rel = self.t[-1] - self.t0
        k_stop = max(self.k, int(np.ceil((rel - 0.5 * self.step) / self.step)))
        while k_stop > self.k and self._g(k_stop - 1) + 0.5 * self.step >= self.t[-1]:
            k_stop -= 1
        return self._emit(k_stop, np.inf)

    def _g(self, k):
        return self.t0 + k * self.step

    def finish(self, t_end: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The grid points left at the end of the log (its last time is the drive's end)."""
        t_end = float(self.t[-1]) if t_end is None else float(t_end)
        return self._emit(grid_size(t_end - self.t0, self.rate_hz, self.stamp_s), t_end)

    def _emit(self, k_stop: int, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        grid = self.t0 + np.arange(self.k, k_stop) * self.step
        self.k = max(self.k, k_stop)
        t, x, area = self.t, self.x, self.area
        if grid.size:
            end = np.isfinite(t_end)
            half = np.minimum(0.5 * self.step, np.minimum(grid - self.t0, t_end - grid))
            point = half <= 1e-12 * (t[-1] - self.t0) if end else half == 0.0
            values = window_means(grid, half, point, t, x, area, self.t0, t[-1] if end else np.inf)
        else:
            values = np.empty((0, x.shape[1]))
        # keep the samples the next windows can reach: from the one at or before g_k − step/2
        keep = max(0, int(np.searchsorted(t, self._g(self.k) - 0.5 * self.step, side="right")) - 2)
        self.t, self.x, self.area = t[keep:], x[keep:], area[keep:]
        return grid, values
