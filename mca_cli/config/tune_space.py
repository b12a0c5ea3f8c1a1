"""The search space of `mca tune` (docs/tuning.md): the tunable washout parameters with their
units and bounds (configs/tune_space.yaml), validated into a frozen `TuneSpace`.

A parameter's name is its key in the washout YAML, with the axis after a dot for per-axis
lists (`translation.scale.x`, `rotation.limit_degps.yaw`); values are in the YAML's units
(degrees, not radians), so a tuned value reads as it will be written. The search works on
normalised coordinates u ∈ [0, 1] per parameter (`to_value`, `to_unit`): linear between the
bounds, or logarithmic for a `log: true` parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from mca_cli.config.defaults import tune_space_path
from mca_cli.config.washout import WashoutConfig, washout_from_mapping, washout_to_mapping
from mca_cli.config.yamlio import Keys, read_config
from mca_cli.errors import InputError

SIGNIFICANT = 5          # digits a tuned value keeps (a tenth of the search's resolution, tolx 1e-4)
UNIFORM_SCALE = "scale"   # --free scale: every path's scale times one factor (the paper's worst-case tuning)
_AXES = {("translation", "scale"): ("x", "y", "z"), ("translation", "limit_mps2"): ("x", "y", "z"),
         ("tilt", "scale"): ("x", "y"), ("rotation", "scale"): ("roll", "pitch", "yaw"),
         ("rotation", "limit_degps"): ("roll", "pitch", "yaw")}
_PATH_KEYS = {"translation": ("scale", "limit_mps2", "cutoff_hz", "damping", "first_order_cutoff_hz"),
              "tilt": ("scale", "cutoff_hz", "damping", "rate_limit_degps", "angle_limit_deg"),
              "rotation": ("scale", "limit_degps", "cutoff_hz", "damping")}
# every name a washout has, in the order of the washout YAML
TUNABLE = tuple(f"{path}.{key}" + (f".{axis}" if axis else "") for path, ks in _PATH_KEYS.items() for key in ks
                for axis in _AXES.get((path, key), (None,)))


@dataclass(frozen=True)
class Parameter:
    """One tunable parameter: its washout key, unit (as in the washout YAML) and bounds."""

    name: str
    unit: str
    low: float
    high: float
    log: bool = False

    def to_value(self, u: float) -> float:
        """The value at normalised coordinate u ∈ [0, 1] (clipped into it)."""
        u = min(1.0, max(0.0, float(u)))
        if self.log:
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)

    def to_unit(self, value: float) -> float:
        """The normalised coordinate of a value (clipped into the bounds first)."""
        v = min(self.high, max(self.low, float(value)))
        if self.log:
            return (math.log(v) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (v - self.low) / (self.high - self.low)

    def at_bound(self, value: float, tolerance: float = 0.01) -> str | None:
        """'low' or 'high' when the value sits within `tolerance` (of the normalised range) of a bound."""
        u = self.to_unit(value)
        return "low" if u <= tolerance else "high" if u >= 1.0 - tolerance else None


@dataclass(frozen=True)
class TuneSpace:
    """The parameters a tuning may change, in the order of the washout YAML."""

    parameters: tuple[Parameter, ...]
    source: str = "tune_space.yaml"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def subset(self, free: list[str] | tuple[str, ...] | None) -> TuneSpace:
        """The parameters named by `free` (names or prefixes at a dot: `tilt`, `rotation.scale`);
        None: all. UNIFORM_SCALE is not a parameter of the space (tune handles it)."""
        if not free:
            return self
        chosen: list[Parameter] = []
        for item in free:
            hits = [p for p in self.parameters if p.name == item or p.name.startswith(item + ".")]
            if not hits:
                # the space named where it is not the shipped one (--space): its names are what count
                shipped = self.source == str(tune_space_path())
                raise InputError(None if shipped else self.source, "--free", self._unknown(item))
            chosen += [p for p in hits if p not in chosen]
        return TuneSpace(tuple(p for p in self.parameters if p in chosen), self.source)

    def _unknown(self, item: str) -> str:
        """What --free says of a name that is neither a parameter nor a prefix of them: the nearest
        names, and every name it takes."""
        import difflib

        groups = sorted({n.rsplit(".", 1)[0] for n in self.names} | {n.split(".")[0] for n in self.names})
        near = difflib.get_close_matches(item, list(self.names) + groups, n=3, cutoff=0.6)
        return (f"unknown parameter {item!r}" + (f"; did you mean {' or '.join(near)}?" if near else "")
                + f" (expected '{UNIFORM_SCALE}', a parameter of the tune space: {', '.join(self.names)}; or a "
                f"prefix of them at a dot: {', '.join(groups)})")

    def values_of(self, washout: WashoutConfig) -> dict[str, float]:
        """The space's parameters as the washout has them (YAML units)."""
        data = washout_to_mapping(washout)
        return {p.name: _get(data, p.name) for p in self.parameters}

    def applied(self, washout: WashoutConfig, values: dict[str, float]) -> WashoutConfig:
        """The washout with `values` (name → YAML value, rounded to SIGNIFICANT digits, so that the
        file written holds exactly the washout that was scored) put in, validated as a washout
        file is."""
        data = washout_to_mapping(washout)
        for name, value in values.items():
            _set(data, name, float(f"{float(value):.{SIGNIFICANT}g}"))
        return washout_from_mapping(data, washout.name)

    def check_rate(self, rate_hz: float) -> None:
        """A cut-off bound at or above rate_hz/10 could make a washout the loader refuses."""
        for p in self.parameters:
            if p.name.endswith("cutoff_hz") and p.high >= rate_hz / 10:
                raise InputError(self.source, f"key 'parameters.{p.name}.high'",
                                 f"expected a cut-off below rate_hz/10 = {rate_hz / 10:g} Hz, got {p.high:g}")


