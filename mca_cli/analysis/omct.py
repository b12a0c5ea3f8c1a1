"""Objective frequency-response test of an MCA (OMCT-style): signals, fits, analytic washout.

Each test drives the MCA with a sinusoid in one degree of freedom of the vehicle and measures
gain and phase, at the input frequency, of one simulator cue. The numeric parts live here and
take arrays and configs; running the replays is `run_omct`, writing files is the command's
(mca_cli/commands/omct.py). Definitions, amplitudes and choices: docs/omct.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from mca_cli.conventions import G
from mca_cli.config.washout import WashoutConfig
from mca_cli.core.map_lookup import grown_tilt_angle_rad, lagged_factor

# The OMCT's twelve frequencies, log-spaced at 0.2 decade from 0.1 rad/s.
FREQUENCIES_RADPS = tuple(round(10.0 ** (-1.0 + 0.2 * k), 3) for k in range(12))

# Input degrees of freedom: which column of the vehicle's (accel, omega) carries the sinusoid.
DOFS = {
    "surge": ("accel", 0), "sway": ("accel", 1), "heave": ("accel", 2),
    "roll": ("omega", 0), "pitch": ("omega", 1), "yaw": ("omega", 2),
}
DOF_UNIT = {"accel": "m/s^2", "omega": "rad/s"}


@dataclass(frozen=True)
class OmctTest:
    """One frequency-response test (docs/omct.md): a DOF driven by sines, one cue read back."""

    name: str
    dof: str          # input degree of freedom (a key of DOFS)
    input: str        # traces.csv column of the input (docs/fidelity.md)
    output: str       # traces.csv column of the output
    output_unit: str
    group: str        # "direct" or "cross-coupling"


TESTS = {t.name: t for t in (
    OmctTest("surge", "surge", "veh_fx", "sim_fx", "m/s^2", "direct"),
    OmctTest("sway", "sway", "veh_fy", "sim_fy", "m/s^2", "direct"),
    OmctTest("heave", "heave", "veh_fz", "sim_fz", "m/s^2", "direct"),
    OmctTest("roll", "roll", "veh_wx", "sim_wx", "rad/s", "direct"),
    OmctTest("pitch", "pitch", "veh_wy", "sim_wy", "rad/s", "direct"),
    OmctTest("yaw", "yaw", "veh_wz", "sim_wz", "rad/s", "direct"),
    # tilt coordination: the platform's pitch / roll angle (pose) per vehicle specific force
    OmctTest("surge_to_pitch", "surge", "veh_fx", "pitch", "rad", "cross-coupling"),
    OmctTest("sway_to_roll", "sway", "veh_fy", "roll", "rad", "cross-coupling"),
    # gravity leaking into the specific force when the platform rotates (a false cue)
    OmctTest("pitch_to_surge", "pitch", "veh_wy", "sim_fx", "m/s^2", "cross-coupling"),
    OmctTest("roll_to_sway", "roll", "veh_wx", "sim_fy", "m/s^2", "cross-coupling"),
)}


def input_unit(test: OmctTest) -> str:
    """The unit of a test's input amplitude (m/s² or rad/s)."""
    return DOF_UNIT[DOFS[test.dof][0]]


# Units the tables and the figure show (degrees at the edges; omct.json stays SI).
DISPLAY_UNITS = {"m/s^2": ("m/s²", 1.0), "rad/s": ("deg/s", math.degrees(1.0)), "rad": ("deg", math.degrees(1.0))}


def display_gain(test_name: str) -> tuple[str, float]:
    """(unit, factor from SI) of a test's gain as shown: '–' when input and output share a unit."""
    t = TESTS[test_name]
    (out_u, out_f), (in_u, in_f) = DISPLAY_UNITS[t.output_unit], DISPLAY_UNITS[input_unit(t)]
    if out_u == in_u:
        return "–", 1.0
    return f"{out_u} per {in_u}", out_f / in_f


