"""Offline optimal cueing: the pose trajectory that best reproduces the vehicle's cues within
the actuators' limits, the fidelity bound every MCA is measured against (docs/optimal.md).

Non-causal: each pose is chosen knowing the drive ahead. The drive is solved in overlapping
windows (receding horizon): a window of `window_s` is optimised, its first `keep_s` are kept,
and the next window starts from the kept trajectory's last spline control points, so pose,
velocity and acceleration are continuous and memory depends on the window, not the drive.

The trajectory has two parts:
- a **plan**: a uniform cubic B-spline of the pose (knots every `knot_s`), optimised by
  sequential quadratic programming. Cues and leg lengths are linearised around the current
  spline (exact Jacobians of the kinematics the report uses), the QP is solved (Clarabel),
  and the linearisation is repeated at the new spline until it stops moving; then the exact
  leg lengths and velocities are checked at every sample, and where one left its limit the
  constraint there is tightened by the overshoot and the window solved again;
- a **fine part**: the plan's remaining specific-force error above the spline's band,
  double-integrated without phase (a zero-phase high-pass at `fine_cutoff_hz`: the drive ahead is known),
  inside a small share of the stroke and velocity (`fine_margin_m`, `fine_velocity_share`)
  that the plan leaves free. Where the sum would still leave a limit the fine part's gain is
  lowered for that block.

Pure numpy/scipy/Clarabel: arrays in, arrays out; nothing here reads files or prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from mca_cli.config.geometry import Geometry
from mca_cli.conventions import (G, base_from_platform, body_rate_from_euler_rate, euler_rate_entries,
                                 rotation_entries, specific_force)
from mca_cli.core.engine import Block

SOLVER = "clarabel"
QP_TOL = 1e-6   # Clarabel's gap tolerance (its feasibility tolerance a tenth of it)
_GZ = np.array([0.0, 0.0, G])


class OptimalSolveError(RuntimeError):
    """A window's quadratic programme did not solve, or its limits could not be met."""

    def __init__(self, window: int, t0: float, t1: float, problem: str):
        self.window, self.t0, self.t1, self.problem = window, t0, t1, problem
        super().__init__(f"window {window} ({t0:.2f}–{t1:.2f} s): {problem}")


@dataclass(frozen=True)
class OptimalSettings:
    """What the optimisation minimises and how it is cut up (docs/optimal.md).

    Cost per sample: Σ_axes ((sim − veh) / threshold)² over specific force x, y, z and angular
    rate x, y, z (the fidelity report's perception thresholds), plus `false_rate_weight` times
    the excess of |ω_sim − ω_veh| over `false_rate_limit_radps` in roll and pitch (an exact
    penalty: zero wherever the limit can be kept), plus a weak regularisation of jerk and pose.
    """

    sf_threshold_mps2: tuple[float, float, float] = (0.17, 0.17, 0.28)
    w_threshold_radps: tuple[float, float, float] = (math.radians(3.0), math.radians(3.6), math.radians(2.6))
    false_rate_limit_radps: float = math.radians(6.0)   # the washout's tilt-rate limit
    false_rate_weight: float = 200.0                    # per rad/s of excess per sample
    jerk_scale_mps3: float = 200.0       # regularisation: the spline's jerk ...
    angular_jerk_scale: float = 20.0     # ... [rad/s³] at weight 1 per scale² per sample ...
    pose_scale: float = 2.0              # ... and a weak pull toward neutral [m], [rad]
    knot_s: float = 0.08                 # spline knot spacing [s]
    length_margin_m: float = 0.001       # the plan keeps this from each stroke limit ...
    velocity_margin: float = 0.01        # ... and this share of max_velocity
    fine_margin_m: float = 0.004         # stroke left to the fine part
    fine_velocity_share: float = 0.06    # share of max_velocity left to the fine part
    fine_cutoff_hz: float = 2.0          # the fine part's zero-phase high-pass corner
    fine_input_limit_mps2: float = 1.0   # soft limit of the fine part's input below fine_split_hz ...
    fine_split_hz: float = 5.0
    fine_high_limit_mps2: float = 10.0   # ... and above it, per axis
    window_s: float = 16.0
    keep_s: float = 13.0
    max_iterations: int = 12             # linearisations per window
    max_tightenings: int = 8             # re-solves after the exact check per window
    tol_pose: float = 2e-4               # [m], [rad]: the linearisation has converged ...
    tol_merit: float = 1e-3              # ... or the merit changes by less than this share ...
    tol_merit_step: float = 0.1          # ... or by less than this with a whole step inside the trust region
    merit_penalty: float = 1e5           # merit: cost + this per m (m/s) of exact overshoot, summed
    trust_m: float = 0.1                # largest step of a control point per linearisation [m] ...
    trust_rad: float = 0.1              # ... [rad]


@dataclass
class SolveInfo:
    """What the solver did over a drive (the report's `optimal` block)."""

    windows: int = 0
    qp_solves: int = 0
    linearisations_max: int = 0
    tightenings: int = 0
    fallbacks: int = 0   # windows that ended on a plan inside the true limits but not its own bounds
    fine_gain_min: float = 1.0
    statuses: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        import clarabel

        return {"solver": f"{SOLVER} {getattr(clarabel, '__version__', '')}".strip(), "status": "solved",
                "windows": self.windows, "qp_solves": self.qp_solves,
                "linearisations_max": self.linearisations_max, "tightenings": self.tightenings,
                "fallbacks": self.fallbacks,
                "fine_gain_min": self.fine_gain_min, "qp_statuses": dict(self.statuses)}


# --- rotation, Euler-rate matrix and leg kinematics with their partial derivatives --------

