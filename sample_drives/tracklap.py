"""A quasi-steady-state (QSS) racetrack lap from a closed race line.

The car is a point mass on the race line. Along the line (arc length s):

1. Curvature κ(s) [1/m], signed, counter-clockwise (left turn) positive, from a periodic
   cubic spline through the points, smoothed by a periodic Gaussian over ``smooth_m``.
2. Speed limit from the lateral grip, v_lat(s) = sqrt(μ·g / |κ|), capped at ``v_max``.
3. A forward pass (acceleration) and a backward pass (braking) under a friction ellipse
   (a_x / a_max)² + (a_y / (μ·g))² ≤ 1, with a_max the drive-acceleration limit when
   speeding up and the braking limit when slowing down. The passes start at the point of
   lowest v_lat, which the car passes at exactly that speed, so the result is periodic: a
   flying lap whose end speed equals its start speed (no standing start).
4. Time from ds / v with constant acceleration per step, then sampling at ``rate_hz``.

Output drive: ax = dv/dt, ay = v²·κ, wz = v·κ; az = 0 and wx = wy = 0. This is a planar
point-mass model: no aerodynamic drag or downforce, no gear shifts, no load transfer, and
hence no body roll, pitch or heave, no slip angle (the car yaws with the path), no track
banking or elevation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from mca_cli.conventions import G
from mca_cli.io.drive import Drive
from mca_cli.errors import InputError


@dataclass(frozen=True)
class CarLimits:
    """Limits of a generic sports car (road tyres on a dry track), SI units.

    mu : lateral friction coefficient; lateral limit μ·g [-] (1.3 → 12.7 m/s²).
    accel_max_mps2 : drive (traction/power) acceleration limit on a straight [m/s²].
    brake_max_mps2 : braking deceleration limit on a straight [m/s²], positive.
    v_max_mps : top speed [m/s] (80 m/s = 288 km/h).
    """

    mu: float = 1.3
    accel_max_mps2: float = 5.0
    brake_max_mps2: float = 11.0
    v_max_mps: float = 80.0

    def __post_init__(self):
        for name in ("mu", "accel_max_mps2", "brake_max_mps2", "v_max_mps"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(None, name, f"expected a positive number, got {value!r}")

    @property
    def lateral_max_mps2(self) -> float:
        return self.mu * G


@dataclass(frozen=True)
class QssLap:
    """A QSS lap along the race line, at nodes s = 0, ds, 2 ds, ... (the last node closes the loop).

    s_m : (m+1,) [m]; kappa_1pm : (m+1,) [1/m]; v_mps : (m+1,) [m/s]; t_s : (m+1,) [s];
    accel_seg_mps2 : (m,) [m/s²] constant longitudinal acceleration of each step.
    """

    s_m: np.ndarray
    kappa_1pm: np.ndarray
    v_mps: np.ndarray
    t_s: np.ndarray
    accel_seg_mps2: np.ndarray
    car: CarLimits
    source: str

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    @property
    def lap_time_s(self) -> float:
        return float(self.t_s[-1])

    def sample(self, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s [m], v [m/s], ax [m/s²]) at times within [0, lap_time], exact for constant
        acceleration per step; κ is linear in s within a step."""
        t = np.asarray(time_s, dtype=float)
        k = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, self.accel_seg_mps2.size - 1)
        tau = t - self.t_s[k]
        a = self.accel_seg_mps2[k]
        v = np.maximum(self.v_mps[k] + a * tau, 0.0)
        s = np.minimum(self.s_m[k] + self.v_mps[k] * tau + 0.5 * a * tau**2, self.s_m[k + 1])
        return s, v, a

    def to_drive(self, rate_hz: float = 100.0, laps: int = 1) -> Drive:
        """The lap (repeated ``laps`` times) as a Drive sampled at rate_hz from t = 0."""
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InputError(None, "rate_hz", f"expected a positive number of Hz, got {rate_hz!r}")
        if int(laps) != laps or laps < 1:
            raise InputError(None, "laps", f"expected a whole number >= 1, got {laps!r}")
        total = self.lap_time_s * laps
        time = np.arange(int(np.floor(total * rate_hz + 1e-9)) + 1) / rate_hz
        s, v, ax = self.sample(np.mod(time, self.lap_time_s))
        kappa = np.interp(s, self.s_m, self.kappa_1pm)
        zeros = np.zeros_like(time)
        accel = np.column_stack([ax, v**2 * kappa, zeros])
        omega = np.column_stack([zeros, zeros, v * kappa])
        c = self.car
        notes = (f"QSS lap of race line {self.source}: {self.length_m:.0f} m, lap time "
                 f"{self.lap_time_s:.2f} s, {laps} lap(s) at {rate_hz:g} Hz; mu {c.mu:g}, accel "
                 f"{c.accel_max_mps2:g} m/s², braking {c.brake_max_mps2:g} m/s², v_max "
                 f"{c.v_max_mps:g} m/s; planar point mass (az = wx = wy = 0)",)
        return Drive(time, accel, omega, self.source, notes)

    def extra_columns(self, drive: Drive) -> dict[str, np.ndarray]:
        """Speed and distance traces matching ``to_drive`` output, for checks and plots."""
        s, v, _ = self.sample(np.mod(drive.time_s, self.lap_time_s))
        return {"speed_mps": v, "distance_m": s}


