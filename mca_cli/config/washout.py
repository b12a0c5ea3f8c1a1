"""Washout parameters (docs/conventions.md, docs/algorithm.md): the validated, typed form of a washout YAML.

Every parameter has a unit in its name and a documented default (configs/washout.yaml
repeats them with comments). Angles are degrees in YAML and radians here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mca_cli.config.mpc import DEFAULT_MPC, MpcConfig, mpc_from_keys, mpc_to_mapping
from mca_cli.config.yamlio import Keys, read_config, shown

# The fastest MCA rate (--rate-hz or rate_hz): 100 kHz, the fastest motion logger's rate
# (io/rules.MIN_STEP_S); every sample costs memory and time, so a rate is capped at load.
MAX_RATE_HZ = 100_000.0


@dataclass(frozen=True)
class TranslationParams:
    """The translation path (docs/algorithm.md): scale, soft limit [m/s²], 2nd-order high-pass
    (cutoff_hz, damping) and a 1st-order high-pass (first_order_cutoff_hz, 0: off)."""

    scale: tuple[float, float, float] = (0.5, 0.5, 0.5)        # [-] per axis x, y, z
    limit_mps2: tuple[float, float, float] = (5.0, 5.0, 4.0)   # soft limit of the scaled input
    cutoff_hz: float = 0.6                                   # 2nd-order high-pass natural frequency
    damping: float = 1.0                                     # 2nd-order high-pass damping ratio
    first_order_cutoff_hz: float = 0.1                       # extra 1st-order high-pass (0: off)


@dataclass(frozen=True)
class TiltParams:
    """Tilt coordination: scale of f_x, f_y, 2nd-order low-pass, tilt-rate and tilt-angle limits
    [rad/s, rad]."""

    scale: tuple[float, float] = (0.5, 0.5)                  # [-] of f_x (pitch) and f_y (roll)
    cutoff_hz: float = 0.5                                   # 2nd-order low-pass natural frequency
    damping: float = 1.0
    rate_limit_radps: float = math.radians(6.0)              # tilt-rate limit
    angle_limit_rad: float = math.radians(10.0)              # tilt-angle limit


@dataclass(frozen=True)
class RotationParams:
    """The rotation path: scale of the roll, pitch, yaw rates, soft limit [rad/s], 2nd-order
    high-pass."""

    scale: tuple[float, float, float] = (0.5, 0.5, 0.5)      # roll, pitch, yaw rate
    limit_radps: tuple[float, float, float] = (math.radians(20.0),) * 3  # soft limit of scaled rate
    cutoff_hz: float = 0.3                                   # 2nd-order high-pass natural frequency
    damping: float = 1.0


MODES = ("restore", "release", "latch")   # the high-level unit's modes (docs/algorithm.md)
# How readily each mode gives a lowered factor back: a map's battery run in one mode covers
# the modes that give it back no sooner (a lower factor history moves the platform no further).
MODE_RANK = {"latch": 0, "release": 1, "restore": 2}


@dataclass(frozen=True)
class AdaptiveParams:
    """The high-level unit: restore, release or latch, the paths the scale factor multiplies and whose
    cut-offs the filter factor raises, and the factors' rates of change."""

    mode: str = "restore"                     # restore: follow the map back up; release: latch, and give the
    #                                           factors back once the stored motion has settled; latch: keep
    #                                           the lowest factor (the paper). A derived map covers its own
    #                                           mode and those that give back later
    scale_translation: bool = True            # which path inputs the scale factor multiplies
    scale_tilt: bool = True
    scale_rotation: bool = True
    filter_translation: bool = True           # which washout cut-offs the filter factor raises
    filter_rotation: bool = False
    filter_tilt: bool = False
    factor_rate_down_per_s: float = 2.0       # how fast an applied factor may fall [1/s]
    factor_rate_up_per_s: float = 0.1         # how fast it may rise again (release, restore) [1/s]


