"""Reading YAML config files into plain mappings, with errors that name the file and key."""

from __future__ import annotations

import hashlib
import re
import reprlib
from pathlib import Path
from typing import Any, Mapping

import yaml

from mca_cli.config.inputs import read_bounded
from mca_cli.errors import InputError

_YAML_TYPES = {"list": "a list", "str": "a single text value", "int": "a single number",
               "float": "a single number", "bool": "a single true/false value"}


# Bounds of every config read (docs/errors.md): the largest config a user writes is a scale
# map (201 x 201 factors, twice, is 0.8 MB) or a drive list of 10 000 drives (1 MB).
MAX_CONFIG_BYTES = 4 << 20
MAX_DEPTH = 32                 # nesting of mappings and lists; the deepest shipped config has 4
MAX_NODES = 250_000            # values with every alias expanded ("billion laughs" is 1e9); a 201 x 201 map has 81 000


# What each kind of config file holds at its top level, all of these keys (docs/conventions.md):
# a file given for one kind that has another's keys, and not its own, is named as what it is.
CONFIG_KINDS = {"geometry": ("base_joints", "platform_joints", "actuator"),
                "washout": ("translation", "tilt", "rotation"),
                "scale map": ("excursion", "velocity", "scale", "filter"),
                "input profile": ("accel", "gyro"),
                "cue cost": ("thresholds", "weights"),
                "tune space": ("parameters",),
                "drive list": ("drives",)}


def read_config(path: str | Path, kind: str) -> dict[str, Any]:
    """`read_yaml_mapping` of a file that should be a config of `kind` (a CONFIG_KINDS name):
    InputError when it holds another kind's keys and not its own (a geometry given as --map)."""
    data = read_yaml_mapping(path)
    own = CONFIG_KINDS[kind]
    if not any(k in data for k in own):
        other = next((name for name, keys in CONFIG_KINDS.items()
                      if name != kind and all(k in data for k in keys)), None)
        if data.get("kind") == "mca-latched-parameters":
            other = "latched parameters"
        if other is not None:
            raise InputError(str(path), None, f"is {_article(other)} {other} file, not {_article(kind)} {kind} "
                             f"(expected {_article(kind)} {kind} file, with {', '.join(own)})")
    return data


def _article(word: str) -> str:
    return "an" if word[0] in "aeiou" else "a"


def read_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of a YAML file; InputError for a missing, unreadable or non-mapping
    file, a file that is not a regular one (a device, a FIFO), over MAX_CONFIG_BYTES, nested
    deeper than MAX_DEPTH, expanding (through aliases) to more than MAX_NODES values, or
    repeating a key."""
    raw = read_bounded(path, "YAML file", MAX_CONFIG_BYTES)
    path = Path(path)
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
    except _Refused as err:
        raise InputError(str(path), f"line {err.line}", err.problem) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        place = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None
        problem = " ".join(str(getattr(err, "problem", None) or "invalid YAML").split())
        raise InputError(str(path), place, f"invalid YAML ({problem})") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as err:  # e.g. a bad timestamp value
        raise InputError(str(path), None, f"invalid YAML ({shown(' '.join(str(err).split()), 200)[1:-1]})") from None
    if data is None:
        raise InputError(str(path), None, "file is empty (expected a YAML mapping of keys)")
    if not isinstance(data, dict):
        got = _YAML_TYPES.get(type(data).__name__, type(data).__name__)
        raise InputError(str(path), "top level", f"expected a YAML mapping of keys, got {got}")
    bad = next((k for k in data if not isinstance(k, str)), None)
    if bad is not None:
        raise InputError(str(path), f"key {shown(bad)}", "expected a text key name")
    return data


class _Refused(Exception):
    """A document refused by the bounds or the duplicate-key rule: its line and why."""

    def __init__(self, line: int, problem: str):
        super().__init__(problem)
        self.line, self.problem = line, problem


# YAML 1.1 (PyYAML) reads 1e2 and 1.0e7 as text: only 1.0e+7 is a float there. Numbers in
# configs are written the way every other language writes them, so these are floats too.
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")


class _Checked:
    """Loader behaviour added to PyYAML's safe loaders: a repeated key in a mapping is refused
    (the last one would silently win), with the lines of both."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge" or not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node)
                line = key_node.start_mark.line + 1
                if key in seen:
                    raise _Refused(line, f"key {shown(key)} appears twice (first on line {seen[key]}; "
                                   "expected each key once in a mapping)")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 number forms that read as another number than the one written, silently: base 60
