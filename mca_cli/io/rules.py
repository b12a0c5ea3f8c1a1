"""The reading rules of every drive log, as pure chunk-wise checks (docs/errors.md).

Every reader (CSV, Parquet, MDF4, several files merged) hands its rows here in chunks, in
file order; a rule raises `InputError(file, place, expected)` on the first row that breaks
it, as soon as that row is read. The few rules that need the whole log (a gap is judged by
the whole log's median step; gravity by the mean vertical reading; plausibility by the
duration and the typical step) are accumulators with flat memory that decide in `finish`.
The streamed replay and the whole-drive reader use the same rules, so they cannot disagree.

Nothing here reads a file or knows a format: arrays and row places in, errors out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mca_cli.conventions import G
from mca_cli.errors import InputError

GAP_FACTOR = 10.0           # a step above GAP_FACTOR x the median step is a gap in the recording
UNIFORM_JITTER = 1e-6       # relative step deviation still counted as uniform
DOWNSAMPLE_FACTOR = 2.0     # a log this many times faster than the MCA rate is averaged, not sampled
MIN_DURATION_S = 1.0        # the washout filters need seconds to act
# Values beyond these are not vehicle motion but a broken log (and would overflow the
# filters): 1000 g and 1000 rad/s. A 10 g crash pulse or a 6 g kerb strike is far inside.
MAX_ABS_ACCEL_MPS2 = 1000.0 * G
MAX_ABS_RATE_RADPS = 1000.0

# Plausibility (docs/errors.md): the median time step of a motion log, once its time unit is
# applied, lies between 10 µs (100 kHz) and 1 s (1 Hz); a speed-only source may be as slow
# as one sample every 10 s. A drive longer than 48 h is a wrong time unit, not a drive (a
# millisecond log read as seconds lasts 1000 times its length: beyond 48 h after 173 s).
MIN_STEP_S = 1e-5
# A log with this many steps of GAP_FACTOR times its median or more changed its rate (or keeps
# dropping out): named so, not as one gap
RATE_CHANGE_STEPS = 100
MAX_STEP_S = 1.0
MAX_SPEED_STEP_S = 10.0
MAX_DURATION_S = 48 * 3600.0
# Warnings: a vehicle does not sustain (mean |value| over SUSTAIN_S) more than these.
SUSTAIN_S = 1.0
SUSTAINED_ACCEL_MPS2 = 7.0 * G      # beyond a race car's sustained cornering, braking or bump load
SUSTAINED_RATE_RADPS = 6.0          # 344 deg/s: beyond a spinning car's yaw rate


def grid_size(duration_s: float, rate_hz: float, stamp_s: float = 0.0) -> int:
    """Samples of the MCA grid t0 + k / rate_hz within a drive of duration_s. The last grid
    point counts as inside the drive within a relative 1e-12 of its end, or within the
    rounding of the stamps themselves: a duration taken between stamps of magnitude stamp_s
    (epoch seconds, 1.7e9: 2.4e-7 s apart) is known to a few units in their last place."""
    slack = stamp_rounding_s(stamp_s) * rate_hz
    return int(np.floor(duration_s * rate_hz * (1 + 1e-12) + 1e-9 + slack)) + 1


def stamp_rounding_s(stamp_s: float) -> float:
    """How far apart two readings of one time can be for stamps of magnitude stamp_s [s]:
    four units in their last place (a step between two stamps has two roundings, and the
    shift to a start at 0 keeps them)."""
    return 4.0 * float(np.spacing(abs(stamp_s)))


def is_uniform(dt_min: float, dt_max: float, step: float) -> bool:
    """Every step within UNIFORM_JITTER (relative) of `step`."""
    return max(abs(dt_max - step), abs(step - dt_min)) <= UNIFORM_JITTER * step


def row_place(line, column: str | None = None) -> str:
    """The place of a row (and a column) in an error message."""
    return f"row {line}" + (f", column '{column}'" if column else "")


# --- values -------------------------------------------------------------------------------

def check_finite(values: np.ndarray, lines: np.ndarray, src: str, column: str, *,
                 allow_nan: bool = False, hint: str = "") -> None:
    """Every value finite (NaN allowed where a repair fills it); else the first bad row."""
    bad = ~np.isfinite(values)
    if allow_nan:
        bad &= ~np.isnan(values)
    if np.any(bad):
        k = int(np.argmax(bad))
        extra = hint if np.isnan(values[k]) else ""
        raise InputError(src, row_place(lines[k], column),
                         f"expected a finite number, got {_text(values[k])!r}{extra}")


def _text(v: float) -> str:
    return {np.inf: "inf", -np.inf: "-inf"}.get(float(v), "nan" if np.isnan(v) else f"{v:g}")


def check_range(accel: np.ndarray, omega: np.ndarray, lines: np.ndarray, src: str, places) -> None:
    """Refuse values no vehicle produces (a broken log, or a wrong unit in a profile).

    places : the six channels' names for messages (ax, ay, az, wx, wy, wz order)."""
    for arr, names, limit, unit in ((accel, places[:3], MAX_ABS_ACCEL_MPS2, "m/s²"),
                                    (omega, places[3:], MAX_ABS_RATE_RADPS, "rad/s")):
        bad = ~(np.abs(arr) <= limit)
        if np.any(bad):
            k, i = np.argwhere(bad)[0]
            raise InputError(src, f"row {lines[k]}, {names[i]}",
                             f"value {arr[k, i]:.6g} {unit} is beyond any vehicle motion (expected "
                             f"|value| <= {limit:g} {unit}; check the log and the units)")


