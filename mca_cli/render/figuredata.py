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
from mca_cli.render.overview import (FIRST_VIOLATION, LARGEST_CUE_ERROR, LARGEST_EXCURSION, LATCH, FigureData,
                                     FigureStyle, OverviewReducer, coinciding_groups, reduce_arrays)

# the factor has latched once it is below its start by more than rounding
LATCH_TOLERANCE = 1e-9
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


def replay_reducer(geometry, expected_samples: int, rate_hz: float, adaptive: bool, start_scale: float,
                   style: FigureStyle) -> OverviewReducer:
    """The streamed reducer of actuators.png; add rows [l1..l6, ldot1..ldot6, scale]."""
    specs = [FIRST_VIOLATION, LARGEST_EXCURSION] + ([LATCH] if adaptive else [])

    def scores(raw, filt):
        lengths, vel = raw[:, :6], raw[:, 6:12]
        return {"first_violation": violation_flags(lengths, vel, geometry),
                "largest_excursion": np.abs(normalised_excursion(lengths, geometry)).max(axis=1),
                "latch": (raw[:, 12] < start_scale - LATCH_TOLERANCE).astype(float)}

    return OverviewReducer(expected_samples, rate_hz, style, specs=specs, score_fn=scores)


def figure5_data(time_s, rate_hz: float, classical, adaptive, geometry, actuator: int, start_scale: float,
                 style: FigureStyle, others: dict | None = None) -> FigureData:
    """FigureData of Figure 5 from the two whole runs' blocks (and `others`: name -> block of
    more algorithms, e.g. optimal); actuator 0-based. Columns: e classical, e adaptive, scale,
    filter factor, classical's violation code, then each other's e (extra['others'] names them),
    then e of actuators 1..6 classical and 1..6 adaptive (from extra['every_e_column'])."""
    others = others or {}
    exc_c = normalised_excursion(classical.lengths_m, geometry)[:, actuator]
    exc_a = normalised_excursion(adaptive.lengths_m, geometry)[:, actuator]
    flags = violation_flags(classical.lengths_m, classical.velocities_mps, geometry)
    # every actuator's e, classical then adaptive: a zoom whose event is on another actuator
    # draws that one too
    every = [normalised_excursion(classical.lengths_m, geometry), normalised_excursion(adaptive.lengths_m, geometry)]
    rows = np.column_stack([exc_c, exc_a, adaptive.scale, adaptive.filter_factor, flags]
                           + [normalised_excursion(b.lengths_m, geometry)[:, actuator] for b in others.values()]
                           + every)

    def scores(raw, filt):
        return {"first_violation": raw[:, 4], "largest_excursion": np.abs(raw[:, 0]),
                "latch": (raw[:, 2] < start_scale - LATCH_TOLERANCE).astype(float)}

    specs = [replace(FIRST_VIOLATION, label="first violation (classical)"),
             replace(LARGEST_EXCURSION, label=f"largest excursion (classical, l{actuator + 1})"), LATCH]
    red = reduce_arrays(time_s, rows, rate_hz, style, specs=specs, score_fn=scores)
    identical = bool(np.array_equal(classical.lengths_m, adaptive.lengths_m))
    max_abs_de = float(np.max(np.abs(exc_c - exc_a))) if exc_c.size else 0.0
    return red.finish(identical=identical, others=list(others), every_e_column=5 + len(others),
                      max_abs_de=max_abs_de)


def specific_force_data(time_s, rate_hz: float, veh_f, results: dict, geometry, style: FigureStyle,
                        adaptive_config: str | None = None, start_scale: float = 1.0) -> FigureData:
    """FigureData of one drive's specific-force figure; results[config] = ReplayResult (whole),
    adaptive_config: the configuration whose latch is an event (it starts at start_scale)."""
    names = list(results)
    first = results[names[0]].block
    adaptive = results[adaptive_config].block if adaptive_config else None
    cols = [veh_f] + [results[n].block.sim_f_mps2 for n in names]
    rows = np.column_stack(cols + [violation_flags(first.lengths_m, first.velocities_mps, geometry),
                                   np.abs(normalised_excursion(first.lengths_m, geometry)).max(axis=1),
                                   adaptive.scale if adaptive is not None else np.ones(len(time_s))])
    n_f = 3 * (1 + len(names))
    filtered = tuple(range(n_f))

    def scores(raw, filt):
        veh = filt[:, :2]
        err = np.zeros(raw.shape[0])
        for k in range(len(names)):
            sim = filt[:, 3 + 3 * k:3 + 3 * k + 2]
            err = np.maximum(err, np.hypot(*(sim - veh).T))
        return {"first_violation": raw[:, n_f], "largest_excursion": raw[:, n_f + 1],
                "latch": (raw[:, n_f + 2] < start_scale - LATCH_TOLERANCE).astype(float), "largest_cue_error": err}

    specs = [replace(FIRST_VIOLATION, label=f"first violation ({names[0]})"),
             replace(LARGEST_EXCURSION, label=f"largest excursion ({names[0]})")]
    if adaptive is not None:
        specs.append(replace(LATCH, label=f"factor latches ({adaptive_config})"))
    specs.append(LARGEST_CUE_ERROR)
    red = reduce_arrays(time_s, rows, rate_hz, style, filtered=filtered, specs=specs, score_fn=scores)
    sim = {n: results[n].block.sim_f_mps2 for n in names}
    groups = coinciding_groups(names, sim, COINCIDE_MPS2)
    return red.finish(groups=groups, tolerance_mps2=COINCIDE_MPS2, near=near_groups(groups, sim, NEAR_RMS_MPS2),
                      near_rms_mps2=NEAR_RMS_MPS2)


def near_groups(groups: list[list[str]], series: dict[str, np.ndarray], rms_tol: float) -> dict:
    """For each group (by its first name) the nearest other group when their RMS difference over
    the drive (all axes) is below rms_tol: {name: (other, rms, max |difference|)}; a pair is
    named once, at the group named first."""
    out = {}
    for g in groups:
        if any(other == g[0] for other, _, _ in out.values()):
            continue
        best = None
        for h in groups:
            if h is g:
                continue
            d = series[g[0]] - series[h[0]]
            rms = float(np.sqrt(np.mean(d * d))) if d.size else 0.0
            if rms < rms_tol and (best is None or rms < best[1]):
                best = (h[0], rms, float(np.max(np.abs(d))))
        if best is not None:
            out[g[0]] = best
    return out
