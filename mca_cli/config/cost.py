"""The cue cost's parameters (docs/fidelity.md, "The cue cost"): the validated, typed form of a
cost YAML (configs/cost.yaml repeats the defaults with comments).

Angles are degrees in YAML and radians here; the false-rotation penalty is per deg/s in YAML
and per rad/s here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from mca_cli.config.yamlio import Keys, read_config

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class CostConfig:
    """What the cue cost weighs (per sample, summed over the six cues; docs/fidelity.md)."""
    sf_threshold_mps2: tuple[float, float, float] = (0.17, 0.17, 0.28)   # x, y, z − g
    w_threshold_radps: tuple[float, float, float] = (3.0 * _DEG, 3.6 * _DEG, 2.6 * _DEG)   # roll, pitch, yaw
    sf_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)   # [-]
    w_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)    # [-]
    false_rotation_limit_radps: float = 6.0 * _DEG             # roll, pitch: free up to this
    false_rotation_penalty_per_radps: float = 7.0 / _DEG       # per sample per rad/s beyond it
    jerk_scale_mps3: float = 200.0          # regularisation of the optimisers only ...
    angular_jerk_scale_radps3: float = 20.0
    pose_scale_m: float = 2.0
    pose_scale_rad: float = 2.0
    name: str = "cue-cost-default"

    @property
    def thresholds(self) -> tuple[float, ...]:
        """The six thresholds: f x, y, z [m/s²], ω x, y, z [rad/s]."""
        return self.sf_threshold_mps2 + self.w_threshold_radps

    @property
    def weights(self) -> tuple[float, ...]:
        """The six weights, in the order of `thresholds`."""
        return self.sf_weight + self.w_weight


DEFAULT_COST = CostConfig()   # the shipped configs/cost.yaml's values


def _triple(keys: Keys, key: str, default, *, scale: float = 1.0, positive: bool) -> tuple[float, float, float]:
    value = keys.raw(key, [v / scale for v in default])
    if not (isinstance(value, (list, tuple)) and len(value) == 3 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise keys.error(key, f"expected a list of 3 numbers, got {value!r}")
    if positive and min(value) <= 0:
        raise keys.error(key, f"expected 3 positive numbers, got {value!r}")
    if not positive and min(value) < 0:
        raise keys.error(key, f"expected 3 numbers >= 0, got {value!r}")
    return tuple(float(v) * scale for v in value)


def cost_from_mapping(data: dict, source: str) -> CostConfig:
    """A CostConfig from a cost YAML's mapping; InputError naming the file and key otherwise."""
    keys, d = Keys(data, source), DEFAULT_COST
    name = keys.text("name", Path(source).stem)
    t = keys.section("thresholds", {})
    sf_thr = _triple(t, "specific_force_mps2", d.sf_threshold_mps2, positive=True)
    w_thr = _triple(t, "angular_rate_degps", d.w_threshold_radps, scale=_DEG, positive=True)
    t.reject_unknown()
    w = keys.section("weights", {})
    sf_w = _triple(w, "specific_force", d.sf_weight, positive=False)
    w_w = _triple(w, "angular_rate", d.w_weight, positive=False)
    w.reject_unknown()
    if max(sf_w + w_w) <= 0:
        raise w.error("specific_force", "expected at least one positive weight over the six cues")
    f = keys.section("false_rotation", {})
    limit = f.number("limit_degps", d.false_rotation_limit_radps / _DEG, nonnegative=True) * _DEG
    penalty = f.number("penalty_per_degps", d.false_rotation_penalty_per_radps * _DEG, nonnegative=True) / _DEG
    f.reject_unknown()
    r = keys.section("regularisation", {})
    reg = (r.number("jerk_scale_mps3", d.jerk_scale_mps3, positive=True),
           r.number("angular_jerk_scale_radps3", d.angular_jerk_scale_radps3, positive=True),
           r.number("pose_scale_m", d.pose_scale_m, positive=True),
           r.number("pose_scale_rad", d.pose_scale_rad, positive=True))
    r.reject_unknown()
    keys.reject_unknown()
    return CostConfig(sf_thr, w_thr, sf_w, w_w, limit, penalty, *reg, name=name)


def load_cost(path: str | Path) -> CostConfig:
    """The cost YAML at `path`, validated (InputError: file, key, what was expected)."""
    return cost_from_mapping(read_config(path, "cue cost"), str(path))