# --- time ---------------------------------------------------------------------------------

class StepHistogram:
    """Counts of time steps in log-spaced bins (1 % wide, 1 ns … 1e12 s), enough to bound the
    median of all the steps of a log of any length from below to within a bin. Bin b holds
    the steps in [EDGES[b-1], EDGES[b]); 230 bins make a factor of 10."""

    EDGES = np.geomspace(1e-9, 1e12, 21 * 230 + 1)
    PER_DECADE = 230

    def __init__(self):
        self.counts = np.zeros(self.EDGES.size + 1, dtype=np.int64)   # below, bins…, above
        # the first step seen in each bin: its row, the row before it, its value
        self.first_line = np.full(self.counts.size, -1, dtype=np.int64)
        self.first_prev = np.zeros(self.counts.size, dtype=np.int64)
        self.first_dt = np.zeros(self.counts.size)

    def add(self, dt: np.ndarray, lines: np.ndarray | None = None, prev_lines: np.ndarray | None = None) -> None:
        """Add time steps dt [s] (with the rows they end at, for messages)."""
        b = np.searchsorted(self.EDGES, dt, side="right")
        self.counts += np.bincount(b, minlength=self.counts.size)
        if lines is not None:
            bins, first = np.unique(b, return_index=True)
            new = self.first_line[bins] < 0
            bins, first = bins[new], first[new]
            self.first_line[bins] = lines[first]
            self.first_prev[bins] = prev_lines[first]
            self.first_dt[bins] = dt[first]

    def median_bin(self) -> int:
        """The bin of the lower middle step (0 when nothing was added)."""
        n = int(self.counts.sum())
        if n == 0:
            return 0
        return int(np.searchsorted(np.cumsum(self.counts), (n - 1) // 2 + 1))

    def median_lower_bound(self) -> float:
        """A value ≤ np.median of every step added (0 when nothing, or a step < 1 ns, is below it)."""
        k = self.median_bin()
        return 0.0 if k == 0 else float(self.EDGES[k - 1])

    def first_at_or_above(self, b: int):
        """(row, row before, step) of the first step in bin b or above, or None."""
        lines = self.first_line[b:]
        seen = np.flatnonzero(lines >= 0)
        if not seen.size:
            return None
        j = b + int(seen[np.argmin(lines[seen])])
        return int(self.first_line[j]), int(self.first_prev[j]), float(self.first_dt[j])


@dataclass
class TimeRules:
    """Time stamps [s] of one source, chunk by chunk: finite and strictly increasing (checked
    as each row is read), continuous (no step GAP_FACTOR x the median step or more: judged
    at the end, from the step histogram), a plausible rate and duration (at the end)."""

    src: str
    column: str
    speed_only: bool = False            # a source feeding only the speed channel may be slow
    unit_key: str = "time.unit"         # the profile key to name in hints
    factor: float = 1.0                 # the stamps' unit -> s (as read), for the hints
    n: int = 0
    t_first: float = np.nan
    t_last: float = np.nan
    line_last: int = 0
    steps: StepHistogram = field(default_factory=StepHistogram)
    whole: bool = True                  # every stamp a whole number (of seconds, as read)
    # steps below the shortest plausible one by more than the clock's rounding (a millionth),
    # counted exactly: the histogram's 1 % bin that holds 1e-5 s less 3e-14 (100 kHz stamps
    # k·1e-5 s in floating point, late in a long log) holds 9.95e-6 s too
    short_steps: int = 0

    def add(self, t: np.ndarray, lines: np.ndarray) -> None:
        """The next time stamps t [s] and their rows, checked."""
        if not t.size:
            return
        check_finite(t, lines, self.src, self.column)
        if self.n:
            tt = np.concatenate([[self.t_last], t])
            ll = np.concatenate([[self.line_last], lines])
        else:
            tt, ll = t, lines
            self.t_first = float(t[0])
        dt = np.diff(tt)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            k = int(bad[0])
            if dt[k] == 0:
                raise InputError(self.src, row_place(ll[k + 1], self.column),
                                 f"duplicated time stamp {tt[k + 1]:.10g} (same as row {ll[k]}); "
                                 f"expected strictly increasing time (or pass --drop-duplicate-times "
                                 f"to keep the first)")
            raise InputError(self.src, row_place(ll[k + 1], self.column),
                             f"time goes backwards ({tt[k + 1]:.10g} after {tt[k]:.10g} on row {ll[k]}); "
                             f"expected strictly increasing time")
        self.steps.add(dt, ll[1:], ll[:-1])
        self.short_steps += int(np.count_nonzero(dt < MIN_STEP_S * (1 - 1e-6)))
        self.whole = self.whole and bool(np.all(t == np.floor(t)))
        self.n += t.size
        self.t_last = float(t[-1])
        self.line_last = int(lines[-1])

    def finish(self) -> list[str]:
        """The whole-log rules: plausible step and duration, then no gap. Returns the warnings
        (see milliseconds_warning)."""
        if self.n < 2:
            return []
        k = self.steps.median_bin()
        edges = self.steps.EDGES
        low = float(edges[max(k - 1, 0)])   # the median is at or above it
        median = self.median_step_s
        lo, hi = MIN_STEP_S, MAX_SPEED_STEP_S if self.speed_only else MAX_STEP_S
        # below the shortest step: the median step (the lower middle one of the n - 1) shorter
        # than it by more than the clock's rounding, counted exactly (the 1 % bins cannot tell)
        too_short = self.short_steps > (self.n - 2) // 2
        if low > hi * (1 + 1e-12) or too_short:
            digits = 2
            while digits < 8 and f"{median:.{digits}g}" in (f"{lo:.{digits}g}", f"{hi:.{digits}g}"):
                digits += 1   # within a bin of the bound: the digits that tell them apart
            shown = f"{median:.{digits}g}"
            raise InputError(self.src, f"column '{self.column}'",
                             f"time step {shown} s (median) is {'longer' if median > hi else 'shorter'} "
                             f"than a motion logger's ({lo:g} s to {hi:g} s)"
                             f"{_unit_hint(median, self.unit_key, self.factor, hi)}")
        duration = self.t_last - self.t_first
        if duration > MAX_DURATION_S:
            raise InputError(self.src, f"column '{self.column}'",
                             f"the log lasts {duration:.4g} s ({duration / 86400:.3g} days), beyond any drive "
                             f"(expected at most {MAX_DURATION_S / 3600:g} h; check {self.unit_key})")
        gap_bin = k + self.steps.PER_DECADE   # steps >= 10 x the median's bin's lower edge
        hit = self.steps.first_at_or_above(gap_bin) if k > 0 else None
        if hit is not None:
            line, prev, dt = hit
            long_steps = int(self.steps.counts[gap_bin:].sum())
            if long_steps >= RATE_CHANGE_STEPS:   # not one pause: the logger's rate changed
                raise InputError(self.src, row_place(line, self.column),
                                 f"the time step changes: {long_steps} steps of {GAP_FACTOR:g}x the median step "
                                 f"of {median:.2g} s or more, the first of {dt:.6g} s after row {prev} (a change of the "
                                 "logger's rate, or repeated gaps); expected continuous sampling at one rate (split "
                                 "the log there)")
            raise InputError(self.src, row_place(line, self.column),
                             f"gap in the recording: a step of {dt:.6g} s after row {prev}, more "
                             f"than {GAP_FACTOR:g}x the median step of {median:.2g} s; expected continuous "
                             f"sampling (split the log at the gap)")
        return self.milliseconds_warning()

    def milliseconds_warning(self) -> list[str]:
        """Whole-number stamps one apart, read as seconds, are a 1 Hz log, or the milliseconds
        of a 1 kHz one: both are plausible when the log would last at least MIN_DURATION_S in
        milliseconds (1000 stamps or more), and both are written this way, so the reading is
        kept and the other named. (A 1 kHz log in ms lasting 173 s or more reads as more than
        48 h in seconds and is refused by the duration rule.)"""
        duration = self.t_last - self.t_first
        if not (self.whole and self.factor == 1.0 and not self.speed_only
                and abs(self.median_step_s - 1.0) < 0.01 and duration / 1000.0 >= MIN_DURATION_S):
            return []
        return [f"warning: column '{self.column}': the time stamps are whole numbers 1 apart, read as "
                f"seconds: a 1 Hz log lasting {duration / 3600:.3g} h; if they are milliseconds (a 1 kHz log "
                f"of {duration / 1000:.4g} s), set {self.unit_key}: ms"]

    @property
    def median_step_s(self) -> float:
        """A lower bound of the log's median time step [s] (within a 1 % bin)."""
        k = self.steps.median_bin()
        return float(np.sqrt(self.steps.EDGES[max(k - 1, 0)] * self.steps.EDGES[min(k, self.steps.EDGES.size - 1)]))


UNIT_NAMES = {"s": "seconds", "ms": "milliseconds", "us": "microseconds", "ns": "nanoseconds"}


def _unit_hint(step_s: float, key: str, factor: float, hi: float) -> str:
    """The time unit that would make a step of step_s (read with `factor`) a plausible one:
    of those that would, the one nearest a 10 ms step."""
    raw = step_s / factor
    fits = [(abs(np.log10(raw * f / 0.01)), u) for u, f in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9))
            if MIN_STEP_S <= raw * f <= hi and not np.isclose(f, factor)]
    if fits:
        unit = min(fits)[1]
        return f" — {UNIT_NAMES[unit]}? set {key}: {unit} (or time.scale)"
    return f"; check {key} and time.scale"


