"""What each time figure draws, as FigureData: its columns, its noisy columns (low-passed for
display) and the scores of its events (docs/plots.md). No matplotlib here: this runs in the
command's process, the drawing in the plot process.

- replay (actuators.png): l1..l6, ldot1..ldot6, scale; events: first violation (a length or a
  velocity limit), largest excursion max_i |e_i|, the factor's latch (adaptive).
- compare (figure5.png): the critical actuator's e classical and adaptive, scale, filter
  factor; events: classical's first violation and largest |e| of that actuator, the adaptive
  factor's latch.
- study (specific_force_<drive>.png): vehicle f x, y, z and each configuration's, all
  low-passed; events: first violation and largest excursion of the first configuration, the
  latch of the first adaptive one, the largest low-passed cue error |Δf|(x, y) of any.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mca_cli.core.kinematics import normalised_excursion
from mca_cli.render.overview import (FEED_SAMPLES, FIRST_VIOLATION, GIVEN_BACK, LARGEST_CUE_ERROR, LARGEST_EXCURSION,
                                     LATCH, LOWERED, FigureData, FigureStyle, OverviewReducer, coinciding_groups)

# the factor has latched once it is below its start by more than rounding
LATCH_TOLERANCE = 1e-9
# a release or restore factor is "lowered" once it is below its start by more than this: the
# first drop a reader can see on the factor's 0–1 axis (a map's corridor edge lowers it by
# 1e-5 long before); it is "given back" where it rises from a factor so lowered
VISIBLY_LOWERED = 0.005
# configurations coincide when their simulator specific force never differs by more than this
# on any sample and axis: 1 mm/s², some 50 times below the smallest perception threshold
COINCIDE_MPS2 = 1e-3
# configurations this close in RMS over the drive are drawn nearly on top of each other: the
# legend names the one each nearly hides (and the thinner line is drawn on top)
NEAR_RMS_MPS2 = 0.05


def violation_flags(lengths_m: np.ndarray, velocities_mps: np.ndarray, geometry) -> np.ndarray:
    """Per sample 0 inside every limit, else which limit is left first in actuator order:
    i (1..6) when actuator i is outside its stroke, 10 + i when only over its velocity limit
    (the value a "first violation" event carries; event_code_text says it in words)."""
    out_len = ((lengths_m > geometry.max_length_m) | (lengths_m < geometry.min_length_m) | ~np.isfinite(lengths_m))
    out_vel = np.abs(velocities_mps) > geometry.max_velocity_mps
    code = np.zeros(lengths_m.shape[0])
    any_len, any_vel = out_len.any(axis=1), out_vel.any(axis=1)
    code[any_vel] = 11.0 + np.argmax(out_vel[any_vel], axis=1)
    code[any_len] = 1.0 + np.argmax(out_len[any_len], axis=1)
    return code


def factor_events(mode: str) -> list:
    """The adaptive factor's events in its mode (docs/plots.md): latch mode keeps the lowest
    factor ("factor latches"); release and restore lower it and may give it back ("factor
    lowered", then "factor given back", the first sample it rises)."""
    return [LATCH] if mode == "latch" else [LOWERED, GIVEN_BACK]


class FactorScores:
    """The factor events' scores of a scale column that arrives block by block: below the
    start value (latch; lowered: visibly) and above the sample before it, that one visibly lowered
    (given back)."""

    def __init__(self, start_scale: float):
        self.start = start_scale
        self.last: float | None = None

    def __call__(self, scale: np.ndarray) -> dict[str, np.ndarray]:
        below = (scale < self.start - LATCH_TOLERANCE).astype(float)
        lowered = (scale < self.start - VISIBLY_LOWERED).astype(float)
        if not scale.size:
            return {"latch": below, "lowered": lowered, "given_back": lowered}
        before = np.concatenate([[scale[0] if self.last is None else self.last], scale[:-1]])
        self.last = float(scale[-1])
        back = (scale > before + LATCH_TOLERANCE) & (before < self.start - VISIBLY_LOWERED)
        return {"latch": below, "lowered": lowered, "given_back": back.astype(float)}


def replay_reducer(geometry, expected_samples: int, rate_hz: float, adaptive: bool, start_scale: float,
                   style: FigureStyle, *, mode: str) -> OverviewReducer:
    """The streamed reducer of actuators.png; add rows [l1..l6, ldot1..ldot6, scale]. mode:
    the adaptive MCA's (the factor's events)."""
    specs = [FIRST_VIOLATION, LARGEST_EXCURSION] + (factor_events(mode) if adaptive else [])
    factor = FactorScores(start_scale)

    def scores(raw, filt):
        lengths, vel = raw[:, :6], raw[:, 6:12]
        return {"first_violation": violation_flags(lengths, vel, geometry),
                "largest_excursion": np.abs(normalised_excursion(lengths, geometry)).max(axis=1),
                **factor(raw[:, 12])}

    return OverviewReducer(expected_samples, rate_hz, style, specs=specs, score_fn=scores)


def figure5_reducer(expected_samples: int, rate_hz: float, actuator: int, start_scale: float,
                    style: FigureStyle, *, mode: str) -> OverviewReducer:
    """The streamed reducer of Figure 5 (actuator 0-based); add figure5_rows of each block.
    finish(identical=classical and adaptive lengths equal on every sample, others=their names).
    mode: the adaptive run's (the factor's events)."""
    factor = FactorScores(start_scale)

    def scores(raw, filt):
        return {"first_violation": raw[:, 4], "largest_excursion": np.abs(raw[:, 0]), **factor(raw[:, 2])}

    specs = [replace(FIRST_VIOLATION, label="first violation (classical)"),
             replace(LARGEST_EXCURSION, label=f"largest excursion (classical, l{actuator + 1})"), *factor_events(mode)]
    return OverviewReducer(expected_samples, rate_hz, style, specs=specs, score_fn=scores)


def figure5_rows(classical, adaptive, others: list, geometry, actuator: int) -> np.ndarray:
    """Figure 5's columns of the same rows of each run (objects with lengths_m, velocities_mps,
    scale, filter_factor: Blocks or spooled rows): e classical, e adaptive, scale, filter
    factor, classical's violation code, then each other's e, then e of actuators 1..6 classical
    and 1..6 adaptive (a zoom whose event is on another actuator draws that one too)."""
    every_c = normalised_excursion(classical.lengths_m, geometry)
    every_a = normalised_excursion(adaptive.lengths_m, geometry)
    flags = violation_flags(classical.lengths_m, classical.velocities_mps, geometry)
    return np.column_stack([every_c[:, actuator], every_a[:, actuator], adaptive.scale, adaptive.filter_factor, flags]
                           + [normalised_excursion(b.lengths_m, geometry)[:, actuator] for b in others]
                           + [every_c, every_a])


class Figure5Agreement:
    """How far classical and adaptive agree over the drive, block by block: `identical` (the
    same lengths on every sample) and `max_abs_de` (the largest |e classical − e adaptive| of
    the figure's actuator), as Figure 5's legend says."""

    def __init__(self, geometry, actuator: int):
        self.geometry, self.actuator = geometry, actuator
        self.identical, self.max_abs_de = True, 0.0
        self._seen = False

    def add(self, classical, adaptive) -> None:
        if not classical.lengths_m.shape[0]:
            return
        self.identical = self.identical and bool(np.array_equal(classical.lengths_m, adaptive.lengths_m))
        de = float(np.max(np.abs(normalised_excursion(classical.lengths_m, self.geometry)[:, self.actuator]
                                 - normalised_excursion(adaptive.lengths_m, self.geometry)[:, self.actuator])))
        self.max_abs_de = de if not self._seen else float(np.maximum(self.max_abs_de, de))
        self._seen = True

    def finish(self) -> dict:
        return {"identical": self.identical, "max_abs_de": self.max_abs_de}


def figure5_data(time_s, rate_hz: float, classical, adaptive, geometry, actuator: int, start_scale: float,
                 style: FigureStyle, others: dict | None = None, *, mode: str) -> FigureData:
    """FigureData of Figure 5 from the two whole runs' blocks (and `others`: name -> block of
    more algorithms, e.g. optimal); actuator 0-based (columns: figure5_rows;
    extra['every_e_column']: where the e of every actuator starts); mode: the adaptive run's."""
    others = others or {}
    red = figure5_reducer(len(time_s), rate_hz, actuator, start_scale, style, mode=mode)
    agree = Figure5Agreement(geometry, actuator)
    for a in range(0, len(time_s), FEED_SAMPLES):
        b = min(len(time_s), a + FEED_SAMPLES)
        c_rows, a_rows = classical.rows(a, b), adaptive.rows(a, b)
        agree.add(c_rows, a_rows)
        red.add(time_s[a:b], figure5_rows(c_rows, a_rows, [o.rows(a, b) for o in others.values()], geometry,
                                          actuator))
    agreed = agree.finish()
    return red.finish(identical=agreed["identical"], others=list(others), every_e_column=5 + len(others),
                      max_abs_de=agreed["max_abs_de"])


def specific_force_reducer(expected_samples: int, rate_hz: float, names: list[str], style: FigureStyle,
                           adaptive_config: str | None = None, start_scale: float = 1.0, *,
                           mode: str) -> OverviewReducer:
    """The streamed reducer of one drive's specific-force figure, configurations `names` in
    order; add specific_force_rows of each block, finish with specific_force_finish. mode:
    the adaptive configuration's (the factor's events)."""
    n_f = 3 * (1 + len(names))
    factor = FactorScores(start_scale)

    def scores(raw, filt):
        veh = filt[:, :2]
        err = np.zeros(raw.shape[0])
        for k in range(len(names)):
            sim = filt[:, 3 + 3 * k:3 + 3 * k + 2]
            err = np.maximum(err, np.hypot(*(sim - veh).T))
        return {"first_violation": raw[:, n_f], "largest_excursion": raw[:, n_f + 1], **factor(raw[:, n_f + 2]),
                "largest_cue_error": err}

    specs = [replace(FIRST_VIOLATION, label=f"first violation ({names[0]})"),
             replace(LARGEST_EXCURSION, label=f"largest excursion ({names[0]})")]
    if adaptive_config is not None:
        specs.extend(replace(e, label=f"{e.label} ({adaptive_config})") for e in factor_events(mode))
    specs.append(LARGEST_CUE_ERROR)
    return OverviewReducer(expected_samples, rate_hz, style, filtered=tuple(range(n_f)), specs=specs, score_fn=scores)


def specific_force_rows(veh_f, runs: list, geometry, adaptive=None) -> np.ndarray:
    """The figure's columns of the same rows of each configuration's run (objects with
    lengths_m, velocities_mps, scale, sim_f_mps2, in the reducer's order): vehicle f, each
    configuration's f, the first's violation code and largest |e|, the adaptive one's scale."""
    first = runs[0]
    return np.column_stack([veh_f] + [b.sim_f_mps2 for b in runs]
                           + [violation_flags(first.lengths_m, first.velocities_mps, geometry),
                              np.abs(normalised_excursion(first.lengths_m, geometry)).max(axis=1),
                              adaptive.scale if adaptive is not None else np.ones(len(veh_f))])


class PairDifferences:
    """For each pair of configurations, over the blocks of a drive: the largest |a − b| and the
    RMS of a − b of their series (n, k), all samples and axes."""

    def __init__(self, names: list[str]):
        self.names = list(names)
        self.largest: dict[tuple[str, str], float] = {}
        self.squares: dict[tuple[str, str], float] = {}
        self.count = 0

    def add(self, series: dict[str, np.ndarray]) -> None:
        for i, a in enumerate(self.names):
            for b in self.names[i + 1:]:
                d = series[a] - series[b]
                if not d.size:
                    continue
                m = float(np.max(np.abs(d)))
                self.largest[a, b] = m if (a, b) not in self.largest else float(np.maximum(self.largest[a, b], m))
                self.squares[a, b] = self.squares.get((a, b), 0.0) + float(np.sum(d * d))
        self.count += series[self.names[0]].size

    def _key(self, a: str, b: str) -> tuple[str, str]:
        return (a, b) if self.names.index(a) < self.names.index(b) else (b, a)

    def max_abs(self, a: str, b: str) -> float:
        return self.largest.get(self._key(a, b), 0.0) if a != b else 0.0

    def stats(self, a: str, b: str) -> tuple[float, float]:
        """(RMS of a − b, largest |a − b|)."""
        if not self.count or a == b:
            return 0.0, 0.0
        return float(np.sqrt(self.squares[self._key(a, b)] / self.count)), self.max_abs(a, b)


def specific_force_finish(reducer: OverviewReducer, names: list[str], diffs: PairDifferences) -> FigureData:
    """The figure's FigureData: the reducer's, with the configurations that coincide (and those
    nearly on top of each other) from the pairs' differences of specific force."""
    groups = coinciding_groups(names, None, COINCIDE_MPS2, diffs.max_abs)
    return reducer.finish(groups=groups, tolerance_mps2=COINCIDE_MPS2,
                          near=near_groups(groups, None, NEAR_RMS_MPS2, diffs.stats), near_rms_mps2=NEAR_RMS_MPS2)


def specific_force_data(time_s, rate_hz: float, veh_f, results: dict, geometry, style: FigureStyle,
                        adaptive_config: str | None = None, start_scale: float = 1.0, *,
                        mode: str) -> FigureData:
    """FigureData of one drive's specific-force figure; results[config] = ReplayResult (whole),
    adaptive_config: the configuration whose factor's events are marked (it starts at
    start_scale, in `mode`)."""
    names = list(results)
    red = specific_force_reducer(len(time_s), rate_hz, names, style, adaptive_config, start_scale, mode=mode)
    diffs = PairDifferences(names)
    for a in range(0, len(time_s), FEED_SAMPLES):
        b = min(len(time_s), a + FEED_SAMPLES)
        runs = [results[n].block.rows(a, b) for n in names]
        red.add(time_s[a:b], specific_force_rows(veh_f[a:b], runs, geometry,
                                                 runs[names.index(adaptive_config)] if adaptive_config else None))
        diffs.add({n: r.sim_f_mps2 for n, r in zip(names, runs)})
    return specific_force_finish(red, names, diffs)


def near_groups(groups: list[list[str]], series: dict[str, np.ndarray] | None, rms_tol: float,
                stats=None) -> dict:
    """For each group (by its first name) the nearest other group when their RMS difference over
    the drive (all axes) is below rms_tol: {name: (other, rms, max |difference|)}; a pair is
    named once, at the group named first. stats(a, b): (rms, max |a − b|) (default: from the
    whole `series`)."""
    stats = stats or (lambda a, b: _rms_max(series[a] - series[b]))
    out = {}
    for g in groups:
        if any(other == g[0] for other, _, _ in out.values()):
            continue
        best = None
        for h in groups:
            if h is g:
                continue
            rms, largest = stats(g[0], h[0])
            if rms < rms_tol and (best is None or rms < best[1]):
                best = (h[0], rms, largest)
        if best is not None:
            out[g[0]] = best
    return out


def _rms_max(d: np.ndarray) -> tuple[float, float]:
    return (float(np.sqrt(np.mean(d * d))), float(np.max(np.abs(d)))) if d.size else (0.0, 0.0)
