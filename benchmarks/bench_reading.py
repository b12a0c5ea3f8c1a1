"""Peak memory and time of reading a long log (issue 12): the default form, through a profile,
and with a bad last row, for 1 h and 4 h at 1 kHz.

Each case runs in a fresh process that streams the log onto the 100 Hz MCA grid
(`stream.file_blocks`, what `mca replay` reads through) and reports its peak RSS
(VmHWM of /proc/self/status) and wall time. Usage:

    python benchmarks/bench_reading.py [--hours 1 4] [--dir DIR] [--keep]

The logs are written with pyarrow (about 70 bytes a row: 1 h at 1 kHz is 0.25 GB).
"""

from __future__ import annotations

import argparse
import tempfile
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

PROFILE = """\
name: bench-foreign
time: {column: t_ms, unit: ms}
accel: {unit: g, x: acc_fwd_g, y: -acc_right_g, z: -acc_down_g, gravity_included: true}
gyro: {unit: deg/s, x: rate_roll_dps, y: -rate_pitch_dps, z: -rate_yaw_dps}
"""


def write_logs(folder: Path, hours: float) -> dict[str, Path]:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    n = int(hours * 3600 * 1000)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {k: folder / f"{k}_{hours:g}h.csv" for k in ("default", "foreign", "bad_last_row")}
    if all(p.exists() for p in paths.values()):
        return paths
    rng = np.random.default_rng(1)
    step = 1 << 20
    writers = {}
    try:
        for start in range(0, n, step):
            k = np.arange(start, min(n, start + step))
            t = k / 1000.0
            a = np.column_stack([2.0 * np.sin(0.05 * t), 3.0 * np.sin(0.031 * t), 0.3 * rng.standard_normal(k.size)])
            w = np.column_stack([0.02 * rng.standard_normal(k.size), 0.02 * rng.standard_normal(k.size),
                                 0.2 * np.sin(0.031 * t)])
            tables = {
                "default": pa.table({"time": t, "ax": a[:, 0], "ay": a[:, 1], "az": a[:, 2],
                                     "wx": w[:, 0], "wy": w[:, 1], "wz": w[:, 2]}),
                "foreign": pa.table({"t_ms": 1.7e12 + k.astype(float), "acc_fwd_g": a[:, 0] / 9.80665,
                                     "acc_right_g": -a[:, 1] / 9.80665, "acc_down_g": -(a[:, 2] + 9.80665) / 9.80665,
                                     "rate_roll_dps": np.degrees(w[:, 0]), "rate_pitch_dps": -np.degrees(w[:, 1]),
                                     "rate_yaw_dps": -np.degrees(w[:, 2])}),
            }
            tables["bad_last_row"] = tables["default"]
            for key, table in tables.items():
                if key not in writers:
                    writers[key] = pacsv.CSVWriter(paths[key], table.schema)
                writers[key].write_table(table)
    finally:
        for wr in writers.values():
            wr.close()
    with open(paths["bad_last_row"], "a") as fh:
        fh.write(f"{n / 1000.0},0,0,oops,0,0,0\n")
    (folder / "foreign.yaml").write_text(PROFILE)
    return paths


CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
from mca_cli.config.profile import as_profile
from mca_cli.errors import InputError
from mca_cli.io.stream import file_blocks
path, profile = sys.argv[1], (sys.argv[2] or None)
out = {}
try:
    blocks = file_blocks(path, 100.0, profile=as_profile(profile))
    n = sum(t.size for t, a, w in blocks)
    out["samples"] = n
except InputError as err:
    out["error"] = str(err)[:160]
out["wall_s"] = round(time.perf_counter() - t0, 2)
# VmHWM: this process's own peak (ru_maxrss would carry the parent's peak over the exec)
try:
    hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
except (OSError, StopIteration):
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out["peak_rss_mb"] = round(hwm / 1024, 1)
print(json.dumps(out))
"""


def run_case(path: Path, profile: Path | None) -> dict:
    res = subprocess.run([sys.executable, "-c", CHILD, str(path), str(profile or "")],
                         capture_output=True, text=True)
    if res.returncode:
        return {"failed": res.stderr[-400:]}
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, nargs="+", default=[1.0, 4.0])
    ap.add_argument("--dir", type=Path, default=Path(tempfile.gettempdir()) / "mca_bench_logs",
                    help="where the generated logs go (default: the system temporary folder)")
    ap.add_argument("--keep", action="store_true", help="keep the generated logs")
    args = ap.parse_args(argv)
    rows = []
    for hours in args.hours:
        t0 = time.perf_counter()
        paths = write_logs(args.dir, hours)
        print(f"# {hours:g} h logs written in {time.perf_counter() - t0:.0f} s "
              f"({paths['default'].stat().st_size / 1e9:.2f} GB default form)", flush=True)
        for key, path in paths.items():
            got = run_case(path, args.dir / "foreign.yaml" if key == "foreign" else None)
            row = {"log": key, "hours": hours, "file_gb": round(path.stat().st_size / 1e9, 3), **got}
            rows.append(row)
            print(json.dumps(row), flush=True)
        if not args.keep:
            for p in paths.values():
                p.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