def read_raceline(path) -> np.ndarray:
    """Points (n, 2) [m] of a closed race line CSV ('# x_m,y_m' header, x,y per line)."""
    path = Path(path)
    src = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(path), None, "file not found") from None
    except UnicodeDecodeError:
        raise InputError(src, None, "not UTF-8 text; expected a CSV of x_m,y_m points") from None
    except OSError as err:
        raise InputError(str(path), None, f"cannot be read ({err.strerror})") from None
    points = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split(",")
        if len(fields) < 2:
            raise InputError(src, f"line {number}", f"expected 'x_m,y_m', got {line!r}")
        try:
            x, y = float(fields[0]), float(fields[1])
        except ValueError:
            if not points:
                continue  # a header line without '#'
            raise InputError(src, f"line {number}", f"expected two numbers x_m,y_m, got {line!r}") from None
        if not (np.isfinite(x) and np.isfinite(y)):
            raise InputError(src, f"line {number}", f"expected finite numbers, got {line!r}")
        points.append((x, y))
    xy = np.array(points, dtype=float).reshape(-1, 2)
    if len(xy) > 1 and np.allclose(xy[0], xy[-1]):
        xy = xy[:-1]
    if len(xy) < 8:
        raise InputError(src, None, f"expected a closed race line of at least 8 points, got {len(xy)}")
    steps = np.linalg.norm(np.diff(np.vstack([xy, xy[:1]]), axis=0), axis=1)
    if np.any(steps == 0):
        k = int(np.argmax(steps == 0))
        raise InputError(src, f"point {k + 2}", "repeats the previous point; expected distinct points")
    return xy


