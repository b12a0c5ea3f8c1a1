"""One washout over one drive, scored as `mca tune` judges it (docs/tuning.md): the cue cost
(core/cue_cost.py, as every report gives it), and the length and velocity violations counted
as the replay report counts them.

A drive is read block by block (a spooled drive: io/drive_spool.py, or an in-memory Drive on the
MCA grid) and every block is reduced at once, so memory does not grow with the drive's length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mca_cli.analysis.violations import ViolationCounter
from mca_cli.config.cost import CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.washout import WashoutConfig
from mca_cli.conventions import specific_force
from mca_cli.core.cue_cost import CueCostSums
from mca_cli.core.engine import BLOCK_SAMPLES, Engine
from mca_cli.io.drive import Drive
from mca_cli.io.stream import drive_blocks


@dataclass(frozen=True)
class DriveScore:
    """What one drive scored. cost_per_s: the cue cost per second of drive (as its replay report
    gives it; NaN when not asked for); max_excursion: the largest |e| (1 is the stroke's end);
    max_velocity_ratio: the largest |v|/max_velocity; sf_rmse_mps2: the specific-force RMSE,
    mean of x and y (docs/fidelity.md), beside the cost."""

    source: str
    cost_per_s: float
    duration_s: float
    length_samples: int
    velocity_samples: int
    max_excursion: float
    max_velocity_ratio: float
    sf_rmse_mps2: float
    samples: int
    scale_final: float = 1.0

    @property
    def cost(self) -> float:
        """The cue cost over the whole drive, cost_per_s × duration: what the tuning sums over
        the drives, so that every second of driving weighs the same."""
        return self.cost_per_s * self.duration_s

    @property
    def feasible(self) -> bool:
        return self.length_samples == 0 and self.velocity_samples == 0

    @property
    def overshoot(self) -> float:
        """How far the drive left the limits, normalised: the excursion and velocity ratio
        beyond 1 plus the share of violating samples; 0 when it kept every limit."""
        if self.feasible:
            return 0.0
        share = (self.length_samples + self.velocity_samples) / max(1, self.samples)
        return max(0.0, self.max_excursion - 1.0) + max(0.0, self.max_velocity_ratio - 1.0) + share

    def to_json(self) -> dict:
        return {"drive": self.source, "cost": self.cost, "cost_per_s": self.cost_per_s, "duration_s": self.duration_s,
                "length_violation_samples": self.length_samples, "velocity_violation_samples": self.velocity_samples,
                "max_excursion": self.max_excursion, "max_velocity_ratio": self.max_velocity_ratio,
                "sf_rmse_mean_mps2": self.sf_rmse_mps2, "scale_final": self.scale_final}


def score_drive(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, drive, cost: CostConfig | None, *,
                adaptive: bool = False, block_samples: int = BLOCK_SAMPLES) -> DriveScore:
    """The washout (classical, or adaptive with `smap`) over `drive` (spooled: io/drive_spool.py,
    or a Drive on the MCA grid), from rest at factor 1; `cost` weighs the cue cost (None: violations only)."""
    engine = Engine(geometry, washout, smap, adaptive=adaptive)
    counter = ViolationCounter(geometry, 1.0 / washout.rate_hz)
    sums = CueCostSums(cost) if cost is not None else None
    half, mid, vmax = 0.5 * geometry.stroke_m, geometry.mid_length_m, geometry.max_velocity_mps
    max_e = max_v = 0.0
    sq = np.zeros(2)
    n = 0
    blocks = drive_blocks(drive, block_samples) if isinstance(drive, Drive) else drive.blocks(block_samples)
    for _, acc, om in blocks:
        b = engine.step_block(acc, om)
        t = (n + np.arange(acc.shape[0])) / washout.rate_hz
        counter.add(t, b.lengths_m, b.velocities_mps)
        veh_f = specific_force(acc)
        if sums is not None:
            sums.add(veh_f, om, b.sim_f_mps2, b.sim_w_radps)
        max_e = max(max_e, float(np.abs(b.lengths_m - mid).max()) / half)
        max_v = max(max_v, float(np.abs(b.velocities_mps).max()) / vmax)
        sq += ((b.sim_f_mps2[:, :2] - veh_f[:, :2]) ** 2).sum(axis=0)
        n += acc.shape[0]
    v = counter.result()
    rmse = float(np.sqrt(sq / max(n, 1)).mean())
    if not np.isfinite(max_e):   # a non-finite pose is never a safe sample
        max_e = max_v = float("inf")
    return DriveScore(drive.source, sums.finish().per_second if sums is not None else float("nan"), n / washout.rate_hz, int(v["length"]["samples"]),
                      int(v["velocity"]["samples"]), max_e, max_v, rmse, n, engine.scale)
