"""report.json and report.md of a replay (docs/conventions.md): violations, excursion, factors, fidelity."""

from __future__ import annotations

import math

import numpy as np

from mca_cli.conventions import G
from mca_cli.core.engine import Block, ReplayResult
from mca_cli.analysis.fidelity import FidelitySums, fidelity_table_md
from mca_cli.config.cost import DEFAULT_COST, CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.core.cue_cost import TERMS, CueCostSums
from mca_cli.core.kinematics import normalised_excursion
from mca_cli.analysis.violations import ViolationCounter
from mca_cli.analysis.path_limits import PathLimitWatch
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.render.tables import cell, seconds, table


class ReportSums:
    """The numbers of a replay report accumulated block by block, so that a streamed drive
    gets the report of the whole; `replay_report` is this over one block."""

    def __init__(self, geometry: Geometry, rate_hz: float, cost: CostConfig = DEFAULT_COST,
                 paths: PathLimitWatch | None = None):
        """paths: an adaptive run's watch of the map's path limits (analysis/path_limits.py)."""
        self.geometry, self.rate_hz = geometry, float(rate_hz)
        self.paths = paths
        self.n = 0
        self.violations = ViolationCounter(geometry, 1.0 / rate_hz)
        self.exc_max = np.zeros(6)
        self.scale_min = math.inf
        self.fidelity = FidelitySums(rate_hz)
        self.cost = CueCostSums(cost)

    def add(self, time_s: np.ndarray, block: Block, veh_f_mps2: np.ndarray, veh_w_radps: np.ndarray) -> None:
        """The next block of a replay: time (n,), the engine's block, the vehicle's cues (n, 3)."""
        if time_s.shape[0] == 0:
            return
        self.n += time_s.shape[0]
        self.violations.add(time_s, block.lengths_m, block.velocities_mps)
        exc = np.abs(normalised_excursion(block.lengths_m, self.geometry))
        self.exc_max = np.maximum(self.exc_max, exc.max(axis=0))
        self.scale_min = min(self.scale_min, float(block.scale.min()))
        self.fidelity.add(veh_f_mps2, veh_w_radps, block.sim_f_mps2, block.sim_w_radps)
        self.cost.add(veh_f_mps2, veh_w_radps, block.sim_f_mps2, block.sim_w_radps)
        if self.paths is not None:
            self.paths.add(veh_f_mps2 - np.array([0.0, 0.0, G]), veh_w_radps, block.pose)

    def report(self, latched: tuple[float, float], *, algorithm: str, inputs: dict,
               notes: tuple[str, ...] = (), solver: dict | None = None, mpc: dict | None = None) -> ReplayReport:
        """The report so far; `solver`: what the optimal cueing's solver did (its `optimal` block),
        `mpc`: what the model-predictive cueing did (its `mpc` block)."""
        scale_latched, filter_latched = latched
        per_act = self.exc_max
        doc = {
            "algorithm": algorithm,
            "inputs": inputs,
            "notes": list(notes),
            "rate_hz": self.rate_hz,
            "samples": self.n,
            "duration_s": self.n / self.rate_hz,
            "violations": self.violations.result(),
            "max_excursion": float(per_act.max()),
            "max_excursion_per_actuator": [float(v) for v in per_act],
            "critical_actuator": int(np.argmax(per_act)) + 1,
            "scale_final": scale_latched,
            "filter_factor_final": filter_latched,
            "scale_min": self.scale_min if self.n else scale_latched,
            "fidelity": self.fidelity.result(),
            "cost": self.cost.finish().as_dict(),
        }
        if solver is not None:
            doc["optimal"] = solver
        if mpc is not None:
            doc["mpc"] = mpc
        if self.paths is not None:
            doc["path_limits_acted"] = self.paths.acted()
        # the typed report holds what report.json holds: a non-finite number is None
        return ReplayReport.from_json(json_safe(doc))


def replay_report(result: ReplayResult, geometry: Geometry, *, algorithm: str, inputs: dict,
                  notes: tuple[str, ...] = (), cost: CostConfig = DEFAULT_COST,
                  paths: PathLimitWatch | None = None) -> ReplayReport:
    """The report of one replay; `inputs` names the files it was made with, `cost` weighs its cue
    cost, `paths` watches an adaptive run's path limits (analysis/path_limits.py)."""
    sums = ReportSums(geometry, result.rate_hz, cost, paths)
    sums.add(result.time_s, result.block, result.veh_f_mps2, result.veh_w_radps)
    mpc = algorithm.startswith("mpc") and result.solver is not None
    return sums.report(result.latched, algorithm=algorithm, inputs=inputs, notes=notes,
                       solver=None if mpc else result.solver, mpc=result.solver if mpc else None)


def _limit_sentence(kind: str, v) -> str:
    return f"{kind} on {v.samples} samples ({seconds(v.duration_s)}, first at {seconds(v.first_time_s)})"


