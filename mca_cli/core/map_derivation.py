"""A scale map derived from a hexapod's workspace and a washout's worst-case response.

The rule (docs/algorithm.md, "How the map is derived"):

1. **Tilt path limit.** Tilt coordination holds its angle whatever the adaptive factor (its
   input is a sustained force, not bounded by a soft limit), so the tilt must fit on its own:
   the tilt angle limit becomes the smaller of the washout's and the combined tilt the platform
   can hold keeping `tilt_reserve` of every leg's half-stroke free (|roll|, |pitch| ≤ T at
   once). The tilt rate is limited likewise to what keeps the legs within `tilt_speed_share`
   of max_velocity.
2. **Floors.** At a held factor s (and the filter factor at its floor) every other path is
   bounded by its soft limit times the L1 norm of its impulse response (core/washout_bounds):
   the commanded pose stays in a box B(s). The scale floor is the largest s whose box, tilt
   included, keeps every leg within `hold_excursion` of the half-stroke and within
   `hold_excursion` of max_velocity, for any input (the kinematics over the box:
   core/workspace). Once the factor has latched at its floor, no input can push a leg past
   that (beyond the decay of what was stored before).
3. **Trigger corridor.** How early downscaling must start so that the motion stored while the
   factor falls does not reach the end stops depends on the filters, the factor's rate and the
   geometry together: it is calibrated by simulation, on the worst-case battery of
   core/manoeuvres, as the most sensitive (highest) trigger excursion, and then the highest
   velocity trigger, with which the adaptive MCA keeps every leg within `margin` of the stroke
   and of max_velocity on every manoeuvre.

4. **Ordinary driving, and the tilt scaled or not** (docs/algorithm.md's step 6). Where the map
   so chosen gives up more than `ORDINARY_LOSS` of classical's specific-force RMSE on ordinary
   driving that classical keeps inside (core/ordinary_loss), the candidates for the factor leaving
   the tilt alone (its path limits bound it whatever the factor) join the safe ones where the
   washout scales the tilt (the paper's factor does), and the most faithful of them within
   ORDINARY_LOSS is taken; if none is, the one that gives up least, where that is less by more
   than `LOSS_TOLERANCE`.

A floor below `TOKEN_FLOOR` names the platform as one that can give only a token cue; no
safe map exists when the floor falls below `MIN_FLOOR` or no trigger passes the battery.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mca_cli.config.geometry import Geometry, mid_stroke_advice
from mca_cli.config.scalemap import ScaleMap, generate_map
from mca_cli.config.washout import WashoutConfig
from mca_cli.core import workspace as W
from mca_cli.core.manoeuvres import battery, fidelity_drives
from mca_cli.core.ordinary_loss import LOSS_TOLERANCE, ORDINARY_LOSS, ordinary_driving, ordinary_loss
from mca_cli.core.map_lookup import velocity_trigger
from mca_cli.core.release import MARGIN
from mca_cli.core.washout_bounds import path_bounds, translation_step_speed
from mca_cli.errors import InputError

RULE = ("derived for the geometry and the washout (docs/algorithm.md): the tilt the platform holds with a "
        "stroke reserve and the soft limits of what the high-level unit cannot catch as path limits; the scale "
        "floor where the washout's worst case (soft limits times the L1 norms of the paths) fits the stroke; "
        "the trigger corridor calibrated on worst-case manoeuvres and chosen for fidelity. The factor is 1 "
        "while the predicted excursion e + v^2/(2 a_stop)/(stroke/2) stays below trigger and |v|/v_max below "
        "velocity_trigger, and falls linearly to its floor where either reaches full (resp. 1).")
TILT_RULE = " The factor leaves the tilt's input alone (scale_tilt false): the tilt path limits bound it."
REACH_RULE = (" With exit_reach, e is the larger of the leg's |e| and the |e| the translation path's stored motion "
              "would take it to if its input vanished, and v is taken toward the limit on that side.")
TILT_RESERVE = 0.2   # of every leg's half-stroke kept free of the held tilt
TOKEN_FLOOR = 0.1    # below this scale floor the platform can give only a token cue
MIN_FLOOR = 0.02     # below this no map is offered: 2 % of the cue is no cue
TRIGGERS = (0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2)   # predicted |e| where downscaling starts
VELOCITY_TRIGGERS = (0.95, 0.85, 0.75, 0.65, 0.55)      # |v|/v_max where it starts at any excursion
FULLS = (1.0, 0.9)
SCORE_TOLERANCE = 0.002
# The least path limits that still give a cue: a fifteenth and less of the perception thresholds
# (0.17 m/s², 2.6–3.6 °/s: configs/cost.yaml), and far above the 1e-4 the map file keeps.
MIN_TILT_RATE_DEGPS = 0.1
MIN_TRANSLATION_LIMIT_MPS2 = 0.01
MIN_ROTATION_LIMIT_DEGPS = 0.1


def rule_of(smap: ScaleMap) -> str:
    """The rule text of a derived map: RULE, and what the exit's reach changes where it has it."""
    return RULE + (REACH_RULE if smap.exit_reach else "") + ("" if smap.scale_tilt else TILT_RULE)