@dataclass(frozen=True)
class WashoutConfig:
    """A washout (the classical MCA, docs/algorithm.md) at rate_hz [Hz]: its three paths and the
    adaptive unit's settings; validated, frozen."""

    rate_hz: float = 100.0
    translation: TranslationParams = TranslationParams()
    tilt: TiltParams = TiltParams()
    rotation: RotationParams = RotationParams()
    adaptive: AdaptiveParams = AdaptiveParams()
    name: str = "washout"
    mpc: MpcConfig = DEFAULT_MPC   # --algorithm mpc (config/mpc.py, docs/mpc.md)

    def with_rate(self, rate_hz: float) -> "WashoutConfig":
        """The same washout run at rate_hz [Hz]."""
        return replace(self, rate_hz=float(rate_hz))


def _triple(keys: Keys, key: str, n: int, default, *, positive=False, nonnegative=False):
    value = keys.raw(key, default)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * n
    if not (isinstance(value, (list, tuple)) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
    )):
        raise keys.error(key, f"expected a number or a list of {n} numbers, got {shown(value)}")
    if positive and min(value) <= 0:
        raise keys.error(key, f"expected positive numbers, got {shown(value)}")
    if nonnegative and min(value) < 0:
        raise keys.error(key, f"expected numbers >= 0, got {shown(value)}")
    return tuple(float(v) for v in value)


def washout_from_mapping(data: dict, source: str) -> WashoutConfig:
    """A WashoutConfig from a washout YAML's mapping (docs/conventions.md; missing keys take the
    defaults), validated; `source` names it in errors."""
    keys = Keys(data, source)
    d = WashoutConfig()
    name = keys.text("name", Path(source).stem)
    rate = keys.number("rate_hz", d.rate_hz, positive=True, hi=MAX_RATE_HZ)

    t = keys.section("translation", {})
    trans = TranslationParams(
        scale=_triple(t, "scale", 3, d.translation.scale, nonnegative=True),
        limit_mps2=_triple(t, "limit_mps2", 3, d.translation.limit_mps2, positive=True),
        cutoff_hz=t.number("cutoff_hz", d.translation.cutoff_hz, positive=True),
        damping=t.number("damping", d.translation.damping, positive=True),
        first_order_cutoff_hz=t.number("first_order_cutoff_hz", d.translation.first_order_cutoff_hz,
                                       nonnegative=True),
    )
    t.reject_unknown()

    k = keys.section("tilt", {})
    tilt = TiltParams(
        scale=_triple(k, "scale", 2, d.tilt.scale, nonnegative=True),
        cutoff_hz=k.number("cutoff_hz", d.tilt.cutoff_hz, positive=True),
        damping=k.number("damping", d.tilt.damping, positive=True),
        rate_limit_radps=math.radians(k.number("rate_limit_degps", math.degrees(d.tilt.rate_limit_radps),
                                               positive=True)),
        angle_limit_rad=math.radians(k.number("angle_limit_deg", math.degrees(d.tilt.angle_limit_rad),
                                              positive=True, hi=60.0)),
    )
    k.reject_unknown()

    r = keys.section("rotation", {})
    rot = RotationParams(
        scale=_triple(r, "scale", 3, d.rotation.scale, nonnegative=True),
        limit_radps=tuple(math.radians(v) for v in _triple(
            r, "limit_degps", 3, [math.degrees(v) for v in d.rotation.limit_radps], positive=True)),
        cutoff_hz=r.number("cutoff_hz", d.rotation.cutoff_hz, positive=True),
        damping=r.number("damping", d.rotation.damping, positive=True),
    )
    r.reject_unknown()

    a = keys.section("adaptive", {})
    da = d.adaptive
    adapt = AdaptiveParams(
        mode=a.choice("mode", MODES, da.mode),
        scale_translation=a.boolean("scale_translation", da.scale_translation),
        scale_tilt=a.boolean("scale_tilt", da.scale_tilt),
        scale_rotation=a.boolean("scale_rotation", da.scale_rotation),
        filter_translation=a.boolean("filter_translation", da.filter_translation),
        filter_rotation=a.boolean("filter_rotation", da.filter_rotation),
        filter_tilt=a.boolean("filter_tilt", da.filter_tilt),
        factor_rate_down_per_s=a.number("factor_rate_down_per_s", da.factor_rate_down_per_s, positive=True),
        factor_rate_up_per_s=a.number("factor_rate_up_per_s", da.factor_rate_up_per_s, positive=True),
    )
    a.reject_unknown()
    mpc = mpc_from_keys(keys.section("mpc", {}))
    keys.reject_unknown()

    cfg = WashoutConfig(rate, trans, tilt, rot, adapt, name, mpc)
    bad = slow_cutoff(cfg)
    if bad:
        key, hz = bad
        raise Keys(data, source).error(key, f"expected a cut-off below rate_hz/10 = {rate / 10:g} Hz, got {hz:g}")
    return cfg