def report_markdown(rep: ReplayReport, title: str, label: str | None = None) -> str:
    """report.md; `label` names the algorithm as run (default: the report's algorithm)."""
    v = rep.violations
    lines = [f"# {title}", ""]
    lines.append(f"Algorithm **{label or rep.algorithm}**, {rep.samples} samples at {rep.rate_hz:g} Hz "
                 f"({cell(rep.duration_s, 1)} s).")
    for key, value in rep.inputs.items():
        lines.append(f"- {key}: `{value}`")
    for note in rep.notes:
        lines.append(f"- note: {note}")
    lines.append("")
    lines.append("**All actuators stayed inside their length and velocity limits.**" if not v.violated else
                 f"**Limits violated:** {_limit_sentence('length', v.length)}, "
                 f"{_limit_sentence('velocity', v.velocity)}.")
    lines += ["", f"Largest normalised excursion |e| = {cell(rep.max_excursion)} (1 = stroke limit), "
              f"actuator {rep.critical_actuator}. {factor_sentence(rep)}", ""]
    if rep.optimal:
        o = rep.optimal
        lines += [f"Optimal cueing: solver {o.solver}, status **{o.status}**, {o.windows} window(s), "
                  f"{o.qp_solves} QP solves (at most {o.linearisations_max} linearisations in a window), "
                  f"{o.tightenings} tightenings after the exact check, smallest fine-part gain "
                  f"{cell(o.fine_gain_min, 2)} (docs/optimal.md).", ""]
    if rep.mpc:
        lines += [mpc_line(rep.mpc), ""]
    header = ["actuator", "max \\|e\\|", "length samples", "length time", "first", "overshoot [mm]",
              "velocity samples", "velocity time", "first", "overshoot [m/s]"]
    rows = [[i + 1, cell(rep.max_excursion_per_actuator[i]), pl.samples, seconds(pl.duration_s),
             seconds(pl.first_time_s), cell(pl.max_overshoot_m, 1, scale=1000.0), pv.samples,
             seconds(pv.duration_s), seconds(pv.first_time_s), cell(pv.max_overshoot_mps)]
            for i, (pl, pv) in enumerate(zip(v.length.per_actuator, v.velocity.per_actuator))]
    lines += ["## Violations per actuator", "", *table(header, rows)]
    lines += ["", "## Cue fidelity", "", cost_line(rep), "", fidelity_table_md(rep.fidelity), ""]
    return "\n".join(lines)


def factor_sentence(rep: ReplayReport) -> str:
    """What report.md says of the factors: none for the optimal cueing (it runs no washout), fixed
    ones for classical, the latched ones for adaptive, and whether the map's path limits acted
    (so that an adaptive run whose factors stayed at 1 is not taken for classical)."""
    if rep.algorithm == "optimal":
        return "The optimal cueing runs no washout: it has no scale or filter factor."
    factors = f"scale {cell(rep.scale_final)}, filter {cell(rep.filter_factor_final)}"
    if rep.algorithm != "adaptive":
        return f"Fixed factors (no adaptation): {factors}."
    text = f"Final latched factors: {factors} (smallest scale during the drive {cell(rep.scale_min)})."
    if rep.path_limits_acted:
        acted = ", ".join(f"{k} on {n} samples" for k, n in rep.path_limits_acted.items())
        text += (f" The map's path limits acted ({acted}): narrower than the washout's "
                 "own, they change the motion even while the factors stay at 1, so this run is not classical's "
                 "(docs/algorithm.md).")
    elif rep.path_limits_acted is not None:
        text += " The map's path limits did not act."
    return text


_TERM_LABELS = {"f_x": "f x", "f_y": "f y", "f_z": "f z − g", "w_x": "roll rate", "w_y": "pitch rate",
                "w_z": "yaw rate", "false_rotation": "false rotation"}


def mpc_line(m) -> str:
    """What the model-predictive cueing did, its preview named (docs/mpc.md)."""
    preview = (f"preview **{m.preview_s:g} s**" + (f" with an error growing {m.preview_error_mps2_per_s:g} m/s² per "
                                                  f"second of lead (seed {m.seed})" if m.preview_error_mps2_per_s else
                                                  " (exact)")
               if m.preview_s else "no preview (**causal**: the prediction decays toward zero)")
    t = m.step_time_ms
    rtf = "–" if m.real_time_factor is None else f"{m.real_time_factor:.2f}"
    return (f"Model-predictive cueing: {preview}; controller {m.controller_rate_hz:g} Hz, horizon "
            f"{m.horizon_s:g} s in {m.intervals} intervals, solver {m.solver}; {m.steps} steps, {m.fallbacks} went on "
            f"with the last plan; step time median {t['median']:.1f} ms, p99 {t['p99']:.1f} ms, max "
            f"{t['max']:.1f} ms; real-time factor {rtf} (docs/mpc.md).")


def cost_line(rep: ReplayReport) -> str:
    """The cue cost per second of drive, in total and per cue (docs/fidelity.md)."""
    c = rep.cost
    if c is None:
        return "Cue cost: not computed."
    parts = ", ".join(f"{_TERM_LABELS[k]} {cell(c.per_cue[k])}" for k in TERMS)
    return f"**Cue cost {cell(c.per_second)} per second of drive** ({parts}; docs/fidelity.md)."


def json_safe(obj):
    """Replace NaN/inf by None recursively (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    return obj