@dataclass(frozen=True)
class Derivation:
    """What the derivation found: the numbers the map is made of and why."""

    held_tilt_rad: float         # the combined tilt the platform holds with the reserve
    tilt_angle_limit_rad: float  # the tilt path limit (≤ the washout's)
    tilt_rate_limit_radps: float
    translation_limit_mps2: tuple[float, float, float]  # the translation input's soft limits (≤ the washout's)
    rotation_limit_radps: tuple[float, float, float]    # the rotation input's soft limits (≤ the washout's)
    scale_floor: float
    filter_floor: float
    trigger: float               # predicted |e| where downscaling starts
    velocity_trigger: float      # |v|/v_max where downscaling starts at any excursion
    full: float                  # predicted |e| where the factors reach their floors
    floor_box_excursion: float   # the worst-case |e| over B(floor)
    battery_max_excursion: float  # the largest |e| of the adaptive MCA on the battery
    battery_max_speed: float      # the largest |v|/v_max on the battery
    battery_worst: str            # the manoeuvre that came nearest a limit
    token: bool                   # the floor is below TOKEN_FLOOR
    fidelity_score: float         # mean normalised specific-force RMSE on fidelity_drives (lower is better)
    mode: str = "restore"         # the high-level unit's mode the battery ran in (what the map covers)
    ordinary_loss: float | None = None  # the largest share of classical's SF RMSE given up on the ordinary
    #                                     drives it keeps inside (None: classical keeps none inside)
    scale_tilt: bool = True       # the factor scales the tilt's input (False: the tilt path limits alone bound it)

    def to_mapping(self) -> dict:
        """The derivation's numbers as the map YAML's `derivation` mapping (degrees, rounded)."""
        deg = np.degrees
        return {"held_tilt_deg": round(float(deg(self.held_tilt_rad)), 3),
                "tilt_angle_limit_deg": round(float(deg(self.tilt_angle_limit_rad)), 3),
                "tilt_rate_limit_degps": round(float(deg(self.tilt_rate_limit_radps)), 3),
                "translation_limit_mps2": [round(float(x), 4) for x in self.translation_limit_mps2],
                "rotation_limit_degps": [round(float(deg(x)), 3) for x in self.rotation_limit_radps],
                "scale_floor": round(self.scale_floor, 4), "filter_floor": round(self.filter_floor, 4),
                "trigger": self.trigger, "full": self.full, "velocity_trigger": self.velocity_trigger,
                "floor_worst_case_excursion": round(self.floor_box_excursion, 4),
                "battery_max_excursion": round(self.battery_max_excursion, 4),
                "battery_max_velocity_ratio": round(self.battery_max_speed, 4),
                "battery_worst_manoeuvre": self.battery_worst, "token_cue": self.token,
                "fidelity_score": round(self.fidelity_score, 5), "mode": self.mode,
                "ordinary_loss": None if self.ordinary_loss is None else round(self.ordinary_loss, 4),
                "scale_tilt": self.scale_tilt}


