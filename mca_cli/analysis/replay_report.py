"""The replay report as typed, frozen parts (docs/conventions.md, report.json).

`ReplayReport` is what `mca replay` reports; `to_json()` is report.json's content, key for key
and in the same order, and `from_json` reads such a document back. Every field is named as
its JSON key, so units are in the names where the keys carry them (`duration_s`,
`max_overshoot_m`); the fidelity metrics are in the units of docs/fidelity.md. A number that
was not finite is None, as JSON has no NaN (report.json writes null).

The report's sums are made by analysis/violations.py and analysis/fidelity.py as JSON-ready
mappings; `ReportSums.report` (analysis/report.py) turns them into these parts.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any


def _json(value: Any) -> Any:
    """A part (or any value inside one) as JSON-ready builtins, fields in declaration order;
    an optional part left None is omitted (the `optimal` block)."""
    if is_dataclass(value):
        out = {}
        for f in fields(value):
            v = getattr(value, f.name)
            if v is None and f.metadata.get("omit_if_none"):
                continue
            out[f.name] = _json(v)
        return out
    if isinstance(value, (list, tuple)):
        return [_json(v) for v in value]
    if isinstance(value, dict):
        return {k: _json(v) for k, v in value.items()}
    return value


class _Part:
    """What every part shares: its JSON form."""

    def to_json(self) -> dict:
        """The JSON-ready dict of this part (as in report.json)."""
        return _json(self)


# --- violations (analysis/violations.py) ---------------------------------------------------

@dataclass(frozen=True)
class ActuatorViolations(_Part):
    """One actuator's samples outside one limit, their time and the first of them [s]."""
    actuator: int               # 1..6
    samples: int
    duration_s: float
    first_time_s: float | None  # None: never outside


@dataclass(frozen=True)
class ActuatorLengthViolations(ActuatorViolations):
    """An actuator's stroke violations; max_overshoot_m [m] beyond the stroke limit."""

    max_overshoot_m: float | None   # beyond the stroke limit; None: a non-finite length


@dataclass(frozen=True)
class ActuatorVelocityViolations(ActuatorViolations):
    """An actuator's velocity violations; max_overshoot_mps [m/s] beyond the velocity limit."""

    max_overshoot_mps: float | None


@dataclass(frozen=True)
class LimitViolations(_Part):
    """The samples outside one limit (length or velocity): a sample counts once however many
    actuators are out at that instant."""
    samples: int
    duration_s: float
    first_time_s: float | None

    @property
    def violated(self) -> bool:
        """Whether any sample left the limit."""
        return self.samples > 0


@dataclass(frozen=True)
class LengthViolations(LimitViolations):
    """The stroke violations of all six actuators and of each (report.json's violations.length)."""

    max_overshoot_m: float | None
    per_actuator: tuple[ActuatorLengthViolations, ...]

    @classmethod
    def from_json(cls, d: dict) -> LengthViolations:
        """From report.json's violations.length."""
        return cls(d["samples"], d["duration_s"], d["first_time_s"], d["max_overshoot_m"],
                   tuple(ActuatorLengthViolations(**a) for a in d["per_actuator"]))


@dataclass(frozen=True)
class VelocityViolations(LimitViolations):
    """The velocity violations of all six actuators and of each (report.json's
    violations.velocity)."""

    max_overshoot_mps: float | None
    per_actuator: tuple[ActuatorVelocityViolations, ...]

    @classmethod
    def from_json(cls, d: dict) -> VelocityViolations:
        """From report.json's violations.velocity."""
        return cls(d["samples"], d["duration_s"], d["first_time_s"], d["max_overshoot_mps"],
                   tuple(ActuatorVelocityViolations(**a) for a in d["per_actuator"]))