# --- whole-log channel statistics --------------------------------------------------------

@dataclass
class ChannelSums:
    """Count, sum, min and max per channel (c,), over chunks (n, c)."""

    c: int
    n: int = 0
    total: np.ndarray = None
    lo: np.ndarray = None
    hi: np.ndarray = None

    def __post_init__(self):
        self.total = np.zeros(self.c)
        self.lo = np.full(self.c, np.inf)
        self.hi = np.full(self.c, -np.inf)

    def add(self, x: np.ndarray) -> None:
        """Add rows (n, k)."""
        if not x.shape[0]:
            return
        self.n += x.shape[0]
        self.total += x.sum(axis=0)
        self.lo = np.minimum(self.lo, x.min(axis=0))
        self.hi = np.maximum(self.hi, x.max(axis=0))

    @property
    def mean(self) -> np.ndarray:
        """The mean of every column added, (k,)."""
        return self.total / max(self.n, 1)


class Sustained:
    """The largest mean |value| per channel over consecutive windows of SUSTAIN_S (by time
    stamp), chunk by chunk; `warnings` names every channel beyond what a vehicle sustains."""

    def __init__(self, names: tuple[str, ...], limits: tuple[float, ...], units: tuple[str, ...],
                 hints: tuple[str, ...]):
        self.names, self.limits, self.units, self.hints = names, np.asarray(limits), units, hints
        c = len(names)
        self.window = None           # index of the open window
        self.sum = np.zeros(c)
        self.count = 0
        self.worst = np.zeros(c)
        self.worst_t = np.zeros(c)

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        """Add samples: t (n,) [s], x (n, k)."""
        if not t.size:
            return
        w = np.floor(t / SUSTAIN_S).astype(np.int64)
        edges = np.flatnonzero(np.diff(w)) + 1
        starts = np.concatenate([[0], edges])
        sums = np.add.reduceat(np.abs(x), starts, axis=0)
        counts = np.diff(np.concatenate([starts, [t.size]]))
        for j, (s, cnt) in enumerate(zip(starts, counts)):
            if self.window is not None and w[s] != self.window:
                self._close()
            if self.window is None or w[s] != self.window:
                self.window, self.sum, self.count = int(w[s]), np.zeros(len(self.names)), 0
            self.sum = self.sum + sums[j]
            self.count += int(cnt)

    def _close(self) -> None:
        if self.count:
            mean = self.sum / self.count
            better = mean > self.worst
            self.worst = np.where(better, mean, self.worst)
            self.worst_t = np.where(better, self.window * SUSTAIN_S, self.worst_t)
        self.count = 0

    def warnings(self) -> list[str]:
        """The warnings of the sustained values found."""
        if self.window is not None:
            self._close()
            self.window = None
        out = []
        for name, lim, unit, hint, worst, t in zip(self.names, self.limits, self.units, self.hints,
                                                    self.worst, self.worst_t):
            if worst > lim:
                out.append(f"warning: channel {name}: |value| averages {worst:.4g} {unit} over "
                           f"{SUSTAIN_S:g} s from t = {t:.6g} s, beyond what a vehicle sustains "
                           f"({lim:.4g} {unit}){hint}")
        return out