def _largest(ok, lo: float, hi: float, tol: float = 1e-4) -> float:
    """The largest x in [lo, hi] with ok(x), for ok monotone (true below, false above); lo if none."""
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def battery_extremes(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, manoeuvres,
                     stop_above: float = np.inf, first: list | None = None) -> tuple[float, float, str]:
    """(largest |e|, largest |v|/v_max, the manoeuvre nearest a limit) of the adaptive MCA over
    the manoeuvres, each from rest at factor 1; stops early once a value passes stop_above.

    first: the indices of the manoeuvres to run first, kept across calls: the one that passed
    stop_above is moved to its front, since the next candidate of a search mostly fails on the
    same one (on the shipped platform 133 of 193 candidates fail; they ran 2134 manoeuvres, now
    245, short ones mostly: the derivation takes about 6 % less). The extremes do not depend on
    the order; the manoeuvre named is the first in the battery's own order to reach them."""
    from mca_cli.core.engine import Engine, initial_state

    engine = Engine(geometry, washout, smap, adaptive=True)
    half, mid, vmax = 0.5 * geometry.stroke_m, geometry.mid_length_m, geometry.max_velocity_mps
    order = first if first is not None else []
    order[:] = order + [i for i in range(len(manoeuvres)) if i not in order]
    peaks = {}
    for i in list(order):
        _, acc, om = manoeuvres[i]
        engine.state = initial_state()
        b = engine.step_block(acc, om)
        peaks[i] = (float(np.abs(b.lengths_m - mid).max() / half), float(np.abs(b.velocities_mps).max() / vmax))
        if max(peaks[i]) > stop_above:
            order.remove(i)
            order.insert(0, i)
            break
    worst_e = max(e for e, _ in peaks.values())
    worst_v = max(v for _, v in peaks.values())
    worst, reached = "", 0.0
    for i in sorted(peaks):  # the battery's order: strictly nearer a limit than every one before
        if max(peaks[i]) > reached:
            worst, reached = manoeuvres[i][0], max(peaks[i])
    return worst_e, worst_v, worst


@dataclass(frozen=True)
class PathLimits:
    """The limits the map puts on the washout's paths (each the tighter of the two)."""

    tilt_angle_rad: float
    tilt_rate_radps: float
    translation_mps2: tuple[float, float, float]   # soft limits of the translation input
    rotation_radps: tuple[float, float, float]     # soft limits of the rotation input

    def applied(self, washout: WashoutConfig) -> WashoutConfig:
        """The washout with these path limits in place of its own."""
        return replace(washout, tilt=replace(washout.tilt, angle_limit_rad=self.tilt_angle_rad,
                                             rate_limit_radps=self.tilt_rate_radps),
                       translation=replace(washout.translation, limit_mps2=self.translation_mps2),
                       rotation=replace(washout.rotation, limit_radps=self.rotation_radps))

    def narrowed(self, kappa: float) -> "PathLimits":
        """The instant parts narrowed by kappa: the rotation feedthrough and the translation
        input's onset. Not the tilt rate: it sets how fast the sustained cue builds, which
        costs fidelity on every corner."""
        return replace(self, translation_mps2=tuple(kappa * x for x in self.translation_mps2),
                       rotation_radps=tuple(kappa * x for x in self.rotation_radps))


OFF_MID_STROKE = 0.05   # neutral legs further than this |e| from mid-stroke waste stroke on one side


def off_mid_stroke(geometry: Geometry) -> str:
    """For a "no safe map" message: when the neutral legs are off mid-stroke (stroke lost on one
    side), how far, and the neutral height that centres them; else nothing."""
    e = geometry.neutral_excursions()
    if np.max(np.abs(e)) <= OFF_MID_STROKE:
        return ""
    return (f"; at neutral the legs are off mid-stroke (e {e.min():+.2f} … {e.max():+.2f})"
            + mid_stroke_advice(geometry))


