"""The sign and unit checks of a log with a speed channel (docs/input-profiles.md, "Sign checks"):
ay against v·wz and ax against dv/dt, on the signals averaged to CHECK_RATE_HZ (vibration out).
Accumulated block by block as co-moments, so memory stays flat in the log's length: `mca check`
prints them, and every replay of such a log warns of a wrong sign or a unit read as another.
"""

from __future__ import annotations

import numpy as np

from mca_cli.conventions import G
from mca_cli.io.forward_mean import FLOOR_MPS2
from mca_cli.io.resample import Resampler

CHECK_RATE_HZ = 10.0    # the checks compare signals averaged to this rate (vibration out)
# a correlation reads as agreement from +0.5, as a wrong sign from −0.5; between, the log has too
# little of the manoeuvre (or too much noise) for the check to tell
SIGN_CLEAR = 0.5

# A unit read as another makes a channel follow the speed's kinematics at a fixed ratio: 1/g for
# accelerations logged in g, 1/3.6 for a speed in km/h (v and dv/dt both 3.6 times too large),
# 1/2.237 for mph, and the products; their inverses for the other way round; 180/pi and pi/180
# for a yaw rate read in the other angle unit (ay against v*wz only). Real logs read right give
# 0.74-1.0 (the comma2k19 highway 0.74: a phone's filtered, lagging accelerations against the
# speed's), so a unit mistake gives that band times the unit's ratio: a slope within
# UNIT_SLOPE_BAND of a ratio is a unit, not a vehicle.
UNIT_SLOPES = ((1 / G, "the accelerations look like they are in g, read as m/s² (set accel.unit: g", "ax ay"),
               (G, "the accelerations look like they are in m/s², read as g (set accel.unit: m/s^2", "ax ay"),
               (1 / 3.6, "the speed looks like it is in km/h, read as m/s (set speed.unit: km/h", "ax ay"),
               (3.6, "the speed looks like it is in m/s, read as km/h (set speed.unit: m/s", "ax ay"),
               (1 / 2.23694, "the speed looks like it is in mph, read as m/s (set speed.unit: mph", "ax ay"),
               (1 / (3.6 * G), "the accelerations look like g and the speed like km/h (set accel.unit: g and "
                               "speed.unit: km/h", "ax ay"),
               (180 / np.pi, "the yaw rate looks like it is in rad/s, read as deg/s (set gyro.unit: rad/s", "ay"),
               (np.pi / 180, "the yaw rate looks like it is in deg/s, read as rad/s (set gyro.unit: deg/s", "ay"))
UNIT_SLOPE_BAND = (0.65, 1.2)


class CoMoments:
    """Count, means, sums of squared deviations and the co-moment of a pair (a, b), merged block by
    block (Chan et al.'s pairwise update): the correlation and the least-squares fit a = slope·b +
    offset of everything added, as a two-pass computation over the whole series gives them."""

    def __init__(self):
        self.n, self.ma, self.mb, self.saa, self.sbb, self.sab = 0, 0.0, 0.0, 0.0, 0.0, 0.0

    def add(self, a: np.ndarray, b: np.ndarray) -> None:
        with np.errstate(all="ignore"):   # a speed at the edge of the floats: no check, not a warning
            self._add(a, b)

    def _add(self, a: np.ndarray, b: np.ndarray) -> None:
        m = a.size
        if not m:
            return
        ma, mb = float(a.mean()), float(b.mean())
        da, db = a - ma, b - mb
        n = self.n + m
        fa, fb = ma - self.ma, mb - self.mb
        self.saa += float((da * da).sum()) + fa * fa * self.n * m / n
        self.sbb += float((db * db).sum()) + fb * fb * self.n * m / n
        self.sab += float((da * db).sum()) + fa * fb * self.n * m / n
        self.ma += fa * m / n
        self.mb += fb * m / n
        self.n = n

    def corr(self) -> float | None:
        den = float(np.sqrt(self.saa * self.sbb))
        r = self.sab / den if den > 0 else None
        return r if r is not None and np.isfinite(r) else None

    def fit(self, r: float | None) -> tuple[bool, float, float]:
        """(fitted, slope, offset) of a on b: fitted where the correlation is clear either way (a
        flipped sign: a slope near −1, the offset still the constant); too weak, the channels as read."""
        fitted = r is not None and abs(r) >= SIGN_CLEAR and self.sbb > 0.0
        slope = self.sab / self.sbb if fitted else 1.0
        return fitted, slope, self.ma - slope * self.mb