@dataclass(frozen=True)
class Violations(_Part):
    """The report's `violations`: actuator length (stroke) and velocity limits."""
    length: LengthViolations
    velocity: VelocityViolations

    @property
    def violated(self) -> bool:
        """Some sample left a limit."""
        return self.length.violated or self.velocity.violated

    @property
    def first_time_s(self) -> float | None:
        """The first time any limit was left [s], None if none was."""
        firsts = [t for t in (self.length.first_time_s, self.velocity.first_time_s) if t is not None]
        return min(firsts) if firsts else None

    @classmethod
    def from_json(cls, d: dict) -> Violations:
        """From report.json's violations."""
        return cls(LengthViolations.from_json(d["length"]), VelocityViolations.from_json(d["velocity"]))


# --- cue fidelity (analysis/fidelity.py, docs/fidelity.md) -----------------------------------

@dataclass(frozen=True)
class AxisFidelity(_Part):
    """One axis's metrics, in the signal's unit (m/s² or rad/s); None where undefined."""
    rmse: float | None
    pearson: float | None
    gain: float | None
    delay_s: float | None       # positive: the simulator lags
    false_cue_samples: int
    false_cue_duration_s: float


@dataclass(frozen=True)
class AxesFidelity(_Part):
    """x, y, z of one quantity (specific force: z is the heave part f_z − g)."""
    x: AxisFidelity
    y: AxisFidelity
    z: AxisFidelity

    def axis(self, name: str) -> AxisFidelity:
        """The metrics of axis 'x', 'y' or 'z'."""
        return getattr(self, name)

    @classmethod
    def from_json(cls, d: dict) -> AxesFidelity:
        """From a block of per-axis metrics of report.json."""
        return cls(*(AxisFidelity(**d[a]) for a in "xyz"))


@dataclass(frozen=True)
class CueFidelity(_Part):
    """Specific force [m/s²] and angular rate [rad/s], axis by axis."""
    specific_force: AxesFidelity
    angular_rate: AxesFidelity

    @classmethod
    def from_json(cls, d: dict) -> CueFidelity:
        """From report.json's fidelity.perceived."""
        return cls(AxesFidelity.from_json(d["specific_force"]), AxesFidelity.from_json(d["angular_rate"]))


@dataclass(frozen=True)
class Axes(_Part):
    """A value per axis x, y, z."""

    x: float
    y: float
    z: float

    def axis(self, name: str) -> float:
        """The value of axis 'x', 'y' or 'z'."""
        return getattr(self, name)


@dataclass(frozen=True)
class CueThresholds(_Part):
    """Perception thresholds: specific force [m/s²], angular rate [rad/s]."""
    specific_force: Axes
    angular_rate: Axes

    @classmethod
    def from_json(cls, d: dict) -> CueThresholds:
        """From a thresholds block of report.json."""
        return cls(Axes(**d["specific_force"]), Axes(**d["angular_rate"]))


@dataclass(frozen=True)
class FidelityThresholds(_Part):
    """The perception thresholds the false cues were counted against: physical, and perceived (or
    None)."""

    physical: CueThresholds
    perceived: CueThresholds | None

    @classmethod
    def from_json(cls, d: dict) -> FidelityThresholds:
        """From report.json's fidelity.thresholds."""
        return cls(CueThresholds.from_json(d["physical"]),
                   None if d["perceived"] is None else CueThresholds.from_json(d["perceived"]))


@dataclass(frozen=True)
class FidelitySummary(_Part):
    """Mean RMSEs over the summary axes: specific force [m/s²], angular rate [rad/s]."""
    sf_rmse_mean: float | None
    w_rmse_mean: float | None
    sf_axes: tuple[str, ...]
    w_axes: tuple[str, ...]
    perceived_sf_rmse_mean: float | None
    perceived_w_rmse_mean: float | None

    @classmethod
    def from_json(cls, d: dict) -> FidelitySummary:
        """From report.json's fidelity.summary."""
        return cls(d["sf_rmse_mean"], d["w_rmse_mean"], tuple(d["sf_axes"]), tuple(d["w_axes"]),
                   d["perceived_sf_rmse_mean"], d["perceived_w_rmse_mean"])


