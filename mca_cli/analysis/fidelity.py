"""Cue-fidelity metrics (docs/fidelity.md): how well the simulator's cues follow the vehicle's.

Every metric is defined, with formula, unit and sign convention, in ``docs/fidelity.md``.
All functions are pure: arrays in, plain ``float``/``int``/``None`` out (JSON-ready).

Conventions used here
---------------------
- Signals are per axis in the vehicle/platform frame (ISO 8855: x forward, y left, z up);
  specific force [m/s²] includes gravity (a vehicle at rest has f = (0, 0, +g)), angular
  rate [rad/s] is (roll, pitch, yaw) rate.
- For the specific-force **z** axis every metric is computed on the heave part f_z − g
  (and, for perceived signals, on f̂_z − K·g, the otolith's output at rest). RMSE, Pearson
  and delay do not change under a common offset; gain and false cues only mean something
  once the constant 1 g is taken out (otherwise gain ≈ 1 and "opposite sign" never happens).
- Delay: positive = the simulator lags the vehicle.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from mca_cli.conventions import G
from mca_cli.errors import InputError
from mca_cli.analysis.perception import CANAL_TELBAN_2005, OTOLITH_TELBAN_2005, SosStream, canal_sos, otolith_sos

__all__ = ["G", "DEFAULT_THRESHOLDS", "AxisSums", "FidelitySums", "axis_metrics", "fidelity"]

AXES = ("x", "y", "z")

# Perception thresholds (Telban & Cardullo 2005, NASA/CR-2005-213747; see docs/fidelity.md).
DEFAULT_THRESHOLDS: dict[str, dict[str, float]] = {
    "specific_force": {"x": 0.17, "y": 0.17, "z": 0.28},  # [m/s²]
    "angular_rate": {  # [rad/s]: roll 3.0, pitch 3.6, yaw 2.6 deg/s
        "x": math.radians(3.0),
        "y": math.radians(3.6),
        "z": math.radians(2.6),
    },
}

# Axes averaged in the summary: the tilt/translation cue axes for specific force (x, y);
# all three rotation axes for angular rate.
SUMMARY_SF_AXES = ("x", "y")
SUMMARY_W_AXES = ("x", "y", "z")


def _as_1d(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise InputError(None, name, f"expected a non-empty 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(None, name, "contains NaN or infinite values")
    return a


# Signals whose spread (constant test) or magnitude (zero test) stays within this many SI
# units (m/s² or rad/s) are treated as constant / zero: far below any perception threshold,
# and it keeps round-off (e.g. f̂_z − K·g of a drive at rest, ~1e-15) from producing
# meaningless gains and correlations.
ZERO_TOL = 1e-9
# a delay is reported where the simulator follows the vehicle at some lag: the normalised
# cross-correlation's peak at least this (a quarter of the variance explained, ρ² = 0.25)
DELAY_MIN_CORRELATION = 0.5


class AxisSums:
    """The fidelity sums of m axes (columns) accumulated over blocks of a drive.

    RMSE, Pearson, gain and false cues are sums; the normalised cross-correlation over lags
    |k| ≤ max_lag is too: Σ sim[n+k]·veh[n] gets, from each block, the pairs whose later
    sample is in that block, which needs only the last max_lag samples of the blocks before
    (the pairs within those are taken out again). The overlap means and energies at the end
    come from the first and last max_lag samples. Sums are over signals shifted by the first
    block's mean, which leaves every metric unchanged and keeps the sums well conditioned.
    The whole-array metrics (`axis_metrics`, `fidelity`) are these sums over one block.
    """

    def __init__(self, m: int, rate_hz: float, thresholds: np.ndarray, max_delay_s: float):
        self.m, self.rate_hz = m, float(rate_hz)
        self.thr = np.asarray(thresholds, dtype=float)
        self.lag = int(math.floor(max_delay_s * rate_hz + 1e-9))
        self.n = 0
        z = lambda: np.zeros(m)  # noqa: E731
        self.err2, self.sv, self.ss, self.svv, self.sss, self.ssv = z(), z(), z(), z(), z(), z()
        self.dot_sv, self.dot_vv, self.false = z(), z(), np.zeros(m, dtype=np.int64)
        self.vmin, self.vmax = np.full(m, np.inf), np.full(m, -np.inf)
        self.smin, self.smax = np.full(m, np.inf), np.full(m, -np.inf)
        self.vabs = z()
        self.shift_v = self.shift_s = None
        self.cross = np.zeros((m, 2 * self.lag + 1))
        self.head_v = self.head_s = np.empty((0, m))
        self.tail_v = self.tail_s = np.empty((0, m))

    def add(self, veh: np.ndarray, sim: np.ndarray) -> None:
        """veh, sim (n, m): the next block of the vehicle's and the simulator's signals."""
        if veh.shape[0] == 0:
            return
        if self.shift_v is None:
            self.shift_v, self.shift_s = veh.mean(axis=0), sim.mean(axis=0)
        self.n += veh.shape[0]
        veh = np.ascontiguousarray(veh, dtype=float)
        sim = np.ascontiguousarray(sim, dtype=float)
        # one pass over the block for all the sums (numpy took a pass per sum)
        sums = np.empty((_N_SUMS, self.m))
        v, s = np.empty(veh.shape), np.empty(sim.shape)
        _compiled_block_sums()(veh, sim, self.shift_v, self.shift_s, self.thr, sums, v, s)
        err2, dot_sv, dot_vv, vmin, vmax, smin, smax, vabs, false, sv, ss, svv, sss, ssv = sums
        self.err2 += err2
        self.dot_sv += dot_sv
        self.dot_vv += dot_vv
        self.vmin = np.minimum(self.vmin, vmin)
        self.vmax = np.maximum(self.vmax, vmax)
        self.smin = np.minimum(self.smin, smin)
        self.smax = np.maximum(self.smax, smax)
        self.vabs = np.maximum(self.vabs, vabs)
        self.false += false.astype(np.int64)
        self.sv += sv
        self.ss += ss
        self.svv += svv
        self.sss += sss
        self.ssv += ssv
        lag = self.lag
        ext_v = np.concatenate([self.tail_v, v])
        ext_s = np.concatenate([self.tail_s, s])
        self.cross += _cross(ext_v, ext_s, lag)
        if self.tail_v.shape[0]:
            self.cross -= _cross(self.tail_v, self.tail_s, lag)
        if self.head_v.shape[0] < lag:
            self.head_v = np.concatenate([self.head_v, v])[:lag]
            self.head_s = np.concatenate([self.head_s, s])[:lag]
        keep = min(lag, ext_v.shape[0])
        self.tail_v, self.tail_s = ext_v[ext_v.shape[0] - keep:].copy(), ext_s[ext_s.shape[0] - keep:].copy()

    def metrics(self) -> list[dict]:
        """One metrics dict per axis (see `axis_metrics`)."""
        n = self.n
        rmse = np.sqrt(self.err2 / n)
        out = []
        delays = self._delays()
        for i in range(self.m):
            const = bool(self.vmax[i] - self.vmin[i] <= ZERO_TOL or self.smax[i] - self.smin[i] <= ZERO_TOL)
            # a cue that never exceeds its perception threshold gives no shape to correlate, scale
            # or delay: its r, gain and delay would describe noise (docs/fidelity.md)
            silent = bool(max(-self.vmin[i], self.vmax[i]) <= self.thr[i]
                          or max(-self.smin[i], self.smax[i]) <= self.thr[i])
            if const or silent:
                pearson = None
            else:
                cov = self.ssv[i] - self.sv[i] * self.ss[i] / n
                var_v = self.svv[i] - self.sv[i] ** 2 / n
                var_s = self.sss[i] - self.ss[i] ** 2 / n
                pearson = max(-1.0, min(1.0, float(cov / math.sqrt(var_v * var_s))))
            gain = None if (self.vabs[i] <= ZERO_TOL or silent) else float(self.dot_sv[i] / self.dot_vv[i])
            lag, peak = delays[i]
            # no lag at which the simulator follows the vehicle: the peak of a correlation this
            # weak is placed by the drive's shape, not by a lag (docs/fidelity.md)
            delay = None if (const or silent or not peak >= DELAY_MIN_CORRELATION) else lag / self.rate_hz
            k = int(self.false[i])
            out.append({"rmse": float(rmse[i]), "pearson": pearson, "gain": gain, "delay_s": delay,
                        "false_cue_samples": k, "false_cue_duration_s": k / self.rate_hz})
        return out

    def _delays(self) -> list[tuple[int, float]]:
        """Per axis, (the lag (samples) of the peak of the normalised cross-correlation, the peak):
        ρ[k] is the Pearson r of the overlapping parts of sim[n + k] and veh[n], so ρ[k] = 1
        where sim is a delayed, scaled copy of veh and a shrinking overlap pulls the peak
        neither toward nor away from zero lag. Ties (within 1e-12) go to the smallest |k|,
        then to the negative one."""
        n, full = self.n, self.lag
        max_lag = max(0, min(full, n - 2))
        lags = np.arange(-max_lag, max_lag + 1)
        j = np.abs(lags)
        pos = lags >= 0
        m = n - j
        out = []
        for i in range(self.m):
            cross = self.cross[i, lags + full]
            hv, tv = _edge(self.head_v[:, i], max_lag), _edge(self.tail_v[::-1, i], max_lag)
            hv2, tv2 = _edge(self.head_v[:, i] ** 2, max_lag), _edge(self.tail_v[::-1, i] ** 2, max_lag)
            hs, ts = _edge(self.head_s[:, i], max_lag), _edge(self.tail_s[::-1, i], max_lag)
            hs2, ts2 = _edge(self.head_s[:, i] ** 2, max_lag), _edge(self.tail_s[::-1, i] ** 2, max_lag)
            # k ≥ 0: veh[0:n−k] with sim[k:n];  k < 0: veh[|k|:n] with sim[0:n−|k|]
            sv = np.where(pos, self.sv[i] - tv[j], self.sv[i] - hv[j])
            sv2 = np.where(pos, self.svv[i] - tv2[j], self.svv[i] - hv2[j])
            ss = np.where(pos, self.ss[i] - hs[j], self.ss[i] - ts[j])
            ss2 = np.where(pos, self.sss[i] - hs2[j], self.sss[i] - ts2[j])
            cov = cross - sv * ss / m
            den = np.sqrt(np.clip(sv2 - sv * sv / m, 0.0, None) * np.clip(ss2 - ss * ss / m, 0.0, None))
            with np.errstate(divide="ignore", invalid="ignore"):
                rho = np.where(den > 0, cov / den, -np.inf)
            best = rho.max()
            cand = lags[rho >= best - 1e-12]
            out.append((int(cand[np.argmin(np.abs(cand) * 2 + (cand > 0))]), float(best)))
        return out


_N_SUMS = 14


def block_sums(veh, sim, shift_v, shift_s, thr, sums, v, s):
    """The sums of `AxisSums.add` over one block (n, m) in one pass, column by column:
    sums (14, m) ← Σ(sim − veh)², Σ sim·veh, Σ veh², min/max of veh and sim, max |veh|, the
    false-cue count, then over v = veh − shift_v, s = sim − shift_s (written to v, s):
    Σ v, Σ s, Σ v², Σ s², Σ s·v. Compiled with numba (`_compiled_block_sums`)."""
    n, m = veh.shape
    for j in range(m):
        err2 = dsv = dvv = sv = ss = svv = sss = ssv = 0.0
        vmin = smin = np.inf
        vmax = smax = -np.inf
        vabs = 0.0
        false = 0
        shv, shs, th = shift_v[j], shift_s[j], thr[j]
        for i in range(n):
            a = veh[i, j]
            b = sim[i, j]
            e = b - a
            err2 += e * e
            dsv += b * a
            dvv += a * a
            vmin = min(vmin, a)
            vmax = max(vmax, a)
            smin = min(smin, b)
            smax = max(smax, b)
            vabs = max(vabs, abs(a))
            # a vehicle within ZERO_TOL of 0 has no direction to oppose: a perceived heave of a
            # drive with no heave is the otolith's round-off (1e-12), not a direction
            if abs(b) > th and ((b > 0.0 and a < -ZERO_TOL) or (b < 0.0 and a > ZERO_TOL)):
                false += 1
            x = a - shv
            y = b - shs
            v[i, j] = x
            s[i, j] = y
            sv += x
            ss += y
            svv += x * x
            sss += y * y
            ssv += y * x
        sums[0, j], sums[1, j], sums[2, j], sums[3, j], sums[4, j] = err2, dsv, dvv, vmin, vmax
        sums[5, j], sums[6, j], sums[7, j], sums[8, j] = smin, smax, vabs, false
        sums[9, j], sums[10, j], sums[11, j], sums[12, j], sums[13, j] = sv, ss, svv, sss, ssv


@lru_cache(maxsize=None)
def _compiled_block_sums():
    from mca_cli.core.jit import compile_loop

    return compile_loop(block_sums, ("in f8 2", "in f8 2", "in f8 1", "in f8 1", "in f8 1", "out f8 2", "out f8 2",
                                     "out f8 2"), nogil=True, error_model="numpy")


def _edge(x: np.ndarray, m: int) -> np.ndarray:
    """[0, x[0], x[0]+x[1], …] up to m terms (the first x.size ≥ m samples)."""
    return np.concatenate(([0.0], np.cumsum(x[:m])))


def _cross(v: np.ndarray, s: np.ndarray, lag: int) -> np.ndarray:
    """(m, 2·lag+1): Σ_n s[n+k]·v[n] over the pairs inside (T, m) arrays v, s, for k = −lag…lag.

    One zero-padded real FFT pair of length ≥ T + lag (no circular wrap reaches the lags);
    numpy's FFT, as fast here as scipy's and without its 0.2 s import."""
    t = v.shape[0]
    nfft = _fast_len(t + lag + 1)
    # transforms along contiguous rows (one per axis): strided ones are several times slower
    spec = np.fft.rfft(np.ascontiguousarray(s.T), nfft, axis=1)
    spec *= np.conj(np.fft.rfft(np.ascontiguousarray(v.T), nfft, axis=1))
    c = np.fft.irfft(spec, nfft, axis=1)
    return c[:, np.arange(-lag, lag + 1) % nfft]


def _fast_len(n: int) -> int:
    """The smallest 2^a·3^b·5^c ≥ n (a fast FFT length)."""
    best = 1 << max(0, (n - 1).bit_length())
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def axis_metrics(
    vehicle: np.ndarray,
    simulator: np.ndarray,
    rate_hz: float,
    threshold: float,
    max_delay_s: float = 2.0,
) -> dict:
    """Fidelity of one axis: ``simulator`` cue against the ``vehicle`` reference.

    vehicle, simulator : (n,) same unit (m/s² or rad/s), sampled at ``rate_hz`` [Hz].
    threshold : perception threshold in the signals' unit (≥ 0).
    max_delay_s : the delay search covers lags in [−max_delay_s, +max_delay_s].

    Returns {"rmse", "pearson", "gain", "delay_s", "false_cue_samples",
    "false_cue_duration_s"}:

    - rmse = sqrt(mean((sim − veh)²)).
    - pearson: Pearson r of sim and veh; None when either is constant or "silent" (its largest
      |value| not above the threshold: no perceptible cue to correlate, docs/fidelity.md).
    - gain: least-squares g of sim ≈ g·veh, g = Σ sim·veh / Σ veh²; None if veh ≡ 0 or either
      is silent.
    - delay_s: lag of the peak of the normalised cross-correlation of the mean-removed
      signals (Pearson r over the overlap at each lag), positive = simulator lags vehicle
      (sim[n] ≈ veh[n − k]); None when either is constant or silent, or when the peak
      correlation is below DELAY_MIN_CORRELATION (at no lag does the simulator follow the vehicle).
    - false cues: samples with |sim| > threshold and sign(sim) = −sign(veh), |veh| > ZERO_TOL.
      Where veh is within ZERO_TOL of 0 there is no vehicle direction to oppose and the sample
      is not a false cue; duration = samples / rate_hz [s].
    """
    veh = _as_1d(vehicle, "vehicle")
    sim = _as_1d(simulator, "simulator")
    if veh.shape != sim.shape:
        raise InputError(None, "simulator", f"shape {sim.shape} differs from vehicle {veh.shape}")
    rate_hz = float(rate_hz)
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(None, "rate_hz", f"must be a positive number, got {rate_hz!r}")
    threshold = float(threshold)
    if not (np.isfinite(threshold) and threshold >= 0):
        raise InputError(None, "threshold", f"must be a number >= 0, got {threshold!r}")
    if not (np.isfinite(max_delay_s) and max_delay_s >= 0):
        raise InputError(None, "max_delay_s", f"must be a number >= 0, got {max_delay_s!r}")

    sums = AxisSums(1, rate_hz, [threshold], max_delay_s)
    sums.add(veh[:, None], sim[:, None])
    return sums.metrics()[0]


def _as_n3(a, name: str, n: int | None) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] == 0:
        raise InputError(None, name, f"expected shape (n, 3), got {a.shape}")
    if n is not None and a.shape[0] != n:
        raise InputError(None, name, f"has {a.shape[0]} samples, expected {n}")
    return a


def _merge_thresholds(thresholds: dict | None) -> dict[str, dict[str, float]]:
    out = {q: dict(v) for q, v in DEFAULT_THRESHOLDS.items()}
    if thresholds:
        for q, per_axis in thresholds.items():
            if q not in out:
                raise InputError(None, f"thresholds.{q}", "unknown quantity "
                                 "(expected specific_force or angular_rate)")
            for ax, val in per_axis.items():
                if ax not in AXES:
                    raise InputError(None, f"thresholds.{q}.{ax}", "unknown axis (expected x, y, z)")
                val = float(val)
                if not (np.isfinite(val) and val >= 0):
                    raise InputError(None, f"thresholds.{q}.{ax}", f"must be >= 0, got {val!r}")
                out[q][ax] = val
    return out


class FidelitySums:
    """The cue-fidelity report of a drive accumulated block by block (see `fidelity`).

    Each block's physical cues go into one AxisSums of six axes (f x, y, z − g; ω x, y, z);
    with `perceived`, the otolith and canal filters run over the blocks with their state
    carried and their outputs go into a second one (z: f̂_z − K·g).
    """

    def __init__(self, rate_hz: float, *, thresholds: dict | None = None, perceived: bool = True,
                 max_delay_s: float = 2.0):
        self.rate_hz, self.perceived = float(rate_hz), perceived
        self.thr = _merge_thresholds(thresholds)
        k_oto = OTOLITH_TELBAN_2005.gain
        self.thr_p = {"specific_force": {ax: k_oto * v for ax, v in self.thr["specific_force"].items()},
                      "angular_rate": dict(self.thr["angular_rate"])}
        self.physical = AxisSums(6, rate_hz, _thr_vector(self.thr), max_delay_s)
        self.offset = np.array([0.0, 0.0, G, 0.0, 0.0, 0.0])
        if perceived:
            self.p_sums = AxisSums(6, rate_hz, _thr_vector(self.thr_p), max_delay_s)
            self.p_offset = np.array([0.0, 0.0, k_oto * G, 0.0, 0.0, 0.0])
            self.filters = [SosStream(otolith_sos(rate_hz)), SosStream(otolith_sos(rate_hz)),
                            SosStream(canal_sos(rate_hz, CANAL_TELBAN_2005)),
                            SosStream(canal_sos(rate_hz, CANAL_TELBAN_2005))]

    def add(self, veh_f, veh_w, sim_f, sim_w) -> None:
        """The next block: (n, 3) arrays as in `fidelity`."""
        self.physical.add(np.hstack([veh_f, veh_w]) - self.offset, np.hstack([sim_f, sim_w]) - self.offset)
        if self.perceived:
            p_vf, p_sf, p_vw, p_sw = (f(x) for f, x in zip(self.filters, (veh_f, sim_f, veh_w, sim_w)))
            self.p_sums.add(np.hstack([p_vf, p_vw]) - self.p_offset, np.hstack([p_sf, p_sw]) - self.p_offset)

    def result(self) -> dict:
        """The metrics of everything added, as `fidelity` returns them (the fidelity block of
        report.json)."""
        out = _by_axis(self.physical.metrics())
        summary = {
            "sf_rmse_mean": _mean_rmse(out, "specific_force", SUMMARY_SF_AXES),
            "w_rmse_mean": _mean_rmse(out, "angular_rate", SUMMARY_W_AXES),
            "sf_axes": list(SUMMARY_SF_AXES),
            "w_axes": list(SUMMARY_W_AXES),
        }
        if self.perceived:
            pblock = _by_axis(self.p_sums.metrics())
            out["perceived"] = pblock
            summary["perceived_sf_rmse_mean"] = _mean_rmse(pblock, "specific_force", SUMMARY_SF_AXES)
            summary["perceived_w_rmse_mean"] = _mean_rmse(pblock, "angular_rate", SUMMARY_W_AXES)
        else:
            out["perceived"] = None
            summary["perceived_sf_rmse_mean"] = None
            summary["perceived_w_rmse_mean"] = None
        out["thresholds"] = {"physical": self.thr, "perceived": self.thr_p if self.perceived else None}
        out["summary"] = summary
        return out


def _thr_vector(thr: dict) -> np.ndarray:
    return np.array([thr["specific_force"][ax] for ax in AXES] + [thr["angular_rate"][ax] for ax in AXES])


def _by_axis(metrics: list[dict]) -> dict:
    return {"specific_force": dict(zip(AXES, metrics[:3])), "angular_rate": dict(zip(AXES, metrics[3:]))}


def _mean_rmse(block: dict, quantity: str, axes) -> float:
    return float(np.mean([block[quantity][ax]["rmse"] for ax in axes]))


def fidelity(
    veh_f,
    veh_w,
    sim_f,
    sim_w,
    rate_hz: float,
    *,
    thresholds: dict | None = None,
    perceived: bool = True,
    max_delay_s: float = 2.0,
) -> dict:
    """Per-axis cue fidelity of the simulator against the vehicle.

    veh_f, sim_f : (n, 3) specific force [m/s²], gravity included (rest = (0, 0, +g)).
    veh_w, sim_w : (n, 3) angular rate [rad/s] (roll, pitch, yaw rate).
    All in the vehicle/platform frame, sampled at ``rate_hz`` [Hz].
    thresholds : optional partial override of :data:`DEFAULT_THRESHOLDS` (SI units),
        e.g. ``{"angular_rate": {"z": 0.05}}``.
    perceived : also compare the signals after the otolith / canal models
        (:mod:`mca_cli.analysis.perception`); ``"perceived"`` is None when False.

    Specific-force z metrics are computed on f_z − g (perceived: f̂_z − K·g). In the
    perceived block, thresholds are the physical thresholds mapped through each model's
    gain at which thresholds apply: K·threshold for the otolith (its DC gain), unchanged for
    the canals (mid-band gain 1). Both sets are returned under ``"thresholds"``.
    This is `FidelitySums` over one block.
    """
    veh_f = _as_n3(veh_f, "veh_f", None)
    n = veh_f.shape[0]
    veh_w = _as_n3(veh_w, "veh_w", n)
    sim_f = _as_n3(sim_f, "sim_f", n)
    sim_w = _as_n3(sim_w, "sim_w", n)
    sums = FidelitySums(rate_hz, thresholds=thresholds, perceived=perceived, max_delay_s=max_delay_s)
    sums.add(veh_f, veh_w, sim_f, sim_w)
    return sums.result()