def unit_warnings(pairs) -> list[str]:
    """A warning when a channel that agrees in sign with the speed's kinematics (correlation at
    least SIGN_CLEAR) is one of UNIT_SLOPES times their size, or sits a constant beyond them
    (the fit's offset): gravity on a horizontal axis (more than forward_mean.FLOOR_MPS2, a
    mount tilted 11.5°). pairs: (CoMoments, r, name, ref)."""
    out = []
    for moments, r, name, ref in pairs:
        fitted, slope, offset = moments.fit(r)
        if abs(offset) > FLOOR_MPS2:
            out.append(f"warning: {name} is {ref} {'+' if offset > 0 else '-'} {abs(offset):.3g} m/s² (expected "
                       f"{ref} alone): gravity on {name}, "
                       "or a tilted mount? check the axis mapping, accel.gravity_included and accel.level")
        if not (fitted and r >= SIGN_CLEAR):
            continue
        for unit, says, channels in UNIT_SLOPES:
            if name in channels.split() and UNIT_SLOPE_BAND[0] < slope / unit < UNIT_SLOPE_BAND[1]:
                out.append(f"warning: {name} is {slope:.3f} times {ref} (expected near 1): {says} in a profile: "
                           "a copy of configs/profiles/default.yaml with that key changed, docs/input-profiles.md)")
    return out


class SpeedChecks:
    """The checks' statistics of a log pushed in pieces (ax, ay, wz, v columns, in time order) on
    the log's CHECK_RATE_HZ grid; dv/dt by central differences, one-sided at the ends (as
    np.gradient of the whole series)."""

    def __init__(self, scan):
        self.slow = Resampler(scan.grid(CHECK_RATE_HZ))
        self.step = 1.0 / CHECK_RATE_HZ
        self.held = np.empty((0, 4))   # the last grid rows, whose dv/dt waits for the next one
        self.first = True
        self.ax_dvdt, self.ay_vwz = CoMoments(), CoMoments()

    def push(self, t: np.ndarray, x: np.ndarray) -> None:
        """The next samples of the log: t (m,) [s], x (m, 4) = ax, ay, wz, v."""
        self._rows(self.slow.push(t, x)[1], last=False)

    def finish(self) -> None:
        self._rows(self.slow.finish()[1], last=True)

    def _rows(self, x: np.ndarray, last: bool) -> None:
        rows = np.vstack([self.held, x]) if x.size else self.held
        if rows.shape[0] < 2:
            self.held = rows
            return
        v = rows[:, 3]
        with np.errstate(all="ignore"):   # a speed at the edge of the floats: no check, not a warning
            dvdt = np.empty(rows.shape[0])
            dvdt[1:-1] = (v[2:] - v[:-2]) / (2.0 * self.step)
            dvdt[0] = (v[1] - v[0]) / self.step
            dvdt[-1] = (v[-1] - v[-2]) / self.step
            vwz = v * rows[:, 2]
        lo = 0 if self.first else 1          # the first row's dv/dt is one-sided; later, row 0 was counted
        hi = rows.shape[0] if last else rows.shape[0] - 1   # the last row waits for its neighbour
        if hi > lo:
            self.ax_dvdt.add(rows[lo:hi, 0], dvdt[lo:hi])
            self.ay_vwz.add(rows[lo:hi, 1], vwz[lo:hi])
            self.first = False
        self.held = rows[-2:]

    def results(self) -> tuple[float | None, float | None, list[str]]:
        """(corr(ay, v·wz), corr(ax, dv/dt), the unit and gravity warnings); none for a log of fewer
        than 3 points on the checks' grid."""
        if self.ax_dvdt.n < 3:
            return None, None, []
        with np.errstate(all="ignore"):
            r_ay, r_ax = self.ay_vwz.corr(), self.ax_dvdt.corr()
            return r_ay, r_ax, unit_warnings(((self.ax_dvdt, r_ax, "ax", "dv/dt"), (self.ay_vwz, r_ay, "ay", "v*wz")))


def sign_warnings(r_ay: float | None, r_ax: float | None) -> list[str]:
    """The wrong signs among the correlations (`SpeedChecks.results`), as warnings: a replay's
    (`mca check` prints its verdicts instead)."""
    out = []
    if r_ay is not None and r_ay <= -SIGN_CLEAR:
        out.append(f"warning: corr(ay, v*wz) = {r_ay:+.3f}: one of ay, wz has the wrong sign (expected near +1; "
                   "mca check shows the sign checks, docs/input-profiles.md)")
    if r_ax is not None and r_ax <= -SIGN_CLEAR:
        out.append(f"warning: corr(ax, dv/dt) = {r_ax:+.3f}: ax has the wrong sign (expected near +1; mca check "
                   "shows the sign checks, docs/input-profiles.md)")
    return out