@dataclass(frozen=True)
class Fidelity(_Part):
    """The report's `fidelity`: the physical cues axis by axis, the perceived ones (None when
    not computed), the thresholds used and the summary."""
    specific_force: AxesFidelity
    angular_rate: AxesFidelity
    perceived: CueFidelity | None
    thresholds: FidelityThresholds
    summary: FidelitySummary

    def quantity(self, name: str) -> AxesFidelity:
        """specific_force or angular_rate."""
        return getattr(self, name)

    @classmethod
    def from_json(cls, d: dict) -> Fidelity:
        """From report.json's fidelity."""
        return cls(AxesFidelity.from_json(d["specific_force"]), AxesFidelity.from_json(d["angular_rate"]),
                   None if d["perceived"] is None else CueFidelity.from_json(d["perceived"]),
                   FidelityThresholds.from_json(d["thresholds"]), FidelitySummary.from_json(d["summary"]))


# --- the cue cost (core/cue_cost.py, docs/fidelity.md) ---------------------------------------

@dataclass(frozen=True)
class CostReport(_Part):
    """The cue cost per second of drive: in total and per term (f_x, f_y, f_z (z − g), w_x, w_y,
    w_z, false_rotation), over `samples` samples."""
    per_second: float | None
    per_cue: dict[str, float | None]
    samples: int

    @classmethod
    def from_json(cls, d: dict) -> CostReport:
        """From report.json's cost."""
        return cls(d["per_second"], dict(d["per_cue"]), d["samples"])


# --- optimal cueing (docs/optimal.md) ------------------------------------------------------

@dataclass(frozen=True)
class SolverInfo(_Part):
    """What the optimal cueing's solver did (core/optimal.py OptimalInfo.as_dict)."""
    solver: str
    status: str
    windows: int
    qp_solves: int
    linearisations_max: int
    tightenings: int
    fallbacks: int
    fine_gain_min: float | None
    qp_statuses: dict[str, int]

    @classmethod
    def from_json(cls, d: dict) -> SolverInfo:
        """From report.json's optimal block."""
        return cls(**{**d, "qp_statuses": dict(d["qp_statuses"])})


@dataclass(frozen=True)
class LegAcceleration(_Part):
    """The legs' acceleration, from their velocity's change between samples (the platform starts at
    rest): the largest [m/s²] and when [s], the geometry's max_acceleration [m/s²] (which only
    `mca map generate` uses, as the stopping deceleration; not a violation), and the samples at
    which some leg's exceeds it."""
    max_mps2: float
    max_time_s: float | None
    limit_mps2: float
    samples_over: int


@dataclass(frozen=True)
class AdaptiveInfo(_Part):
    """An adaptive run's high-level mode (latch, release or restore; docs/algorithm.md), the
    number of stretches over which its scale factor rose again (0 in latch mode), and the applied
    scale factor at the last sample (None in a report written before it was recorded)."""
    mode: str
    scale_rises: int
    scale_last: float | None = None


# --- model-predictive cueing (docs/mpc.md) ------------------------------------------------

@dataclass(frozen=True)
class MpcReport(_Part):
    """What the model-predictive cueing did (core/mpc.py MpcInfo.as_dict): its settings, the
    preview, the steps and fallbacks, the step time [ms] and the real-time factor (drive
    duration ÷ the controller's wall time)."""
    solver: str
    controller_rate_hz: float
    horizon_s: float
    intervals: int
    preview_s: float
    preview_error_mps2_per_s: float
    seed: int
    steps: int
    fallbacks: int
    qp_statuses: dict[str, int]
    step_time_ms: dict[str, float]
    real_time_factor: float | None
    hf_channel: bool = False      # the high-frequency channel on top of the plan (docs/mpc.md)
    hf_clipped_samples: int = 0   # the high-frequency channel's clipped output samples (0 when off)
    hf_dropped_steps: int = 0     # steps whose channel output the exact check refused

    @classmethod
    def from_json(cls, d: dict) -> MpcReport:
        return cls(**{**d, "qp_statuses": dict(d["qp_statuses"]), "step_time_ms": dict(d["step_time_ms"])})


# --- the report ----------------------------------------------------------------------------

