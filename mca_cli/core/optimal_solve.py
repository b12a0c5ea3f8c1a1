"""The sequential quadratic programming of one window (docs/optimal.md, "How it is solved"):
QP steps by Clarabel, backtracking on the merit, tightening after the exact check, the last
resort."""

from __future__ import annotations

import numpy as np

from mca_cli.core.optimal_settings import QP_TOL, SOLVER, OptimalSolveError, SolveInfo
from mca_cli.core.optimal_window import Window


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


def _qp_step(win: Window, C: np.ndarray, trust: float, info: SolveInfo):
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


def solve_window(win: Window, C0: np.ndarray, info: SolveInfo, index: int, t0: float) -> np.ndarray:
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

