"""Drive lists: one YAML file naming each drive log with the input profile it is read
through, accepted wherever a command takes several drives (docs/input-profiles.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mca_cli.config.inputs import note_input
from mca_cli.errors import InputError

DRIVE_LIST_SUFFIXES = (".yaml", ".yml")
LOG_SUFFIXES = (".csv", ".txt", ".parquet", ".pq", ".mf4", ".mdf")
# a log may be compressed whole: its own suffix stands before one of these (io/compression.py)
COMPRESSION_SUFFIXES = {".gz": "gzip", ".bz2": "bzip2", ".xz": "xz", ".zst": "zstd"}
# The files of a log's form that commands of this package write into --out (io/outputs.py's
# KNOWN_OUTPUTS holds them): a folder of drives is not read for them, so that a batch into the
# drives' own folder does not take its summary or a replay's traces for a drive the next time.
# compare writes one trace file per algorithm it runs (commands/common.ALGORITHMS; a test holds
# the two lists together).
TRACE_ALGORITHMS = ("classical", "adaptive", "optimal", "mpc")
OUTPUT_LOGS = ("traces.csv", "traces.parquet", "summary.csv") + tuple(
    f"{name}_traces.{fmt}" for name in TRACE_ALGORITHMS for fmt in ("csv", "parquet"))
# A data set's own notes beside its logs (README.txt, SOURCE.txt, LICENSE.txt): a folder of
# drives is not read for them, as a text log may also end in .txt; named on its own, one is read.
NOTE_STEMS = ("readme", "source", "sources", "license", "licence", "notice", "copying", "authors",
              "changelog", "changes", "citation", "manifest", "notes", "note")


def in_drive_folder(path: Path) -> bool:
    """Whether a file in a folder of drives is read as a drive: a log's suffix (compressed or
    not), and neither one of mca's own outputs nor a data set's note."""
    name = path.name.lower()
    if log_suffix(path) not in LOG_SUFFIXES or name in OUTPUT_LOGS:
        return False
    return not (log_suffix(path) == ".txt" and name.split(".")[0] in NOTE_STEMS)


def log_suffix(path: Path) -> str:
    """The log format's suffix, lower case, under a compression suffix: ".csv" of "lap.csv.gz"."""
    path = Path(path)
    suffixes = [s.lower() for s in path.suffixes]
    if len(suffixes) >= 2 and suffixes[-1] in COMPRESSION_SUFFIXES:
        return suffixes[-2]
    return path.suffix.lower()


@dataclass(frozen=True)
class DriveSpec:
    """One drive of a command: the log and the profile it is read through (None: default form)."""

    log: Path
    profile: object = None       # a loaded InputProfile or None

    @property
    def name(self) -> str:
        """The log's file name."""
        return self.log.name


def drive_specs(paths: list[Path], profile: Path | None = None) -> list[DriveSpec]:
    """The drives named on a command line: logs, folders (their logs, sorted) and drive lists
    (YAML: `drives:` a list of `{log: FILE, profile: FILE}` or plain file names, relative to
    the list). `profile` (--profile) applies to every drive not given its own."""
    from mca_cli.config.profile import as_profile

    default = as_profile(profile)
    out: list[DriveSpec] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and in_drive_folder(f))
            if not found:
                raise InputError(str(p), None, f"folder holds no drive log ({', '.join('*' + s for s in LOG_SUFFIXES)}, "
                                 f"also compressed: {', '.join(COMPRESSION_SUFFIXES)}; not mca's own "
                                 f"{', '.join(OUTPUT_LOGS)}, nor a README.txt or other note)")
            out += [DriveSpec(f, default) for f in found]
        elif p.suffix.lower() in DRIVE_LIST_SUFFIXES:
            out += read_drive_list(p, default)
        else:
            out.append(DriveSpec(p, default))
    for spec in out:   # noted before any is read: no output of this run may replace one
        note_input(spec.log)
    return out


def read_drive_list(path: Path, default=None) -> list[DriveSpec]:
    """A drive list file; InputError naming the file and the entry on any problem."""
    from mca_cli.config.profile import load_profile, profile_file
    from mca_cli.config.yamlio import read_yaml_mapping, shown

    data = read_yaml_mapping(path)
    drives = data.get("drives")
    unknown = [k for k in data if k not in ("drives", "description")]
    if unknown:
        raise InputError(str(path), f"key '{unknown[0]}'", "unknown key (expected 'drives' and optionally 'description')")
    if not isinstance(drives, list) or not drives:
        raise InputError(str(path), "key 'drives'", "expected a list of drives ({log: FILE, profile: FILE} "
                         "or a file name)")
    base = path.parent
    profiles: dict[Path, object] = {}
    out = []
    for i, entry in enumerate(drives):
        where = f"key 'drives[{i}]'"
        if isinstance(entry, str):
            entry = {"log": entry}
        if not isinstance(entry, dict) or not isinstance(entry.get("log"), str) or not entry["log"].strip():
            raise InputError(str(path), where, f"expected a mapping with 'log' (and 'profile'), got {shown(entry)}")
        extra = [k for k in entry if k not in ("log", "profile")]
        if extra:
            raise InputError(str(path), f"key 'drives[{i}].{extra[0]}'", "unknown key (expected 'log' and 'profile')")
        log = base / entry["log"]
        prof = default
        if entry.get("profile") is not None:
            if not isinstance(entry["profile"], str):
                raise InputError(str(path), f"key 'drives[{i}].profile'", f"expected a profile file name, got {shown(entry['profile'])}")
            pp = profile_file(entry["profile"], base)
            if pp not in profiles:
                profiles[pp] = load_profile(pp)
            prof = profiles[pp]
        out.append(DriveSpec(log, prof))
    return out