def path_limits(geometry: Geometry, washout: WashoutConfig, *, tilt_reserve: float,
                tilt_speed_share: float, instant_speed_share: float, source: str) -> tuple[float, PathLimits]:
    """(held tilt, the path limits): what must hold whatever the adaptive factor, because the
    high-level unit cannot act on it in time (docs/algorithm.md)."""
    held = W.held_tilt_limit(geometry, excursion=1.0 - tilt_reserve)
    tilt = min(washout.tilt.angle_limit_rad, held)
    if tilt < np.radians(0.5):
        raise InputError(None, source, f"no safe map: the platform cannot hold even 0.5° of tilt with "
                         f"{tilt_reserve:.0%} of its stroke in reserve (held tilt {np.degrees(held):.2f}°)"
                         + off_mid_stroke(geometry))
    vmax = geometry.max_velocity_mps
    tilt_box = ((0, 0, 0), (tilt, tilt, 0))
    # Leg speed is linear in the rates: the tilt rate gets its share of max_velocity.
    unit = W.box_leg_speed(geometry, *tilt_box, (0, 0, 0, 1.0, 1.0, 0))
    tilt_rate = min(washout.tilt.rate_limit_radps, tilt_speed_share * vmax / unit)
    room = instant_speed_share * vmax - W.box_leg_speed(geometry, *tilt_box, (0, 0, 0, tilt_rate, tilt_rate, 0))
    # The rotation path passes a step of its input straight through (a high-pass), before the
    # high-level unit can act; a held rate that reverses is a step of twice the limit. A step
    # of the translation input (braking from a straight) builds its velocity within tenths of
    # a second, faster than the factor can fall. Each axis's soft limit is narrowed until that
    # keeps the legs within instant_speed_share of max_velocity, tilt rate included; axes
    # together are left to the high-level unit and checked on the battery.
    t = washout.translation
    step_speed = translation_step_speed(2 * np.pi * t.cutoff_hz, t.damping, 2 * np.pi * t.first_order_cutoff_hz,
                                        washout.rate_hz)
    kappa = np.ones(6)
    for d in range(6):
        rates = np.zeros(6)
        rates[d] = step_speed * t.limit_mps2[d] if d < 3 else 2.0 * washout.rotation.limit_radps[d - 3]
        speed = W.box_leg_speed(geometry, *tilt_box, rates)
        if speed > 0:
            kappa[d] = float(np.clip(room / speed, 0.0, 1.0))
    limits = PathLimits(float(tilt), float(tilt_rate), tuple(float(x) for x in kappa[:3] * np.asarray(t.limit_mps2)),
                        tuple(float(x) for x in kappa[3:] * np.asarray(washout.rotation.limit_radps)))
    if (np.degrees(limits.tilt_rate_radps) < MIN_TILT_RATE_DEGPS
            or min(limits.translation_mps2) < MIN_TRANSLATION_LIMIT_MPS2
            or np.degrees(min(limits.rotation_radps)) < MIN_ROTATION_LIMIT_DEGPS):
        raise InputError(None, source, f"no safe map: at max_velocity {vmax:g} m/s the actuators leave no room for "
                         f"a cue (tilt rate {np.degrees(tilt_rate):.3g} deg/s, translation soft limits down to "
                         f"{min(limits.translation_mps2):.3g} m/s^2, rotation to "
                         f"{np.degrees(min(limits.rotation_radps)):.3g} deg/s; expected at least "
                         f"{MIN_TILT_RATE_DEGPS:g} deg/s, {MIN_TRANSLATION_LIMIT_MPS2:g} m/s^2, "
                         f"{MIN_ROTATION_LIMIT_DEGPS:g} deg/s)")
    return held, limits


def fidelity_score(geometry: Geometry, washout: WashoutConfig, smap: ScaleMap, drives) -> float:
    """Weighted mean over the drives of the adaptive MCA's specific-force RMSE (x and y) divided
    by the drive's own RMS specific force (x and y): 0 is a perfect cue, 1 no cue at all."""
    from mca_cli.core.engine import Engine, initial_state

    engine = Engine(geometry, washout, smap, adaptive=True)
    total = weights = 0.0
    for name, acc, om in drives:
        engine.state = initial_state()
        b = engine.step_block(acc, om)
        err = b.sim_f_mps2[:, :2] - acc[:, :2]
        # ordinary driving weighs as much as all racing: sensitivity there is the point
        w = len(drives) - 1.0 if name == "road" else 1.0
        total += w * float(np.sqrt(np.mean(err ** 2)) / np.sqrt(np.mean(acc[:, :2] ** 2)))
        weights += w
    return total / weights


