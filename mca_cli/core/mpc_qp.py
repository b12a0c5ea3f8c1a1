"""One step's quadratic programme of the model-predictive cueing (docs/mpc.md, "One QP per
step"): the cue cost over the horizon, linearised about the reference plan (the last plan,
shifted), with the leg-length and leg-velocity limits linearised at the intervals' midpoints
and ends, the false rotation as slack variables (the cost's exact L1 penalty), the stroke
margins restored where the reference is inside one (a slack at an exact L1 penalty) and the
terminal condition (at rest at the horizon's end). Solved by DAQP (a dual active-set solver for dense
QPs). Pure numpy + daqp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.config.cost import CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.config.mpc import MpcConfig
from mca_cli.core.mpc_grid import Grid, PointMaps
from mca_cli.core.mpc_legs import legs
from mca_cli.core.pose_partials import (
    GZ,
    euler_matrix_and_partials,
    rotation_and_partials,
)

SOLVER = "daqp"
_INF = 1e30
_EQUALITY = 5   # DAQP's sense of an equality row
_ACTIVE, _ACTIVE_LOWER = 1, 3   # DAQP's sense of a row active at its upper, lower bound (a warm start)
SLACK_CURVATURE = 1e-2   # ½·this·(slack in thresholds)²: keeps the active-set iterations well conditioned
SCREEN_ROOM_M = 0.02   # the leg-length rows given to the first solve: the reference within this of a bound
MAX_SOLVES = 8   # solves of one QP with the rows the last solution broke added (then the step falls back)
_ROW_TOL = 1e-7   # a row is broken beyond this (m, m/s)
# a reference inside a stroke margin: the margin's bound held by a slack at this L1 penalty [cost per m]
# (exact: the same plans for 1e3 to 1e5 on a lap and a road drive, docs/mpc.md), the slack in mm
MARGIN_PENALTY_PER_M = 1e4
MARGIN_SLACK_M = 1e-3
_RATE_SCREEN = 0.5   # false-rotation rows where the reference's deviation exceeds this share of the limit


@dataclass
class LimitRows:
    """The linearised leg limits at K points, kept factored, since the solve needs few of the
    rows and the values of all: the row of leg l's length at point k is jac[k, l] ⊗ P[k] (over
    u's (interval, coordinate)), of its velocity jac[k, l] ⊗ V[k] + dldq[k, l] ⊗ P[k]; rows in
    the order (lengths, velocities) × (point, leg); lo ≤ row·δu ≤ hi."""
    jac: np.ndarray    # (K, 6, 6) ∂l/∂pose
    dldq: np.ndarray   # (K, 6, 6) ∂l̇/∂pose at a fixed pose rate
    P: np.ndarray      # (K, N) the points' pose maps (PointMaps.P)
    V: np.ndarray      # (K, N) and rate maps
    lo: np.ndarray     # (12K,) the bounds, relaxed to hold at the reference
    hi: np.ndarray     # (12K,)
    lo_margin: np.ndarray   # (12K,) the bounds that keep the margins, not relaxed
    hi_margin: np.ndarray   # (12K,)

    def rows(self, index: np.ndarray) -> np.ndarray:
        """The rows `index` as a matrix (len(index), 6N)."""
        k_count = self.P.shape[0]
        velocity, rest = np.divmod(index, 6 * k_count)
        k, leg = np.divmod(rest, 6)
        velocity = velocity.astype(bool)
        lead = np.where(velocity[:, None], self.V[k], self.P[k])
        out = lead[:, :, None] * self.jac[k, leg][:, None, :]
        out[velocity] += self.P[k[velocity]][:, :, None] * self.dldq[k[velocity], leg[velocity]][:, None, :]
        return out.reshape(index.size, 6 * self.P.shape[1])

    def values(self, du: np.ndarray) -> np.ndarray:
        """Every row times the step du (N, 6): (12K,)."""
        pose, rate = self.P @ du, self.V @ du
        length = np.einsum("kld,kd->kl", self.jac, pose)
        velocity = np.einsum("kld,kd->kl", self.jac, rate) + np.einsum("kld,kd->kl", self.dldq, pose)
        return np.concatenate([length.reshape(-1), velocity.reshape(-1)])


@dataclass
class StepQP:
    """min ½xᵀHx + fᵀx over x = [δu / unit (6N), the false rotation's slacks / slack_unit (ns),
    the margins' slacks / MARGIN_SLACK_M], with simple bounds bl ≤ x ≤ bu (the first entries
    of bu, bl, one per variable), the rows bl ≤ Ax ≤ bu (the false rotation, the margins, the
    terminal equalities; `sense` per entry) and the leg limits lo ≤ limits.rows·δu ≤ hi."""
    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    bu: np.ndarray
    bl: np.ndarray
    sense: np.ndarray
    unit: np.ndarray
    nu: int
    slack_at: np.ndarray    # the (point, axis) of each false-rotation slack
    limits: LimitRows

    def full(self):
        """The whole QP in DAQP's form (H, f, A, bu, bl, sense), every limit row written out
        (after the simple bounds, before the other rows)."""
        n = self.limits.lo.size
        rows = self.limits.rows(np.arange(n)) * self.unit
        nb = self.H.shape[0]
        A = np.vstack([np.hstack([rows, np.zeros((n, nb - self.nu))]), self.A])
        def bounds(b, lim):
            return np.concatenate([b[:nb], lim, b[nb:]])
        sense = np.concatenate([self.sense[:nb], np.zeros(n, dtype=np.int32), self.sense[nb:]])
        return self.H, self.f, A, bounds(self.bu, self.limits.hi), bounds(self.bl, self.limits.lo), sense


def _cue_jacobians(maps: PointMaps, q, v, a):
    """Cues f, ω (K, 3) at the points and their Jacobians by u, (K, 3, N, 6) each (exact
    partials of f = Rᵀ(a − g_vec) and ω = E(φ, θ)·Euler rate)."""
    rot = rotation_and_partials(q[:, 3:])
    ag = a[:, :3] + GZ
    f = np.einsum("nji,nj->ni", rot[0], ag)
    E = euler_matrix_and_partials(q[:, 3], q[:, 4])
    er = v[:, 3:]
    w = np.einsum("nij,nj->ni", E[0], er)
    k = q.shape[0]
    pos_f, acc_f = np.zeros((k, 3, 6)), np.zeros((k, 3, 6))
    pos_f[:, :, 3:] = np.einsum("anji,nj->nia", rot[1:], ag)
    acc_f[:, :, :3] = rot[0].transpose(0, 2, 1)
    pos_w, rate_w = np.zeros((k, 3, 6)), np.zeros((k, 3, 6))
    pos_w[:, :, 3:5] = np.einsum("anij,nj->nia", E[1:], er)
    rate_w[:, :, 3:] = E[0]
    P, V, S = (m[:, None, :, None] for m in (maps.P, maps.V, maps.S))
    Jf = pos_f[:, :, None, :] * P + acc_f[:, :, None, :] * S
    Jw = pos_w[:, :, None, :] * P + rate_w[:, :, None, :] * V
    return f, w, Jf, Jw


def _limit_rows(maps: PointMaps, q, v, geo: Geometry, cfg: MpcConfig):
    """Leg lengths and velocities at the points, linearised (LimitRows), their bounds on the
    step relaxed to hold at the reference (the step 0 is always feasible)."""
    length, jac, ldot = legs(q, v, geo)
    # ∂l̇/∂pose at a fixed pose rate: l̇ = ∇l·q̇, so it is the Hessian of l times q̇, and (the
    # Hessian being symmetric) the derivative of ∇l along q̇: one difference, not six
    speed = np.maximum(np.abs(v).max(axis=1), 1e-12)[:, None]
    step = 1e-6 / speed
    dldq = (legs(q + step * v, v, geo)[1] - jac) / step[:, :, None]
    vmax = geo.max_velocity_mps * (1.0 - cfg.velocity_margin)
    # the margin grows with the lead: the linearisation's error does, since the plan changes
    # most far ahead, where each step's new preview and prediction reshape it
    margin = (cfg.length_margin_m + cfg.length_margin_growth_m_per_s * maps.s)[:, None]
    hi = np.concatenate([(geo.max_length_m - margin - length).reshape(-1), (vmax - ldot).reshape(-1)])
    lo = np.concatenate([(geo.min_length_m + margin - length).reshape(-1), (-vmax - ldot).reshape(-1)])
    return LimitRows(jac, dldq, maps.P, maps.V, np.minimum(lo, 0.0), np.maximum(hi, 0.0), lo, hi)


def regularisation(grid: Grid, mid: PointMaps, cost: CostConfig, cfg: MpcConfig):
    """The plan's regularisation as least-squares rows, the same at every step of a grid (built
    once): the jerk between intervals, (Δu/T)²·T / scale², and the pull toward neutral,
    (pose/scale)²·T at the midpoints. → (jerk weights (N, 6), pull weights (N, 6), rows, their Gram)."""
    n, T = grid.n, grid.durations_s
    jscale = np.array([cost.jerk_scale_mps3] * 3 + [cost.angular_jerk_scale_radps3] * 3)
    wj = 1.0 / (np.sqrt(T)[:, None] * jscale)
    D = (np.eye(n) - np.eye(n, k=-1))[:, None, :, None] * np.eye(6)[None, :, None, :] * wj[:, :, None, None]
    pull = np.sqrt(T)[:, None] / np.array([cfg.neutral_pull_m] * 3 + [cfg.neutral_pull_rad] * 3)
    Jp = mid.P[:, None, :, None] * np.eye(6)[None, :, None, :] * pull[:, :, None, None]
    rows = np.vstack([D.reshape(6 * n, 6 * n), Jp.reshape(6 * n, 6 * n)])
    return wj, pull, rows, rows.T @ rows


def build_qp(grid: Grid, mid: PointMaps, limits: PointMaps, state, u_ref: np.ndarray, veh_mid: np.ndarray,
             geo: Geometry, cost: CostConfig, cfg: MpcConfig, const) -> StepQP:
    """The step's QP. state: (q0, v0, a_prev) (6,) each; u_ref (N, 6) the reference plan;
    veh_mid (N, 6) the predicted vehicle specific force and angular rate over each interval;
    const: the grid's regularisation()."""
    q0, v0, a_prev = state
    n, T = grid.n, grid.durations_s
    q, v, a = mid.evaluate(q0, v0, u_ref)
    f, w, Jf, Jw = _cue_jacobians(mid, q, v, a)
    # least-squares rows: the cues (threshold-normalised, weighted by each interval's time),
    # the jerk between intervals and the pull toward neutral
    wt = np.sqrt(T)[:, None] * np.sqrt(np.array(cost.weights)) / np.array(cost.thresholds)
    r_cue = np.hstack([f - veh_mid[:, :3], w - veh_mid[:, 3:]]) * wt
    J_cue = np.concatenate([Jf, Jw], axis=1) * wt[:, :, None, None]
    wj, pull, reg_rows, reg_gram = const
    du = np.diff(np.vstack([a_prev, u_ref]), axis=0)
    J_cue = J_cue.reshape(6 * n, 6 * n)
    reg_resid = np.concatenate([(du * wj).reshape(-1), (q * pull).reshape(-1)])
    Hu = 2.0 * (J_cue.T @ J_cue + reg_gram)
    grad = 2.0 * (J_cue.T @ r_cue.reshape(-1) + reg_rows.T @ reg_resid)
    unit = 1.0 / np.sqrt(np.maximum(np.diag(Hu), 1e-12))   # Jacobi scaling of the step
    # false rotation in roll and pitch: |ω − ω̂| ≤ limit + slack, slack ≥ 0 at penalty·T each,
    # where it can matter (the reference beyond half the limit); elsewhere no row
    lim, slack_unit = cost.false_rotation_limit_radps, cost.w_threshold_radps[0]
    dev = (w - veh_mid[:, 3:])[:, :2].reshape(-1)
    near = np.flatnonzero(np.abs(dev) > _RATE_SCREEN * lim)
    ns = near.size
    Jr = Jw[:, :2].reshape(2 * n, 6 * n)[near] * unit
    eye = np.eye(ns) * slack_unit
    A_rate = np.block([[Jr, -eye], [-Jr, -eye]])
    bu_rate = np.concatenate([lim - dev[near], lim + dev[near]])
    rows = _limit_rows(limits, *limits.evaluate(q0, v0, u_ref)[:2], geo, cfg)
    # the terminal condition: at rest at the horizon's end, Σ T_j u_j = −v0
    A_end = np.kron(T[None, :], np.eye(6)) * unit
    end = -v0 - T @ u_ref
    # where the reference is inside a margin (its bound relaxed to hold there), the margin is
    # restored as far as the plan can: the margin's bound with a slack at an exact L1 penalty
    band, sign = _margin_band(rows)
    nm = band.size
    A_band = np.hstack([rows.rows(band) * unit * sign[:, None], np.zeros((nm, ns)), -np.eye(nm) * MARGIN_SLACK_M])
    bu_band = sign * np.where(sign > 0, rows.hi_margin[band], rows.lo_margin[band])
    pad = np.zeros((2 * ns, nm))
    A = np.vstack([np.hstack([A_rate, pad]), A_band, np.hstack([A_end, np.zeros((6, ns + nm))])])
    bu = np.concatenate([np.full(6 * n, _INF), np.full(ns + nm, _INF), bu_rate, bu_band, end])
    bl = np.concatenate([np.full(6 * n, -_INF), np.zeros(ns + nm), np.full(2 * ns + nm, -_INF), end])
    sense = np.zeros(bu.size, dtype=np.int32)
    sense[-6:] = _EQUALITY
    H = np.zeros((6 * n + ns + nm, 6 * n + ns + nm))
    H[:6 * n, :6 * n] = Hu * np.outer(unit, unit)
    H[6 * n:, 6 * n:] = np.eye(ns + nm) * SLACK_CURVATURE   # the slacks cost linearly; DAQP needs H > 0
    fvec = np.concatenate([grad * unit,
                           cost.false_rotation_penalty_per_radps * np.repeat(T, 2)[near] * slack_unit,
                           np.full(nm, MARGIN_PENALTY_PER_M * MARGIN_SLACK_M)])
    return StepQP(H, fvec, A, bu, bl, sense, unit, 6 * n, near, rows)


