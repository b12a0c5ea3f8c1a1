"""Input profiles: how a foreign drive log maps onto the default drive form (docs/conventions.md).

A profile is a YAML file (see docs/input-profiles.md) that names, for one kind of log, the
CSV layout, the time column and its unit, and for each vehicle-frame channel (ax, ay, az,
wx, wy, wz) the source column, its unit and its sign. Gravity can be removed and a tilted
mount levelled. Loading validates everything once into the frozen objects below; the
reading pipeline applies them (``io.log.DriveLog``: the mapping in ``io.mapping``, the frames
in ``io.frames``).
"""

from __future__ import annotations

import codecs
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mca_cli.conventions import G
from mca_cli.errors import InputError
from mca_cli.config.yamlio import Keys, read_config, shown

AXES = ("x", "y", "z")

# Unit name -> factor to SI, per kind of quantity. Names are matched exactly.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
ACCEL_UNITS = {"m/s^2": 1.0, "m/s²": 1.0, "m/s2": 1.0, "g": G, "G": G}
GYRO_UNITS = {"rad/s": 1.0, "deg/s": np.pi / 180.0, "°/s": np.pi / 180.0}
# Units of a column that is differentiated to give the channel (``differentiate: true``).
ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180.0, "°": np.pi / 180.0}
SPEED_UNITS = {"m/s": 1.0, "km/h": 1.0 / 3.6, "mph": 0.44704}
LEVEL_METHODS = ("none", "mean_gravity")
FRAMES = ("vehicle", "earth")
HEADING_CONVENTIONS = ("yaw", "compass")
GROUPS = ("accel", "gyro", "speed", "orientation")   # what `files` may place in a file of its own


@dataclass(frozen=True)
class CsvLayout:
    """Where the names row and the data are, and how cells are separated.

    header_line : 1-based line number of the column-names row.
    skip_lines : further 1-based line numbers to skip (e.g. a units row); blank lines are
        always skipped.
    decimal : the decimal mark of the numbers ('.' or ',').
    """

    header_line: int = 1
    skip_lines: tuple[int, ...] = ()
    delimiter: str = ","
    quotechar: str = '"'
    encoding: str = "utf-8"
    decimal: str = "."


@dataclass(frozen=True)
class TimeSpec:
    """The time stamps of a file: column, unit (or a date-time format), scale and offset.

    factor : stamp -> s (the unit's factor times `scale`); fmt : None for numbers, 'iso' or
    a strptime pattern for date-time text (then unit and scale do not apply)."""

    column: str = "time"
    unit: str = "s"
    factor: float = 1.0          # unit -> s
    offset: float | None = None  # None: subtract the first stamp; else this value [column unit]
    fmt: str | None = None
    scale: float = 1.0


@dataclass(frozen=True)
class ChannelSpec:
    """One vehicle-frame channel: value = sign · scale · factor · column (or its time derivative).

    file : the `files` group the column is read from (None: the log itself)."""

    column: str
    unit: str
    factor: float              # unit -> SI
    sign: float = 1.0
    scale: float = 1.0
    differentiate: bool = False
    key: str = ""              # YAML key, e.g. 'gyro.z', for messages
    file: str | None = None

    @property
    def gain(self) -> float:
        """The factor a source value is multiplied by: sign × scale × unit factor to SI."""
        return self.sign * self.scale * self.factor

    @property
    def source(self) -> tuple[str | None, str]:
        """(file group or None for the log itself, column) the channel is read from."""
        return (self.file, self.column)


@dataclass(frozen=True)
class FileSpec:
    """A source file of its own for one channel group (`files.<group>`), relative to the log."""

    group: str
    name: str
    time: TimeSpec


@dataclass(frozen=True)
class Orientation:
    """Earth-frame input: the vehicle's attitude, from a heading or a quaternion (vehicle -> earth).

    heading : the yaw column (ISO 8855: counter-clockwise about +z from the earth x axis) or a
    compass heading (clockwise from north, the earth frame x east, y north); quaternion : the
    (w, x, y, z) columns, scalar first."""

    heading: ChannelSpec | None = None
    convention: str = "yaw"
    quaternion: tuple[ChannelSpec, ...] = ()

    def specs(self) -> tuple[ChannelSpec, ...]:
        """The orientation's channels: the heading, or the four quaternion columns."""
        return ((self.heading,) if self.heading else ()) + self.quaternion


