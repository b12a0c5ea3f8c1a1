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
- a **fine part**: the plan's remaining specific-force error above the spline's band, fed
  through a translational band-pass (double integration with washout, `fine_cutoff_hz`),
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
from mca_cli.conventions import G, base_from_platform, body_rate_from_euler_rate, specific_force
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
    fine_cutoff_hz: float = 4.0          # the fine part's band-pass corner
    fine_input_limit_mps2: float = 1.0   # soft limit of the fine part's input, per axis
    window_s: float = 10.0
    keep_s: float = 7.0
    max_iterations: int = 12             # linearisations per window
    max_tightenings: int = 8             # re-solves after the exact check per window
    tol_pose: float = 2e-4               # [m], [rad]: the linearisation has converged ...
    tol_merit: float = 1e-3              # ... or the merit changes by less than this share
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

def _rot3(c, s, axis: int, derivative: bool) -> np.ndarray:
    n = c.shape[0]
    m = np.zeros((n, 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[:, i, i] = c
    m[:, j, j] = c
    m[:, j, i] = s
    m[:, i, j] = -s
    if not derivative:
        m[:, axis, axis] = 1.0
    return m


def rotation_and_partials(angles: np.ndarray) -> np.ndarray:
    """R = Rz(ψ)·Ry(θ)·Rx(φ) and ∂R/∂φ, ∂R/∂θ, ∂R/∂ψ for angles (n, 3) → (4, n, 3, 3)."""
    out = []
    mats = [(_rot3(np.cos(a), np.sin(a), ax, False), _rot3(-np.sin(a), np.cos(a), ax, True))
            for ax, a in enumerate(angles.T)]
    (X, dX), (Y, dY), (Z, dZ) = mats
    zy = Z @ Y
    out = [zy @ X, zy @ dX, Z @ dY @ X, dZ @ Y @ X]
    return np.stack(out)


def euler_matrix_and_partials(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """E with ω_body = E·(φ̇, θ̇, ψ̇) (as conventions.body_rate_from_euler_rate), ∂E/∂φ, ∂E/∂θ."""
    cf, sf, ct, st = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch)
    E = np.zeros((3, roll.shape[0], 3, 3))
    E[0, :, 0, 0] = 1.0
    E[0, :, 0, 2], E[0, :, 1, 1], E[0, :, 1, 2], E[0, :, 2, 1], E[0, :, 2, 2] = -st, cf, sf * ct, -sf, cf * ct
    E[1, :, 1, 1], E[1, :, 1, 2], E[1, :, 2, 1], E[1, :, 2, 2] = -sf, cf * ct, -cf, -sf * ct
    E[2, :, 0, 2], E[2, :, 1, 2], E[2, :, 2, 2] = -ct, -sf * st, -cf * st
    return E


def legs_and_jacobian(poses: np.ndarray, geometry: Geometry):
    """|l_i| (n, 6) and ∂|l_i|/∂pose (n, 6, 6) for poses (n, 6)."""
    rot = rotation_and_partials(poses[:, 3:])
    r_is = poses[:, :3] + np.array([0.0, 0.0, geometry.neutral_height_m])
    legs = np.einsum("nij,kj->nki", rot[0], geometry.platform_joints_m) + r_is[:, None, :] - geometry.base_joints_m
    length = np.linalg.norm(legs, axis=2)
    unit = legs / length[..., None]
    jac = np.empty(length.shape + (6,))
    jac[..., :3] = unit
    for j in range(3):
        jac[..., 3 + j] = np.einsum("nki,nij,kj->nk", unit, rot[1 + j], geometry.platform_joints_m)
    return length, jac


def cues(pose: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Simulator specific force and angular rate (platform frame) of a trajectory given by its
    pose, pose rate and pose acceleration (n, 6) each: f = Rᵀ(a − g_vec), ω = E·Euler rate."""
    r = base_from_platform(pose[:, 3], pose[:, 4], pose[:, 5])
    f = np.einsum("nji,nj->ni", r, accel[:, :3] + _GZ)
    return f, body_rate_from_euler_rate(pose[:, 3], pose[:, 4], rate[:, 3:])


# --- the spline ----------------------------------------------------------------------------

def spline_basis(segments: int, per_segment: int, dt_s: float):
    """Uniform cubic B-spline: sample values, first and second time derivatives as sparse
    (segments·per_segment, segments + 3) matrices of the control points."""
    s = np.arange(per_segment) / per_segment
    b = np.stack([(1 - s) ** 3, 3 * s ** 3 - 6 * s ** 2 + 4, -3 * s ** 3 + 3 * s ** 2 + 3 * s + 1, s ** 3], 1) / 6
    d1 = np.stack([-(1 - s) ** 2, 3 * s ** 2 - 4 * s, -3 * s ** 2 + 2 * s + 1, s ** 2], 1) / 2
    d2 = np.stack([1 - s, 3 * s - 2, 1 - 3 * s, s], 1)
    span = per_segment * dt_s
    n = segments * per_segment
    rows = np.repeat(np.arange(n), 4)
    cols = (np.repeat(np.arange(segments), per_segment)[:, None] + np.arange(4)).reshape(-1)
    shape = (n, segments + 3)
    return [sp.csr_matrix((np.tile(m, (segments, 1)).reshape(-1) / span ** k, (rows, cols)), shape=shape)
            for k, m in enumerate((b, d1, d2))]


def _expand(B: sp.csr_matrix, coef: np.ndarray) -> sp.csr_matrix:
    """Rows Σ_j coef[:, j]·B[:, c]·(coordinate j of control point c) over 6 pose coordinates:
    B (n, M), coef (n, 6) → (n, 6M) with variable index 6c + j."""
    Bc = B.tocoo()
    rows = np.repeat(Bc.row, 6)
    cols = (6 * Bc.col[:, None] + np.arange(6)).reshape(-1)
    vals = (Bc.data[:, None] * coef[Bc.row]).reshape(-1)
    return sp.csr_matrix((vals, (rows, cols)), shape=(B.shape[0], 6 * B.shape[1]))


# --- one window --------------------------------------------------------------------------

class _Window:
    """A window: `segments` spline segments of `per` samples; control points 0–2 fixed."""

    def __init__(self, segments: int, per: int, h: float, geometry: Geometry, s: OptimalSettings,
                 veh_f: np.ndarray, veh_w: np.ndarray, fixed: np.ndarray):
        self.nseg, self.per, self.h, self.geometry, self.s = segments, per, h, geometry, s
        self.n = segments * per
        self.B = spline_basis(segments, per, h)
        self.Bfree = [b[:, 3:].tocsr() for b in self.B]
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
        # regularisation on the free control points: jerk of every segment, and the pose
        span = per * h
        d3 = sp.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(segments, segments + 3)) / span ** 3
        jscale = np.array([s.jerk_scale_mps3] * 3 + [s.angular_jerk_scale] * 3)
        wseg = math.sqrt(per)   # a segment's jerk holds for `per` samples
        self.Rj = _expand(d3.tocsr(), np.tile(wseg / jscale, (segments, 1)))
        self.Rp = _expand(self.B[0], np.full((self.n, 6), 1.0 / s.pose_scale))
        self.Rj_free = self.Rj[:, 18:]
        self.Rp_free = self.Rp[:, 18:]

    def trajectory(self, C: np.ndarray):
        return tuple(b @ C for b in self.B)

    def cost(self, C: np.ndarray) -> float:
        q, dq, ddq = self.trajectory(C)
        f, w = cues(q, dq, ddq)
        ef = (f - self.veh_f) * self.wf
        ew = (w - self.veh_w) * self.ww
        excess = np.maximum(np.abs(w[:, :2] - self.veh_w[:, :2]) - self.s.false_rate_limit_radps, 0.0)
        rj, rp = self.Rj @ C.reshape(-1), self.Rp @ C.reshape(-1)
        return float(0.5 * (np.sum(ef ** 2) + np.sum(ew ** 2) + rj @ rj + rp @ rp)
                     + self.s.false_rate_weight * excess.sum())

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

    def qp(self, C: np.ndarray, trust: float = 1.0, relax: bool = False):
        """The QP for the step δ of the free control points at C: min ½δᵀPδ + cᵀδ, Aδ ≤ b."""
        s, geo = self.s, self.geometry
        q, dq, ddq = self.trajectory(C)
        rot = rotation_and_partials(q[:, 3:])
        ag = ddq[:, :3] + _GZ
        f = np.einsum("nji,nj->ni", rot[0], ag)
        E = euler_matrix_and_partials(q[:, 3], q[:, 4])
        er = dq[:, 3:]
        w = np.einsum("nij,nj->ni", E[0], er)
        B0, B1, B2 = self.Bfree
        n = self.n
        blocks, res = [], []
        for i in range(3):
            c0 = np.zeros((n, 6))   # ∂f_i/∂pose
            c2 = np.zeros((n, 6))   # ∂f_i/∂pose acceleration
            c2[:, :3] = rot[0][:, :, i]
            for a in range(3):
                c0[:, 3 + a] = np.einsum("nj,nj->n", rot[1 + a][:, :, i], ag)
            blocks.append((_expand(B0, c0) + _expand(B2, c2)) * self.wf[i])
            res.append((f[:, i] - self.veh_f[:, i]) * self.wf[i])
        jw = []
        for i in range(3):
            c0 = np.zeros((n, 6))
            c1 = np.zeros((n, 6))
            c1[:, 3:] = E[0][:, i, :]
            c0[:, 3] = np.einsum("nj,nj->n", E[1][:, i, :], er)
            c0[:, 4] = np.einsum("nj,nj->n", E[2][:, i, :], er)
            Ji = _expand(B0, c0) + _expand(B1, c1)
            jw.append(Ji)
            blocks.append(Ji * self.ww[i])
            res.append((w[:, i] - self.veh_w[:, i]) * self.ww[i])
        Cv = C.reshape(-1)
        blocks += [self.Rj_free, self.Rp_free]
        res += [self.Rj @ Cv, self.Rp @ Cv]
        J = sp.vstack(blocks).tocsr()
        r = np.concatenate(res)
        nv_pose = J.shape[1]

        # constraints at the check rows: leg lengths and velocities (only the sides that can
        # become active, see _screen), false rate
        rows_c = self.check_rows
        length, jac = legs_and_jacobian(q[rows_c], geo)
        ldot = np.einsum("nkj,nj->nk", jac, dq[rows_c])
        half = 0.5 * geo.stroke_m
        e = (length - geo.mid_length_m) / half
        A_parts, b_parts = [], []
        Bc0, Bc1 = B0[rows_c], B1[rows_c]
        # the first segment is set almost entirely by the fixed control points: there the bounds
        # never ask more than the inherited state allows
        first = (rows_c < self.per) | relax
        hi_b = np.where(first[:, None], np.maximum(self.len_hi, length + 1e-6), self.len_hi)
        lo_b = np.where(first[:, None], np.minimum(self.len_lo, length - 1e-6), self.len_lo)
        vl_b = np.where(first[:, None], np.maximum(self.vel_lim, np.abs(ldot) + 1e-6), self.vel_lim)
        act = self.active
        self._screen(e, ldot)
        # ∂l̇/∂pose at fixed pose rate (l̇ = J(pose)·rate), by forward differences of J
        eps = 1e-6
        dldq = np.empty_like(jac)
        for j in range(6):
            qe = q[rows_c].copy()
            qe[:, j] += eps
            dldq[:, :, j] = (np.einsum("nkj,nj->nk", legs_and_jacobian(qe, geo)[1], dq[rows_c]) - ldot) / eps
        for leg in range(6):
            Jl = _expand(Bc0, jac[:, leg, :])
            Jv = _expand(Bc1, jac[:, leg, :]) + _expand(Bc0, dldq[:, leg, :])
            for sel, Am, bm in (
                    (act[0][:, leg], Jl, hi_b[:, leg] - length[:, leg]),
                    (act[1][:, leg], -Jl, length[:, leg] - lo_b[:, leg]),
                    (act[2][:, leg], Jv, vl_b[:, leg] - ldot[:, leg]),
                    (act[3][:, leg], -Jv, vl_b[:, leg] + ldot[:, leg])):
                if sel.any():
                    A_parts.append(Am[np.flatnonzero(sel)])
                    b_parts.append(bm[sel])
        # false rate in roll and pitch: |ω + Jδ − ω_veh| ≤ limit + slack, slack ≥ 0
        lim = s.false_rate_limit_radps
        slack_rows = []
        for ax in range(2):
            dev = w[rows_c, ax] - self.veh_w[rows_c, ax]
            self.rate_active[:, ax] |= np.abs(dev) > 0.5 * lim
            near = np.flatnonzero(self.rate_active[:, ax])
            if near.size:
                Jr = jw[ax][rows_c[near]]
                for sign in (1.0, -1.0):
                    A_parts.append(sign * Jr)
                    b_parts.append(lim - sign * dev[near])
                    slack_rows.append(near.size)
        nslack_pairs = sum(slack_rows[::2])
        A = sp.vstack(A_parts).tocsr() if A_parts else sp.csr_matrix((0, nv_pose))
        b = np.concatenate(b_parts) if b_parts else np.zeros(0)
        nrow = A.shape[0]
        # slack columns: each false-rate pair (upper, lower) shares one slack
        rows_s, cols_s = [], []
        r0, k = nrow - 2 * nslack_pairs, 0
        for cnt in slack_rows[::2]:   # per axis: cnt upper rows, then cnt lower rows
            j = np.arange(cnt)
            rows_s += [r0 + j, r0 + cnt + j]
            cols_s += [k + j, k + j]
            r0, k = r0 + 2 * cnt, k + cnt
        S = sp.csr_matrix((-np.ones(2 * nslack_pairs), (np.concatenate(rows_s or [np.zeros(0, int)]),
                                                        np.concatenate(cols_s or [np.zeros(0, int)]))),
                          shape=(nrow, nslack_pairs))
        A = sp.hstack([A, S]).tocsr()
        # slack ≥ 0, and a trust region on the step (the linearisation holds near C)
        parts = [A, sp.hstack([sp.csr_matrix((nslack_pairs, nv_pose)), -sp.identity(nslack_pairs)])]
        bounds = [b, np.zeros(nslack_pairs)]
        if True:   # a trust region: the linearisation holds near C
            box = trust * np.tile([s.trust_m] * 3 + [s.trust_rad] * 3, nv_pose // 6)
            parts += [sp.hstack([sp.identity(nv_pose), sp.csr_matrix((nv_pose, nslack_pairs))]),
                      sp.hstack([-sp.identity(nv_pose), sp.csr_matrix((nv_pose, nslack_pairs))])]
            bounds += [box, box]
        A = sp.vstack(parts).tocsc()
        b = np.concatenate(bounds)
        P = (J.T @ J).tocsc()
        P = sp.block_diag([P, sp.csc_matrix((nslack_pairs, nslack_pairs))], format="csc")
        c = np.concatenate([J.T @ r, np.full(nslack_pairs, s.false_rate_weight)])
        return P, c, A, b, nv_pose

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


def _solve_qp(P, c, A, b):
    import clarabel

    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = QP_TOL
    st.tol_feas = 0.1 * QP_TOL
    cones = [clarabel.NonnegativeConeT(b.size)] if b.size else []
    r = clarabel.DefaultSolver(sp.triu(P, format="csc"), c, A, b, cones, st).solve()
    return np.asarray(r.x), str(r.status)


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
            P, c, A, b, nv = win.qp(C, trust)
            # variables scaled so that a unit step moves the cues by about one threshold
            unit = np.tile([win.h * win.per * win.h * win.per * s.sf_threshold_mps2[0]] * 3
                           + [s.sf_threshold_mps2[0] / G] * 3, nv // 6)
            scale = np.concatenate([unit, np.full(P.shape[0] - nv, s.w_threshold_radps[0])])
            D = sp.diags(scale)
            x, status = _solve_qp((D @ P @ D).tocsc(), scale * c, (A @ D).tocsc(), b)
            if status not in ("Solved", "AlmostSolved"):
                # bounds the current point already breaks by more than a step within the trust
                # region can mend: asked no more than the current point allows (the step δ = 0
                # is then feasible); the exact check afterwards tightens them again
                P, c, A, b, nv = win.qp(C, trust, relax=True)
                x, status = _solve_qp((D @ P @ D).tocsc(), scale * c, (A @ D).tocsc(), b)
                info.qp_solves += 1
            info.qp_solves += 1
            info.statuses[status] = info.statuses.get(status, 0) + 1
            if status not in ("Solved", "AlmostSolved") or not np.all(np.isfinite(x)):
                if tightened and win.within_limits(best):
                    info.fallbacks += 1
                    return best   # the tightened bounds conflict; the last plan keeps the true limits
                raise OptimalSolveError(index, t0, t1, f"the QP solver ({SOLVER}) ended with status {status}")
            full = (x * scale)[:nv].reshape(-1, 6)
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
            merit = m_new
            trust = min(1.0, 1.5 * trust) if accepted_last else trust
            accepted_last = True
            C = trial
            info.linearisations_max = max(info.linearisations_max, it + 1)
            if np.max(np.abs(win.B[0][:, 3:] @ step)) < s.tol_pose:
                break
        over_len, over_vel, hi_side, near = win.violations(C)
        if over_len.max() <= 0.0 and over_vel.max() <= 0.0:
            return C
        best = C.copy()
        info.tightenings += 1
        for over, fix in ((over_len, "len"), (over_vel, "vel")):
            idx, leg = np.nonzero(over > 0.0)
            for k, i in zip(idx, leg):
                amount = over[k, i] + (s.length_margin_m if fix == "len" else
                                       s.velocity_margin * win.geometry.max_velocity_mps)
                j = near[k]
                # never tighter than a quarter of the stroke or half the velocity: an overshoot
                # that large is a linearisation far from its point, not a margin to keep
                g = win.geometry
                if fix == "vel":
                    win.vel_lim[j, i] = max(win.vel_lim[j, i] - amount, 0.5 * g.max_velocity_mps)
                elif hi_side[k, i]:
                    win.len_hi[j, i] = max(win.len_hi[j, i] - amount, g.max_length_m - 0.25 * g.stroke_m)
                else:
                    win.len_lo[j, i] = min(win.len_lo[j, i] + amount, g.min_length_m + 0.25 * g.stroke_m)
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

class _FineChannel:
    """Displacement, velocity and acceleration of x = u·s/((s² + 2ωs + ω²)(s + ω/10)), per axis,
    discretised by the bilinear transform, state carried between blocks."""

    def __init__(self, cutoff_hz: float, h: float):
        from scipy.signal import bilinear

        w = 2 * math.pi * cutoff_hz
        den = np.polymul([1.0, 2 * w, w * w], [1.0, 0.1 * w])
        self.filters = []
        for num in ([1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]):
            bz, az = bilinear(num, den, fs=1.0 / h)
            self.filters.append((bz, az))
        self.state = [np.zeros((3, len(az) - 1)) for _, az in self.filters]

    def run(self, u: np.ndarray, commit: bool):
        from scipy.signal import lfilter

        out, new = [], []
        for (bz, az), zi in zip(self.filters, self.state):
            y, zf = lfilter(bz, az, u, axis=0, zi=zi.T)
            out.append(y)
            new.append(zf.T)
        if commit:
            self.state = new
        return out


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
        self.fine = _FineChannel(settings.fine_cutoff_hz, self.h)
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
        q, dq, ddq = (m[:nk] for m in win.trajectory(C))
        block = self._with_fine(q, dq, ddq, specific_force(acc[:nk]), om[:nk], float(self._t[0]))
        t, a, w = self._t[:nk], self._acc[:nk], self._om[:nk]
        self._fixed = C[keep:keep + 3].copy()
        self._guess = C[keep + 3:].copy()
        self._t, self._acc, self._om = self._t[nk:], self._acc[nk:], self._om[nk:]
        self._start = self._start[nk:]
        self._done += nk
        if self.progress is not None:
            self.progress(self._done, max(self.expected or 0, self._done))
        return t, a, w, block

    def _faded(self, xva):
        x, v, a = xva
        b, b1, b2 = _fade(x.shape[0], self.h)
        return b * x, b * v + b1 * x, b * a + 2 * b1 * v + b2 * x

    def _with_fine(self, q, dq, ddq, veh_f, veh_w, t0):
        """Add the fine part to the plan's kept samples and make the engine's Block."""
        geo = self.geometry
        f_plan, _ = cues(q, dq, ddq)
        r = base_from_platform(q[:, 3], q[:, 4], q[:, 5])
        u = np.einsum("nij,nj->ni", r, veh_f - f_plan)   # the plan's error, base frame
        # soft-limited: the fine part is for what the spline cannot follow, not for the
        # sustained error the plan leaves where the platform cannot give more (its transient
        # would take stroke the fine part does not have)
        lim = self.s.fine_input_limit_mps2
        u = u / np.sqrt(1.0 + (u / lim) ** 2)
        for gain in (1.0, 0.5, 0.25, 0.0, None):
            if gain is None:
                # the motion still stored in the fine part faded out over the block's first
                # half second (smoothly, so position and velocity stay continuous), its state cleared
                x, v, a = self._faded(self.fine.run(0.0 * u, commit=False))
            else:
                x, v, a = self.fine.run(gain * u, commit=False)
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
        if gain is None:
            self.fine.state = [np.zeros_like(z) for z in self.fine.state]
            gain = 0.0
        else:
            self.fine.run(gain * u, commit=True)
        self.info.fine_gain_min = min(self.info.fine_gain_min, gain)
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
