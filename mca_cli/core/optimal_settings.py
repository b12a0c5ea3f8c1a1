"""What the optimal cueing minimises and how it is cut up, what its solver did, and how it fails
(docs/optimal.md)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mca_cli.config.cost import DEFAULT_COST, CostConfig

SOLVER = "clarabel"
QP_TOL = 1e-6   # Clarabel's gap tolerance (its feasibility tolerance a tenth of it)


class OptimalSolveError(RuntimeError):
    """A window's quadratic programme did not solve, or its limits could not be met."""

    def __init__(self, window: int, t0: float, t1: float, problem: str):
        self.window, self.t0, self.t1, self.problem = window, t0, t1, problem
        super().__init__(f"window {window} ({t0:.2f}–{t1:.2f} s): {problem}")


@dataclass(frozen=True)
class OptimalSettings:
    """What the optimisation minimises and how it is cut up (docs/optimal.md).

    Cost per sample: the cue cost of `cost` (config/cost.py, docs/fidelity.md) — Σ over the six
    cues of weight·((sim − veh) / threshold)² plus the false-rotation penalty beyond its limit —
    halved (½Σ, the least-squares form), plus `cost`'s weak regularisation of jerk and pose.
    """

    cost: CostConfig = DEFAULT_COST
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