@dataclass(frozen=True)
class InputProfile:
    """A validated input profile. ``accel``/``gyro`` hold one ChannelSpec or None per axis x, y, z.

    mount_rad : (roll, pitch, yaw) [rad] of the logger in the vehicle (sensor -> vehicle
    rotation Rz(yaw)·Ry(pitch)·Rx(roll)); frame : 'vehicle' (the axes map onto the vehicle's)
    or 'earth' (rotated into the vehicle frame by `orientation`); lowpass_hz : the input
    low-pass corner of the accel and gyro groups (None: none)."""

    name: str
    source: str                                   # the profile file, for messages
    description: str = ""
    csv: CsvLayout = field(default_factory=CsvLayout)
    time: TimeSpec = field(default_factory=TimeSpec)
    accel: tuple[ChannelSpec | None, ...] = (None, None, None)
    gyro: tuple[ChannelSpec | None, ...] = (None, None, None)
    gravity_included: bool = False
    level: str = "none"
    speed: ChannelSpec | None = None
    files: tuple[FileSpec, ...] = ()
    mount_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: str = "vehicle"
    orientation: Orientation | None = None
    lowpass_hz: tuple[float | None, float | None] = (None, None)
    lowpass_order: int = 2

    def specs(self) -> tuple[ChannelSpec, ...]:
        """Every channel the profile reads (accel, gyro, speed, orientation)."""
        out = [s for s in (*self.accel, *self.gyro, self.speed) if s is not None]
        return tuple(out) + (self.orientation.specs() if self.orientation else ())

    def columns(self, file: str | None = None) -> dict[str, str]:
        """Source column of one file -> the profile key that uses it (time first)."""
        fs = next((f for f in self.files if f.group == file), None)
        used = {(fs.time if fs else self.time).column: "time.column"}
        for spec in self.specs():
            if spec.file == file:
                used.setdefault(spec.column, spec.key)
        return used


def shipped_profiles() -> dict[str, Path]:
    """The shipped profiles (configs/profiles/) by name: the file's stem."""
    from mca_cli.config.defaults import shipped_dir

    return {p.stem: p for p in sorted(shipped_dir("configs").joinpath("profiles").glob("*.yaml"))}


def profile_file(profile, base: Path | None = None) -> Path:
    """The file a --profile value (or a drive list's `profile`, relative to `base`) names: a path,
    or the bare name of a shipped profile (`krp_kart_essay`) where nothing but a folder of that
    name is there (a FIFO or a device stays itself, to be refused as such), so that the shipped
    ones need no install path."""
    path = Path(profile)
    where = base / path if base is not None else path
    if (where.exists() and not where.is_dir()) or len(path.parts) != 1 or path.suffix:
        return where
    shipped = shipped_profiles()
    if path.name in shipped:
        return shipped[path.name]
    raise InputError(str(where), None, "file not found, nor the name of a shipped profile ("
                     + ", ".join(shipped) + ")")


def as_profile(profile) -> InputProfile | None:
    """A profile path or shipped name loaded (None and loaded profiles pass through)."""
    if profile is None or isinstance(profile, InputProfile):
        return profile
    return load_profile(profile_file(profile))