# --- the washout's transfer functions (docs/algorithm.md), continuous or bilinear ----------

def _s_of(omega_radps, dt_s: float | None) -> np.ndarray:
    """s on the imaginary axis, or its bilinear (Tustin) image 2/T·(z−1)/(z+1), z = e^{jωT}:
    the kernel's trapezoidal filters are exactly the bilinear transform (docs/algorithm.md)."""
    w = np.asarray(omega_radps, dtype=float)
    if dt_s is None:
        return 1j * w
    z = np.exp(1j * w * dt_s)
    return 2.0 / dt_s * (z - 1.0) / (z + 1.0)


def _high_pass2(s, w, zeta):
    return s * s / (s * s + 2.0 * zeta * w * s + w * w)


def _low_pass2(s, w, zeta):
    return w * w / (s * s + 2.0 * zeta * w * s + w * w)


def washout_response(washout: WashoutConfig, test: str, omega_radps, *, discrete: bool = False) -> np.ndarray:
    """The linearised washout's frequency response of `test` (output per input, SI units),
    complex, at omega_radps; small inputs (soft limits, tilt-rate limit and asin linear), the
    adaptive unit off. discrete: the bilinear transform at the washout's rate instead of the
    continuous transfer function."""
    s = _s_of(omega_radps, 1.0 / washout.rate_hz if discrete else None)
    t, k, r = washout.translation, washout.tilt, washout.rotation
    two_pi = 2.0 * math.pi
    h_t = _high_pass2(s, two_pi * t.cutoff_hz, t.damping)
    if t.first_order_cutoff_hz > 0:
        h_t = h_t * s / (s + two_pi * t.first_order_cutoff_hz)
    h_k = _low_pass2(s, two_pi * k.cutoff_hz, k.damping)
    h_r = _high_pass2(s, two_pi * r.cutoff_hz, r.damping)
    # Tilt: pitch = −asin(f̃_x/g), roll = asin(f̃_y/g) of the low-passed scaled force f̃; gravity
    # in the tilted platform gives back +f̃ in sim_f (−g·sin(pitch) = f̃_x, g·sin(roll) = f̃_y).
    # Rotation: the angle is the integral 1/s of the high-passed rate; sim_fx = −g·sin(pitch),
    # sim_fy = g·cos(pitch)·sin(roll).
    responses = {
        "surge": t.scale[0] * h_t + k.scale[0] * h_k,
        "sway": t.scale[1] * h_t + k.scale[1] * h_k,
        "heave": t.scale[2] * h_t,
        "roll": r.scale[0] * h_r,
        "pitch": r.scale[1] * h_r,
        "yaw": r.scale[2] * h_r,
        "surge_to_pitch": -k.scale[0] / G * h_k,
        "sway_to_roll": k.scale[1] / G * h_k,
        "pitch_to_surge": -G * r.scale[1] * h_r / s,
        "roll_to_sway": G * r.scale[0] * h_r / s,
    }
    return np.asarray(responses[test], dtype=complex) * np.ones_like(s)


def linear_model_key(washout: WashoutConfig) -> tuple:
    """What the linearised washout depends on (two configs with equal keys have one model)."""
    t, k, r = washout.translation, washout.tilt, washout.rotation
    return (washout.rate_hz, t.scale, t.cutoff_hz, t.damping, t.first_order_cutoff_hz, k.scale, k.cutoff_hz,
            k.damping, r.scale, r.cutoff_hz, r.damping)


def slowest_decay_radps(washout: WashoutConfig) -> float:
    """The smallest decay rate −Re(p) over the washout filters' poles [1/s]."""
    return slowest_pole(washout)[1]