def derive_map(geometry: Geometry, washout: WashoutConfig, *, progress=None, **settings) -> tuple[ScaleMap, Derivation]:
    """The map for this geometry and washout, and how it was derived (see the module's rule; the
    settings are _safe_candidates'). progress(done, total): after each setting of the path
    narrowing, full and velocity trigger (total: those of the first 4 narrowings, grown when a
    narrower one is needed), then, where step 6 runs, those of the tilt left alone and one for
    each candidate run on the ordinary drives; done reaches total once, as it returns."""
    span = [0, 0]   # the phases done before this one, and this one's total so far

    def counted(done, total):   # one more always to come, so that a phase's end is not the end
        span[1] = total
        if progress is not None:
            progress(span[0] + done, span[0] + total + 1)

    def finish(found):
        if progress is not None:
            progress(span[0] + span[1] + 1, span[0] + span[1] + 1)
        return found

    floors = {}   # the scale floors do not depend on the tilt flag: one bisection per narrowing
    safe = _safe_candidates(geometry, washout, progress=counted, floors=floors, **settings)
    best = choose(safe)
    ordinary = ordinary_driving(geometry, washout, best[1])
    best_loss = ordinary_loss(geometry, washout, best[1], ordinary)
    # in restore mode only, as the exit's reach: a release-derived map of slow actuators that step 6
    # took passed the battery but left max_velocity on race laps (docs/algorithm.md, step 6)
    if best_loss is None or best_loss <= ORDINARY_LOSS or washout.adaptive.mode != "restore":
        return finish(_taken(best, best_loss))
    # step 6 (docs/algorithm.md): the safe candidates, with those of the tilt left alone where the
    # washout scales it, held to the ordinary-driving bound where any meets it
    alone = replace(washout, adaptive=replace(washout.adaptive, scale_tilt=False))
    if washout.adaptive.scale_tilt:
        span[0], span[1] = span[0] + span[1], 0
        try:
            safe = safe + _safe_candidates(geometry, alone, progress=counted, floors=floors, **settings)
        except InputError:
            pass
    span[0], span[1] = span[0] + span[1], 0
    allowed = [i for i, c in enumerate(safe) if best[2].token or not c[2].token]   # no token floor for one above it

    def loss_of(i, stop_above=float("inf")):
        counted(i, len(safe))
        c = safe[i]
        return best_loss if c is best else ordinary_loss(geometry, washout if c[2].scale_tilt else alone, c[1],
                                                         ordinary, stop_above)

    # a candidate's run stops at the first drive past the bound: it is not within, whatever the rest
    losses = {i: loss_of(i, ORDINARY_LOSS) for i in allowed}
    within = [(*safe[i][:2], replace(safe[i][2], ordinary_loss=losses[i])) for i in allowed
              if losses[i] <= ORDINARY_LOSS]
    counted(len(safe), len(safe))
    if within:
        pick = choose(within)
        return finish(_taken(pick, pick[2].ordinary_loss))
    # none meets it: the least loss, if clearly less. The loss is a largest over drives, so a run
    # stops once a drive passes the least found so far (or what the least must beat): that one
    # cannot be the least, and the candidate kept is the one a full run of every candidate keeps.
    # A share the first pass stopped at is a lower bound of the candidate's loss: at or above the
    # least found, the candidate need not run again.
    span[0], span[1] = span[0] + len(safe), 0
    pick, least = None, best_loss - LOSS_TOLERANCE
    for i in allowed:
        if losses[i] >= least:
            counted(i, len(safe))
            continue
        loss = loss_of(i, least)
        if loss < least:
            pick, least = i, loss
    return finish(_taken(safe[pick], least) if pick is not None else _taken(best, best_loss))