def rotation_and_partials(angles: np.ndarray) -> np.ndarray:
    """R = Rz(ψ)·Ry(θ)·Rx(φ) and ∂R/∂φ, ∂R/∂θ, ∂R/∂ψ for angles (n, 3) → (4, n, 3, 3)."""
    (cf, ct, cp), (sf, st, sp) = np.cos(angles).T, np.sin(angles).T
    out = np.zeros((4, angles.shape[0], 3, 3))
    R, dF, dT, dP = out
    (R[:, 0, 0], R[:, 0, 1], R[:, 0, 2], R[:, 1, 0], R[:, 1, 1], R[:, 1, 2],
     R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]) = rotation_entries(cf, sf, ct, st, cp, sp)
    dF[:, :, 1], dF[:, :, 2] = R[:, :, 2], -R[:, :, 1]          # R·∂Rx/∂φ: columns 1, 2 turned
    dT[:, 0, 0], dT[:, 0, 1], dT[:, 0, 2] = -cp * st, cp * ct * sf, cp * ct * cf
    dT[:, 1, 0], dT[:, 1, 1], dT[:, 1, 2] = -sp * st, sp * ct * sf, sp * ct * cf
    dT[:, 2, 0], dT[:, 2, 1], dT[:, 2, 2] = -ct, -st * sf, -st * cf
    dP[:, 0], dP[:, 1] = -R[:, 1], R[:, 0]                      # ∂Rz/∂ψ·…: rows 0, 1 turned
    return out