def load_profile(path) -> InputProfile:
    """Read and validate a profile YAML file; InputError naming file and key on any problem."""
    path = Path(path)
    src = str(path)
    keys = Keys(read_config(path, "input profile"), src)
    name = keys.text("name", path.stem)
    description = keys.raw("description", "")
    if not isinstance(description, str):
        raise keys.error("description", f"expected a string, got {shown(description)}")

    csv = _csv_layout(keys.section("csv", {}))
    time = _time_spec(keys.section("time", {}))
    files = _files(keys.section("files", {}), time)
    placed = {f.group for f in files}

    def file_of(group):
        return group if group in placed else None

    acc = keys.section("accel", {})
    acc_unit = _unit(acc, "unit", ACCEL_UNITS, "m/s^2")
    gravity = acc.boolean("gravity_included", False)
    level = acc.choice("level", LEVEL_METHODS, "none")
    acc_lp = _lowpass(acc)
    accel = tuple(_channel(acc, axis, acc_unit, ACCEL_UNITS, SPEED_UNITS, file_of("accel")) for axis in AXES)
    acc.reject_unknown()

    gyr = keys.section("gyro", {})
    gyro_unit = _unit(gyr, "unit", GYRO_UNITS, "rad/s")
    gyro_lp = _lowpass(gyr)
    gyro = tuple(_channel(gyr, axis, gyro_unit, GYRO_UNITS, ANGLE_UNITS, file_of("gyro")) for axis in AXES)
    gyr.reject_unknown()

    speed = None
    if keys.has("speed"):
        sp = keys.section("speed")
        speed = _channel_mapping(sp, "speed", _unit(sp, "unit", SPEED_UNITS, "m/s"), SPEED_UNITS, file_of("speed"))

    mount = (0.0, 0.0, 0.0)
    if keys.has("mount"):
        m = keys.section("mount")
        mount = tuple(float(np.radians(m.number(k, 0.0))) for k in ("roll_deg", "pitch_deg", "yaw_deg"))
        m.reject_unknown()
    frame = keys.choice("frame", FRAMES, "vehicle")
    orientation = _orientation(keys.section("orientation"), file_of("orientation")) if keys.has("orientation") else None
    keys.reject_unknown()

    if not any(s is not None for s in (*accel, *gyro)):
        raise InputError(src, None, "maps no channel: every vehicle channel would be 0 (expected at least "
                         "one of accel.x, accel.y, accel.z, gyro.x, gyro.y, gyro.z naming a column; a profile names "
                         "every channel it reads: start from a copy of configs/profiles/default.yaml)")
    _one_column_per_axis(keys, (*accel, *gyro), {f.group: f.name for f in files})
    if frame == "earth" and orientation is None:
        raise keys.error("frame", "frame: earth needs an 'orientation' section (a heading column or quaternion "
                         "columns) to rotate the input into the vehicle frame")
    if orientation is not None and frame != "earth":
        raise keys.error("orientation", "orientation is used with frame: earth only (set frame: earth)")
    for f in files:
        if f.group == "speed" and speed is None or f.group == "orientation" and orientation is None or \
                f.group == "accel" and not any(accel) or f.group == "gyro" and not any(gyro):
            raise keys.error(f"files.{f.group}", f"names a file for '{f.group}', but the profile maps no "
                             f"{f.group} channel")
    if level == "mean_gravity":
        if not gravity:
            raise acc.error("level", "levelling by the mean gravity direction needs "
                            "gravity_included: true (the gravity vector is what it measures)")
        if any(spec is None or spec.differentiate for spec in accel):
            raise acc.error("level", "levelling needs all three accelerometer axes x, y, z as columns")
        if frame == "earth":
            raise acc.error("level", "levelling does not apply to earth-frame input (its z is already up)")
    if gravity and (accel[2] is None or accel[2].differentiate):
        raise acc.error("z", "gravity_included: true needs the vertical accelerometer column "
                        "(gravity is removed along it)")
    return InputProfile(name=name, source=src, description=description, csv=csv, time=time,
                        accel=accel, gyro=gyro, gravity_included=gravity, level=level, speed=speed,
                        files=files, mount_rad=mount, frame=frame, orientation=orientation,
                        lowpass_hz=(acc_lp, gyro_lp))


# Below this corner an input low-pass removes the motion cues themselves (a tilt's sustained
# cue builds over seconds); it is for vibration, some hertz and up. Far below it the filter's
# design is singular besides.
MIN_LOWPASS_HZ = 0.1


def _lowpass(k: Keys) -> float | None:
    if not k.has("lowpass_hz"):
        return None
    hz = k.number("lowpass_hz", positive=True)
    if hz < MIN_LOWPASS_HZ:
        raise k.error("lowpass_hz", f"{hz:g} Hz would remove the motion itself (expected a corner of at least "
                      f"{MIN_LOWPASS_HZ:g} Hz: the low-pass is for vibration, some hertz and up)")
    return hz