def slow_cutoff(cfg: WashoutConfig) -> tuple[str, float] | None:
    """The first filter cut-off at or above a tenth of the MCA rate, where the discrete
    filters stop following their transfer functions (key, Hz); None if all are below."""
    for key, hz in (("translation.cutoff_hz", cfg.translation.cutoff_hz), ("tilt.cutoff_hz", cfg.tilt.cutoff_hz),
                    ("rotation.cutoff_hz", cfg.rotation.cutoff_hz),
                    ("translation.first_order_cutoff_hz", cfg.translation.first_order_cutoff_hz)):
        if hz >= cfg.rate_hz / 10:
            return key, hz
    return None


def load_washout(path: str | Path) -> WashoutConfig:
    """The washout YAML file at `path`, validated (docs/conventions.md); InputError if it is not
    valid."""
    return washout_from_mapping(read_config(path, "washout"), str(path))


def _degrees(rad: float) -> float:
    """Degrees for the YAML, rounded to 1e-12 so that 6° read in is written as 6.0, not as the
    6.000000000000001 of the round trip through radians."""
    return round(math.degrees(rad), 12)


def washout_to_mapping(cfg: WashoutConfig) -> dict:
    """The YAML form of a config (inverse of washout_from_mapping); used by `mca tune`."""
    t, k, r, a = cfg.translation, cfg.tilt, cfg.rotation, cfg.adaptive
    return {
        "name": cfg.name,
        "rate_hz": cfg.rate_hz,
        "translation": {"scale": list(t.scale), "limit_mps2": list(t.limit_mps2), "cutoff_hz": t.cutoff_hz,
                        "damping": t.damping, "first_order_cutoff_hz": t.first_order_cutoff_hz},
        "tilt": {"scale": list(k.scale), "cutoff_hz": k.cutoff_hz, "damping": k.damping,
                 "rate_limit_degps": _degrees(k.rate_limit_radps),
                 "angle_limit_deg": _degrees(k.angle_limit_rad)},
        "rotation": {"scale": list(r.scale), "limit_degps": [_degrees(v) for v in r.limit_radps],
                     "cutoff_hz": r.cutoff_hz, "damping": r.damping},
        "adaptive": {"mode": a.mode, "scale_translation": a.scale_translation, "scale_tilt": a.scale_tilt,
                     "scale_rotation": a.scale_rotation, "filter_translation": a.filter_translation,
                     "filter_rotation": a.filter_rotation, "filter_tilt": a.filter_tilt,
                     "factor_rate_down_per_s": a.factor_rate_down_per_s,
                     "factor_rate_up_per_s": a.factor_rate_up_per_s},
        **({"mpc": mpc_to_mapping(cfg.mpc)} if cfg.mpc != DEFAULT_MPC else {}),
    }


def scaled_uniformly(cfg: WashoutConfig, factor: float) -> WashoutConfig:
    """Every input scale factor multiplied by `factor` (the worst-case tuning knob)."""
    return replace(
        cfg,
        translation=replace(cfg.translation, scale=tuple(np.multiply(cfg.translation.scale, factor).tolist())),
        tilt=replace(cfg.tilt, scale=tuple(np.multiply(cfg.tilt.scale, factor).tolist())),
        rotation=replace(cfg.rotation, scale=tuple(np.multiply(cfg.rotation.scale, factor).tolist())),
    )
