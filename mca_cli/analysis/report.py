"""report.json of a replay (docs/conventions.md): violations, excursion, factors, fidelity; its
Markdown is `render.report_markdown`."""

from __future__ import annotations

import math

import numpy as np

from mca_cli.conventions import G
from mca_cli.core.engine import Block, ReplayResult
from mca_cli.analysis.fidelity import FidelitySums
from mca_cli.config.cost import DEFAULT_COST, CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.core.cue_cost import CueCostSums
from mca_cli.core.kinematics import normalised_excursion
from mca_cli.analysis.violations import ViolationCounter
from mca_cli.analysis.path_limits import PathLimitWatch
from mca_cli.analysis.replay_report import ReplayReport


class ReportSums:
    """The numbers of a replay report accumulated block by block, so that a streamed drive
    gets the report of the whole; `replay_report` is this over one block."""

    def __init__(self, geometry: Geometry, rate_hz: float, cost: CostConfig = DEFAULT_COST,
                 paths: PathLimitWatch | None = None, mode: str | None = None):
        """paths: an adaptive run's watch of the map's path limits (analysis/path_limits.py);
        mode: an adaptive run's high-level mode (latch, release, restore), named in the report
        with the number of times the scale factor rose again."""
        self.geometry, self.rate_hz = geometry, float(rate_hz)
        self.paths, self.mode = paths, mode
        self.scale_last, self.rising, self.rises = math.nan, False, 0
        self.n = 0
        self.violations = ViolationCounter(geometry, 1.0 / rate_hz)
        self.exc_max = np.zeros(6)
        self.v_last = np.zeros(6)   # the legs' velocity before the block: at rest before the first
        self.acc_max, self.acc_max_time, self.acc_over = 0.0, None, 0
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
        self._leg_acceleration(time_s, block.velocities_mps)
        self._count_rises(block.scale)
        self.fidelity.add(veh_f_mps2, veh_w_radps, block.sim_f_mps2, block.sim_w_radps)
        self.cost.add(veh_f_mps2, veh_w_radps, block.sim_f_mps2, block.sim_w_radps)
        if self.paths is not None:
            self.paths.add(veh_f_mps2 - np.array([0.0, 0.0, G]), veh_w_radps, block.pose, block.scale)

    def _leg_acceleration(self, time_s: np.ndarray, velocities_mps: np.ndarray) -> None:
        """The largest leg acceleration, from each sample's velocity change, and the samples at which
        some leg's exceeds the geometry's max_acceleration, carried across blocks."""
        acc = np.abs(np.diff(velocities_mps, axis=0, prepend=self.v_last[None, :])).max(axis=1) * self.rate_hz
        k = int(np.argmax(acc))
        if acc[k] > self.acc_max:
            self.acc_max, self.acc_max_time = float(acc[k]), float(time_s[k])
        self.acc_over += int(np.count_nonzero(acc > self.geometry.max_acceleration_mps2))
        self.v_last = velocities_mps[-1].copy()

    def _count_rises(self, scale: np.ndarray) -> None:
        """Count the stretches over which the scale factor rises (a release or a restore giving
        the factor back), carried across blocks."""
        rising = np.diff(scale, prepend=scale[0] if math.isnan(self.scale_last) else self.scale_last) > 0.0
        starts = rising & ~np.concatenate(([self.rising], rising[:-1]))
        self.rises += int(starts.sum())
        self.scale_last, self.rising = float(scale[-1]), bool(rising[-1])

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
        if self.mode is not None:
            doc["adaptive"] = {"mode": self.mode, "scale_rises": self.rises,
                               "scale_last": self.scale_last if self.n else scale_latched}
        doc["leg_acceleration"] = {"max_mps2": self.acc_max, "max_time_s": self.acc_max_time,
                                   "limit_mps2": self.geometry.max_acceleration_mps2, "samples_over": self.acc_over}
        # the typed report holds what report.json holds: a non-finite number is None
        return ReplayReport.from_json(json_safe(doc))


def replay_report(result: ReplayResult, geometry: Geometry, *, algorithm: str, inputs: dict,
                  notes: tuple[str, ...] = (), cost: CostConfig = DEFAULT_COST,
                  paths: PathLimitWatch | None = None, mode: str | None = None) -> ReplayReport:
    """The report of one replay; `inputs` names the files it was made with, `cost` weighs its cue
    cost, `paths` watches an adaptive run's path limits (analysis/path_limits.py), `mode` names
    an adaptive run's high-level mode."""
    sums = ReportSums(geometry, result.rate_hz, cost, paths, mode)
    sums.add(result.time_s, result.block, result.veh_f_mps2, result.veh_w_radps)
    mpc = algorithm.startswith("mpc") and result.solver is not None
    return sums.report(result.latched, algorithm=algorithm, inputs=inputs, notes=notes,
                       solver=None if mpc else result.solver, mpc=result.solver if mpc else None)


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


def compile_loops() -> None:
    """The report's compiled loops (the one-pass sums, the perception filters) compiled, or
    loaded from numba's cache, now: while another process compiles the kernel
    (core/engine.start_compiling), rather than in the first block's sums. On a first command
    they wait for the kernel's steps' compile process to end (engine.wait_for_steps): the
    kernel's compile is then down to the loop itself, on one core, and the other is free."""
    from mca_cli.analysis import fidelity, perception
    from mca_cli.core.engine import wait_for_steps

    wait_for_steps()
    fidelity._compiled_block_sums()
    perception._compiled_sosfilt()
