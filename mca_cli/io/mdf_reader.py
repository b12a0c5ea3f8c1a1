"""Reading an ASAM MDF4 log (.mf4: CANape, INCA, Vector loggers) through `asammdf`, in
chunks of records. Channels are picked by name; each channel group has its own master
(time) channel, so channels of different groups are read as separate sources and merged on
their own time stamps (`merge.merged`). Each row's place is its 1-based record number."""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Mapping

import numpy as np

from mca_cli.config.inputs import open_regular
from mca_cli.errors import InputError
from mca_cli.io.compression import seekable_path, temporary_folder
from mca_cli.io.csv_reader import Chunk

CHUNK_RECORDS = 1 << 18
MASTER = "time"   # the name the master channel goes by in a profile (time.column)


# the first bytes of an MDF file: finalised, or left unfinalised by a logger that lost power
# (asammdf reads both)
MDF_MAGICS = (b"MDF ", b"UnFinMF ")

def open_mdf(path: Path):
    """The MDF4 file at `path`, opened with asammdf (the [mdf] extra); InputError if it cannot
    be."""
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(str(path), None, "reading MDF4 needs the asammdf package (pip install 'mca_cli[mdf]')") from None
    # a regular file (a device or a FIFO is refused without reading it), noted as an input
    open_regular(path, "MDF4 drive log").close()
    try:
        # a compressed file decompressed first (io/compression.py); what asammdf writes while it
        # reads (temporary files, a copy of a file it cannot map) goes into mca's own temporary
        # folder, removed when the command ends
        tempfile.tempdir = str(temporary_folder())
        return MDF(seekable_path(path, MDF_MAGICS, "MDF4"))
    except InputError:
        raise
    except Exception as err:  # asammdf's errors for a file that is not MDF
        # asammdf names the file by its memory map's repr ('<mmap.mmap closed=False, …>')
        why = re.sub(r"'?<mmap\.mmap[^>]*>'?", "the file", " ".join(str(err).split()))[:200]
        raise InputError(path.name, None, f"not readable as MDF ({why}); expected an ASAM MDF4 drive log") from None


def channel_groups(mdf, names, src: str, profile_source: str | None) -> dict[int, list[str]]:
    """The channel group of each named channel: group index -> names (in the given order)."""
    groups: dict[int, list[str]] = {}
    for name in names:
        where = mdf.channels_db.get(name)
        if not where:
            need = f"of profile {profile_source}" if profile_source else "(the default names ax … wz)"
            known = ", ".join(repr(n) for n in list(mdf.channels_db)[:15])
            raise InputError(src, "channels", f"no channel '{name}' {need}; found {known}")
        if len(where) > 1:   # asammdf would read the first one, silently
            raise InputError(src, "channels", f"channel '{name}' appears {len(where)} times (channel groups "
                             f"{', '.join(str(g) for g, _ in where[:5])}); expected unique channel names")
        groups.setdefault(where[0][0], []).append(name)
    return groups


@dataclass
class MdfSource:
    """The named channels of one channel group, with its master channel as `time_column`."""

    path: Path
    mdf: object
    group: int
    wanted: Mapping[str, str | None]      # channel names (time_column: the master)
    time_column: str = MASTER
    allow_missing: bool = False
    # channel -> (the unit it is read in, the table of units of its kind, given by a profile?)
    units: Mapping[str, tuple] | None = None

    @property
    def src(self) -> str:
        """The file's name, as errors name it."""
        return self.path.name

    @property
    def label(self) -> str:
        """The file and channel group, as the merge note names it."""
        return f"{self.path.name} channel group {self.group}"

    def chunks(self) -> Iterator[Chunk]:
        """The group's wanted channels in chunks of records."""
        names = [c for c in self.wanted if c != self.time_column]
        total = self.mdf.groups[self.group].channel_group.cycles_nr
        if total < 2:
            raise InputError(self.src, f"channel group {self.group}", f"expected at least 2 records, got {total}")
        factors: dict[str, float] = {}
        for start in range(0, total, CHUNK_RECORDS):
            count = min(CHUNK_RECORDS, total - start)
            cols = {}
            master = None
            for name in names:
                index = next(i for g, i in self.mdf.channels_db[name] if g == self.group)
                sig = self.mdf.get(name, group=self.group, index=index, record_offset=start, record_count=count)
                # float() would read true as 1.0; asammdf gives a 1-bit flag back as uint8 0/1
                if sig.samples.dtype.kind == "b" or getattr(sig, "bit_count", 8) == 1:
                    raise InputError(self.src, f"channel '{name}'", "holds bool values (a 1-bit flag); "
                                     "expected numbers")
                if name not in factors:
                    factors[name] = unit_factor(self.src, name, getattr(sig, "unit", ""), (self.units or {}).get(name))
                try:
                    cols[name] = np.asarray(sig.samples, dtype=float)
                except (TypeError, ValueError):
                    raise InputError(self.src, f"channel '{name}'", f"holds {sig.samples.dtype} values; "
                                     "expected numbers") from None
                if factors[name] != 1.0:
                    cols[name] = cols[name] * factors[name]
                master = np.asarray(sig.timestamps, dtype=float)
            cols[self.time_column] = master
            yield Chunk(cols, np.arange(start + 1, start + 1 + master.size, dtype=np.int64))


def unit_factor(src: str, name: str, stated, expected) -> float:
    """The factor that brings a channel from the unit its file states into the unit it is read
    in. expected: (unit, table of units of its kind {name: factor to SI}, given by a profile)
    or None (a channel of no known kind: taken as it is). A file that states no unit is
    taken in the expected one. Without a profile (the default form: m/s², rad/s) a unit of
    the right kind is converted (g, deg/s), any other refused; a profile's unit must agree
    with the file's when the file states one the table knows."""
    stated = str(stated or "").strip()
    if expected is None or not stated:
        return 1.0
    unit, table, from_profile = expected
    known = next((u for u in table if u == stated or u.lower() == stated.lower()), None)
    if known is None:
        if from_profile:
            return 1.0   # a unit name we do not know: the profile's author said what it is
        raise InputError(src, f"channel '{name}'", f"its unit is {stated!r} (expected {', '.join(table)}; or a "
                         "profile that says what it is)")
    if table[known] == table[unit]:
        return 1.0
    if from_profile:
        raise InputError(src, f"channel '{name}'", f"the file states unit {stated!r}, the profile {unit!r} "
                         "(expected them to agree: correct the profile's unit)")
    return table[known] / table[unit]