def _files(k: Keys, time: TimeSpec) -> tuple[FileSpec, ...]:
    out = []
    for group in list(k.data):
        if group not in GROUPS:
            continue
        value = k.raw(group)
        if isinstance(value, str) and value.strip():
            out.append(FileSpec(group, value.strip(), time))
            continue
        if not isinstance(value, dict):
            raise k.error(group, f"expected a file name or a mapping with 'file' (and 'time'), got {shown(value)}")
        f = k.section(group)
        fname = _column_name(f, "file")
        t = _time_spec(f.section("time"), time) if f.has("time") else time
        f.reject_unknown()
        out.append(FileSpec(group, fname, t))
    k.reject_unknown(GROUPS)
    return tuple(out)


def _orientation(k: Keys, file: str | None) -> Orientation:
    heading = quat = None
    if k.has("heading"):
        unit = _unit(k, "unit", ANGLE_UNITS, "deg")
        heading = _channel(k, "heading", unit, ANGLE_UNITS, ANGLE_UNITS, file)
    convention = k.choice("convention", HEADING_CONVENTIONS, "yaw")
    if k.has("quaternion"):
        names = k.raw("quaternion")
        if not (isinstance(names, list) and len(names) == 4 and all(isinstance(n, str) and n.strip() for n in names)):
            raise k.error("quaternion", f"expected a list of 4 column names [w, x, y, z], got {shown(names)}")
        quat = tuple(ChannelSpec(n.strip(), "-", 1.0, 1.0, 1.0, False, f"{k.prefix}quaternion[{i}]", file)
                     for i, n in enumerate(names))
    k.reject_unknown()
    if (heading is None) == (quat is None):
        raise k.error("heading", "expected exactly one of 'heading' (a column) or 'quaternion' (4 columns)")
    return Orientation(heading, convention, quat or ())


def _csv_layout(k: Keys) -> CsvLayout:
    header = k.raw("header_line", 1)
    if isinstance(header, bool) or not isinstance(header, int) or header < 1:
        raise k.error("header_line", f"expected a line number >= 1, got {shown(header)}")
    skip = k.raw("skip_lines", [])
    if isinstance(skip, int) and not isinstance(skip, bool):
        skip = [skip]
    if not isinstance(skip, list) or not all(isinstance(s, int) and not isinstance(s, bool)
                                             and s > header for s in skip):
        raise k.error("skip_lines", f"expected a list of line numbers after the header line "
                      f"{header}, got {shown(skip)}")
    delimiter = k.raw("delimiter", ",")
    if delimiter == "\\t":
        delimiter = "\t"
    if not isinstance(delimiter, str) or len(delimiter) != 1:
        raise k.error("delimiter", f"expected one character such as ',' ';' or '\\t', got {shown(delimiter)}")
    quote = k.raw("quotechar", '"')
    if not isinstance(quote, str) or len(quote) != 1:
        raise k.error("quotechar", f"expected one character, got {shown(quote)}")
    encoding = k.text("encoding", "utf-8")
    try:
        "".encode(encoding)
    except LookupError:
        raise k.error("encoding", f"unknown text encoding {shown(encoding)} (expected e.g. utf-8, latin-1)") from None
    try:   # what the reader does with it: a codec of domain names (idna) or bytes (hex) is no file's
        codecs.getincrementaldecoder(encoding)(errors="surrogateescape").decode("t,ax\n".encode(encoding), final=True)
    except (UnicodeError, LookupError, TypeError, ValueError):
        raise k.error("encoding", f"{shown(encoding)} is not a text encoding of files (expected e.g. utf-8, "
                      "latin-1, utf-16)") from None
    decimal = k.raw("decimal", ".")
    if decimal not in (".", ","):
        raise k.error("decimal", f"expected '.' or ',', got {shown(decimal)}")
    if decimal == "," and delimiter == ",":
        raise k.error("decimal", "a decimal comma needs another csv.delimiter than ',' (e.g. ';')")
    k.reject_unknown()
    return CsvLayout(header, tuple(sorted(set(skip))), delimiter, quote, encoding, decimal)