def _margin_band(rows: LimitRows):
    """The limit rows whose reference is inside the margin, and +1 / −1 for the upper / lower bound."""
    upper = rows.hi_margin < 0.0
    band = np.flatnonzero(upper | (rows.lo_margin > 0.0))
    return band, np.where(upper[band], 1.0, -1.0)


def solve_qp(qp: StepQP):
    """δu (N, 6) of the step's QP, or None; DAQP's exit flag (1: optimal); the solves it took."""
    x, flag, solves = solve_qp_variables(qp)
    if x is None:
        return None, flag, solves
    return (x[:qp.nu] * qp.unit).reshape(-1, 6), flag, solves


def solve_qp_variables(qp: StepQP):
    """The QP's optimum x (its own variables: δu / unit, then the slacks / slack_unit), or None;
    DAQP's exit flag; the solves it took.

    DAQP works on the QP's least-distance form: its setup factors H and transforms every
    constraint row by the factor, in its own dense loops (~90 % of its time on these QPs), and
    every iteration passes over every row. So (1) the change of variables is made here, with
    LAPACK: H_u = L·Lᵀ, z_u = Lᵀ·x_u, the slacks scaled to unit curvature, and DAQP is given
    H = I; the slacks come first, so that DAQP's simple bounds are theirs alone (δu is free);
    (2) the limit rows are given lazily: first the leg lengths whose reference is within
    SCREEN_ROOM_M of a bound, then, solve by solve, every other limit row the solution breaks.
    A solution that keeps every row is the full QP's optimum (it is optimal for a relaxation
    of it and feasible for it), so the screen changes the time, never the result."""
    import daqp
    from scipy.linalg import solve_triangular

    nu, ns = qp.nu, qp.H.shape[0] - qp.nu
    try:
        chol = np.linalg.cholesky(qp.H[:nu, :nu])
    except np.linalg.LinAlgError:
        return None, -1, 0
    root = np.sqrt(SLACK_CURVATURE)
    def least_distance(A):   # the rows in z = [slacks·root, Lᵀ·x_u]
        return np.hstack([A[:, nu:] / root, solve_triangular(chol, A[:, :nu].T, lower=True, check_finite=False).T])
    f = np.concatenate([qp.f[nu:] / root, solve_triangular(chol, qp.f[:nu], lower=True, check_finite=False)])
    nb = nu + ns   # the simple bounds: δu's (free, left out), then the slacks'
    other = least_distance(qp.A)
    bu_s, bl_s = qp.bu[nu:nb] * root, qp.bl[nu:nb] * root
    lim = qp.limits
    lengths = lim.lo.size // 2   # the limit rows: the leg lengths, then the leg velocities
    keep = np.zeros(lim.lo.size, dtype=bool)
    keep[:lengths] = np.minimum(lim.hi[:lengths], -lim.lo[:lengths]) < SCREEN_ROOM_M
    # each solve after the first starts from the last one's active set (its rows are all given
    # again), so it only adds the rows that were broken: DAQP's `sense` flags, 1 active, 3 at the lower bound
    sense_lim = np.zeros(lim.lo.size, dtype=np.int32)
    sense_fixed = np.concatenate([qp.sense[nu:nb], qp.sense[nb:]])
    for solves in range(1, MAX_SOLVES + 1):
        rows = np.flatnonzero(keep)
        given = lim.rows(rows) * qp.unit
        A = np.vstack([least_distance(np.hstack([given, np.zeros((rows.size, ns))])), other])
        sense = np.concatenate([sense_fixed[:ns], sense_lim[rows], sense_fixed[ns:]])
        z, _, flag, info = daqp.solve(np.eye(nb), f, A, np.concatenate([bu_s, lim.hi[rows], qp.bu[nb:]]),
                                      np.concatenate([bl_s, lim.lo[rows], qp.bl[nb:]]), sense)
        if flag < 1 or not np.all(np.isfinite(z)):
            return None, int(flag), solves
        x = np.concatenate([solve_triangular(chol.T, np.asarray(z[ns:]), lower=False, check_finite=False),
                            np.asarray(z[:ns]) / root])
        value = lim.values((x[:nu] * qp.unit).reshape(-1, 6))
        broken = ~keep & ((value > lim.hi + _ROW_TOL) | (value < lim.lo - _ROW_TOL))
        if not broken.any():
            return x, int(flag), solves
        keep |= broken
        lam = np.asarray(info["lam"])
        active = np.where(lam > 0, _ACTIVE, np.where(lam < 0, _ACTIVE_LOWER, 0)).astype(np.int32)
        equal = sense == _EQUALITY
        active[equal] = _EQUALITY
        sense_lim[rows] = active[ns:ns + rows.size]
        sense_fixed = np.concatenate([active[:ns], active[ns + rows.size:]])
    return None, -1, MAX_SOLVES