# (1:30 is 90), digits grouped by underscores other than in thousands (0_6 is 6, a slip for 0.6
# as likely as not) and a leading zero (010 is octal 8). YAML 1.2 and every other reader take
# them otherwise or refuse them.
_OCTAL_INT = re.compile(r"^[-+]?0[0-9]+$")
# thousands grouped as in Python (1_000, 12_500.5): what is written is what YAML 1.1 reads
_THOUSANDS = re.compile(r"^[-+]?[1-9][0-9]{0,2}(?:_[0-9]{3})+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?$")


def _unambiguous(node, kind: str) -> None:
    text = node.value
    why = ("is a base-60 number in YAML 1.1" if ":" in text else "groups digits with '_' (YAML 1.1 drops them)"
           if "_" in text and not _THOUSANDS.match(text) else "has a leading zero (an octal number in YAML 1.1)"
           if kind == "int" and _OCTAL_INT.match(text) else None)
    if why is not None:
        raise _Refused(node.start_mark.line + 1, f"{text} {why}: write the number plainly (e.g. 90, 0.6, 10), "
                       "or quote it if it is text")


def _plain_float(loader, node):
    """A float written plainly (see _unambiguous)."""
    _unambiguous(node, "float")
    return yaml.SafeLoader.construct_yaml_float(loader, node)


def _bounded_int(loader, node):
    """An integer written plainly (see _unambiguous), refused where no float holds it (every
    number of a config is used as one)."""
    _unambiguous(node, "int")
    try:
        value = yaml.SafeLoader.construct_yaml_int(loader, node)
    except ValueError:   # more digits than Python converts (4 300)
        value = _FLOAT_MAX * 2
    if abs(value) > _FLOAT_MAX:
        raise _Refused(node.start_mark.line + 1, f"the integer {shown(node.value, 24)} is beyond every "
                       "floating-point number (expected a number of at most about 1.8e308)")
    return value


_FLOAT_MAX = 1.7976931348623157e308


class _PyLoader(_Checked, yaml.SafeLoader):
    pass


_PyLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789."))
_PyLoader.add_constructor("tag:yaml.org,2002:int", _bounded_int)
_PyLoader.add_constructor("tag:yaml.org,2002:float", _plain_float)
_LOADERS = [_PyLoader]
if getattr(yaml, "CSafeLoader", None) is not None:
    class _CLoader(_Checked, yaml.CSafeLoader):
        pass

    _CLoader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789."))
    _CLoader.add_constructor("tag:yaml.org,2002:int", _bounded_int)
    _CLoader.add_constructor("tag:yaml.org,2002:float", _plain_float)
    _LOADERS.insert(0, _CLoader)


def _check_bounds(text: str, loader) -> None:
    """Walk the document's events (the parser holds no tree) and refuse it before it is built
    when it nests deeper than MAX_DEPTH or expands to more than MAX_NODES values: an alias
    counts as every value of the node it names, so a few lines of anchors that would expand
    to 1e9 values are refused at the line where the count passes the bound."""
    depth, nodes, aliased = 0, 0, False
    started: list[tuple[str | None, int]] = []    # open collections: (anchor, nodes before it)
    size: dict[str, int] = {}                     # anchor -> values of its node, expanded
    for ev in yaml.parse(text, Loader=loader):
        if isinstance(ev, yaml.AliasEvent):
            nodes += size.get(ev.anchor, 1)
            aliased = True
        elif isinstance(ev, yaml.ScalarEvent):
            nodes += 1
            if ev.anchor is not None:
                size[ev.anchor] = 1
        elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            nodes += 1
            started.append((ev.anchor, nodes - 1))
            if depth > MAX_DEPTH:
                raise _Refused(ev.start_mark.line + 1, f"nested more than {MAX_DEPTH} levels deep (expected a "
                               f"config of at most {MAX_DEPTH} levels of mappings and lists)")
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            anchor, before = started.pop()
            if anchor is not None:
                size[anchor] = nodes - before
        if nodes > MAX_NODES:
            how = "expands, through its aliases (*name), to" if aliased else "holds"
            raise _Refused(ev.start_mark.line + 1, f"{how} more than {MAX_NODES:,} values (expected a config "
                           "of at most that many)")


def _parse(text: str):
    """The document, through libyaml when PyYAML has it (a 41 × 41 map: 0.01 s instead of
    0.25 s), bounds checked first (_check_bounds). A document libyaml refuses is parsed again
    by the pure-Python loader, so that errors are worded the same on every installation, when
    it is small (PURE_PYTHON_BYTES): that parser looks ahead over a nested flow collection at
    a cost that grows with its depth squared."""
    for loader in _LOADERS:
        try:
            _check_bounds(text, loader)
            return yaml.load(text, Loader=loader)
        except yaml.YAMLError as err:
            if "nesting depth" in str(err):   # libyaml's own bound (1000 levels)
                mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
                raise _Refused(mark.line + 1 if mark else 1, f"nested more than {MAX_DEPTH} levels deep "
                               f"(expected a config of at most {MAX_DEPTH} levels of mappings and lists)") from None
            if loader is _LOADERS[-1] or len(text) > PURE_PYTHON_BYTES:
                raise
    return None


