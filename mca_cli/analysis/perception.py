"""Vestibular perception models: otolith (specific force) and semicircular canals (rate).

Source
------
Telban, R. J. and Cardullo, F. M., *Motion Cueing Algorithm Development: Human-Centered
Linear and Nonlinear Approaches*, NASA/CR-2005-213747, NASA Langley Research Center,
May 2005 (chapter on vestibular models). The forms and constants used here:

Otolith (specific force f → perceived specific force f̂), per axis::

    f̂/f (s) = K (τa s + 1) / ((τL s + 1)(τs s + 1)),   K = 0.4, τa = 13.2 s,
                                                       τL = 5.33 s, τs = 0.66 s

Semicircular canals (angular rate ω → perceived rate ω̂), per axis::

    ω̂/ω (s) = τa τL s² / ((τa s + 1)(τL s + 1)(τs s + 1)),   τL = 5.73 s,
                                                             τs = 0.005 s, τa = 80 s

The otolith form is the Young & Meiry (1968) model, 1.5 (s + 0.076) / ((s + 0.19)(s + 1.5)),
written with time constants (1/0.076 = 13.2 s, 1.5 · 0.076 / (0.19 · 1.5) = 0.4). The canal
constants (long time constant ≈ 5.7 s, adaptation 80 s) agree with the SCC time constant
5.7 s and adaptation constant 80 s of Table 4 of Rader, Oman & Merfeld, J. Neurophysiol.
102:2232–2244 (2009), doi:10.1152/jn.00116.2009, and the otolith constants are those of the
public model in ZiGaMi/StewardPlatformEvaluation (human_perception.py); both were checked.
The report itself was not in the reference store used when this was written: the canal τs
and the thresholds in :mod:`mca_cli.analysis.fidelity` (0.17/0.17/0.28 m/s²; 3.0/3.6/2.6 deg/s) are the
values as commonly reproduced from it and still need confirming against its text (see
``docs/fidelity.md``).

Implementation
--------------
Each continuous transfer function is mapped to discrete time at the signal's rate with the
bilinear (Tustin) transform in zero-pole-gain form and run as second-order sections, which
stays well conditioned when the 80 s adaptation pole sits at z = 1 − 1.25e-5 (1 kHz). The
design (`bilinear_zpk`, the pairing into sections, the steady-state `zi`) is the
computation of ``scipy.signal`` written out for these real, low-order models, and the
filter is its direct-form-II-transposed section loop, compiled with numba: importing
``scipy.signal`` alone took 0.7 s of every replay. ``tests/test_fastpath.py`` holds the
sections, states and outputs equal to scipy's. The filter starts in the steady state of the
first sample, so a drive that begins at rest with f = (0, 0, +g) gives f̂_z = K·g from the
first sample and no start-up transient.
"""

from __future__ import annotations

from dataclasses import dataclass

from functools import lru_cache

import numpy as np

from mca_cli.errors import InputError

__all__ = [
    "OtolithParams",
    "CanalParams",
    "OTOLITH_TELBAN_2005",
    "CANAL_TELBAN_2005",
    "otolith_tf",
    "canal_tf",
    "otolith_sos",
    "canal_sos",
    "perceived_specific_force",
    "perceived_angular_rate",
    "SosStream",
    "sosfilt_zi",
]


@dataclass(frozen=True)
class OtolithParams:
    """Otolith model K (τa s + 1) / ((τL s + 1)(τs s + 1)); time constants in s."""

    gain: float
    tau_a_s: float
    tau_l_s: float
    tau_s_s: float


@dataclass(frozen=True)
class CanalParams:
    """Canal model τa τL s² / ((τa s + 1)(τL s + 1)(τs s + 1)); time constants in s."""

    tau_a_s: float
    tau_l_s: float
    tau_s_s: float


OTOLITH_TELBAN_2005 = OtolithParams(gain=0.4, tau_a_s=13.2, tau_l_s=5.33, tau_s_s=0.66)
CANAL_TELBAN_2005 = CanalParams(tau_a_s=80.0, tau_l_s=5.73, tau_s_s=0.005)


def otolith_tf(p: OtolithParams = OTOLITH_TELBAN_2005) -> tuple[np.ndarray, np.ndarray]:
    """Continuous transfer function (num, den) in descending powers of s."""
    num = p.gain * np.array([p.tau_a_s, 1.0])
    den = np.polymul([p.tau_l_s, 1.0], [p.tau_s_s, 1.0])
    return num, den


def canal_tf(p: CanalParams = CANAL_TELBAN_2005) -> tuple[np.ndarray, np.ndarray]:
    """Continuous transfer function (num, den) in descending powers of s."""
    num = np.array([p.tau_a_s * p.tau_l_s, 0.0, 0.0])
    den = np.polymul(np.polymul([p.tau_a_s, 1.0], [p.tau_l_s, 1.0]), [p.tau_s_s, 1.0])
    return num, den