def euler_matrix_and_partials(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """E with ω_body = E·(φ̇, θ̇, ψ̇) (as conventions.body_rate_from_euler_rate), ∂E/∂φ, ∂E/∂θ."""
    cf, sf, ct, st = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    E = np.zeros((3, roll.shape[0], 3, 3))
    E[0, :, 0, 0] = 1.0
    E[0, :, 0, 2], E[0, :, 1, 1], E[0, :, 1, 2], E[0, :, 2, 1], E[0, :, 2, 2] = euler_rate_entries(cf, sf, ct, st)
    E[1, :, 1, 1], E[1, :, 1, 2], E[1, :, 2, 1], E[1, :, 2, 2] = -sf, cf * ct, -cf, -sf * ct
    E[2, :, 0, 2], E[2, :, 1, 2], E[2, :, 2, 2] = -ct, -sf * st, -cf * st
    return E


def legs_and_jacobian(poses: np.ndarray, geometry: Geometry):
    """|l_i| (n, 6) and ∂|l_i|/∂pose (n, 6, 6) for poses (n, 6)."""
    rp = rotation_and_partials(poses[:, 3:]) @ geometry.platform_joints_m.T   # R·p_i and ∂: (4, n, 3, 6)
    legs = rp[0] + (poses[:, :3] + np.array([0.0, 0.0, geometry.neutral_height_m]))[:, :, None]
    legs -= geometry.base_joints_m.T
    length = np.sqrt(np.einsum("nik,nik->nk", legs, legs))
    unit = legs / length[:, None, :]
    jac = np.empty(length.shape + (6,))
    jac[..., :3] = unit.transpose(0, 2, 1)
    jac[..., 3:] = np.einsum("nik,jnik->nkj", unit, rp[1:])
    return length, jac


def cues(pose: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Simulator specific force and angular rate (platform frame) of a trajectory given by its
    pose, pose rate and pose acceleration (n, 6) each: f = Rᵀ(a − g_vec), ω = E·Euler rate."""
    r = base_from_platform(pose[:, 3], pose[:, 4], pose[:, 5])
    f = np.einsum("nji,nj->ni", r, accel[:, :3] + _GZ)
    return f, body_rate_from_euler_rate(pose[:, 3], pose[:, 4], rate[:, 3:])


# --- the spline ----------------------------------------------------------------------------

def local_basis(per_segment: int, dt_s: float) -> list[np.ndarray]:
    """Uniform cubic B-spline inside one segment: the weights (per_segment, 4) of its four
    control points for the value and its first and second time derivatives at each sample."""
    s = np.arange(per_segment) / per_segment
    b = np.stack([(1 - s) ** 3, 3 * s ** 3 - 6 * s ** 2 + 4, -3 * s ** 3 + 3 * s ** 2 + 3 * s + 1, s ** 3], 1) / 6
    d1 = np.stack([-(1 - s) ** 2, 3 * s ** 2 - 4 * s, -3 * s ** 2 + 2 * s + 1, s ** 2], 1) / 2
    d2 = np.stack([1 - s, 3 * s - 2, 1 - 3 * s, s], 1)
    span = per_segment * dt_s
    return [m / span ** k for k, m in enumerate((b, d1, d2))]


def spline_basis(segments: int, per_segment: int, dt_s: float):
    """Uniform cubic B-spline: sample values, first and second time derivatives as sparse
    (segments·per_segment, segments + 3) matrices of the control points."""
    n = segments * per_segment
    rows = np.repeat(np.arange(n), 4)
    cols = (np.repeat(np.arange(segments), per_segment)[:, None] + np.arange(4)).reshape(-1)
    return [sp.csr_matrix((np.tile(m, (segments, 1)).reshape(-1), (rows, cols)), shape=(n, segments + 3))
            for m in local_basis(per_segment, dt_s)]


# --- one window --------------------------------------------------------------------------

class _Window:
    """A window: `segments` spline segments of `per` samples; control points 0–2 fixed.

    Sample k lies in segment k // per and depends on control points σ … σ + 3 only, so every
    row of the linearised problem is a dense 24-vector (4 points × 6 coordinates) at known
    columns: the QP is assembled from such rows with numpy, no sparse products per row."""

    def __init__(self, segments: int, per: int, h: float, geometry: Geometry, s: OptimalSettings,
                 veh_f: np.ndarray, veh_w: np.ndarray, fixed: np.ndarray):
        self.nseg, self.per, self.h, self.geometry, self.s = segments, per, h, geometry, s
        self.n = segments * per
        self.B = spline_basis(segments, per, h)
        self.veh_f, self.veh_w, self.fixed = veh_f, veh_w, fixed
        stride = max(1, per // 2)   # the limits in the QP every half knot; every sample in the exact check
        # sample 0 is set by the fixed control points alone (and was checked by the last window)
        self.check_rows = np.union1d(np.arange(stride, self.n, stride), [self.n - 1])
        nc = self.check_rows.size
        plan_m = s.length_margin_m + s.fine_margin_m
        self.len_hi = np.full((nc, 6), geometry.max_length_m - plan_m)
        self.len_lo = np.full((nc, 6), geometry.min_length_m + plan_m)
        self.vel_lim = np.full((nc, 6), geometry.max_velocity_mps * (1.0 - s.velocity_margin - s.fine_velocity_share))
        self.active = np.zeros((4, nc, 6), dtype=bool)   # length hi, lo, velocity +, − rows in the QP
        self.rate_active = np.zeros((nc, 2), dtype=bool)
        self.wf = 1.0 / np.array(s.sf_threshold_mps2)
        self.ww = 1.0 / np.array(s.w_threshold_radps)
        self._structure()

    def _structure(self) -> None:
        """What is the same for every QP of the window: the local basis at each sample, each
        sample's 24 columns, the regularisation's 24×24 block per segment, the variables' scale
        and the pattern of P's upper triangle."""
        s, per, span = self.s, self.per, self.per * self.h
        self.seg = np.repeat(np.arange(self.nseg), per)
        self.bk = [np.tile(m, (self.nseg, 1)) for m in local_basis(per, self.h)]   # (n, 4) each
        # column of (control point σ + a, coordinate j) among the free variables; < 0: fixed
        self.cols = (6 * (self.seg[:, None] + np.arange(4)) - 18)[:, :, None] + np.arange(6)
        self.cols = self.cols.reshape(self.n, 24)
        self.nv = 6 * (self.nseg + 3) - 18
        # regularisation: ½ Σ_σ C_σᵀ K C_σ with C_σ = control points σ … σ + 3 — the jerk of each
        # segment (held for `per` samples) and the pose at each sample
        d3 = np.array([-1.0, 3.0, -3.0, 1.0]) / span ** 3
        jscale = np.array([s.jerk_scale_mps3] * 3 + [s.angular_jerk_scale] * 3)
        b0 = local_basis(per, self.h)[0]
        self.K = (np.kron(np.outer(d3, d3) * per, np.diag(1.0 / jscale ** 2))
                  + np.kron(b0.T @ b0, np.eye(6)) / s.pose_scale ** 2)
        # variables scaled so that a unit step moves the cues by about one threshold
        thr = s.sf_threshold_mps2[0]
        self.unit = np.tile([span * span * thr] * 3 + [thr / G] * 3, 4)   # per column of a 24-row
        self.slack_unit = s.w_threshold_radps[0]
        self.trust_box = np.array([s.trust_m] * 3 + [s.trust_rad] * 3)   # at trust 1
        pc = self.cols[::per]   # (nseg, 24): the columns of each segment
        keep = (pc[:, :, None] >= 0) & (pc[:, None, :] >= 0) & (pc[:, :, None] <= pc[:, None, :])
        self._pmask = keep
        self._prow = np.broadcast_to(pc[:, :, None], keep.shape)[keep]
        self._pcol = np.broadcast_to(pc[:, None, :], keep.shape)[keep]

    def trajectory(self, C: np.ndarray):
        return tuple(b @ C for b in self.B)

    def _segments(self, C: np.ndarray) -> np.ndarray:
        """(nseg, 24): each segment's four control points."""
        return np.stack([C[a:a + self.nseg] for a in range(4)], axis=1).reshape(self.nseg, 24)

    def cost(self, C: np.ndarray) -> float:
        q, dq, ddq = self.trajectory(C)
        f, w = cues(q, dq, ddq)
        ef = (f - self.veh_f) * self.wf
        ew = (w - self.veh_w) * self.ww
        excess = np.maximum(np.abs(w[:, :2] - self.veh_w[:, :2]) - self.s.false_rate_limit_radps, 0.0)
        cs = self._segments(C)
        reg = np.einsum("sx,xy,sy->", cs, self.K, cs)
        return float(0.5 * (np.sum(ef ** 2) + np.sum(ew ** 2) + reg) + self.s.false_rate_weight * excess.sum())

    def _screen(self, e: np.ndarray, ldot: np.ndarray) -> None:
        """Rows beyond 60 % of the way from mid-stroke to a limit, or 50 % of max_velocity, join
        the QP; a row once in stays in for the window (rows coming and going would make the
        linearisations alternate)."""
        act, vlim = self.active, self.geometry.max_velocity_mps
        act[0] |= e > 0.6
        act[1] |= e < -0.6
        act[2] |= ldot > 0.5 * vlim
        act[3] |= ldot < -0.5 * vlim

    def screen(self, C: np.ndarray) -> None:
        """Rows near their limit at trajectory C join the window's QPs."""
        q, dq, _ = self.trajectory(C)
        length, jac = legs_and_jacobian(q[self.check_rows], self.geometry)
        g = self.geometry
        self._screen((length - g.mid_length_m) / (0.5 * g.stroke_m), np.einsum("nkj,nj->nk", jac, dq[self.check_rows]))

    def within_limits(self, C: np.ndarray) -> bool:
        """The plan inside the actuators' true limits at every sample (no room left for the fine part)."""
        q, dq, _ = self.trajectory(C)
        length, jac = legs_and_jacobian(q, self.geometry)
        ldot = np.einsum("nkj,nj->nk", jac, dq)
        g = self.geometry
        return bool(length.max() <= g.max_length_m and length.min() >= g.min_length_m
                    and np.abs(ldot).max() <= g.max_velocity_mps)

    def merit(self, C: np.ndarray) -> float:
        """Cost plus a penalty on the plan's exact overshoot of its bounds."""
        over_len, over_vel, _, _ = self.violations(C)
        return self.cost(C) + self.s.merit_penalty * (np.maximum(over_len, 0).sum() + np.maximum(over_vel, 0).sum())

    def _cue_rows(self, q, dq, ddq):
        """The cues at the current spline and their derivatives by the window's free variables:
        f, w (n, 3) and Lf, Lw (n, 3, 24) — row i of sample k over its 24 columns."""
        rot = rotation_and_partials(q[:, 3:])
        ag = ddq[:, :3] + _GZ
        f = np.einsum("nji,nj->ni", rot[0], ag)
        E = euler_matrix_and_partials(q[:, 3], q[:, 4])
        er = dq[:, 3:]
        w = np.einsum("nij,nj->ni", E[0], er)
        n = self.n
        b0, b1, b2 = (b[:, None, :, None] for b in self.bk)   # (n, 1, 4, 1)
        pos_f = np.zeros((n, 3, 6))       # ∂f_i/∂pose: the angles
        pos_f[:, :, 3:] = np.einsum("anji,nj->nia", rot[1:], ag)
        acc_f = np.zeros((n, 3, 6))       # ∂f_i/∂pose acceleration: the translation
        acc_f[:, :, :3] = rot[0].transpose(0, 2, 1)
        pos_w = np.zeros((n, 3, 6))       # ∂ω_i/∂(roll, pitch)
        pos_w[:, :, 3:5] = np.einsum("anij,nj->nia", E[1:], er)
        rate_w = np.zeros((n, 3, 6))      # ∂ω_i/∂Euler rate
        rate_w[:, :, 3:] = E[0]
        Lf = (b0 * pos_f[:, :, None, :] + b2 * acc_f[:, :, None, :]).reshape(n, 3, 24)
        Lw = (b0 * pos_w[:, :, None, :] + b1 * rate_w[:, :, None, :]).reshape(n, 3, 24)
        return f, w, Lf, Lw

    def _objective(self, C, f, w, Lf, Lw):
        """½xᵀPx + cᵀx of the pose variables (scaled): the linearised cue errors in least
        squares and the regularisation, summed per segment into 24×24 blocks."""
        L = np.concatenate([Lf * self.wf[:, None], Lw * self.ww[:, None]], axis=1) * self.unit
        r = np.concatenate([(f - self.veh_f) * self.wf, (w - self.veh_w) * self.ww], axis=1)
        Ls = L.reshape(self.nseg, self.per * 6, 24)
        K = self.K * np.outer(self.unit, self.unit)
        G = np.matmul(Ls.transpose(0, 2, 1), Ls) + K
        g = np.einsum("srx,sr->sx", Ls, r.reshape(self.nseg, self.per * 6)) + self._segments(C) @ self.K * self.unit
        P = sp.coo_matrix((G[self._pmask], (self._prow, self._pcol)), shape=(self.nv, self.nv)).tocsc()
        P.sum_duplicates()
        c = np.bincount(self.cols[::self.per][self.cols[::self.per] >= 0],
                        g[self.cols[::self.per] >= 0], minlength=self.nv)
        return P, c

    def _limit_rows(self, q, dq, relax: bool):
        """The linearised leg-length and leg-velocity rows Jδ ≤ b at the check rows, only the
        sides that can become active (see _screen): values (m, 24), sample of each row, b."""
        geo, rows_c = self.geometry, self.check_rows
        length, jac = legs_and_jacobian(q[rows_c], geo)
        ldot = np.einsum("nkj,nj->nk", jac, dq[rows_c])
        # the first segment is set almost entirely by the fixed control points: there the bounds
        # never ask more than the inherited state allows
        first = ((rows_c < self.per) | relax)[:, None]
        hi_b = np.where(first, np.maximum(self.len_hi, length + 1e-6), self.len_hi)
        lo_b = np.where(first, np.minimum(self.len_lo, length - 1e-6), self.len_lo)
        vl_b = np.where(first, np.maximum(self.vel_lim, np.abs(ldot) + 1e-6), self.vel_lim)
        self._screen((length - geo.mid_length_m) / (0.5 * geo.stroke_m), ldot)
        # ∂l̇/∂pose at fixed pose rate (l̇ = J(pose)·rate), by forward differences of J, where a
        # velocity row is in the QP
        eps = 1e-6
        dldq = np.zeros_like(jac)
        vr = np.flatnonzero((self.active[2] | self.active[3]).any(axis=1))
        for j in range(6):
            qe = q[rows_c[vr]].copy()
            qe[:, j] += eps
            dldq[vr, :, j] = (np.einsum("nkj,nj->nk", legs_and_jacobian(qe, geo)[1], dq[rows_c[vr]]) - ldot[vr]) / eps
        b0, b1 = (b[rows_c][:, None, :, None] for b in self.bk[:2])
        Jl = (b0 * jac[:, :, None, :]).reshape(-1, 6, 24)
        Jv = (b1 * jac[:, :, None, :] + b0 * dldq[:, :, None, :]).reshape(-1, 6, 24)
        vals, at, bound = [], [], []
        for sel, Jm, bm in ((self.active[0], Jl, hi_b - length), (self.active[1], -Jl, length - lo_b),
                            (self.active[2], Jv, vl_b - ldot), (self.active[3], -Jv, vl_b + ldot)):
            k, leg = np.nonzero(sel)
            vals.append(Jm[k, leg])
            at.append(rows_c[k])
            bound.append(bm[k, leg])
        return np.concatenate(vals), np.concatenate(at), np.concatenate(bound)

    def _rate_rows(self, w, Lw):
        """False rate in roll and pitch, |ω + Jδ − ω_veh| ≤ limit + slack, at the check rows
        where it can matter: values (m, 24), sample, b and the slack of each row."""
        lim, rows_c = self.s.false_rate_limit_radps, self.check_rows
        vals, at, bound, slack = [], [], [], []
        k0 = 0
        for ax in range(2):
            dev = w[rows_c, ax] - self.veh_w[rows_c, ax]
            self.rate_active[:, ax] |= np.abs(dev) > 0.5 * lim
            near = np.flatnonzero(self.rate_active[:, ax])
            for sign in (1.0, -1.0):   # each pair (upper, lower) shares one slack
                vals.append(sign * Lw[rows_c[near], ax])
                at.append(rows_c[near])
                bound.append(lim - sign * dev[near])
                slack.append(k0 + np.arange(near.size))
            k0 += near.size
        return np.concatenate(vals), np.concatenate(at), np.concatenate(bound), np.concatenate(slack), k0

    def qp(self, C: np.ndarray, trust: float = 1.0, relax: bool = False):
        """The QP for the step of the free control points at C, in scaled variables (a unit
        step moves the cues by about one threshold): min ½xᵀPx + cᵀx, Ax ≤ b, P its upper
        triangle. Returns P, c, A, b, the number of pose variables and the variables' scale."""
        s = self.s
        q, dq, ddq = self.trajectory(C)
        f, w, Lf, Lw = self._cue_rows(q, dq, ddq)
        P, c = self._objective(C, f, w, Lf, Lw)
        lv, lat, lb = self._limit_rows(q, dq, relax)
        rv, rat, rb, rslack, ns = self._rate_rows(w, Lw)
        vals, at = np.concatenate([lv, rv]) * self.unit, np.concatenate([lat, rat])
        m, nv = vals.shape[0], self.nv
        cols = self.cols[at]
        ok = cols >= 0
        rows = np.broadcast_to(np.arange(m)[:, None], cols.shape)[ok]
        # the slack of each false-rate row; slack ≥ 0; a trust region on the step (the
        # linearisation holds near C)
        srow = lv.shape[0] + np.arange(rv.shape[0])
        box = trust * np.tile(self.trust_box / self.unit[:6], nv // 6)
        eye_v, eye_s = np.arange(nv), np.arange(ns)
        A = sp.coo_matrix((np.concatenate([vals[ok], np.full(srow.size, -self.slack_unit), -np.ones(ns), np.ones(nv), -np.ones(nv)]),
                           (np.concatenate([rows, srow, m + eye_s, m + ns + eye_v, m + ns + nv + eye_v]),
                            np.concatenate([cols[ok], nv + rslack, nv + eye_s, eye_v, eye_v]))),
                          shape=(m + ns + 2 * nv, nv + ns)).tocsc()
        b = np.concatenate([lb, rb, np.zeros(ns), box, box])
        P = sp.csc_matrix((P.data, P.indices, np.concatenate([P.indptr, np.full(ns, P.indptr[-1])])),
                          shape=(nv + ns, nv + ns))   # the slacks cost linearly only
        c = np.concatenate([c, np.full(ns, s.false_rate_weight * self.slack_unit)])
        scale = np.concatenate([np.tile(self.unit[:6], nv // 6), np.full(ns, self.slack_unit)])
        return P, c, A, b, nv, scale

    def tighten(self, over_len, over_vel, hi_side, near) -> None:
        """Each bound the exact check found broken (see `violations`) moved in by the overshoot
        and the plan's margin, at its nearest check row."""
        s, g = self.s, self.geometry
        for over, fix in ((over_len, "len"), (over_vel, "vel")):
            idx, leg = np.nonzero(over > 0.0)
            for k, i in zip(idx, leg):
                amount = over[k, i] + (s.length_margin_m if fix == "len" else s.velocity_margin * g.max_velocity_mps)
                j = near[k]
                # never tighter than a quarter of the stroke or half the velocity: an overshoot
                # that large is a linearisation far from its point, not a margin to keep
                if fix == "vel":
                    self.vel_lim[j, i] = max(self.vel_lim[j, i] - amount, 0.5 * g.max_velocity_mps)
                elif hi_side[k, i]:
                    self.len_hi[j, i] = max(self.len_hi[j, i] - amount, g.max_length_m - 0.25 * g.stroke_m)
                else:
                    self.len_lo[j, i] = min(self.len_lo[j, i] + amount, g.min_length_m + 0.25 * g.stroke_m)

    def violations(self, C: np.ndarray):
        """Exact check of the plan against its own bounds at every sample: the overshoot (n, 6)
        of lengths and of velocities (≤ 0 inside)."""
        q, dq, _ = self.trajectory(C)
        length, jac = legs_and_jacobian(q, self.geometry)
        ldot = np.einsum("nkj,nj->nk", jac, dq)
        # every sample is judged against the bounds of its nearest check row
        near = np.clip(np.searchsorted(self.check_rows, np.arange(self.n)), 0, self.check_rows.size - 1)
        hi, lo, vl = self.len_hi[near], self.len_lo[near], self.vel_lim[near]
        g = self.geometry
        first = slice(0, self.per)
        hi[first] = g.max_length_m - self.s.length_margin_m - 0.5 * self.s.fine_margin_m
        lo[first] = g.min_length_m + self.s.length_margin_m + 0.5 * self.s.fine_margin_m
        vl[first] = g.max_velocity_mps * (1.0 - self.s.velocity_margin - 0.5 * self.s.fine_velocity_share)
        # tolerance: the plan's own margin and half the fine part's share (the fine part's gain
        # falls where the plan has used some of its room)
        slack_m = self.s.length_margin_m + 0.5 * self.s.fine_margin_m
        slack_v = (self.s.velocity_margin + 0.5 * self.s.fine_velocity_share) * self.geometry.max_velocity_mps
        return (np.maximum(length - hi - slack_m, lo - length - slack_m), np.abs(ldot) - vl - slack_v,
                length > self.geometry.mid_length_m, near)


def _solve_qp(P, c, A, b, refine=False):
    """min ½xᵀPx + cᵀx subject to Ax ≤ b, P given by its upper triangle.

    Without Clarabel's iterative refinement of each Newton step it takes half the time and
    ends with the same steps on these (scaled, well-conditioned) QPs; `refine` turns it on,
    for a QP that did not solve without it (docs/optimal.md)."""
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = QP_TOL
    st.tol_feas = 0.1 * QP_TOL
    st.iterative_refinement_enable = refine
    cones = [clarabel.NonnegativeConeT(b.size)] if b.size else []
    r = clarabel.DefaultSolver(P, c, A, b, cones, st).solve()
    return np.asarray(r.x), str(r.status)


_SOLVED = ("Solved", "AlmostSolved")


def _qp_step(win: _Window, C: np.ndarray, trust: float, info: SolveInfo):
    """The QP's step of the free control points at C, (M − 3, 6), or None; and the status."""
    P, c, A, b, nv, scale = win.qp(C, trust)
    x, status = _solve_qp(P, c, A, b)
    if status not in _SOLVED:
        x, status = _solve_qp(P, c, A, b, True)
        info.qp_solves += 1
    if status not in _SOLVED:
        # bounds the current point already breaks by more than a step within the trust region
        # can mend: asked no more than the current point allows (the step δ = 0 is then
        # feasible); the exact check afterwards tightens them again
        P, c, A, b, nv, scale = win.qp(C, trust, relax=True)
        x, status = _solve_qp(P, c, A, b, True)
        info.qp_solves += 1
    info.qp_solves += 1
    info.statuses[status] = info.statuses.get(status, 0) + 1
    if status not in _SOLVED or not np.all(np.isfinite(x)):
        return None, status
    return (x * scale)[:nv].reshape(-1, 6), status


def solve_window(win: _Window, C0: np.ndarray, info: SolveInfo, index: int, t0: float) -> np.ndarray:
    """Optimise one window's control points (M, 6) from C0; the first three stay fixed."""
    s = win.s
    C = C0.copy()
    C[:3] = win.fixed
    t1 = t0 + win.n * win.h
    best, trust = C, 1.0
    for tightened in range(s.max_tightenings + 1):
        merit = win.merit(C)
        accepted_last = True
        for it in range(s.max_iterations):
            full, status = _qp_step(win, C, trust, info)
            if full is None:
                if tightened and win.within_limits(best):
                    info.fallbacks += 1
                    return best   # the tightened bounds conflict; the last plan keeps the true limits
                raise OptimalSolveError(index, t0, t1, f"the QP solver ({SOLVER}) ended with status {status}")
            # backtracking along the QP's step (merit evaluations are cheap, QP solves are not)
            for alpha in (1.0, 0.5, 0.25):
                step = alpha * full
                trial = C.copy()
                trial[3:] += step
                m_new = win.merit(trial)
                if m_new <= merit:
                    break
                win.screen(trial)
            if abs(m_new - merit) <= s.tol_merit * abs(merit):
                if m_new < merit:
                    C = trial
                break      # converged: the merit no longer moves
            if m_new > merit and trust > 1e-3:
                # the linearisation did not hold over this step: the rows it broke join the QP,
                # and a shorter step is tried
                win.screen(trial)
                trust *= 0.5
                accepted_last = False
                continue
            # a whole step inside the trust region: the linearisation held over it, and the next
            # one gains a small share of what this one did (Gauss–Newton near its optimum)
            settled = (alpha == 1.0 and merit - m_new < s.tol_merit_step * abs(merit)
                       and np.all(np.abs(full) < 0.99 * trust * win.trust_box))
            merit = m_new
            trust = min(1.0, 1.5 * trust) if accepted_last else trust
            accepted_last = True
            C = trial
            info.linearisations_max = max(info.linearisations_max, it + 1)
            if np.max(np.abs(win.B[0][:, 3:] @ step)) < s.tol_pose:
                break
            if settled:
                break
        over_len, over_vel, hi_side, near = win.violations(C)
        if over_len.max() <= 0.0 and over_vel.max() <= 0.0:
            return C
        best = C.copy()
        info.tightenings += 1
        win.tighten(over_len, over_vel, hi_side, near)
    # the last resort: back along the way from the start trajectory (the last window's tail and
    # the causal MCA's poses) to the plan, as far as the true limits allow
    start = C0.copy()
    start[:3] = win.fixed
    for alpha in (1.0, 0.75, 0.5, 0.25, 0.0):
        trial = start + alpha * (best - start)
        if win.within_limits(trial):
            info.fallbacks += 1
            return trial
    raise OptimalSolveError(index, t0, t1, f"the limits still failed the exact check after "
                            f"{s.max_tightenings} tightenings")


# --- the fine part ---------------------------------------------------------------------------

def _spectrum(u: np.ndarray, h: float):
    nfft = 1 << max(1, int(2 * u.shape[0] - 1).bit_length())
    return np.fft.rfft(u, nfft, axis=0), np.fft.rfftfreq(nfft, h), nfft


def _high_pass(f: np.ndarray, cutoff_hz: float, order: int = 2) -> np.ndarray:
    r = (f / cutoff_hz) ** (2 * order)
    return (r / (1.0 + r))[:, None]


def split_soft_limited(u: np.ndarray, h: float, split_hz: float, lim_low: float, lim_high: float):
    """u (n, 3) split without phase at split_hz, each part soft-limited per axis (v/√(1 + (v/L)²))
    and summed: the sustained error is held small, the vibration above split_hz passes."""
    spec, f, nfft = _spectrum(u, h)
    high = np.fft.irfft(spec * _high_pass(f, split_hz), nfft, axis=0)[:u.shape[0]]
    low = u - high
    return low / np.sqrt(1.0 + (low / lim_low) ** 2) + high / np.sqrt(1.0 + (high / lim_high) ** 2)


def zero_phase_fine(u: np.ndarray, h: float, cutoff_hz: float, order: int = 2):
    """Displacement, velocity and acceleration (n, 3) whose acceleration is u (n, 3) high-passed
    without phase: A = U·HP, X = −A/(2πf)², V = j2πf·X, HP = r^2k/(1 + r^2k), r = f/cutoff (a
    Butterworth magnitude squared, as a forward-backward Butterworth of order k). Zero-padded to
    twice the length, so that the FFT's wrap-around stays outside the segment."""
    n = u.shape[0]
    spec, f, nfft = _spectrum(u, h)
    w = 2 * math.pi * f
    acc = spec * _high_pass(f, cutoff_hz, order)
    inv = np.zeros_like(w)
    inv[1:] = -1.0 / w[1:] ** 2
    pos = acc * inv[:, None]
    vel = pos * (1j * w)[:, None]
    return [np.fft.irfft(z, nfft, axis=0)[:n] for z in (pos, vel, acc)]


def _taper(n: int, rise: int, fall: int) -> np.ndarray:
    """1 with raised-cosine ramps over the first `rise` and the last `fall` of n samples."""
    w = np.ones(n)
    if rise:
        w[:rise] = 0.5 - 0.5 * np.cos(np.pi * (np.arange(rise) + 0.5) / rise)
    if fall:
        w[n - fall:] = 0.5 + 0.5 * np.cos(np.pi * (np.arange(fall) + 0.5) / fall)
    return w[:, None]


class _FineChannel:
    """The fine part block by block (docs/optimal.md, "The fine part"): zero-phase over the kept
    block with margins on both sides — the last `tail_s` of the previous block's input and the
    window's look-ahead — and joined to the previous block's solution, extended into this one,
    over `blend_s`. Memory: the tail and the extension, whatever the drive's length."""

    def __init__(self, settings: OptimalSettings, h: float, tail_s: float = 2.0, blend_s: float = 0.4):
        self.s, self.h = settings, h
        self.n_tail = max(1, int(round(tail_s / h)))
        self.n_blend = max(1, int(round(blend_s / h)))
        self.tail = np.zeros((0, 3))
        self.ext = [np.zeros((0, 3))] * 3   # the previous block's solution over this block's start

    def solve(self, u: np.ndarray, nk: int):
        """u (n, 3): the input over the kept block (first nk) and the look-ahead. → the block's
        x, v, a at gain 1 (kept samples) and the same over the following blend span."""
        s = self.s
        nt, ahead = self.tail.shape[0], u.shape[0] - nk
        seg = split_soft_limited(np.vstack([self.tail, u]), self.h, s.fine_split_hz,
                                 s.fine_input_limit_mps2, s.fine_high_limit_mps2)
        seg = seg * _taper(nt + u.shape[0], nt // 2, ahead // 2)
        out = zero_phase_fine(seg, self.h, s.fine_cutoff_hz)
        m = min(self.n_blend, ahead)
        return [z[nt:nt + nk] for z in out], [z[nt + nk:nt + nk + m] for z in out]

    def joined(self, xva, gain: float | None):
        """gain·xva (None: 0), blended from the previous block's extension over the first
        blend span by β = 1 − smoothstep, its derivative terms in v and a exactly."""
        n = xva[0].shape[0]
        g = 0.0 if gain is None else gain
        x, v, a = (g * z for z in xva)
        b, b1, b2 = _fade(n, self.h, self.n_blend * self.h)
        m = min(self.ext[0].shape[0], n)
        xp, vp, ap = (np.vstack([e[:m], np.zeros((n - m, 3))]) for e in self.ext)
        dx, dv, da = xp - x, vp - v, ap - a
        return x + b * dx, v + b * dv + b1 * dx, a + b * da + 2 * b1 * dv + b2 * dx

    def commit(self, u_kept: np.ndarray, ext, gain: float | None):
        self.tail = np.vstack([self.tail, u_kept])[-self.n_tail:]
        g = 0.0 if gain is None else gain
        self.ext = [g * z for z in ext]


# --- the whole drive, streamed -----------------------------------------------------------

class OptimalCueing:
    """The drive in, optimal blocks out, window by window (memory of one window).

    feed(time, accel, omega) takes the next samples (vehicle frame, accel without gravity) and
    returns the finished ones as (time, accel, omega, Block) tuples; finish() returns the rest.
    """

    def __init__(self, geometry: Geometry, rate_hz: float, settings: OptimalSettings = OptimalSettings(),
                 progress=None, expected_samples: int | None = None, start_poses=None):
        """start_poses(accel, omega) → poses (n, 6): a causal MCA's poses for the next samples, in
        order (a feasible trajectory the optimisation starts from); None: start at neutral."""
        self.start_poses = start_poses
        self._start = np.empty((0, 6))
        self.geometry, self.h, self.s = geometry, 1.0 / float(rate_hz), settings
        self.per = max(1, int(round(settings.knot_s * rate_hz)))
        self.win_seg = max(4, int(round(settings.window_s / (self.per * self.h))))
        self.keep_seg = max(1, min(self.win_seg - 2, int(round(settings.keep_s / (self.per * self.h)))))
        self.info = SolveInfo()
        self.fine = _FineChannel(settings, self.h)
        self._t = np.empty(0)
        self._acc = np.empty((0, 3))
        self._om = np.empty((0, 3))
        self._fixed = np.zeros((3, 6))   # the platform starts at neutral, at rest
        self._guess = np.zeros((0, 6))
        self._done = 0
        self.progress, self.expected = progress, expected_samples

    def feed(self, time_s, accel_mps2, omega_radps) -> list:
        self._t = np.concatenate([self._t, np.asarray(time_s, dtype=float)])
        self._acc = np.concatenate([self._acc, np.asarray(accel_mps2, dtype=float)])
        self._om = np.concatenate([self._om, np.asarray(omega_radps, dtype=float)])
        if self.start_poses is not None:
            self._start = np.concatenate([self._start, np.asarray(self.start_poses(accel_mps2, omega_radps))])
        out = []
        while self._t.shape[0] >= self.win_seg * self.per:
            out.append(self._step(self.win_seg, self.keep_seg))
        return out

    def finish(self) -> list:
        """Solve what is left: a last window, padded to whole segments by holding the vehicle's
        last sample (the padding is not output)."""
        out = []
        while self._t.shape[0] > 0:
            n = self._t.shape[0]
            seg = -(-n // self.per)
            if seg > self.win_seg:
                out.append(self._step(self.win_seg, self.keep_seg))
                continue
            pad = seg * self.per - n
            out.append(self._step(seg, seg, pad=pad))
        return out

    def _step(self, seg: int, keep: int, pad: int = 0):
        n = seg * self.per
        acc, om = self._acc[:n], self._om[:n]
        if pad:
            acc = np.vstack([acc, np.repeat(acc[-1:], pad, axis=0)])
            om = np.vstack([om, np.repeat(om[-1:], pad, axis=0)])
        win = _Window(seg, self.per, self.h, self.geometry, self.s, specific_force(acc), om, self._fixed)
        C0 = np.empty((seg + 3, 6))
        C0[:3] = self._fixed
        g = min(self._guess.shape[0], seg)
        C0[3:3 + g] = self._guess[:g]
        C0[3 + g:] = C0[2 + g]
        if self.start_poses is not None:
            # the new part: the causal MCA's poses as a spline, shifted to meet the last window's
            # tail where the new control points begin and drawn back to them over a second
            start = self._start[:n]
            if pad:
                start = np.vstack([start, np.repeat(start[-1:], pad, axis=0)])
            held = win.B[0] @ C0
            j0 = min(g * self.per, n - 1)
            fade = np.clip(1.0 - (np.arange(n) - j0) * self.h / 1.0, 0.0, 1.0)[:, None]
            target = np.where(np.arange(n)[:, None] < j0, held, start + (held[j0] - start[j0]) * fade)
            C0[3 + g:] = fit_spline(win, target, C0[:3 + g])
        self.info.windows += 1
        C = solve_window(win, C0, self.info, self.info.windows, float(self._t[0]))
        nk = keep * self.per - pad
        q, dq, ddq = (m[:n - pad] for m in win.trajectory(C))   # kept, then the look-ahead
        block = self._with_fine(q, dq, ddq, specific_force(acc[:n - pad]), nk, float(self._t[0]))
        t, a, w = self._t[:nk], self._acc[:nk], self._om[:nk]
        self._fixed = C[keep:keep + 3].copy()
        self._guess = C[keep + 3:].copy()
        self._t, self._acc, self._om = self._t[nk:], self._acc[nk:], self._om[nk:]
        self._start = self._start[nk:]
        self._done += nk
        if self.progress is not None:
            self.progress(self._done, max(self.expected or 0, self._done))
        return t, a, w, block

    def _with_fine(self, q, dq, ddq, veh_f, nk, t0):
        """Add the fine part to the plan's first nk samples (the rest: the window's look-ahead,
        which the fine part sees but does not output) and make the engine's Block."""
        geo = self.geometry
        f_plan, _ = cues(q, dq, ddq)
        r = base_from_platform(q[:, 3], q[:, 4], q[:, 5])
        u = np.einsum("nij,nj->ni", r, veh_f - f_plan)   # the plan's error, base frame
        xva, ext = self.fine.solve(u, nk)
        q, dq, ddq = q[:nk], dq[:nk], ddq[:nk]
        for gain in (1.0, 0.7, 0.5, 0.35, 0.25, 0.12, 0.0, None):
            # None: the previous block's extension faded out alone (smoothly, so position and
            # velocity stay continuous) and nothing carried into the next block
            x, v, a = self.fine.joined(xva, gain)
            pose, rate, accel = q.copy(), dq.copy(), ddq.copy()
            pose[:, :3] += x
            rate[:, :3] += v
            accel[:, :3] += a
            length, jac = legs_and_jacobian(pose, geo)
            ldot = np.einsum("nkj,nj->nk", jac, rate)
            ok = (length.max() <= geo.max_length_m and length.min() >= geo.min_length_m
                  and np.abs(ldot).max() <= geo.max_velocity_mps)
            if ok:
                break
        else:
            raise OptimalSolveError(self.info.windows, t0, t0 + q.shape[0] * self.h,
                                    "the plan and its fine part left a limit")
        self.fine.commit(u[:nk], ext, gain)
        self.info.fine_gain_min = min(self.info.fine_gain_min, 0.0 if gain is None else gain)
        f, w = cues(pose, rate, accel)
        crit = np.argmax(np.abs(length - geo.mid_length_m), axis=1).astype(np.int64)
        n = pose.shape[0]
        return Block(pose, length, ldot, np.ones(n), np.ones(n), crit, f, w)


def _fade(n: int, h: float, span_s: float = 0.5):
    """β(t) = 1 − smoothstep(t / span) and its first two time derivatives over n samples."""
    span = max(min(span_s, n * h), h)
    tau = np.clip(np.arange(n) * h / span, 0.0, 1.0)
    inside = (tau < 1.0).astype(float)
    beta = 1.0 - (3 * tau ** 2 - 2 * tau ** 3)
    d1 = -(6 * tau - 6 * tau ** 2) / span * inside
    d2 = -(6 - 12 * tau) / span ** 2 * inside
    return beta[:, None], d1[:, None], d2[:, None]


def fit_spline(win: _Window, poses: np.ndarray, known: np.ndarray) -> np.ndarray:
    """The control points after the `known` first ones whose spline is closest (least squares) to
    poses (n, 6) at the window's samples."""
    from scipy.sparse.linalg import spsolve

    B = win.B[0]
    k = known.shape[0]
    Bf = B[:, k:]
    rhs = poses - B[:, :k] @ known
    lhs = (Bf.T @ Bf + 1e-9 * sp.identity(Bf.shape[1])).tocsc()
    return np.asarray(spsolve(lhs, Bf.T @ rhs)).reshape(-1, 6)


def optimal_trajectory(geometry: Geometry, rate_hz: float, accel_mps2: np.ndarray, omega_radps: np.ndarray,
                       settings: OptimalSettings = OptimalSettings(), progress=None, start_poses=None):
    """A whole drive (arrays (n, 3), vehicle frame) → (Block of n samples, SolveInfo)."""
    n = accel_mps2.shape[0]
    oc = OptimalCueing(geometry, rate_hz, settings, progress=progress, expected_samples=n,
                       start_poses=start_poses)
    parts = oc.feed(np.arange(n) / rate_hz, accel_mps2, omega_radps) + oc.finish()
    blocks = [p[3] for p in parts]
    whole = Block(*(np.concatenate([getattr(b, f) for b in blocks]) for f in Block.__dataclass_fields__))
    return whole, oc.info


def cue_cost(sim_f: np.ndarray, sim_w: np.ndarray, veh_f: np.ndarray, veh_w: np.ndarray,
             settings: OptimalSettings = OptimalSettings()) -> float:
    """The fidelity part of the cost the optimisation minimises, for any MCA's cues (n, 3)
    each: Σ ((sim − veh)/threshold)² / 2 + false_rate_weight · Σ false-rate excess."""
    s = settings
    ef = (sim_f - veh_f) / np.array(s.sf_threshold_mps2)
    ew = (sim_w - veh_w) / np.array(s.w_threshold_radps)
    excess = np.maximum(np.abs(sim_w[:, :2] - veh_w[:, :2]) - s.false_rate_limit_radps, 0.0)
    return float(0.5 * (np.sum(ef ** 2) + np.sum(ew ** 2)) + s.false_rate_weight * excess.sum())
