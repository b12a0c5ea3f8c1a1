"""`mca convert`: a log read through its profile, written in the default form (CSV or
Parquet by the file's suffix) at its own rate, chunk by chunk into a staged file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mca_cli.errors import InputError

from mca_cli.commands.common import Outcome
from mca_cli.commands.options import Repair
from mca_cli.io.log import DriveLog
from mca_cli.io.sources import DEFAULT_COLUMNS, SPEED_COLUMN


def convert(log: str | Path, out: str | Path, *, profile: str | Path | None = None,
            repair: Repair = Repair()) -> Outcome:
    """Write `log` in the default form to `out`; `Outcome.result`: rows, columns, notes."""
    got = convert_log(Path(log), Path(out), profile, repair)
    # what the reading did to the log (a repair, a levelling) is in no file beside it: said here, as check does
    notes = "".join(f"\n  note: {n}" for n in got["notes"])
    return Outcome(got, f"{Path(log).name}: {got['rows']} rows ({', '.join(got['columns'])}) -> {out}{notes}")


def convert_log(log: Path, out: Path, profile=None, repair=None) -> dict:
    """The log read through its profile, written in the default form at its own rate: CSV
    (time, ax … wz, and speed_mps when the log has a speed channel) or Parquet by the suffix of `out`.
    Streamed chunk by chunk into a staged file; returns what was written."""
    from mca_cli.config.profile import as_profile
    from mca_cli.io.outputs import staged_file

    out = Path(out)
    kind = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}.get(out.suffix.lower())
    if kind is None:
        raise InputError(str(out), "--out", "expected a file name ending in .csv or .parquet")
    dl = DriveLog(log, as_profile(profile), repair)
    scan = dl.scan()
    names = list(DEFAULT_COLUMNS) + ([SPEED_COLUMN] if scan.has_speed else [])   # the names the default form reads
    rows = 0
    with staged_file(out) as tmp:
        if kind == "csv":
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                fh.write(",".join(names) + "\n")
                for piece in dl.pieces(scan):
                    cols = _columns(piece, scan.has_speed)
                    np.savetxt(fh, cols, fmt=["%.12g"] + ["%.7g"] * (cols.shape[1] - 1), delimiter=",")
                    rows += cols.shape[0]
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            schema = pa.schema([(n, pa.float64()) for n in names])
            with pq.ParquetWriter(tmp, schema) as writer:
                for piece in dl.pieces(scan):
                    cols = _columns(piece, scan.has_speed)
                    writer.write_table(pa.table({n: cols[:, i] for i, n in enumerate(names)}, schema=schema))
                    rows += cols.shape[0]
    return {"rows": rows, "columns": names, "out": str(out), "notes": list(scan.notes)}


def _columns(piece, speed: bool) -> np.ndarray:
    parts = [piece.time_s[:, None], piece.accel_mps2, piece.omega_radps]
    if speed:
        parts.append(piece.speed_mps[:, None])
    return np.hstack(parts)


