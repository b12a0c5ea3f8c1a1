"""Reading YAML config files into plain mappings, with errors that name the file and key."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Mapping

import yaml

from mca_cli.errors import InputError


_YAML_TYPES = {"list": "a list", "str": "a single text value", "int": "a single number",
               "float": "a single number", "bool": "a single true/false value"}


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of a YAML file; InputError for a missing, unreadable or non-mapping file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), None, "is a directory (expected a YAML file)")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(str(path), None, "file not found (expected an existing YAML file)") from None
    except IsADirectoryError:
        raise InputError(str(path), None, "is a directory (expected a YAML file)") from None
    except OSError as err:
        raise InputError(str(path), None, f"cannot be read ({err.strerror or err}; expected a readable "
                         "YAML file)") from None
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise InputError(str(path), f"line {line}", f"byte 0x{raw[err.start]:02x} is not UTF-8 text "
                         "(expected a UTF-8 YAML file)") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise InputError(str(path), f"line {line}", "contains a NUL byte: not a text file (expected a "
                         "UTF-8 YAML file)")
    if not text.strip() or all(not ln.strip() or ln.lstrip().startswith("#") for ln in text.splitlines()):
        raise InputError(str(path), None, "file is empty (expected a YAML mapping of keys)")
    try:
        data = _parse(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        place = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None
        problem = " ".join(str(getattr(err, "problem", None) or "invalid YAML").split())
        raise InputError(str(path), place, f"invalid YAML ({problem})") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as err:  # e.g. a bad timestamp value
        raise InputError(str(path), None, f"invalid YAML ({' '.join(str(err).split())})") from None
    if data is None:
        raise InputError(str(path), None, "file is empty (expected a YAML mapping of keys)")
    if not isinstance(data, dict):
        got = _YAML_TYPES.get(type(data).__name__, type(data).__name__)
        raise InputError(str(path), "top level", f"expected a YAML mapping of keys, got {got}")
    bad = next((k for k in data if not isinstance(k, str)), None)
    if bad is not None:
        raise InputError(str(path), f"key {bad!r}", "expected a text key name")
    return data


def _parse(text: str):
    """yaml.safe_load, through libyaml when PyYAML has it (a 41 × 41 map: 0.01 s instead of
    0.25 s). A document libyaml refuses is parsed again by the pure-Python loader, so that
    errors are worded the same on every installation."""
    loader = getattr(yaml, "CSafeLoader", None)
    if loader is not None:
        try:
            return yaml.load(text, Loader=loader)
        except yaml.YAMLError:
            pass
    return yaml.safe_load(text)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (recorded in latched-parameter files)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Keys:
    """Typed access to one YAML mapping, naming file and dotted key in every error."""

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = ""):
        self.data, self.source, self.prefix = data, source, prefix
        self._used: set[str] = set()

    def _where(self, key: str) -> str:
        return f"key '{self.prefix}{key}'"

    def error(self, key: str, problem: str) -> InputError:
        """An InputError at `key` of this file (its full key path), saying `problem`."""
        return InputError(self.source, self._where(key), problem)

    def has(self, key: str) -> bool:
        """Whether the mapping has `key`."""
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        """The value at `key` as it is (marked used); `default` if missing, or an error without
        one."""
        self._used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(key, "missing")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, lo: float | None = None, hi: float | None = None) -> float:
        """The number at `key` (finite, within the bounds asked for) as a float."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {value!r}")
        value = float(value)
        if not np_isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"expected a positive number, got {value:g}")
        if nonnegative and value < 0:
            raise self.error(key, f"expected a number >= 0, got {value:g}")
        if lo is not None and value < lo:
            raise self.error(key, f"expected a number >= {lo:g}, got {value:g}")
        if hi is not None and value > hi:
            raise self.error(key, f"expected a number <= {hi:g}, got {value:g}")
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        """The true/false at `key`."""
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: Any = ...) -> str:
        """The value at `key`, one of `choices`."""
        value = self.raw(key, default)
        if value not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def text(self, key: str, default: Any = ...) -> str:
        """The non-empty string at `key`."""
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {value!r}")
        return value

    def section(self, key: str, default: Any = ...) -> "Keys":
        """The mapping at `key` as Keys (its errors name the nested key path)."""
        value = self.raw(key, default)
        if not isinstance(value, dict):
            raise self.error(key, f"expected a mapping, got {type(value).__name__}")
        return Keys(value, self.source, f"{self.prefix}{key}.")

    def reject_unknown(self) -> None:
        """Unknown keys are typos more often than not: refuse them."""
        unknown = [k for k in self.data if k not in self._used]
        if unknown:
            raise InputError(self.source, self._where(str(unknown[0])),
                             f"unknown key (expected one of {', '.join(sorted(self._used))})")


def np_isfinite(value: float) -> bool:
    """Whether a float is finite (without importing numpy)."""
    return value == value and value not in (float("inf"), float("-inf"))