# A road car's body (docs/errors.md, "Plausibility warnings"): what it can do, on 0.25 s means of
# the signed channels (a 0.25 s mean has its first zero at 4 Hz: vibration and a phone's
# rattle average out, the body's motion, its modes at 1-2 Hz, stays, at >= 0.78 of its peak).
BODY_WINDOW_S = 0.25
ROAD_MU = 1.5                 # tyre grip: road tyres reach 1.1-1.2, racing slicks (no aero) ~1.5
BODY_MODE_HZ = 1.5            # body roll, pitch and heave modes of road cars: 1-1.5 Hz
ROLL_TRAVEL_DEG = 6.0         # body roll at 1.2 g with a 5 deg/g roll gradient
PITCH_TRAVEL_DEG = 4.0        # dive under braking at the grip limit
HEAVE_TRAVEL_M = 0.1          # suspension travel to the bump stop
MIN_TURN_RADIUS_M = 5.0       # the tightest turning circle of a car
# peak rate of a travel oscillating at the body mode: travel · 2π·f; yaw: r = v/R with v·r <= μg
# at best sqrt(μg/R); heave: travel · (2π·f)²
ROAD_HORIZONTAL_MPS2 = ROAD_MU * G                                                    # 14.7 m/s²
ROAD_VERTICAL_MPS2 = HEAVE_TRAVEL_M * (2 * np.pi * BODY_MODE_HZ) ** 2                 # 8.9 m/s²
ROAD_ROLL_RADPS = np.radians(ROLL_TRAVEL_DEG) * 2 * np.pi * BODY_MODE_HZ             # 56.5 deg/s
ROAD_PITCH_RADPS = np.radians(PITCH_TRAVEL_DEG) * 2 * np.pi * BODY_MODE_HZ           # 37.7 deg/s
ROAD_YAW_RADPS = float(np.sqrt(ROAD_MU * G / MIN_TURN_RADIUS_M))                      # 98.1 deg/s