def _taken(candidate: tuple, loss: float | None) -> tuple[ScaleMap, Derivation]:
    """The map and derivation of a chosen candidate (score, map, Derivation), with its ordinary loss."""
    _, smap, d = candidate
    return (replace(smap, battery_max_excursion=d.battery_max_excursion, battery_max_velocity=d.battery_max_speed,
                    derived_mode=d.mode, scale_tilt=d.scale_tilt), replace(d, ordinary_loss=loss))


def _safe_candidates(geometry: Geometry, washout: WashoutConfig, *, tilt_reserve: float = TILT_RESERVE,
                     tilt_speed_share: float = 0.25, instant_speed_share: float = 0.9, hold_excursion: float = 0.9,
                     margin: float = MARGIN, filter_floor: float = 0.4, a_stop_mps2: float | None = None,
                     source: str = "map generate", progress=None, floors: dict | None = None) -> list[tuple]:
    """The candidate maps for this geometry and this washout's flags as they are that keep the
    battery within the margin (steps 1–3 of the rule), [(fidelity score, map, Derivation)] in
    search order; InputError if there are none. floors: {narrowings: (floor, its box's |e|)},
    filled as found (shared by searches that differ in the tilt flag alone)."""
    held, limits0 = path_limits(geometry, washout, tilt_reserve=tilt_reserve, tilt_speed_share=tilt_speed_share,
                                instant_speed_share=instant_speed_share, source=source)
    manoeuvres = battery(washout)
    floors = {} if floors is None else floors
    # the exit's reach in restore mode only: with it, maps derived in release and latch mode let the slow
    # actuators' race laps leave max_velocity (docs/algorithm.md, "The exit's reach")
    exits = washout.adaptive.mode == "restore"

    def candidate(trigger, vtrig, full, n):
        """The map of a trigger pair with the instant paths narrowed n times by 15 %."""
        limits = limits0.narrowed(0.85 ** n)
        if n not in floors:
            floors[n] = _floor(geometry, limits.applied(washout), filter_floor, hold_excursion)
        floor = floors[n][0]
        if floor < MIN_FLOOR:
            raise InputError(None, source, f"no safe map: at a factor of {MIN_FLOOR:g} the washout's worst case "
                             f"still reaches |e| = {floors[n][1]:.2f} on this platform (expected <= "
                             f"{hold_excursion:g}); reduce the washout's soft limits or gains" + off_mid_stroke(geometry))
        smap = _map(geometry, trigger, vtrig, full, floor, filter_floor, limits, a_stop_mps2, exits)
        return with_tilt_room(smap, washout), limits, floor

    # Of the maps that keep the battery within the margin, the most faithful one: three knobs
    # trade cue for safety (the trigger and where the factors reach their floors, the velocity
    # trigger, narrower instant paths), and no fixed order of them is best on every platform,
    # so each safe candidate is scored by its specific-force error on racing and road drives
    # (fidelity_drives) and the best is taken. For each setting of the other knobs the highest
    # safe trigger and the one below it are scored (a lower trigger only drops earlier).
    fidelity_set = fidelity_drives(washout)
    safe, last, first = [], None, []
    per_n, done = len(FULLS) * len(VELOCITY_TRIGGERS), 0
    for n in range(12):
        if n >= 4 and safe:
            break  # narrower paths are scored only while nothing wider is safe
        for full in FULLS:
            for vtrig in VELOCITY_TRIGGERS:
                if progress is not None:
                    progress(done, per_n * max(4, n + 1))
                done += 1
                scored = 0
                for trigger in (t for t in TRIGGERS if t < full):
                    smap, limits, floor = candidate(trigger, vtrig, full, n)
                    e, v, worst = battery_extremes(geometry, washout, smap, manoeuvres, stop_above=margin,
                                                   first=first)
                    last = (e, v, worst)
                    if e > margin or v > margin:
                        continue
                    score = fidelity_score(geometry, washout, smap, fidelity_set)
                    safe.append((score, smap, Derivation(
                        held, limits.tilt_angle_rad, limits.tilt_rate_radps, limits.translation_mps2,
                        limits.rotation_radps, floor, filter_floor, float(trigger), float(vtrig), float(full),
                        floors[n][1], e, v, worst, floor < TOKEN_FLOOR, score, washout.adaptive.mode,
                        scale_tilt=washout.adaptive.scale_tilt)))
                    scored += 1
                    if scored == 2:
                        break
    if progress is not None:
        progress(done, done)
    if safe:
        return safe
    e, v, worst = last
    raise InputError(None, source, f"no safe map: even the most cautious map reaches |e| = {e:.2f} or "
                     f"|v|/v_max = {v:.2f} on the worst-case manoeuvre '{worst}' (expected <= {margin:g})"
                     + off_mid_stroke(geometry))


