"""One window of the optimal cueing: its spline, its cost and merit, the linearised QP and the
exact check of its limits (docs/optimal.md, "How it is solved")."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mca_cli.config.geometry import Geometry
from mca_cli.conventions import G
from mca_cli.core.optimal_settings import OptimalSettings
from mca_cli.core.pose_partials import (
    GZ,
    cues,
    euler_matrix_and_partials,
    legs_and_jacobian,
    rotation_and_partials,
)
from mca_cli.core.spline import local_basis, spline_basis


class Window:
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
        c = s.cost   # ½·weight·(error/threshold)²: the rows scaled by √weight / threshold
        self.wf = np.sqrt(c.sf_weight) / np.array(c.sf_threshold_mps2)
        self.ww = np.sqrt(c.w_weight) / np.array(c.w_threshold_radps)
        self.rate_limit = c.false_rotation_limit_radps
        self.rate_weight = 0.5 * c.false_rotation_penalty_per_radps   # the cost is halved
        self._structure()

    def _structure(self) -> None:
        """What is the same for every QP of the window: the local basis at each sample, each
        sample's 24 columns, the regularisation's 24×24 block per segment, the variables' scale
        and the pattern of P's upper triangle."""
        s, per, span = self.s, self.per, self.per * self.h
        c = s.cost
        self.seg = np.repeat(np.arange(self.nseg), per)
        self.bk = [np.tile(m, (self.nseg, 1)) for m in local_basis(per, self.h)]   # (n, 4) each
        # column of (control point σ + a, coordinate j) among the free variables; < 0: fixed
        self.cols = (6 * (self.seg[:, None] + np.arange(4)) - 18)[:, :, None] + np.arange(6)
        self.cols = self.cols.reshape(self.n, 24)
        self.nv = 6 * (self.nseg + 3) - 18
        # regularisation: ½ Σ_σ C_σᵀ K C_σ with C_σ = control points σ … σ + 3 — the jerk of each
        # segment (held for `per` samples) and the pose at each sample
        d3 = np.array([-1.0, 3.0, -3.0, 1.0]) / span ** 3
        jscale = np.array([c.jerk_scale_mps3] * 3 + [c.angular_jerk_scale_radps3] * 3)
        b0 = local_basis(per, self.h)[0]
        self.K = (np.kron(np.outer(d3, d3) * per, np.diag(1.0 / jscale ** 2))
                  + np.kron(b0.T @ b0, np.diag(1.0 / np.array([c.pose_scale_m] * 3 + [c.pose_scale_rad] * 3) ** 2)))
        # variables scaled so that a unit step moves the cues by about one threshold
        thr = c.sf_threshold_mps2[0]
        self.unit = np.tile([span * span * thr] * 3 + [thr / G] * 3, 4)   # per column of a 24-row
        self.slack_unit = c.w_threshold_radps[0]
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
        excess = np.maximum(np.abs(w[:, :2] - self.veh_w[:, :2]) - self.rate_limit, 0.0)
        cs = self._segments(C)
        reg = np.einsum("sx,xy,sy->", cs, self.K, cs)
        return float(0.5 * (np.sum(ef ** 2) + np.sum(ew ** 2) + reg) + self.rate_weight * excess.sum())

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
        ag = ddq[:, :3] + GZ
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
        lim, rows_c = self.rate_limit, self.check_rows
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
        c = np.concatenate([c, np.full(ns, self.rate_weight * self.slack_unit)])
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


def fit_spline(win: Window, poses: np.ndarray, known: np.ndarray) -> np.ndarray:
    """The control points after the `known` first ones whose spline is closest (least squares) to
    poses (n, 6) at the window's samples."""
    from scipy.sparse.linalg import spsolve

    B = win.B[0]
    k = known.shape[0]
    Bf = B[:, k:]
    rhs = poses - B[:, :k] @ known
    lhs = (Bf.T @ Bf + 1e-9 * sp.identity(Bf.shape[1])).tocsc()
    return np.asarray(spsolve(lhs, Bf.T @ rhs)).reshape(-1, 6)