class RoadCarBody:
    """Windows of BODY_WINDOW_S (by time stamp) of the six channels, chunk by chunk: per check
    (horizontal |(ax, ay)|, |az|, |wx|, |wy|, |wz| of the window means) the worst window, its
    time and how many windows were beyond what a road car's body can do; `warnings` names each."""

    CHECKS = (("ax, ay", "horizontal acceleration", ROAD_HORIZONTAL_MPS2, "m/s²", 1.0,
               f"{ROAD_MU:g} g: the grip of any tyre without aero"),
              ("az", "vertical acceleration", ROAD_VERTICAL_MPS2, "m/s²", 1.0,
               f"{HEAVE_TRAVEL_M:g} m of suspension travel at its {BODY_MODE_HZ:g} Hz mode"),
              ("wx", "roll rate", ROAD_ROLL_RADPS, "deg/s", np.degrees(1.0),
               f"{ROLL_TRAVEL_DEG:g}° of body roll at its {BODY_MODE_HZ:g} Hz mode"),
              ("wy", "pitch rate", ROAD_PITCH_RADPS, "deg/s", np.degrees(1.0),
               f"{PITCH_TRAVEL_DEG:g}° of body pitch at its {BODY_MODE_HZ:g} Hz mode"),
              ("wz", "yaw rate", ROAD_YAW_RADPS, "deg/s", np.degrees(1.0),
               f"√(μg/R) at a {MIN_TURN_RADIUS_M:g} m turning radius"))

    def __init__(self):
        self.window = None
        self.sum, self.count = np.zeros(6), 0
        k = len(self.CHECKS)
        self.worst, self.worst_t, self.beyond = np.zeros(k), np.zeros(k), np.zeros(k, dtype=np.int64)

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        """t (n,) [s], x (n, 6) ax, ay, az [m/s², gravity excluded], wx, wy, wz [rad/s]."""
        if not t.size:
            return
        w = np.floor(t / BODY_WINDOW_S).astype(np.int64)
        starts = np.concatenate([[0], np.flatnonzero(np.diff(w)) + 1])
        sums = np.add.reduceat(x, starts, axis=0)
        counts = np.diff(np.concatenate([starts, [t.size]]))
        for j, s in enumerate(starts):
            if self.window is not None and w[s] != self.window:
                self._close()
            if self.window is None:
                self.window, self.sum, self.count = int(w[s]), np.zeros(6), 0
            self.sum = self.sum + sums[j]
            self.count += int(counts[j])

    def _close(self) -> None:
        if self.count:
            m = self.sum / self.count
            values = np.array([np.hypot(m[0], m[1]), abs(m[2]), abs(m[3]), abs(m[4]), abs(m[5])])
            limits = np.array([c[2] for c in self.CHECKS])
            self.beyond += values > limits
            better = values > self.worst
            self.worst = np.where(better, values, self.worst)
            self.worst_t = np.where(better, self.window * BODY_WINDOW_S, self.worst_t)
        self.window, self.count = None, 0

    def warnings(self) -> list[str]:
        """The warnings of the windows beyond a road car's limits."""
        if self.window is not None:
            self._close()
        out = []
        for (chan, what, lim, unit, to_unit, why), worst, t, n in zip(self.CHECKS, self.worst, self.worst_t,
                                                                   self.beyond):
            if n:
                out.append(f"warning: channel {chan}: {what} {worst * to_unit:.4g} {unit} ({BODY_WINDOW_S:g} s mean) "
                           f"at t = {t:.6g} s ({n} window(s) beyond), more than a road car can have "
                           f"({lim * to_unit:.3g} {unit}: {why}); a race car or kart may, a phone loose in its "
                           "mount or a wrong axis mapping does")
        return out