@dataclass(frozen=True)
class ReplayReport(_Part):
    """One replay's report (report.json; keys in docs/conventions.md).

    `max_excursion*` are normalised excursions |e| (1 = the stroke limit); `critical_actuator`
    is 1..6; `scale_final`, `filter_factor_final` the factors the high-level unit holds at the end
    (its targets: the latched ones in latch mode; the applied factor follows them), `scale_min`
    the smallest scale factor during the drive; `cost` the cue cost (None only in a report
    written before it existed); `optimal` only for the optimal cueing."""
    algorithm: str
    inputs: dict[str, str]
    notes: tuple[str, ...]
    rate_hz: float
    samples: int
    duration_s: float
    violations: Violations
    max_excursion: float | None
    max_excursion_per_actuator: tuple[float | None, ...]
    critical_actuator: int
    scale_final: float | None
    filter_factor_final: float | None
    scale_min: float | None
    fidelity: Fidelity
    cost: CostReport | None = field(default=None, metadata={"omit_if_none": True})
    optimal: SolverInfo | None = field(default=None, metadata={"omit_if_none": True})
    mpc: MpcReport | None = field(default=None, metadata={"omit_if_none": True})
    # adaptive runs on a map with path limits: {limit that acted: samples it acted on}
    # (analysis/path_limits.py); empty when none did
    path_limits_acted: dict[str, int] | None = field(default=None, metadata={"omit_if_none": True})
    adaptive: AdaptiveInfo | None = field(default=None, metadata={"omit_if_none": True})
    # None only in a report written before it was recorded
    leg_acceleration: LegAcceleration | None = field(default=None, metadata={"omit_if_none": True})

    @property
    def violated(self) -> bool:
        """Some sample left a length or velocity limit."""
        return self.violations.violated

    @classmethod
    def from_json(cls, d: dict) -> ReplayReport:
        """A report from report.json's content (json.load of the file)."""
        return cls(d["algorithm"], dict(d["inputs"]), tuple(d["notes"]), d["rate_hz"], d["samples"],
                   d["duration_s"], Violations.from_json(d["violations"]), d["max_excursion"],
                   tuple(d["max_excursion_per_actuator"]), d["critical_actuator"], d["scale_final"],
                   d["filter_factor_final"], d["scale_min"], Fidelity.from_json(d["fidelity"]),
                   CostReport.from_json(d["cost"]) if d.get("cost") is not None else None,
                   SolverInfo.from_json(d["optimal"]) if d.get("optimal") is not None else None,
                   MpcReport.from_json(d["mpc"]) if d.get("mpc") is not None else None,
                   dict(d["path_limits_acted"]) if d.get("path_limits_acted") is not None else None,
                   AdaptiveInfo(**d["adaptive"]) if d.get("adaptive") is not None else None,
                   LegAcceleration(**d["leg_acceleration"]) if d.get("leg_acceleration") is not None else None)

    def to_pandas(self):
        """The report's numbers as a one-row pandas DataFrame (so that reports concatenate).

        One column per number of `to_json()` (booleans and strings left out: `algorithm` is
        the index), named by its path with dots: "violations.length.samples",
        "fidelity.specific_force.x.rmse", "fidelity.thresholds.physical.angular_rate.z". List
        items are numbered from 1, like the actuators: "max_excursion_per_actuator.1",
        "violations.velocity.per_actuator.6.max_overshoot_mps". Units are those of the JSON
        keys; a null (a non-finite number) is NaN."""
        import pandas as pd

        flat: dict[str, float | int] = {}
        _numbers(self.to_json(), "", flat)
        return pd.DataFrame([flat], index=pd.Index([self.algorithm], name="algorithm"))


def _numbers(value, path: str, out: dict) -> None:
    """Every number under `value` into out[dotted path] (None → NaN where a number belongs)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _numbers(v, f"{path}.{k}" if path else k, out)
    elif isinstance(value, list):
        for i, v in enumerate(value, start=1):
            _numbers(v, f"{path}.{i}", out)
    elif value is None:
        out[path] = float("nan")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        out[path] = value
