"""Derivative-free minimisation of a cost under a feasibility constraint on the unit box
(docs/tuning.md): CMA-ES (the `cma` package) from a feasible start.

The objective is a replay: no gradient, noise-free but kinked (the soft limits, the tilt's
rate and angle limits, the stroke's end), with strongly coupled parameters (a cut-off and a
scale trade against each other). CMA-ES learns that coupling from the samples it ranks and
needs only the ranking, so the constraint enters as a penalty that ranks every infeasible
candidate behind the feasible start: cost + how far past the limits, never a feasible cost
traded against a violation. The start is feasible by construction (the uniform worst-case
tuning), so the best feasible candidate is never worse than it.

Reproducible: the same seed, start and budget in evaluations give the same candidates and
the same result on any executor (a budget in seconds stops after however many fit).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Evaluate = Callable[[list[np.ndarray]], list[tuple[float, float]]]   # unit vectors -> (cost, overshoot)


@dataclass(frozen=True)
class Trial:
    """One candidate: its normalised coordinates, cost and how far it left the limits (0: feasible)."""

    index: int
    generation: int
    unit: tuple[float, ...]
    cost: float
    overshoot: float

    @property
    def feasible(self) -> bool:
        return self.overshoot == 0.0


@dataclass(frozen=True)
class SearchResult:
    """What a constrained search did: its trials, the best feasible one, why it stopped."""

    trials: tuple[Trial, ...]   # every candidate in the order evaluated; trials[0] is the start
    best: Trial                 # the feasible candidate of least cost (the start if none beat it)
    stopped: str                # why the search ended: "evaluations", "time" or "converged"


def penalised(cost: float, overshoot: float, reference: float) -> float:
    """The ranking value: the cost when feasible; otherwise behind the feasible start
    (`reference`, its cost) by how far the candidate left the limits."""
    if overshoot == 0.0:
        return cost
    scale = abs(reference) if np.isfinite(reference) and reference != 0 else 1.0
    base = max(cost, reference) if np.isfinite(cost) else reference
    return base + scale * (0.01 + min(overshoot, 1e6))


def generation_size(n_parameters: int) -> int:
    """Candidates per generation for n free parameters: CMA-ES's default population,
    4 + floor(3 ln n) (13 for 21 to 29 parameters)."""
    return 4 + int(3.0 * math.log(max(int(n_parameters), 1)))


def minimise(evaluate: Evaluate, start: Sequence[float], *, seed: int = 1, evaluations: int | None = 400,
             time_s: float | None = None, sigma0: float = 0.2, popsize: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             clock: Callable[[], float] = time.monotonic) -> SearchResult:
    """Minimise the cost over the unit box [0, 1]^n from `start` (feasible), within the budget:
    at most `evaluations` candidates (whole generations, the start counted) and/or `time_s`
    seconds. `evaluate` scores a generation at once (in parallel where it can)."""
    with warnings.catch_warnings():   # cma warns when matplotlib is missing: it plots nothing here
        warnings.simplefilter("ignore")
        import cma

    if evaluations is None and time_s is None:
        raise ValueError("a budget is needed: evaluations or time_s")
    t0 = clock()
    x0 = np.clip(np.asarray(start, dtype=float), 0.0, 1.0)
    (c0, o0), = evaluate([x0])
    trials = [Trial(0, 0, tuple(x0.tolist()), float(c0), float(o0))]
    total = evaluations if evaluations is not None else 0
    if progress:
        progress(1, total or 1)
    opts = {"bounds": [0.0, 1.0], "seed": int(seed) + 1, "verbose": -9, "tolx": 1e-4, "tolfun": 1e-9,
            "popsize": int(popsize or generation_size(x0.size))}
    es = cma.CMAEvolutionStrategy(x0.tolist(), sigma0, opts)
    stopped, generation, gen_time = "converged", 0, 0.0
    while not es.stop():
        if evaluations is not None and len(trials) + es.popsize > evaluations:
            stopped = "evaluations"
            break
        if time_s is not None and clock() - t0 + gen_time > time_s:
            stopped = "time"
            break
        t_gen = clock()
        generation += 1
        xs = [np.clip(np.asarray(x, dtype=float), 0.0, 1.0) for x in es.ask()]
        scores = evaluate(xs)
        fitness = []
        for x, (c, o) in zip(xs, scores):
            trials.append(Trial(len(trials), generation, tuple(x.tolist()), float(c), float(o)))
            fitness.append(penalised(float(c), float(o), trials[0].cost))
        es.tell(xs, fitness)
        gen_time = clock() - t_gen
        if progress:
            progress(len(trials), max(total, len(trials)))
    if progress:   # the budget's end need not fall on a whole generation: say it is done
        progress(len(trials), len(trials))
    feasible = [t for t in trials if t.feasible] or trials[:1]
    best = min(feasible, key=lambda t: (t.cost, t.index))
    return SearchResult(tuple(trials), best, stopped)
