"""The adaptive scale map (docs/conventions.md, docs/algorithm.md; the paper's Figure 4).

Two tables over normalised actuator excursion |e| (0 at mid-stroke, 1 at the stroke
limit) and normalised velocity toward the nearer limit (v / max_velocity, negative when moving
away): the adaptive scale factor and the filter factor, each in (0, 1]. The high-level unit
looks every actuator up every sample; the smallest value over the six is the critical one.
The look-up and the path limits the map brings are algorithm code: `core.map_lookup`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mca_cli.errors import InputError
from mca_cli.config.geometry import Geometry
from mca_cli.config.yamlio import Keys, read_config, shown


@dataclass(frozen=True)
class ScaleMap:
    """excursion : (ne,) and velocity : (nv,) strictly increasing [-];
    scale, filter : (ne, nv) factors in (0, 1], rows over excursion."""

    name: str
    excursion: np.ndarray
    velocity: np.ndarray
    scale: np.ndarray
    filter: np.ndarray
    rule: str = ""
    geometry_sha256: str = ""  # of the geometry file `mca map generate` derived it from, if known
    washout_sha256: str = ""   # of the washout file it was derived for, if known
    # Path limits the map derives for its geometry and washout (None: the washout's own). They
    # act with the high-level unit (core.map_lookup.limit_paths): the tilt the platform can
    # hold with a stroke reserve.
    tilt_angle_limit_rad: float | None = None
    tilt_rate_limit_radps: float | None = None
    translation_limit_mps2: tuple[float, float, float] | None = None  # soft limits of the translation input
    rotation_limit_radps: tuple[float, float, float] | None = None    # soft limits of the rotation input
    # The leg speed, as a share of max_velocity, that the tilt may fill beyond its rate limit, up
    # to the washout's own (core/kernel.tilt_within_budget; None: the rate limit holds).
    tilt_speed_budget: float | None = None
    # The tilt angle limit at a factor of 1, above tilt_angle_limit_rad, which holds at the map's
    # scale floor; in between it is linear in the factor (None: tilt_angle_limit_rad throughout).
    tilt_angle_at_full_scale_rad: float | None = None
    # The adaptive MCA looks each leg up at the larger of its |e| and the exit's reach: the largest
    # |e| of the translation path's free response if its input vanished (core/exit_reach.py).
    exit_reach: bool = False
    # Whether the scale factor may scale the tilt's input (with the washout's own adaptive.scale_tilt):
    # False where the map was derived for the factor leaving the tilt to its path limits.
    scale_tilt: bool = True
    # The largest |e| and |v|/v_max of the adaptive MCA on the derivation's battery (its
    # `derivation`), if derived: the reserve the release of the latched factor may use.
    battery_max_excursion: float | None = None
    battery_max_velocity: float | None = None
    # The high-level unit's mode the battery ran in (latch, release or restore), if derived (None:
    # not derived); a map derived before the mode was recorded counts as derived in release mode.
    derived_mode: str | None = None
    # The same two files' content hashes (yamlio.content_sha256: comments and layout aside), if
    # recorded: a file whose bytes differ but whose content does not is the same input.
    geometry_content_sha256: str = ""
    washout_content_sha256: str = ""


def _axis(keys: Keys, key: str) -> np.ndarray:
    value = keys.raw(key)
    arr = _number_array(keys, key, value, 1)
    if arr.size < 2:
        raise keys.error(key, "expected at least 2 points")
    if np.any(np.diff(arr) <= 0):
        i = int(np.flatnonzero(np.diff(arr) <= 0)[0])
        raise keys.error(key, f"axis not strictly increasing at index {i + 1} ({arr[i]:g} -> {arr[i + 1]:g})")
    if key == "excursion" and arr[0] < 0:
        raise keys.error(key, f"expected values >= 0, got {arr[0]:g}")
    if np.max(np.abs(arr)) > MAX_AXIS:
        raise keys.error(key, f"expected normalised values within ±{MAX_AXIS:g} (1 is the stroke or velocity "
                         f"limit), got {arr[np.argmax(np.abs(arr))]:g}")
    return arr


# The axes are normalised (1: the stroke limit, the velocity limit): no actuator goes 10 times
# beyond them, and an axis spread wider only hides the table in its first cell.
MAX_AXIS = 10.0


def _number_array(keys: Keys, key: str, value, ndim: int) -> np.ndarray:
    """A list (ndim 1) or a list of rows (ndim 2) of finite numbers; a cell that is not one is
    named by its place, key[j] or key[i][j]."""
    what = "a list" if ndim == 1 else "a list of equal-length rows"
    if not isinstance(value, list):
        raise keys.error(key, f"expected {what} of numbers, got {shown(value)}")
    rows = value if ndim == 2 else [value]

    def place(i, j):
        return f"{key}[{i}][{j}]" if ndim == 2 else f"{key}[{j}]"

    for i, row in enumerate(rows):
        if not isinstance(row, list):
            raise keys.error(f"{key}[{i}]", f"expected a row (a list) of numbers, got {shown(row)}")
        for j, x in enumerate(row):   # np.asarray would read '1' and true as numbers
            if not isinstance(x, (int, float)) or isinstance(x, bool):
                raise keys.error(place(i, j), f"expected a finite number, got {shown(x)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):   # ragged rows; an integer beyond the floats
        raise keys.error(key, f"expected {what} of finite numbers") from None
    if arr.ndim != ndim:
        raise keys.error(key, f"expected {what} of numbers")
    bad = np.argwhere(~np.isfinite(arr.reshape(len(rows), -1)))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        raise keys.error(place(i, j), f"expected a finite number, got {shown(rows[i][j])}")
    return arr


def _table(keys: Keys, key: str, shape: tuple[int, int]) -> np.ndarray:
    arr = _number_array(keys, key, keys.raw(key), 2)
    if arr.shape != shape:
        raise keys.error(key, f"expected {shape[0]} rows (excursion) of {shape[1]} values (velocity), got shape {arr.shape}")
    bad = np.argwhere((arr <= 0) | (arr > 1))
    if bad.size:
        i, j = bad[0]
        raise keys.error(f"{key}[{i}][{j}]", f"expected a factor in (0, 1], got {arr[i, j]:g}")
    return arr


def _positive_triple(keys: Keys, key: str, to_si: float) -> tuple[float, float, float]:
    value = keys.raw(key)
    if not (isinstance(value, list) and len(value) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x < float("inf") for x in value)):
        raise keys.error(key, f"expected 3 positive numbers, got {shown(value)}")
    return tuple(float(x) * to_si for x in value)


def map_from_mapping(data: dict, source: str) -> ScaleMap:
    """A ScaleMap from a map YAML's mapping (docs/conventions.md), validated; `source` names it in
    errors."""
    keys = Keys(data, source)
    name = keys.text("name", Path(source).stem)
    e = _axis(keys, "excursion")
    v = _axis(keys, "velocity")
    scale = _table(keys, "scale", (e.size, v.size))
    filt = _table(keys, "filter", (e.size, v.size)) if keys.has("filter") else np.ones_like(scale)
    rule = keys.raw("rule", "")
    made = keys.raw("generated_from", None)
    derived = keys.raw("derivation", None)  # the numbers `mca map generate` derived, for the reader
    battery = _battery_extremes(derived)
    derived_mode = _derived_mode(keys, derived, battery)
    tilt_angle = tilt_rate = trans_limit = rot_limit = tilt_budget = tilt_full = None
    exit_reach = keys.boolean("exit_reach", False)
    scale_tilt = keys.boolean("scale_tilt", True)
    if keys.has("path_limits"):
        lim = keys.section("path_limits")
        tilt_angle_deg = lim.number("tilt_angle_limit_deg", positive=True, hi=60.0)
        tilt_angle = np.radians(tilt_angle_deg)
        tilt_rate = np.radians(lim.number("tilt_rate_limit_degps", positive=True))
        trans_limit = _positive_triple(lim, "translation_limit_mps2", 1.0)
        rot_limit = _positive_triple(lim, "rotation_limit_degps", np.pi / 180)
        if lim.has("tilt_speed_budget"):
            tilt_budget = lim.number("tilt_speed_budget", positive=True, hi=1.0)
        if lim.has("tilt_angle_at_full_scale_deg"):
            tilt_full = np.radians(lim.number("tilt_angle_at_full_scale_deg", lo=tilt_angle_deg, hi=60.0))
        lim.reject_unknown()
    keys.reject_unknown()
    made = made if isinstance(made, dict) else {}
    if not isinstance(rule, str):
        raise keys.error("rule", "expected a text")
    for arr in (e, v, scale, filt):
        arr.setflags(write=False)
    hashes = {k: made[k] for k in SOURCE_HASHES if isinstance(made.get(k), str)}
    return ScaleMap(name, e, v, scale, filt, rule, **hashes,
                    tilt_angle_limit_rad=None if tilt_angle is None else float(tilt_angle),
                    tilt_rate_limit_radps=None if tilt_rate is None else float(tilt_rate),
                    translation_limit_mps2=trans_limit, rotation_limit_radps=rot_limit,
                    tilt_speed_budget=None if tilt_budget is None else float(tilt_budget),
                    tilt_angle_at_full_scale_rad=None if tilt_full is None else float(tilt_full),
                    exit_reach=exit_reach, scale_tilt=scale_tilt, battery_max_excursion=battery[0], battery_max_velocity=battery[1],
                    derived_mode=derived_mode)


# The `generated_from` hashes a ScaleMap keeps (fields of the same names): the files' bytes and content
SOURCE_HASHES = ("geometry_sha256", "washout_sha256", "geometry_content_sha256", "washout_content_sha256")


def _derived_mode(keys: Keys, derived, battery) -> str | None:
    """The mode a derived map's battery ran in: its `derivation`'s `mode`; "release" for a map
    derived before the mode was recorded; None for a map not derived. A mode that is none of
    them is an error: it decides which runs the map warns about."""
    from mca_cli.config.washout import MODES

    if battery[0] is None:
        return None
    mode = derived.get("mode", "release")
    if mode not in MODES:
        raise keys.error("derivation", f"expected mode one of {', '.join(MODES)}, got {shown(mode)}")
    return mode


def _battery_extremes(derived) -> tuple[float | None, float | None]:
    """The battery's largest |e| and |v|/v_max of a map's `derivation` mapping, when both are
    numbers in [0, 1] (otherwise the map is treated as not derived: None, None)."""
    if not isinstance(derived, dict):
        return None, None
    e, v = derived.get("battery_max_excursion"), derived.get("battery_max_velocity_ratio")
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0.0 <= x <= 1.0 for x in (e, v)):
        return float(e), float(v)
    return None, None


def load_map(path: str | Path) -> ScaleMap:
    """The scale-map YAML file at `path`, validated (docs/conventions.md); InputError if it is not
    valid."""
    return map_from_mapping(read_config(path, "scale map"), str(path))


def map_to_mapping(smap: ScaleMap, generated_from: dict | None = None, derivation: dict | None = None) -> dict:
    """The map as its YAML mapping (what `map_from_mapping` reads), with where it was generated from
    and the derivation's numbers if given."""
    out = {"name": smap.name, "rule": smap.rule}
    if generated_from:
        out["generated_from"] = generated_from
    if derivation:
        out["derivation"] = derivation
    if smap.tilt_angle_limit_rad is not None:
        out["path_limits"] = {"tilt_angle_limit_deg": round(float(np.degrees(smap.tilt_angle_limit_rad)), 4),
                              "tilt_rate_limit_degps": round(float(np.degrees(smap.tilt_rate_limit_radps)), 4),
                              "translation_limit_mps2": [round(float(x), 4) for x in smap.translation_limit_mps2],
                              "rotation_limit_degps": [round(float(np.degrees(x)), 4) for x in smap.rotation_limit_radps]}
        if smap.tilt_speed_budget is not None:
            out["path_limits"]["tilt_speed_budget"] = round(float(smap.tilt_speed_budget), 4)
        if smap.tilt_angle_at_full_scale_rad is not None:
            out["path_limits"]["tilt_angle_at_full_scale_deg"] = round(float(np.degrees(smap.tilt_angle_at_full_scale_rad)), 4)
    if smap.exit_reach:
        out["exit_reach"] = True
    if not smap.scale_tilt:
        out["scale_tilt"] = False
    out |= {
           "excursion": [round(float(x), 6) for x in smap.excursion],
           "velocity": [round(float(x), 6) for x in smap.velocity],
           "scale": [[round(float(x), 6) for x in row] for row in smap.scale],
           "filter": [[round(float(x), 6) for x in row] for row in smap.filter]}
    return out