def curvature_along(xy: np.ndarray, ds_m: float = 1.0, smooth_m: float = 8.0
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Signed curvature of a closed line at uniform arc length.

    xy : (n, 2) [m], the line's points in driving order (not repeating the first).
    Returns s (m+1,) [m] from 0 to the lap length and κ (m+1,) [1/m], left turns positive,
    smoothed by a periodic Gaussian of standard deviation smooth_m [m] (0: none).
    """
    closed = np.vstack([xy, xy[:1]])
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    spline = CubicSpline(chord, closed, bc_type="periodic")
    # re-parametrise by the spline's own arc length (chords under-measure in corners)
    fine = np.linspace(0.0, chord[-1], 20 * len(closed) + 1)
    speed = np.linalg.norm(spline(fine, 1), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine))])
    m = max(int(round(arc[-1] / ds_m)), 8)
    s = np.linspace(0.0, arc[-1], m + 1)
    u = np.interp(s, arc, fine)
    d1, d2 = spline(u, 1), spline(u, 2)
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3
    if smooth_m > 0:
        step = s[1] - s[0]
        kappa[:-1] = gaussian_filter1d(kappa[:-1], smooth_m / step, mode="wrap")
        kappa[-1] = kappa[0]
    return s, kappa


def speed_profile(s_m: np.ndarray, kappa_1pm: np.ndarray, car: CarLimits) -> np.ndarray:
    """Periodic QSS speed (m+1,) [m/s] at the nodes of a closed lap (last node = first)."""
    m = s_m.size - 1
    ds = np.diff(s_m)
    kap = np.abs(kappa_1pm[:-1])
    ay_max = car.lateral_max_mps2
    with np.errstate(divide="ignore"):
        v_lat = np.where(kap > 0, np.sqrt(ay_max / np.where(kap > 0, kap, 1.0)), np.inf)
    v_lim = np.minimum(v_lat, car.v_max_mps)
    start = int(np.argmin(v_lim))
    order = (start + np.arange(m + 1)) % m           # one full loop, back to the start node
    lim = v_lim[order]
    kk = kap[order]
    dsl = ds[order[:-1]]

    def grip_left(v_a: float, v_b: float, k_a: float, k_b: float) -> float:
        ay = max(v_a**2 * k_a, v_b**2 * k_b)
        return np.sqrt(max(0.0, 1.0 - (ay / ay_max) ** 2))

    fwd = lim.copy()
    for i in range(m):
        # ellipse checked at both ends of the step: first with the end speed as it would be
        # without the grip used at the end node, then again with that speed (never larger)
        cand = np.sqrt(fwd[i] ** 2 + 2 * car.accel_max_mps2 * grip_left(fwd[i], 0, kk[i], 0) * dsl[i])
        cand = min(cand, lim[i + 1])
        cand = min(cand, np.sqrt(fwd[i] ** 2 + 2 * car.accel_max_mps2
                                 * grip_left(fwd[i], cand, kk[i], kk[i + 1]) * dsl[i]))
        fwd[i + 1] = min(lim[i + 1], cand)
    bwd = fwd.copy()
    for i in range(m, 0, -1):
        cand = np.sqrt(bwd[i] ** 2 + 2 * car.brake_max_mps2 * grip_left(bwd[i], 0, kk[i], 0) * dsl[i - 1])
        cand = min(cand, bwd[i - 1])
        cand = min(cand, np.sqrt(bwd[i] ** 2 + 2 * car.brake_max_mps2
                                 * grip_left(bwd[i], cand, kk[i], kk[i - 1]) * dsl[i - 1]))
        bwd[i - 1] = min(bwd[i - 1], cand)
    v = np.empty(m + 1)
    v[order[:-1]] = bwd[:-1]
    v[m] = v[0]
    return v


def qss_lap(xy: np.ndarray, car: CarLimits = CarLimits(), ds_m: float = 1.0,
            smooth_m: float = 8.0, source: str = "race line") -> QssLap:
    """The QSS lap of a closed race line xy (n, 2) [m] in driving order."""
    s, kappa = curvature_along(np.asarray(xy, dtype=float), ds_m, smooth_m)
    v = speed_profile(s, kappa, car)
    ds = np.diff(s)
    accel = (v[1:] ** 2 - v[:-1] ** 2) / (2 * ds)
    t = np.concatenate([[0.0], np.cumsum(2 * ds / (v[1:] + v[:-1]))])
    return QssLap(s, kappa, v, t, accel, car, source)


def lap_drive(path, car: CarLimits = CarLimits(), rate_hz: float = 100.0, laps: int = 1,
              ds_m: float = 1.0, smooth_m: float = 8.0) -> Drive:
    """Read a race-line CSV and return its QSS flying lap as a Drive at rate_hz."""
    path = Path(path)
    lap = qss_lap(read_raceline(path), car, ds_m, smooth_m, source=path.name)
    return lap.to_drive(rate_hz, laps)