def choose(safe: list) -> tuple | None:
    """Of the safe candidates [(score, map, Derivation)] in search order (wider paths and higher
    triggers first), the one to ship: the most faithful, where a gain under SCORE_TOLERANCE is no
    reason to narrow a path or lower a trigger (the earlier one stays); and if its floor is a token
    one, the first candidate with a floor at or above TOKEN_FLOOR that scores within
    SCORE_TOLERANCE of it (the fidelity drives do not show what a token floor costs)."""
    best = None
    for c in safe:
        if best is None or c[0] < best[0] - SCORE_TOLERANCE:
            best = c
    if best is not None and best[2].token:
        best = next((c for c in safe if not c[2].token and c[0] <= best[0] + SCORE_TOLERANCE), best)
    return best


def _floor(geometry: Geometry, limited: WashoutConfig, filter_floor: float, hold_excursion: float) -> tuple[float, float]:
    """(scale floor, worst-case |e| over its box): the largest held factor whose worst-case box
    of poses and rates keeps every leg within hold_excursion (stroke and max_velocity)."""
    bounds = path_bounds(limited, filter_factor=filter_floor)
    vmax = geometry.max_velocity_mps

    def fits(s: float) -> bool:
        th, rh = bounds.pose_half(s)
        return (W.box_excursion(geometry, th, rh) <= hold_excursion
                and W.box_leg_speed(geometry, th, rh, bounds.rate_half(s)) <= hold_excursion * vmax)

    floor = _largest(fits, 0.0, 1.0)
    th, rh = bounds.pose_half(max(floor, MIN_FLOOR))
    return floor, W.box_excursion(geometry, th, rh)


# The share of the map's velocity trigger that the tilt may fill beyond its rate limit: the tilt's
# extra speed alone never takes a leg at mid-stroke into the velocity corridor (it would lower the
# factor for the tilt's own sake), as instant_speed_share keeps a share of max_velocity free.
TILT_BUDGET_SHARE = 0.9


def with_tilt_room(smap: ScaleMap, washout: WashoutConfig) -> ScaleMap:
    """The map with the room its tilt gets above the path limits while the factor is high
    (docs/algorithm.md): the speed budget where its tilt rate is below the washout's, and the
    washout's tilt angle at a factor of 1 where the held tilt is below it."""
    if smap.tilt_rate_limit_radps is not None and smap.tilt_rate_limit_radps < washout.tilt.rate_limit_radps:
        smap = replace(smap, tilt_speed_budget=TILT_BUDGET_SHARE * velocity_trigger(smap))
    if smap.tilt_angle_limit_rad is not None and smap.tilt_angle_limit_rad < washout.tilt.angle_limit_rad:
        smap = replace(smap, tilt_angle_at_full_scale_rad=washout.tilt.angle_limit_rad)
    return smap


def _map(geometry, trigger, vtrig, full, floor, filter_floor, limits: PathLimits, a_stop, exits: bool) -> ScaleMap:
    smap = generate_map(geometry, a_stop_mps2=a_stop, trigger=float(trigger), full=float(full),
                        velocity_trigger=float(vtrig), scale_floor=max(floor, 1e-6),
                        filter_floor=filter_floor)
    return replace(smap, tilt_angle_limit_rad=limits.tilt_angle_rad, tilt_rate_limit_radps=limits.tilt_rate_radps,
                   translation_limit_mps2=limits.translation_mps2, rotation_limit_radps=limits.rotation_radps,
                   exit_reach=exits)
