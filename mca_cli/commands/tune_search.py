"""The full tuning of `mca tune` (docs/tuning.md): every free washout parameter searched at once
for the least cue cost over the drive set, under zero length and velocity violations on every
drive, by CMA-ES (core/constrained_search) from the uniform worst-case tuning.

A candidate is scored over all training drives as one task of the executor (a process pool or
a Dask cluster), the drives spooled once (io/drive_spool.py). With `adaptive`, the candidate runs with
the high-level unit on and a map derived for the geometry and that candidate washout
(core/map_derivation), so the map's guarantee holds for whatever the search returns; a
candidate for which no safe map exists is infeasible.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from mca_cli.analysis.drive_score import DriveScore, score_drive
from mca_cli.config.cost import CostConfig
from mca_cli.config.geometry import Geometry
from mca_cli.config.scalemap import ScaleMap
from mca_cli.config.tune_space import TuneSpace
from mca_cli.config.washout import WashoutConfig
from mca_cli.core.constrained_search import SearchResult, minimise
from mca_cli.errors import InputError

NO_MAP_OVERSHOOT = 10.0   # how far past the limits a candidate with no safe map ranks


@dataclass(frozen=True)
class CandidateScore:
    """A washout over the drive set: the scores per drive, the map it ran with (adaptive) and,
    when no safe map exists for it, why."""

    drives: tuple[DriveScore, ...]
    smap: ScaleMap | None = None
    derivation: dict | None = None
    no_map: str | None = None

    @property
    def cost(self) -> float:
        return float(sum(d.cost for d in self.drives)) if self.drives else float("inf")

    @property
    def overshoot(self) -> float:
        if self.no_map is not None:
            return NO_MAP_OVERSHOOT
        return float(sum(d.overshoot for d in self.drives))

    @property
    def feasible(self) -> bool:
        return self.overshoot == 0.0


def score_candidate(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, drives, cost: CostConfig | None,
                    adaptive: bool, derive: bool = True) -> CandidateScore:
    """One candidate over the drives (a task of its own). Adaptive: with a map derived for it
    (`derive`), or with `smap` as given."""
    derivation = None
    if adaptive and derive:
        from mca_cli.core.map_derivation import derive_map

        try:
            smap, found = derive_map(geometry, washout, source="tune")
        except InputError as err:
            return CandidateScore((), None, None, err.problem)
        derivation = found.to_mapping()
    scores = tuple(score_drive(geometry, washout, smap, d, cost, adaptive=adaptive) for d in drives)
    return CandidateScore(scores, smap if adaptive else None, derivation)


@dataclass(frozen=True)
class FullTune:
    """What the search found: the tuned washout, its scores and how the search went."""

    washout: WashoutConfig
    values: dict[str, float]          # the free parameters' tuned values (YAML units)
    start_values: dict[str, float]    # where the search started
    best: CandidateScore
    start: CandidateScore
    search: SearchResult
    elapsed_s: float


def full_tune(geometry: Geometry, start: WashoutConfig, smap: ScaleMap, drives: list, space: TuneSpace,
              cost: CostConfig, *, name: str = "tuned", adaptive: bool = False, seed: int = 1, evaluations: int | None = 400,
              time_s: float | None = None, executor=None, progress=None) -> FullTune:
    """Search the free parameters of `space` from the washout `start` (feasible on the drives:
    the uniform worst-case tuning, or any washout with adaptive); `drives` spooled or held
    (io/drive_spool.py), sent to `executor` once for the whole search."""
    from mca_cli.commands.executors import Inline

    executor = executor or Inline()
    drives = executor.share(list(drives))
    t0 = time.monotonic()
    start_values = space.values_of(start)
    x0 = [p.to_unit(start_values[p.name]) for p in space.parameters]
    seen: dict[tuple, CandidateScore] = {}

    def washout_at(unit) -> WashoutConfig:
        return space.applied(start, {p.name: p.to_value(u) for p, u in zip(space.parameters, unit)})

    def evaluate(units):
        scores = executor.map(score_candidate, [(geometry, washout_at(u), smap, drives, cost, adaptive)
                                                for u in units])
        for u, s in zip(units, scores):
            seen[tuple(float(x) for x in u)] = s
        return [(s.cost, s.overshoot) for s in scores]

    result = minimise(evaluate, x0, seed=seed, evaluations=evaluations, time_s=time_s, progress=progress)
    best_unit = result.best.unit
    tuned = replace(washout_at(best_unit), name=name)
    values = space.values_of(tuned)
    return FullTune(tuned, values, {p.name: start_values[p.name] for p in space.parameters},
                    seen[best_unit], seen[result.trials[0].unit], result, time.monotonic() - t0)