PURE_PYTHON_BYTES = 8 << 10


def content_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a YAML file's content, its comments and layout aside: of its mapping read
    as every config is (read_yaml_mapping), written as sorted JSON. "" for a file that does not
    read as a mapping (its file hash is then what is compared)."""
    try:
        return mapping_sha256(read_yaml_mapping(path))
    except InputError:
        return ""


def mapping_sha256(data: Mapping) -> str:
    """Hex SHA-256 of a config's mapping written as sorted JSON (what content_sha256 hashes)."""
    import json

    text = json.dumps(data, sort_keys=True, default=str, ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def same_input(path: str | Path, file_sha: str, content_sha: str) -> bool:
    """Whether the file at `path` is the one recorded by its hashes: the same bytes, or, where the
    content's hash was recorded too, the same content (a comment added is the same input)."""
    if file_sha == file_sha256(path):
        return True
    return bool(content_sha) and content_sha == content_sha256(path)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (recorded in latched-parameter files)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def shown(value: Any, limit: int = 80) -> str:
    """repr(value) for a message, bounded: at most `limit` characters, built without formatting
    a huge value whole (a long text, a list of a million items)."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 2, 8, 8, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 60, 60, 40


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
                raise self.error(key, "missing" + self._near_miss(key))
            return default
        return self.data[key]

    def _near_miss(self, key: str) -> str:
        """For a missing key: a key of this mapping one typing slip away from it (a letter added,
        dropped, changed, or two swapped: max_lenght for max_length), not yet read here. Two
        slips apart are more often two keys (min_length and max_length)."""
        if len(key) < 4:
            return ""
        close = [str(k) for k in self.data if k not in self._used and _one_slip(key, str(k))]
        return f" (there is a key '{close[0]}': a misspelling?)" if close else ""

    def number(self, key: str, default: Any = ..., *, positive: bool = False,
               nonnegative: bool = False, lo: float | None = None, hi: float | None = None) -> float:
        """The number at `key` (finite, within the bounds asked for) as a float."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"expected a number, got {shown(value)}")
        value = float(value)
        if not np_isfinite(value):
            raise self.error(key, f"expected a finite number, got {shown(value)}")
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
            raise self.error(key, f"expected true or false, got {shown(value)}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: Any = ...) -> str:
        """The value at `key`, one of `choices`."""
        value = self.raw(key, default)
        if value not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {shown(value)}")
        return value

    def text(self, key: str, default: Any = ...) -> str:
        """The non-empty string at `key`."""
        value = self.raw(key, default)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {shown(value)}")
        return value

    def section(self, key: str, default: Any = ...) -> "Keys":
        """The mapping at `key` as Keys (its errors name the nested key path)."""
        value = self.raw(key, default)
        if not isinstance(value, dict):
            raise self.error(key, f"expected a mapping, got {type(value).__name__}")
        return Keys(value, self.source, f"{self.prefix}{key}.")

    def reject_unknown(self, known: tuple[str, ...] = ()) -> None:
        """Unknown keys are typos more often than not: refuse them. `known`: keys this
        mapping may hold besides those read."""
        unknown = [k for k in self.data if k not in self._used and k not in known]
        if unknown:
            names = sorted({str(k) for k in self._used} | set(known))
            expected = f"expected one of {', '.join(names)}" if names else "expected no keys here"
            raise InputError(self.source, self._where(shown(str(unknown[0]))[1:-1]), f"unknown key ({expected})")


def _one_slip(a: str, b: str) -> bool:
    """Whether b is a at most one edit away: an insertion, deletion, substitution, or a swap of
    two neighbouring characters (the optimal string alignment distance is 1)."""
    if a == b or abs(len(a) - len(b)) > 1:
        return False
    if len(a) == len(b):
        diff = [i for i in range(len(a)) if a[i] != b[i]]
        return len(diff) == 1 or (len(diff) == 2 and diff[1] == diff[0] + 1
                                  and a[diff[0]] == b[diff[1]] and a[diff[1]] == b[diff[0]])
    short, long_ = (a, b) if len(a) < len(b) else (b, a)
    i = next((i for i in range(len(short)) if short[i] != long_[i]), len(short))
    return short[i:] == long_[i + 1:]


def np_isfinite(value: float) -> bool:
    """Whether a float is finite (without importing numpy)."""
    return value == value and value not in (float("inf"), float("-inf"))
