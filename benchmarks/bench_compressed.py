"""Compressed logs (docs/input-profiles.md): size, compression time, and the time and peak memory
of reading each through `stream.file_blocks` (what `mca replay` reads through), beside the plain
CSV, for logs of two lengths at 1 kHz (flat memory: the peak must not grow with the length).

    python benchmarks/bench_compressed.py [--hours 0.1 0.4] [--dir DIR] [--all-formats-up-to H]

gzip and zstd at every length; bzip2 and xz (slow to write) up to --all-formats-up-to hours.
Each read runs in a fresh process (bench_reading.CHILD: peak RSS from VmHWM).
"""

from __future__ import annotations

import argparse
import bz2
import gzip
import json
import lzma
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_reading import run_case, write_logs

BUFFER = 1 << 20


def compress(src: Path, kind: str) -> tuple[Path, float]:
    """src compressed as `kind` (streamed), and the seconds it took."""
    import zstandard

    out = src.with_name(src.name + {"gzip": ".gz", "bzip2": ".bz2", "xz": ".xz", "zstd": ".zst"}[kind])
    t0 = time.perf_counter()
    with open(src, "rb") as fin:
        if kind == "zstd":
            with open(out, "wb") as fout:
                zstandard.ZstdCompressor(level=3).copy_stream(fin, fout)
        else:
            # the tools' defaults (gzip -6, bzip2 -9), xz at preset 1 (its default 6 takes minutes here)
            opener = {"gzip": lambda p: gzip.open(p, "wb", compresslevel=6), "bzip2": lambda p: bz2.open(p, "wb"),
                      "xz": lambda p: lzma.open(p, "wb", preset=1)}[kind]
            with opener(out) as fout:
                shutil.copyfileobj(fin, fout, BUFFER)
    return out, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, nargs="+", default=[0.1, 0.4])
    ap.add_argument("--dir", type=Path, default=Path(tempfile.gettempdir()) / "mca_bench_compressed")
    ap.add_argument("--all-formats-up-to", type=float, default=0.1)
    args = ap.parse_args(argv)
    for hours in args.hours:
        plain = write_logs(args.dir / f"{hours:g}h", hours)["default"]
        kinds = ["gzip", "zstd"] + (["bzip2", "xz"] if hours <= args.all_formats_up_to else [])
        for kind in ["plain"] + kinds:
            path, secs = (plain, 0.0) if kind == "plain" else compress(plain, kind)
            got = run_case(path, None)
            print(json.dumps({"hours": hours, "format": kind, "mb": round(path.stat().st_size / 1e6, 1),
                              "compress_s": round(secs, 1), **got}), flush=True)
            if kind != "plain":
                path.unlink()
        shutil.rmtree(args.dir / f"{hours:g}h")
    return 0


if __name__ == "__main__":
    sys.exit(main())