def _sos_from_zpk(z, p, k, rate_hz: float) -> np.ndarray:
    """Real zeros z and poles p (as many zeros as poles or fewer, at most 4 poles) of a
    continuous model with gain k → bilinear-discretised second-order sections at rate_hz.

    As scipy.signal.bilinear_zpk + zpk2sos: the zeros the transform adds sit at z = −1; the
    sections are ordered by their poles' distance from the unit circle (nearest last), each
    paired with the zeros nearest to them, the gain in the first section."""
    rate_hz = float(rate_hz)
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise InputError(None, "rate_hz", f"must be a positive number, got {rate_hz!r}")
    z, p = np.asarray(z, float), np.asarray(p, float)
    fs2 = 2.0 * rate_hz
    zd = np.append((fs2 + z) / (fs2 - z), -np.ones(p.size - z.size))
    pd = (fs2 + p) / (fs2 - p)
    kd = float(k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p)))
    if pd.size % 2:  # an odd order gets a pole and a zero at the origin
        zd, pd = np.append(zd, 0.0), np.append(pd, 0.0)
    zd, pd = list(zd), list(pd)
    sections = []
    while pd:
        # the pole nearest the unit circle and, after it, the one nearest to it; each takes
        # the remaining zero nearest to it (scipy's "nearest" pairing for real roots)
        i = int(np.argmin(np.abs(1.0 - np.abs(pd))))
        p1 = pd.pop(i)
        z1 = zd.pop(int(np.argmin(np.abs(np.array(zd) - p1))))
        j = int(np.argmin(np.abs(np.array(pd) - p1)))
        p2 = pd.pop(j)
        z2 = zd.pop(int(np.argmin(np.abs(np.array(zd) - p2))))
        sections.append(np.concatenate([np.convolve([1.0, -z1], [1.0, -z2]),
                                        np.convolve([1.0, -p1], [1.0, -p2])]))
    sos = np.array(sections[::-1])
    sos[0, :3] *= kd
    return sos


def otolith_sos(rate_hz: float, p: OtolithParams = OTOLITH_TELBAN_2005) -> np.ndarray:
    """Second-order sections of the bilinear-discretised otolith model at ``rate_hz``."""
    z = [-1.0 / p.tau_a_s]
    poles = [-1.0 / p.tau_l_s, -1.0 / p.tau_s_s]
    k = p.gain * p.tau_a_s / (p.tau_l_s * p.tau_s_s)
    return _sos_from_zpk(z, poles, k, rate_hz)


def canal_sos(rate_hz: float, p: CanalParams = CANAL_TELBAN_2005) -> np.ndarray:
    """Second-order sections of the bilinear-discretised canal model at ``rate_hz``."""
    z = [0.0, 0.0]
    poles = [-1.0 / p.tau_a_s, -1.0 / p.tau_l_s, -1.0 / p.tau_s_s]
    k = 1.0 / p.tau_s_s  # τa τL / (τa τL τs)
    return _sos_from_zpk(z, poles, k, rate_hz)


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """(n_sections, 2): the section states in the steady state of a unit step (as
    scipy.signal.sosfilt_zi: lfilter_zi per section, times the DC gain of those before)."""
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        i_minus_a = np.eye(2) - np.array([[-a[1], 1.0], [-a[2], 0.0]])
        zi[s] = scale * np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])
        scale *= np.sum(b) / np.sum(a)
    return zi


def sosfilt_into(sos, x, zi, y):
    """Direct form II transposed sections over x (n, c) into y (n, c), the states zi
    (n_sections, 2, c) carried and updated in place (scipy.signal.sosfilt's loop)."""
    n, c = x.shape
    for j in range(c):
        for k in range(n):
            v = x[k, j]
            for s in range(sos.shape[0]):
                out = sos[s, 0] * v + zi[s, 0, j]
                zi[s, 0, j] = sos[s, 1] * v - sos[s, 4] * out + zi[s, 1, j]
                zi[s, 1, j] = sos[s, 2] * v - sos[s, 5] * out
                v = out
            y[k, j] = v


@lru_cache(maxsize=None)
def _compiled_sosfilt():
    from mca_cli.core.jit import compile_loop

    return compile_loop(sosfilt_into, ("in f8 2", "in f8 2", "out f8 3", "out f8 2"), nogil=True,
                        error_model="numpy")


class SosStream:
    """A second-order-section filter over a signal that arrives in blocks, its state (zi)
    carried from one block to the next; it starts in the steady state of the first sample."""

    def __init__(self, sos: np.ndarray):
        self.sos = np.ascontiguousarray(sos, dtype=float)
        self.zi = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x (n,) or (n, c), the next block → the filtered block, same shape."""
        x = np.asarray(x, dtype=float)
        x2 = np.ascontiguousarray(x.reshape(x.shape[0], -1))
        if self.zi is None:
            self.zi = np.ascontiguousarray(sosfilt_zi(self.sos)[:, :, None] * x2[0][None, None, :])
        y = np.empty(x2.shape)
        _compiled_sosfilt()(self.sos, x2, self.zi, y)
        return y.reshape(x.shape)


def _run(sos: np.ndarray, x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2) or x.shape[0] == 0:
        raise InputError(None, name, f"expected shape (n,) or (n, 3) with n >= 1, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError(None, name, "contains NaN or infinite values")
    return SosStream(sos)(x)


def perceived_specific_force(
    f: np.ndarray, rate_hz: float, params: OtolithParams = OTOLITH_TELBAN_2005
) -> np.ndarray:
    """Otolith response to specific force.

    f : (n,) or (n, 3) [m/s²] sampled at ``rate_hz`` [Hz]; returns the same shape, in the
    model's output units (m/s² scaled by the DC gain K: a steady 1 m/s² gives K m/s²).
    Starts in the steady state of ``f[0]``.
    """
    return _run(otolith_sos(rate_hz, params), f, "specific force")


def perceived_angular_rate(
    w: np.ndarray, rate_hz: float, params: CanalParams = CANAL_TELBAN_2005
) -> np.ndarray:
    """Semicircular-canal response to angular rate.

    w : (n,) or (n, 3) [rad/s] sampled at ``rate_hz`` [Hz]; returns the same shape [rad/s]
    (mid-band gain ≈ 1, DC gain 0). Starts in the steady state of ``w[0]`` (for a constant
    rate that steady state is zero perceived rate).
    """
    return _run(canal_sos(rate_hz, params), w, "angular rate")