def _time_spec(k: Keys, base: TimeSpec | None = None) -> TimeSpec:
    """`time` (or a file's own `time`, whose missing keys come from `base`)."""
    base = base or TimeSpec()
    column = _column_name(k, "column", base.column)
    unit = _unit(k, "unit", TIME_UNITS, base.unit)
    scale = k.number("scale", base.scale, positive=True)
    fmt = k.raw("format", base.fmt)
    if fmt is not None and not (isinstance(fmt, str) and fmt.strip()):
        raise k.error("format", f"expected 'iso' or a strptime pattern such as '%Y-%m-%d %H:%M:%S.%f', got {shown(fmt)}")
    if isinstance(fmt, str) and fmt != "iso" and "%" not in fmt:
        raise k.error("format", f"expected 'iso' or a strptime pattern with % fields, got {shown(fmt)}")
    offset = k.raw("offset", "first" if base.offset is None else base.offset)
    if offset == "first":
        offset_value = None
    elif isinstance(offset, (int, float)) and not isinstance(offset, bool) and np.isfinite(float(offset)):
        if fmt is not None:
            raise k.error("offset", f"expected 'first' with time.format (date-time stamps: the drive starts at "
                          f"its first one), got {shown(offset)}")
        offset_value = float(offset)
    else:
        raise k.error("offset", f"expected 'first' or a number in {unit}, got {shown(offset)}")
    k.reject_unknown()
    return TimeSpec(column, unit, TIME_UNITS[unit] * scale, offset_value, fmt, scale)


def _column_name(k: Keys, key: str, default: Any = ...) -> str:
    value = k.raw(key, default)
    if not isinstance(value, str) or not value.strip():
        raise k.error(key, f"expected a column name, got {shown(value)}")
    return value.strip()


def _unit(k: Keys, key: str, table: dict[str, float], default: str) -> str:
    unit = k.raw(key, default)
    if not isinstance(unit, str) or unit not in table:
        raise k.error(key, f"unknown unit {shown(unit)} (expected one of {', '.join(table)})")
    return unit


def _one_column_per_axis(keys: Keys, specs, file_names: dict[str, str]) -> None:
    """Two axes of the vehicle (accel and gyro) read from one column of one file is a slip of the
    mapping: one of them would carry the other's signal (the copy of a line left unedited).
    file_names: each group's file (`files:`), so that two groups placed in one file are one."""
    seen: dict[tuple[str, str | None], str] = {}
    for spec in specs:
        if spec is None:
            continue
        file = file_names.get(spec.file, spec.file) if spec.file is not None else None
        first = seen.setdefault((spec.column, file), spec.key)
        if first != spec.key:
            raise keys.error(spec.key, f"names column '{spec.column}', as {first} does: each axis needs a column "
                             "of its own (leave an axis out, or null, where the log has none)")


def _channel(group: Keys, axis: str, group_unit: str, units: dict[str, float],
             derivative_units: dict[str, float], file: str | None = None) -> ChannelSpec | None:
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
            raise group.error(axis, f"expected a column name, optionally with a leading '-', got {shown(value)}")
        return ChannelSpec(name, group_unit, units[group_unit], sign, 1.0, False, key, file)
    if not isinstance(value, dict):
        raise group.error(axis, f"expected a column name or a mapping with 'column', got {shown(value)}")
    return _channel_mapping(group.section(axis), key, group_unit, units, file, derivative_units)


def _channel_mapping(c: Keys, key: str, group_unit: str, units: dict[str, float], file: str | None,
                     derivative_units: dict[str, float] | None = None) -> ChannelSpec:
    column = _column_name(c, "column")
    sign = c.raw("sign", 1)
    if sign not in (1, -1) or isinstance(sign, bool):
        raise c.error("sign", f"expected 1 or -1, got {shown(sign)}")
    scale = c.number("scale", 1.0, positive=True)
    differentiate = c.boolean("differentiate", False) if derivative_units is not None else False
    table = derivative_units if differentiate else units
    # A differentiated column has a unit of its own kind (deg, km/h...): no default for it.
    unit = _unit(c, "unit", table, ... if differentiate else group_unit)
    c.reject_unknown()
    return ChannelSpec(column, unit, table[unit], float(sign), scale, differentiate, key, file)
