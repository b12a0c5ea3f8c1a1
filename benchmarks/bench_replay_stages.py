"""Where a warm `mca replay` of a 10-minute 1 kHz log spends its time: each stage run alone.

    python benchmarks/bench_replay_stages.py [--rate-hz 100] [--log ten_minutes.csv]

The stages of commands/pipeline.replay_blocks one after the other in this process, with no
thread beside them, each timed in wall and CPU time: the imports, the log's first pass (the
scan: parse, every reading rule, the spool), the second pass (the spool read back and
resampled onto the MCA grid), numba's import and the cached kernel's load, the kernel, the
report's sums, the trace file (CSV and Parquet), the figure's reducer, matplotlib's import and
the actuator figure (those two run in the plot process in a replay). In `mca replay` the
trace writer, the sums and the plot process run beside the engine, so the sum here is more
than the command's wall time; the stages' sizes are what this shows. Run it with a warm numba
cache (any replay before it).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


class Laps:
    def __init__(self):
        self.t = (time.perf_counter(), time.process_time())
        self.start = self.t

    def lap(self, label: str) -> None:
        now = (time.perf_counter(), time.process_time())
        print(f"{label:44s} wall {now[0] - self.t[0]:6.3f} s  CPU {now[1] - self.t[1]:6.3f} s", flush=True)
        self.t = now

    def total(self) -> None:
        print(f"{'all stages':44s} wall {self.t[0] - self.start[0]:6.3f} s  CPU {self.t[1] - self.start[1]:6.3f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate-hz", type=float, default=100.0)
    ap.add_argument("--log", type=Path, help="a log to use instead of a synthetic 10-minute 1 kHz one")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="mca-bench-stages-"))
    log = a.log
    if log is None:
        from synthetic import write_synthetic_csv

        log = tmp / "ten_minutes.csv"
        write_synthetic_csv(log, 600.0, 1000.0)
    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {log.name}, MCA at {a.rate_hz:g} Hz")
    t = Laps()
    import numpy as np

    from mca_cli.commands import pipeline as P
    from mca_cli.commands.options import TraceOptions
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.conventions import specific_force
    from mca_cli.core.engine import Engine, block_columns
    from mca_cli.io.stream import file_blocks
    from mca_cli.io.traces import TraceWriter
    from mca_cli.render.figuredata import replay_reducer
    t.lap("imports (the command's modules)")
    setup = load_setup(rate_hz=a.rate_hz)
    t.lap("the setup (geometry, washout, map)")
    blocks = file_blocks(log, a.rate_hz)
    t.lap(f"first pass: the scan ({log.stat().st_size >> 20} MB)")
    parts = list(blocks)
    t.lap(f"second pass: resampled ({blocks.samples} samples)")
    from mca_cli.core.jit import import_numba

    import_numba()
    t.lap("numba's import")
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=True)
    t.lap("the cached kernel loaded")
    outs = [(tt, acc, om, eng.step_block(acc, om)) for tt, acc, om in parts]
    t.lap("the kernel")
    from mca_cli.analysis import report

    report.compile_loops()
    t.lap("the report's cached loops loaded")
    sink = P.ReportSink(setup, True)
    for tt, acc, om, b in outs:
        sink.add(P.Samples(tt, specific_force(acc), om, b))
    sink.finish().report(eng.latched, algorithm="adaptive", inputs={}, notes=())
    t.lap("the report's sums")
    for fmt in ("csv", "parquet"):
        path = tmp / f"traces.{fmt}"
        with TraceWriter(path, fmt) as w:
            for tt, acc, om, b in outs:
                w.write(block_columns(tt, b, specific_force(acc), om))
        t.lap(f"the trace file, {fmt} ({path.stat().st_size >> 20} MB)")
    style = TraceOptions().style
    red = replay_reducer(setup.geometry, blocks.expected_samples, blocks.rate_hz, True, setup.start_factors[0], style,
                         mode=setup.washout.adaptive.mode)
    for tt, _acc, _om, b in outs:
        red.add(tt, np.hstack([b.lengths_m, b.velocities_mps, b.scale[:, None]]))
    figure = red.finish()
    t.lap("the figure's reducer")
    from mca_cli.render import timeplots
    from mca_cli.render.mpl import pyplot

    pyplot()
    t.lap("matplotlib's import (plot process)")
    timeplots.plot_actuators(tmp / "actuators.png", figure, setup.geometry, adaptive=True, title=log.name,
                             style=style, also_png=None)
    t.lap("the actuator figure drawn (plot process)")
    t.total()


if __name__ == "__main__":
    main()