def slowest_pole(washout: WashoutConfig) -> tuple[str, float]:
    """The washout key whose filter has the slowest pole, and that pole's decay rate −Re(p) [1/s]."""
    two_pi = 2.0 * math.pi
    t, k, r = washout.translation, washout.tilt, washout.rotation
    rates = []
    for key, w, zeta in (("translation", two_pi * t.cutoff_hz, t.damping), ("tilt", two_pi * k.cutoff_hz, k.damping),
                         ("rotation", two_pi * r.cutoff_hz, r.damping)):
        # the slower root of s² + 2ζωs + ω²: ζω when complex, else ω(ζ − √(ζ² − 1)), written
        # ω / (ζ + √(ζ² − 1)) to keep it from rounding to 0 for a large ζ
        rates.append((key, zeta * w if zeta < 1.0 else w / (zeta + math.sqrt(zeta * zeta - 1.0))))
    if t.first_order_cutoff_hz > 0:
        rates.append(("translation.first_order_cutoff_hz", two_pi * t.first_order_cutoff_hz))
    return min(rates, key=lambda kr: kr[1])


# The transient of the slowest pole, t·e^(−σt) for a double pole, is below 1e-4 of its start
# after 12 time constants.
SETTLE_TIME_CONSTANTS = 12.0
MIN_FIT_S = 10.0       # fit over at least this long, and
MIN_FIT_PERIODS = 2    # at least this many whole periods


def settle_time_s(washout: WashoutConfig) -> float:
    """How long each test runs before its fit window: 12 time constants of the slowest pole."""
    return SETTLE_TIME_CONSTANTS / slowest_decay_radps(washout)


# Caps of the test's work (docs/omct.md), checked before it runs: the settling of the slowest
# pole (the shipped washout: 19 s) and the samples of one test, settling and fit window, at
# the MCA rate (the shipped washout at 100 Hz: 14 500; inputs and traces of 4e6 samples are
# about 0.5 GB).
MAX_SETTLE_S = 600.0
MAX_TEST_SAMPLES = 4_000_000


def work_problem(washout: WashoutConfig, frequencies_radps=FREQUENCIES_RADPS) -> tuple[str, str] | None:
    """(washout key, problem) when the test of this washout would pass a cap; else None."""
    key, rate = slowest_pole(washout)
    settle = SETTLE_TIME_CONSTANTS / rate
    if not settle <= MAX_SETTLE_S:
        return key, (f"its slowest pole decays at {rate:.3g} 1/s: the test would settle {settle:.3g} s before each "
                     f"fit (expected at most {MAX_SETTLE_S:g} s, i.e. a decay rate of at least "
                     f"{SETTLE_TIME_CONSTANTS / MAX_SETTLE_S:g} 1/s; check cutoff_hz and damping)")
    w = min(frequencies_radps)
    n = math.ceil(settle * washout.rate_hz) + round(fit_periods(w) * 2.0 * math.pi / w * washout.rate_hz)
    if n > MAX_TEST_SAMPLES:
        return "rate_hz", (f"the test at {w:g} rad/s would run {n:,} samples at {washout.rate_hz:g} Hz (expected at "
                           f"most {MAX_TEST_SAMPLES:,}; a lower MCA rate)")
    return None


def fit_periods(omega_radps: float) -> int:
    """Whole periods fitted at omega_radps [rad/s]: at least MIN_FIT_PERIODS and MIN_FIT_S
    seconds."""
    period = 2.0 * math.pi / omega_radps
    return max(MIN_FIT_PERIODS, math.ceil(MIN_FIT_S / period))


@dataclass(frozen=True)
class SineInput:
    """One sinusoidal replay: the vehicle's inputs (n, 3) and where the fit window starts."""

    time_s: np.ndarray
    accel_mps2: np.ndarray   # gravity excluded (docs: drive CSV form)
    omega_radps: np.ndarray
    fit_start: int           # first sample of the fit window (the window runs to the end)


