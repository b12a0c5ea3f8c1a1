"""Vehicle drives: the data type, reading a log into one (through `io.log`, the one pipeline
of every reader), and writing the default form (CSV or Parquet).

Default form (docs/input-profiles.md): a header row, then columns ``time`` [s], ``ax ay az``
[m/s², ISO 8855 vehicle frame x forward / y left / z up, gravity excluded: a vehicle at rest
logs 0, 0, 0] and ``wx wy wz`` [rad/s, roll/pitch/yaw rate]. Extra columns are ignored.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from mca_cli.conventions import specific_force
from mca_cli.io.log import DriveLog
from mca_cli.io.repair import Repair
from mca_cli.io.sources import DEFAULT_COLUMNS

if TYPE_CHECKING:
    from mca_cli.config.profile import InputProfile


@dataclass(frozen=True)
class Drive:
    """A vehicle motion recording in the vehicle frame (ISO 8855: x forward, y left, z up).

    time_s : (n,) [s], strictly increasing.
    accel_mps2 : (n, 3) [m/s²] acceleration, gravity excluded (at rest 0, 0, 0).
    omega_radps : (n, 3) [rad/s] body rates roll, pitch, yaw.
    source : the file (or generator) the drive came from.
    notes : processing notes for the report (resampling, gravity removal, levelling...).
    stamp_s : [s] the magnitude of the log's stamps before they were shifted to start at 0
        (epoch seconds: their rounding, which resampling allows for: io/rules.grid_size).
    The arrays are read-only.
    """

    time_s: np.ndarray
    accel_mps2: np.ndarray
    omega_radps: np.ndarray
    source: str
    notes: tuple[str, ...] = ()
    stamp_s: float = 0.0

    def __post_init__(self):
        t = np.array(self.time_s, dtype=float).reshape(-1)
        a = np.array(self.accel_mps2, dtype=float)
        w = np.array(self.omega_radps, dtype=float)
        n = t.size
        if n < 2:
            raise ValueError(f"a drive needs at least 2 samples, got {n}")
        if a.shape != (n, 3) or w.shape != (n, 3):
            raise ValueError(f"accel and omega must have shape ({n}, 3), got {a.shape} and {w.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(a)) and np.all(np.isfinite(w))):
            raise ValueError("drive arrays must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("drive time must be strictly increasing")
        for name, arr in (("time_s", t), ("accel_mps2", a), ("omega_radps", w)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time_s[-1] - self.time_s[0])

    @property
    def mean_rate_hz(self) -> float:
        """(n - 1) / duration [Hz]."""
        return (self.n - 1) / self.duration_s

    @property
    def specific_force_mps2(self) -> np.ndarray:
        """(n, 3) [m/s²] f = a − g_vec (docs/conventions.md)."""
        return specific_force(self.accel_mps2)


# --- reading ------------------------------------------------------------------------------

def read_drive(path, profile: "InputProfile | None" = None, repair: Repair | None = None) -> Drive:
    """Read a drive log whole (at its own rate): the default form when profile is None, else
    through the profile. Every problem with the file raises InputError naming the file, the
    row (file line number) or column, and what was expected. `repair` opts in to the
    documented repairs; each one applied adds a note. For logs of any length use
    `stream.file_blocks` (the same pipeline, resampled block by block)."""
    log = DriveLog(path, profile, repair)
    scan = log.scan()
    pieces = list(log.pieces(scan))
    t = np.concatenate([p.time_s for p in pieces])
    a = np.vstack([p.accel_mps2 for p in pieces])
    w = np.vstack([p.omega_radps for p in pieces])
    return Drive(t, a, w, log.src, tuple(scan.notes), scan.stamp_s)


# --- writing ------------------------------------------------------------------------------

def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_drive_csv(drive: Drive, path, extra: Mapping[str, np.ndarray] | None = None) -> None:
    """Write the drive in the default CSV form (time,ax,ay,az,wx,wy,wz), atomically.

    extra : optional further (n,) columns appended after the default ones (readers ignore
    them), e.g. a speed trace for checks.
    """
    path = Path(path)
    names = list(DEFAULT_COLUMNS)
    cols = [drive.time_s, *drive.accel_mps2.T, *drive.omega_radps.T]
    fmts = ["%.9g"] + ["%.7g"] * 6
    for name, values in (extra or {}).items():
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != drive.n:
            raise ValueError(f"extra column {name!r} has {values.size} values, the drive {drive.n}")
        names.append(name)
        cols.append(values)
        fmts.append("%.7g")
    data = np.column_stack(cols)
    _write_atomic(path, names, data, fmts)


def _write_atomic(path: Path, names, data, fmts) -> None:
    from mca_cli.io.outputs import beside_name

    fd, tmp = tempfile.mkstemp(prefix=f".{beside_name(path.name)}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(",".join(names) + "\n")
            np.savetxt(fh, data, fmt=fmts, delimiter=",")
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
