"""The cue cost (docs/fidelity.md, "The cue cost"): one number for how far the simulator's cues
are from the vehicle's, used by every report and minimised by the optimisers.

Per sample k, with the six cues (specific force x, y, z − g; roll, pitch, yaw rate), their
perception thresholds thr and weights w (config/cost.py):

    c_k = Σ_cues w·((sim − veh)/thr)²  +  penalty · Σ_{roll, pitch} max(0, |ω_sim − ω_veh| − limit)

reported per second of drive, (1/T)·∫c dt = the mean of c_k over the samples, in total and per
term. Pure numpy: arrays in, numbers out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.config.cost import DEFAULT_COST, CostConfig

CUES = ("f_x", "f_y", "f_z", "w_x", "w_y", "w_z")   # f_z: the heave part f_z − g
TERMS = CUES + ("false_rotation",)


def cost_terms(veh_f: np.ndarray, veh_w: np.ndarray, sim_f: np.ndarray, sim_w: np.ndarray,
               cost: CostConfig = DEFAULT_COST) -> np.ndarray:
    """The cost's terms per sample, (n, 7) in the order of TERMS: the six weighted squared
    threshold-normalised errors and the false-rotation penalty. veh_f, sim_f (n, 3) [m/s²]
    (gravity included on both, so that z is f_z − g's error); veh_w, sim_w (n, 3) [rad/s]."""
    err = np.hstack([np.asarray(sim_f, float) - veh_f, np.asarray(sim_w, float) - veh_w])
    out = np.empty((err.shape[0], 7))
    out[:, :6] = np.asarray(cost.weights) * (err / np.asarray(cost.thresholds)) ** 2
    excess = np.maximum(np.abs(err[:, 3:5]) - cost.false_rotation_limit_radps, 0.0)
    out[:, 6] = cost.false_rotation_penalty_per_radps * excess.sum(axis=1)
    return out


@dataclass(frozen=True)
class CueCost:
    """A drive's cue cost per second of drive (the time average of the per-sample cost):
    `per_second` in total and `per_cue` by term (TERMS; they sum to the total)."""
    per_second: float
    per_cue: dict[str, float]
    samples: int

    def as_dict(self) -> dict:
        """The cost as report.json's cost block."""
        return {"per_second": self.per_second, "per_cue": dict(self.per_cue), "samples": self.samples}


class CueCostSums:
    """The cue cost accumulated block by block: memory of seven sums, whatever the drive's
    length. `cue_cost` is this over one block."""

    def __init__(self, cost: CostConfig = DEFAULT_COST):
        self.cost = cost
        self.sums = np.zeros(7)
        self.n = 0

    def add(self, veh_f, veh_w, sim_f, sim_w) -> None:
        """The next block's cues (n, 3) each, as in `cost_terms`."""
        if np.shape(veh_f)[0] == 0:
            return
        self.sums += cost_terms(veh_f, veh_w, sim_f, sim_w, self.cost).sum(axis=0)
        self.n += np.shape(veh_f)[0]

    def finish(self) -> CueCost:
        """The cost of everything added."""
        mean = self.sums / max(self.n, 1)
        return CueCost(float(mean.sum()), {k: float(v) for k, v in zip(TERMS, mean)}, self.n)


def cue_cost(veh_f, veh_w, sim_f, sim_w, cost: CostConfig = DEFAULT_COST) -> CueCost:
    """The cue cost of whole arrays (n, 3) each (see `cost_terms`)."""
    sums = CueCostSums(cost)
    sums.add(veh_f, veh_w, sim_f, sim_w)
    return sums.finish()
