"""Input profiles: how a foreign drive log maps onto the default drive form (DESIGN §2).

A profile is a YAML file (see docs/input-profiles.md) that names, for one kind of log, the
CSV layout, the time column and its unit, and for each vehicle-frame channel (ax, ay, az,
wx, wy, wz) the source column, its unit and its sign. Gravity can be removed and a tilted
mount levelled. Loading validates everything once into the frozen objects below; applying
a profile (``vehicle_channels``) is pure array work and is called by ``drive.read_drive``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mca_cli.conventions import G
from mca_cli.errors import InputError
from mca_cli.config.yamlio import Keys, read_yaml_mapping

AXES = ("x", "y", "z")
ACCEL_NAMES = ("ax", "ay", "az")
GYRO_NAMES = ("wx", "wy", "wz")

# Unit name -> factor to SI, per kind of quantity. Names are matched exactly.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
ACCEL_UNITS = {"m/s^2": 1.0, "m/s²": 1.0, "m/s2": 1.0, "g": G, "G": G}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0, "°/s": np.pi / 180.0}
# Units of a column that is differentiated to give the channel (``differentiate: true``).
ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180.0, "°": np.pi / 180.0}
SPEED_UNITS = {"m/s": 1.0, "km/h": 1.0 / 3.6}
LEVEL_METHODS = ("none", "mean_gravity")


@dataclass(frozen=True)
class CsvLayout:
    """Where the names row and the data are, and how cells are separated.

    header_line : 1-based line number of the column-names row.
    skip_lines : further 1-based line numbers to skip (e.g. a units row); blank lines are
        always skipped.
    """

    header_line: int = 1
    skip_lines: tuple[int, ...] = ()
    delimiter: str = ","
    quotechar: str = '"'
    encoding: str = "utf-8"


@dataclass(frozen=True)
class TimeSpec:
    column: str = "time"
    unit: str = "s"
    factor: float = 1.0          # unit -> s
    offset: float | None = None  # None: subtract the first stamp; else this value [column unit]


@dataclass(frozen=True)
class ChannelSpec:
    """One vehicle-frame channel: value = sign · scale · factor · column (or its time derivative)."""

    column: str
    unit: str
    factor: float              # unit -> SI
    sign: float = 1.0
    scale: float = 1.0
    differentiate: bool = False
    key: str = ""              # YAML key, e.g. 'gyro.z', for messages

    @property
    def gain(self) -> float:
        return self.sign * self.scale * self.factor


@dataclass(frozen=True)
class InputProfile:
    """A validated input profile. ``accel``/``gyro`` hold one ChannelSpec or None per axis x, y, z."""

    name: str
    source: str                                   # the profile file, for messages
    description: str = ""
    csv: CsvLayout = field(default_factory=CsvLayout)
    time: TimeSpec = field(default_factory=TimeSpec)
    accel: tuple[ChannelSpec | None, ...] = (None, None, None)
    gyro: tuple[ChannelSpec | None, ...] = (None, None, None)
    gravity_included: bool = False
    level: str = "none"

    def columns(self) -> dict[str, str]:
        """Source column -> the profile key that uses it (time first)."""
        used = {self.time.column: "time.column"}
        for spec in (*self.accel, *self.gyro):
            if spec is not None:
                used.setdefault(spec.column, spec.key)
        return used


def load_profile(path) -> InputProfile:
    """Read and validate a profile YAML file; InputError naming file and key on any problem."""
    path = Path(path)
    src = str(path)
    keys = Keys(read_yaml_mapping(path), src)
    name = keys.text("name", path.stem)
    description = keys.raw("description", "")
    if not isinstance(description, str):
        raise keys.error("description", f"expected a string, got {description!r}")

    csv = _csv_layout(keys.section("csv", {}))
    time = _time_spec(keys.section("time", {}))

    acc = keys.section("accel", {})
    acc_unit = _unit(acc, "unit", ACCEL_UNITS, "m/s^2")
    gravity = acc.boolean("gravity_included", False)
    level = acc.choice("level", LEVEL_METHODS, "none")
    accel = tuple(_channel(acc, axis, acc_unit, ACCEL_UNITS, SPEED_UNITS) for axis in AXES)
    acc.reject_unknown()

    gyr = keys.section("gyro", {})
    gyro_unit = _unit(gyr, "unit", GYRO_UNITS, "rad/s")
    gyro = tuple(_channel(gyr, axis, gyro_unit, GYRO_UNITS, ANGLE_UNITS) for axis in AXES)
    gyr.reject_unknown()
    keys.reject_unknown()

    if level == "mean_gravity":
        if not gravity:
            raise acc.error("level", "levelling by the mean gravity direction needs "
                            "gravity_included: true (the gravity vector is what it measures)")
        if any(spec is None or spec.differentiate for spec in accel):
            raise acc.error("level", "levelling needs all three accelerometer axes x, y, z as columns")
    if gravity and (accel[2] is None or accel[2].differentiate):
        raise acc.error("z", "gravity_included: true needs the vertical accelerometer column "
                        "(gravity is removed along it)")
    return InputProfile(name=name, source=src, description=description, csv=csv, time=time,
                        accel=accel, gyro=gyro, gravity_included=gravity, level=level)


def _csv_layout(k: Keys) -> CsvLayout:
    header = k.raw("header_line", 1)
    if isinstance(header, bool) or not isinstance(header, int) or header < 1:
        raise k.error("header_line", f"expected a line number >= 1, got {header!r}")
    skip = k.raw("skip_lines", [])
    if isinstance(skip, int) and not isinstance(skip, bool):
        skip = [skip]
    if not isinstance(skip, list) or not all(isinstance(s, int) and not isinstance(s, bool)
                                             and s > header for s in skip):
        raise k.error("skip_lines", f"expected a list of line numbers after the header line "
                      f"{header}, got {skip!r}")
    delimiter = k.raw("delimiter", ",")
    if delimiter == "\\t":
        delimiter = "\t"
    if not isinstance(delimiter, str) or len(delimiter) != 1:
        raise k.error("delimiter", f"expected one character such as ',' ';' or '\\t', got {delimiter!r}")
    quote = k.raw("quotechar", '"')
    if not isinstance(quote, str) or len(quote) != 1:
        raise k.error("quotechar", f"expected one character, got {quote!r}")
    encoding = k.text("encoding", "utf-8")
    try:
        "".encode(encoding)
    except LookupError:
        raise k.error("encoding", f"unknown text encoding {encoding!r} (expected e.g. utf-8, latin-1)") from None
    k.reject_unknown()
    return CsvLayout(header, tuple(sorted(set(skip))), delimiter, quote, encoding)


def _time_spec(k: Keys) -> TimeSpec:
    column = _column_name(k, "column", "time")
    unit = _unit(k, "unit", TIME_UNITS, "s")
    offset = k.raw("offset", "first")
    if offset == "first":
        offset_value = None
    elif isinstance(offset, (int, float)) and not isinstance(offset, bool) and np.isfinite(offset):
        offset_value = float(offset)
    else:
        raise k.error("offset", f"expected 'first' or a number in {unit}, got {offset!r}")
    k.reject_unknown()
    return TimeSpec(column, unit, TIME_UNITS[unit], offset_value)


def _column_name(k: Keys, key: str, default: Any = ...) -> str:
    value = k.raw(key, default)
    if not isinstance(value, str) or not value.strip():
        raise k.error(key, f"expected a column name, got {value!r}")
    return value.strip()


def _unit(k: Keys, key: str, table: dict[str, float], default: str) -> str:
    unit = k.raw(key, default)
    if unit not in table:
        raise k.error(key, f"unknown unit {unit!r} (expected one of {', '.join(table)})")
    return unit


def _channel(group: Keys, axis: str, group_unit: str, units: dict[str, float],
             derivative_units: dict[str, float]) -> ChannelSpec | None:
    """One axis of 'accel' or 'gyro': absent/null, '[-]column', or a mapping."""
    key = f"{group.prefix}{axis}"
    value = group.raw(axis, None)
    if value is None:
        return None
    if isinstance(value, str):
        name = value.strip()
        sign = 1.0
        if name.startswith("-"):
            sign, name = -1.0, name[1:].strip()
        elif name.startswith("+"):
            name = name[1:].strip()
        if not name:
            raise group.error(axis, f"expected a column name, optionally with a leading '-', got {value!r}")
        return ChannelSpec(name, group_unit, units[group_unit], sign, 1.0, False, key)
    if not isinstance(value, dict):
        raise group.error(axis, f"expected a column name or a mapping with 'column', got {value!r}")
    c = group.section(axis)
    column = _column_name(c, "column")
    sign = c.raw("sign", 1)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise c.error("sign", f"expected 1 or -1, got {sign!r}")
    scale = c.number("scale", 1.0, positive=True)
    differentiate = c.boolean("differentiate", False)
    table = derivative_units if differentiate else units
    # A differentiated column has a unit of its own kind (deg, km/h...): no default for it.
    unit = _unit(c, "unit", table, ... if differentiate else group_unit)
    c.reject_unknown()
    return ChannelSpec(column, unit, table[unit], float(sign), scale, differentiate, key)


# --- applying a profile -------------------------------------------------------------------

def vehicle_channels(profile: InputProfile, time_s: np.ndarray, columns: dict[str, np.ndarray],
                     drive_source: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Map validated source columns onto (accel (n, 3) [m/s², gravity excluded], omega (n, 3) [rad/s]).

    time_s : (n,) [s] strictly increasing; columns : source column -> (n,) float values in
    the file's units. Returns accel, omega and processing notes.
    """
    n = time_s.size
    notes: list[str] = []
    accel = np.zeros((n, 3))
    omega = np.zeros((n, 3))
    for out, specs, names in ((accel, profile.accel, ACCEL_NAMES), (omega, profile.gyro, GYRO_NAMES)):
        for i, spec in enumerate(specs):
            if spec is None:
                continue
            values = columns[spec.column] * spec.gain
            if spec.differentiate:
                if spec.unit in ANGLE_UNITS:
                    values = np.unwrap(values)
                values = np.gradient(values, time_s)
                notes.append(f"{names[i]} = {'-' if spec.sign < 0 else ''}d/dt of column "
                             f"'{spec.column}' [{spec.unit}] (central differences)")
            out[:, i] = values
    missing = [name for specs, group in ((profile.accel, ACCEL_NAMES), (profile.gyro, GYRO_NAMES))
               for name, spec in zip(group, specs) if spec is None]
    if missing:
        notes.append(f"no {', '.join(missing)} channel in the log: set to 0")

    if profile.level == "mean_gravity":
        rot, angle_deg, mean_f = levelling_rotation(accel)
        accel = accel @ rot.T
        omega = omega @ rot.T
        notes.append(f"levelled by the mean gravity direction: rotated {angle_deg:.2f} deg so the mean "
                     f"specific force ({mean_f[0]:.3f}, {mean_f[1]:.3f}, {mean_f[2]:.3f}) m/s² points "
                     f"along +z (assumes the drive's mean longitudinal and lateral acceleration are "
                     f"near zero; mount yaw cannot be corrected this way)")
    if profile.gravity_included:
        mean_up = float(np.mean(accel[:, 2]))
        if mean_up < 0.5 * G:
            raise InputError(drive_source, f"column '{profile.accel[2].column}' ({profile.accel[2].key})",
                             f"with gravity included the mean vertical specific force after mapping is "
                             f"{mean_up:.2f} m/s²; expected about +{G:.2f} along +z (up): check the "
                             f"sign of {profile.accel[2].key} in profile {profile.source}")
        accel[:, 2] -= G
        notes.append(f"gravity removed: g = {G} m/s² subtracted from az (mean vertical specific "
                     f"force was {mean_up:.3f} m/s², so az keeps a mean of {mean_up - G:+.3f} m/s²)")
    return accel, omega, notes


def levelling_rotation(specific_force: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The smallest rotation taking the mean of specific_force (n, 3) onto +z.

    Returns (R (3, 3) with R @ mean ∥ +z, rotation angle [deg], the mean (3,) [m/s²]).
    """
    mean_f = specific_force.mean(axis=0)
    u = mean_f / np.linalg.norm(mean_f)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    s, c = np.linalg.norm(axis), float(np.dot(u, z))
    if s < 1e-12:
        if c > 0:
            return np.eye(3), 0.0, mean_f
        return np.diag([1.0, -1.0, -1.0]), 180.0, mean_f
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + s * kx + (1 - c) * (kx @ kx)  # Rodrigues
    return rot, float(np.degrees(np.arctan2(s, c))), mean_f