class MotionWarnings:
    """The motion checks of the six vehicle channels (ax … wz): what no vehicle sustains
    (`Sustained`), a mean forward acceleration no drive has (`forward_mean.ForwardMean`) and
    what a road car's body cannot do (`RoadCarBody`)."""

    def __init__(self, *checks):
        self.checks = checks

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        """Add samples: t (n,) [s], the six channels x (n, 6)."""
        for c in self.checks:
            c.add(t, x)

    def warnings(self) -> list[str]:
        """Each check's warnings; a channel that the first (what no vehicle sustains: a wrong
        unit, usually) names is not named again by the later ones."""
        out, named = [], set()
        for c in self.checks:
            for w in c.warnings():
                channels = set(w.split(":")[1].replace("channel", "").replace(" ", "").split(","))
                if not channels & named:
                    out.append(w)
                    named |= channels
        return out


def motion_warnings() -> MotionWarnings:
    """The motion checks of the six vehicle channels (ax … wz)."""
    acc_hint = "; check accel.unit (g read as m/s²?) and the mapping"
    rate_hint = "; deg/s read as rad/s? check gyro.unit"
    from mca_cli.io.forward_mean import ForwardMean

    return MotionWarnings(Sustained(("ax", "ay", "az", "wx", "wy", "wz"),
                                    (SUSTAINED_ACCEL_MPS2,) * 3 + (SUSTAINED_RATE_RADPS,) * 3,
                                    ("m/s²",) * 3 + ("rad/s",) * 3, (acc_hint,) * 3 + (rate_hint,) * 3),
                          ForwardMean(), RoadCarBody())