def sine_input(dof: str, amplitude: float, omega_radps: float, rate_hz: float, settle_s: float) -> SineInput:
    """amplitude·sin(ωt) in `dof` from t = 0, for settle_s and then whole periods to fit."""
    dt = 1.0 / rate_hz
    period = 2.0 * math.pi / omega_radps
    fit_start = math.ceil(settle_s * rate_hz)
    n = fit_start + max(2, round(fit_periods(omega_radps) * period * rate_hz))
    t = np.arange(n) * dt
    accel, omega = np.zeros((n, 3)), np.zeros((n, 3))
    kind, axis = DOFS[dof]
    (accel if kind == "accel" else omega)[:, axis] = amplitude * np.sin(omega_radps * t)
    return SineInput(t, accel, omega, fit_start)


def fit_sinusoid(time_s: np.ndarray, y: np.ndarray, omega_radps: float) -> tuple[complex, float, float]:
    """Least squares y ≈ a·sin(ωt) + b·cos(ωt) + c → (phasor P = a + j·b, offset c, rms of
    the residual); y ≈ |P|·sin(ωt + arg P), so arg P is the lead over sin(ωt)."""
    wt = omega_radps * np.asarray(time_s, dtype=float)
    basis = np.column_stack([np.sin(wt), np.cos(wt), np.ones_like(wt)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    resid = y - basis @ coef
    return complex(coef[0], coef[1]), float(coef[2]), float(np.sqrt(np.mean(resid * resid)))


def principal_phase_deg(phase_deg) -> np.ndarray:
    """Into (−180°, 180°]: the one wrapping of every reported phase (docs/omct.md), so that a
    near-zero lag reads near 0° in every test (surge −3.7°, sway → roll −3.6° at 0.1 rad/s)."""
    p = np.asarray(phase_deg, dtype=float)
    return p - 360.0 * np.ceil((p - 180.0) / 360.0)


def wrap_deg(phase_deg) -> np.ndarray:
    """Into [−180°, 180°) (a difference of two phases)."""
    return (np.asarray(phase_deg, dtype=float) + 180.0) % 360.0 - 180.0


# the soft limit u/√(1+(u/L)²) "acts" on a test when it lowers the fundamental's gain by more
# than this share (its describing function): below it, two gain curves are one on the figure's
# log axis (2 % is 0.009 of a decade)
SOFT_LIMIT_ACTS = 0.02


def soft_limit_gain(ratio: float) -> float:
    """The describing function of u/√(1+(u/L)²) for a sine of amplitude ratio·L: the
    fundamental's amplitude over ratio·L, (2/π)∫₀^π sin²θ/√(1 + ratio² sin²θ) dθ (midpoint rule on
    2000 points: exact to 1e-9 for this smooth periodic integrand)."""
    theta = (np.arange(2000) + 0.5) * (math.pi / 2000)
    s2 = np.sin(theta) ** 2
    return float(2.0 / math.pi * np.sum(s2 / np.sqrt(1.0 + ratio * ratio * s2)) * (math.pi / 2000))


@lru_cache(maxsize=None)
def soft_limit_acting_ratio(share: float = SOFT_LIMIT_ACTS) -> float:
    """The amplitude ratio u/L above which the soft limit lowers the fundamental by more than
    `share` (bisection on the monotone soft_limit_gain; 0.2349 for 2 %)."""
    lo, hi = 0.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if soft_limit_gain(mid) > 1.0 - share else (lo, mid)
    return 0.5 * (lo + hi)


# --- amplitudes: the linear range of the washout ------------------------------------------

SOFT_LIMIT_SHARE = 0.05   # scaled input ≤ 5 % of its soft limit: the fundamental within 0.1 %
TILT_LIMIT_SHARE = 0.5    # tilt rate and angle at most half their limits at every frequency
FALLBACK_AMPLITUDE = {"accel": 1.0, "omega": math.radians(5.0)}  # a channel scaled by 0


def linear_amplitudes(washout: WashoutConfig, frequencies_radps=FREQUENCIES_RADPS) -> dict[str, float]:
    """Input amplitude per degree of freedom (m/s² or rad/s) inside the washout's linear range:
    the scaled input at most 5 % of its soft limit (u/√(1+(u/L)²) then gives the fundamental
    within 0.1 % of linear), and for surge and sway the linear tilt's rate and angle at most
    half their limits at every test frequency."""
    t, k, r = washout.translation, washout.tilt, washout.rotation
    w = np.asarray(frequencies_radps, dtype=float)
    amps = {}
    for dof, (kind, axis) in DOFS.items():
        scale, limit = ((t.scale[axis], t.limit_mps2[axis]) if kind == "accel"
                        else (r.scale[axis], r.limit_radps[axis]))
        bounds = [SOFT_LIMIT_SHARE * limit / scale] if scale > 0 else []
        if dof in ("surge", "sway") and k.scale[axis] > 0:
            # the linear tilt angle per input [rad per m/s²]
            per_input = np.abs(washout_response(washout, "surge_to_pitch" if axis == 0 else "sway_to_roll", w))
            bounds.append(TILT_LIMIT_SHARE * k.rate_limit_radps / float(np.max(w * per_input)))
            bounds.append(TILT_LIMIT_SHARE * k.angle_limit_rad / float(np.max(per_input)))
        amps[dof] = min(bounds) if bounds else FALLBACK_AMPLITUDE[kind]
    return amps


# --- running the tests --------------------------------------------------------------------

@dataclass(frozen=True)
class Cues:
    """What an algorithm made of one test signal (arrays (n, ...), SI, as the traces)."""

    pose: np.ndarray          # (n, 6) x, y, z [m], roll, pitch, yaw [rad]
    sim_f_mps2: np.ndarray    # (n, 3)
    sim_w_radps: np.ndarray   # (n, 3)
    excursion: np.ndarray     # (n, 6) normalised actuator excursion e_i
    velocity_ratio: np.ndarray  # (n, 6) actuator velocity / max velocity
    scale: np.ndarray | None = None          # (n,) adaptive factors, None for algorithms without
    filter_factor: np.ndarray | None = None

    def column(self, name: str) -> np.ndarray:
        """The (n,) cue or pose column of that traces.csv name (sim_fx…sim_wz, x…yaw)."""
        if name.startswith("sim_f"):
            return self.sim_f_mps2[:, "xyz".index(name[-1])]
        if name.startswith("sim_w"):
            return self.sim_w_radps[:, "xyz".index(name[-1])]
        return self.pose[:, ("x", "y", "z", "roll", "pitch", "yaw").index(name)]


ZERO_GAIN = 1e-10   # [SI] below this a fitted response is rounding, not a cue

Responder = Callable[[np.ndarray, np.ndarray], Cues]   # (accel, omega) → cues, fresh state each call


@dataclass
class OmctResult:
    """One test over the frequencies. Gains in output unit per input unit (SI); phases are the
    output's lead over the input [deg]; linear_* the analytic washout (None without one)."""

    test: OmctTest
    amplitude: float
    frequency_radps: list[float]
    gain: list[float] = field(default_factory=list)
    phase_deg: list[float] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)      # rms misfit / fitted amplitude
    active_limits: list[list[str]] = field(default_factory=list)
    max_excursion: list[float] = field(default_factory=list)
    scale_min: list[float | None] = field(default_factory=list)
    linear_gain: list[float] | None = None
    linear_phase_deg: list[float] | None = None

    def to_dict(self) -> dict:
        """The test's entry of omct.json: gain and phase per frequency, with the input, output and
        units."""
        t = self.test
        out = {"input": t.input, "input_unit": input_unit(t), "output": t.output, "output_unit": t.output_unit,
               "gain_unit": f"({t.output_unit})/({input_unit(t)})", "group": t.group,
               "frequency_radps": self.frequency_radps, "amplitude": self.amplitude,
               "gain": self.gain, "phase_deg": self.phase_deg, "residual": self.residual,
               "active_limits": self.active_limits, "max_excursion": self.max_excursion,
               "scale_min": self.scale_min}
        if self.linear_gain is not None:
            out["linear_gain"] = self.linear_gain
            out["linear_phase_deg"] = self.linear_phase_deg
        return out


@dataclass
class OmctRun:
    """Every test of one run (an algorithm with a washout and an amplitude scale), as omct.json
    holds it."""

    label: str
    algorithm: str
    washout: WashoutConfig
    amplitude_scale: float
    settle_s: float
    amplitudes: dict[str, float]
    tests: dict[str, OmctResult]
    inputs: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The run's entry of omct.json."""
        return {"label": self.label, "algorithm": self.algorithm, "inputs": self.inputs,
                "rate_hz": self.washout.rate_hz, "amplitude_scale": self.amplitude_scale,
                "settle_s": self.settle_s, "linear_amplitudes": self.amplitudes,
                "tests": {name: r.to_dict() for name, r in self.tests.items()}}


def active_limits(sig: SineInput, cues: Cues, dof: str, washout: WashoutConfig | None,
                  tilt_growth: tuple[float, float, float] | None = None) -> list[str]:
    """Which nonlinear parts acted on this replay: soft_limit (the scaled input large enough for
    the limit to lower the fundamental by more than SOFT_LIMIT_ACTS, 2 %), tilt_rate / tilt_angle (surge, sway: the pose's tilt within 0.1 % of the limit),
    stroke / velocity (an actuator beyond ±1 of its excursion or velocity), adaptive (a factor
    below its start in the fitted periods). washout None: an algorithm without one (only the actuator limits).
    tilt_growth: where the map lets the tilt angle grow with the factor (map_lookup.tilt_room_on),
    the angle limit is the one at each sample's factor, lagged as the kernel lags it."""
    active = []
    if washout is not None:
        active += _washout_limits(sig, cues, dof, washout, tilt_growth)
    if np.max(np.abs(cues.excursion)) > 1.0:
        active.append("stroke")
    if np.max(np.abs(cues.velocity_ratio)) > 1.0:
        active.append("velocity")
    fit = slice(sig.fit_start, None)   # a factor lowered by the start from rest and back by then bends nothing
    if cues.scale is not None and (np.min(cues.scale[fit]) < cues.scale[0] or np.min(cues.filter_factor[fit]) < cues.filter_factor[0]):
        active.append("adaptive")
    return active


def _washout_limits(sig: SineInput, cues: Cues, dof: str, washout: WashoutConfig, tilt_growth) -> list[str]:
    kind, axis = DOFS[dof]
    t, k, r = washout.translation, washout.tilt, washout.rotation
    peak = float(np.max(np.abs((sig.accel_mps2 if kind == "accel" else sig.omega_radps)[:, axis])))
    scale, limit = (t.scale[axis], t.limit_mps2[axis]) if kind == "accel" else (r.scale[axis], r.limit_radps[axis])
    active = []
    if scale * peak > soft_limit_acting_ratio() * limit:
        active.append("soft_limit")
    if dof in ("surge", "sway"):
        tilt = cues.pose[:, 4 if dof == "surge" else 3]
        if np.max(np.abs(np.diff(tilt))) * washout.rate_hz >= 0.999 * k.rate_limit_radps:
            active.append("tilt_rate")
        grows = tilt_growth is not None and cues.scale is not None
        limit = grown_tilt_angle_rad(tilt_growth, lagged_factor(cues.scale, washout.rate_hz)[0]) if grows else k.angle_limit_rad
        if np.any(np.abs(tilt) >= 0.999 * limit):
            active.append("tilt_angle")
    return active


def run_omct(respond: Responder, washout: WashoutConfig, amplitudes: dict[str, float], *,
             label: str, algorithm: str, amplitude_scale: float = 1.0, linear_model: bool = True,
             frequencies_radps=FREQUENCIES_RADPS, tests=tuple(TESTS), progress=None,
             tilt_growth: tuple[float, float, float] | None = None) -> OmctRun:
    """Every test at every frequency: one replay per (input degree of freedom, frequency), each
    from the neutral pose at rest, fitted on whole periods after settle_time_s. tilt_growth: as
    `active_limits`."""
    freqs = [float(w) for w in frequencies_radps]
    settle = settle_time_s(washout)
    chosen = [TESTS[name] for name in tests]
    results = {t.name: OmctResult(t, amplitude_scale * amplitudes[t.dof], freqs) for t in chosen}
    phasors = {t.name: [] for t in chosen}
    dofs = [d for d in DOFS if any(t.dof == d for t in chosen)]
    total, done = len(dofs) * len(freqs), 0
    for dof in dofs:
        amp = amplitude_scale * amplitudes[dof]
        for w in freqs:
            sig = sine_input(dof, amp, w, washout.rate_hz, settle)
            cues = respond(sig.accel_mps2, sig.omega_radps)
            window = slice(sig.fit_start, None)
            active = active_limits(sig, cues, dof, washout if linear_model else None, tilt_growth)
            for t in chosen:
                if t.dof != dof:
                    continue
                p, _, rms = fit_sinusoid(sig.time_s[window], cues.column(t.output)[window], w)
                phasors[t.name].append(p / amp)
                res = results[t.name]
                res.residual.append(rms / abs(p) if abs(p) > 0 else float("nan"))
                res.active_limits.append(active)
                res.max_excursion.append(float(np.max(np.abs(cues.excursion))))
                res.scale_min.append(None if cues.scale is None else float(np.min(cues.scale)))
            done += 1
            if progress is not None:
                progress(done, total)
    for t in chosen:
        res, p = results[t.name], np.asarray(phasors[t.name])
        # a response at rounding level is none (a channel scaled by 0): gain 0, no phase
        p = np.where(np.abs(p) < ZERO_GAIN, 0.0, p)
        res.gain = [float(v) for v in np.abs(p)]
        phase = principal_phase_deg(np.degrees(np.angle(p)))
        if linear_model:
            h = washout_response(washout, t.name, freqs)
            model = principal_phase_deg(np.degrees(np.angle(h))) if np.all(h != 0) else np.full(len(freqs), np.nan)
            res.linear_gain = [float(v) for v in np.abs(h)]
            res.linear_phase_deg = [float(v) for v in model]
        res.phase_deg = [float(v) if g > 0 else float("nan") for v, g in zip(phase, res.gain)]
    return OmctRun(label, algorithm, washout, amplitude_scale, settle, dict(amplitudes), results)


PLATFORM_SHARE = 0.5   # the test moves the actuators at most half way to the map's safe-box edge


def fit_to_platform(respond: Responder, washout: WashoutConfig, amplitudes: dict[str, float],
                    excursion_room: float, velocity_room: float,
                    frequencies_radps=FREQUENCIES_RADPS) -> dict[str, float]:
    """The amplitudes, each lowered (never raised) so that at every frequency the actuators move
    at most half the room from their neutral excursion and half the room in velocity (ratio
    to the velocity limit). The rooms are the scale map's safe box, where the adaptive unit
    returns exactly 1 (kernel.safe_box), less the neutral pose's excursion. One pilot replay
    per degree of freedom and frequency through `respond` (classical); the washout is linear
    at these amplitudes, so the excursions scale with them."""
    settle = settle_time_s(washout)
    out = {}
    for dof, amp in amplitudes.items():
        worst_e = worst_v = 0.0
        for w in frequencies_radps:
            sig = sine_input(dof, amp, float(w), washout.rate_hz, settle)
            cues = respond(sig.accel_mps2, sig.omega_radps)
            worst_e = max(worst_e, float(np.max(np.abs(cues.excursion - cues.excursion[0]))))
            worst_v = max(worst_v, float(np.max(np.abs(cues.velocity_ratio))))
        factor = 1.0
        if excursion_room > 0 and worst_e > 0:
            factor = min(factor, PLATFORM_SHARE * excursion_room / worst_e)
        if velocity_room > 0 and worst_v > 0:
            factor = min(factor, PLATFORM_SHARE * velocity_room / worst_v)
        out[dof] = amp * factor
    return out