def _split(name: str) -> tuple[str, str, int | None]:
    parts = name.split(".")
    if len(parts) == 3:
        axes = _AXES[(parts[0], parts[1])]
        return parts[0], parts[1], list(axes).index(parts[2])
    return parts[0], parts[1], None


def _get(data: dict, name: str) -> float:
    path, key, axis = _split(name)
    value = data[path][key]
    return float(value[axis] if axis is not None else value)


def _set(data: dict, name: str, value: float) -> None:
    path, key, axis = _split(name)
    if axis is None:
        data[path][key] = value
    else:
        data[path][key] = list(data[path][key])
        data[path][key][axis] = value


# what each parameter must satisfy for the washout loader to accept it
_MIN = {"scale": 0.0, "damping": 0.0, "limit_mps2": 0.0, "limit_degps": 0.0, "cutoff_hz": 0.0,
        "first_order_cutoff_hz": 0.0, "rate_limit_degps": 0.0, "angle_limit_deg": 0.0}
_MAX = {"angle_limit_deg": 60.0}


def tune_space_from_mapping(data: dict, source: str) -> TuneSpace:
    """The tune space of a YAML mapping (read from `source`), every entry checked."""
    keys = Keys(data, source)
    section = keys.section("parameters")
    params = []
    for name in section.data:
        if name not in TUNABLE:
            raise section.error(name, f"not a tunable washout parameter (expected one of {', '.join(TUNABLE)})")
        k = section.section(name)
        unit = k.text("unit")
        low, high = k.number("low"), k.number("high")
        log = k.boolean("log", False)
        k.reject_unknown()
        _, key, _ = _split(name)
        strict = key != "scale" and key != "first_order_cutoff_hz"   # these may be 0 in a washout
        if low < _MIN[key] or (strict and low <= _MIN[key]):
            raise k.error("low", f"expected a number {'>' if strict else '>='} {_MIN[key]:g}, got {low:g}")
        if key in _MAX and high > _MAX[key]:
            raise k.error("high", f"expected a number <= {_MAX[key]:g}, got {high:g}")
        if not high > low:
            raise k.error("high", f"expected a number above low = {low:g}, got {high:g}")
        if log and low <= 0:
            raise k.error("low", f"expected a positive number on a logarithmic axis, got {low:g}")
        params.append(Parameter(name, unit, low, high, log))
    if not params:
        raise section.error("", "expected at least one parameter")
    order = {n: i for i, n in enumerate(TUNABLE)}
    return TuneSpace(tuple(sorted(params, key=lambda p: order[p.name])), source)


def load_tune_space(path: str | Path | None = None) -> TuneSpace:
    """The space of a YAML file, or the shipped configs/tune_space.yaml."""
    path = Path(path) if path is not None else tune_space_path()
    return tune_space_from_mapping(read_config(path, "tune space"), str(path))