RULE = (
    "stopping distance against remaining stroke, and velocity against its limit: an actuator "
    "at normalised excursion e moving toward its nearer limit at v [m/s] would come to rest "
    "after v^2/(2 a_stop); its predicted excursion is e + v^2/(2 a_stop)/(stroke/2). The "
    "factor is 1 while the predicted excursion stays below trigger and |v|/v_max below "
    "velocity_trigger, and falls linearly to its floor where either reaches full (resp. 1)."
)


def generate_map(geometry: Geometry, *, a_stop_mps2: float | None = None, trigger: float = 0.6,
                 full: float = 1.0, velocity_trigger: float = 0.7, scale_floor: float = 0.3,
                 filter_floor: float = 0.4, n_excursion: int = 41, n_velocity: int = 41) -> ScaleMap:
    """A map derived from a geometry's actuator limits (the rule is in RULE).

    a_stop_mps2 defaults to the geometry's max_acceleration. The velocity axis spans
    −1 … 1 of max_velocity (negative: moving away from the nearer limit), the excursion
    axis 0 … 1 of half the stroke.
    """
    if not 0 < trigger < full <= 1.2:
        raise InputError(None, "map generate", f"expected 0 < trigger < full <= 1.2, got {trigger:g}, {full:g}")
    if not 0 < velocity_trigger < 1:
        raise InputError(None, "map generate", f"expected 0 < velocity trigger < 1, got {velocity_trigger:g}")
    for label, f in (("scale floor", scale_floor), ("filter floor", filter_floor)):
        if not 0 < f <= 1:
            raise InputError(None, "map generate", f"expected a {label} in (0, 1], got {f:g}")
    a_stop = geometry.max_acceleration_mps2 if a_stop_mps2 is None else a_stop_mps2
    if not 0 < a_stop < float("inf"):
        raise InputError(None, "map generate", f"expected a positive, finite stopping deceleration, got {a_stop:g}")
    e = np.linspace(0.0, 1.0, n_excursion)
    v = np.linspace(-1.0, 1.0, n_velocity)
    half = 0.5 * geometry.stroke_m
    stop_n = (np.maximum(v, 0.0) * geometry.max_velocity_mps) ** 2 / (2 * a_stop) / half
    predicted = e[:, None] + stop_n[None, :]
    w_stroke = np.clip((predicted - trigger) / (full - trigger), 0.0, 1.0)
    w_vel = np.clip((np.abs(v) - velocity_trigger) / (1.0 - velocity_trigger), 0.0, 1.0)
    w = np.maximum(w_stroke, w_vel[None, :])
    scale = 1.0 - w * (1.0 - scale_floor)
    filt = 1.0 - w * (1.0 - filter_floor)
    name = f"{geometry.name}-generated"
    return ScaleMap(name, e, v, scale, filt, RULE + f" trigger={trigger:g}, full={full:g}, "
                    f"velocity_trigger={velocity_trigger:g}, a_stop={a_stop:g} m/s^2, "
                    f"scale floor={scale_floor:g}, filter floor={filter_floor:g}.")
