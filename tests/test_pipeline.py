"""The one streamed path (commands/pipeline.py): read → engine → sinks gives what the whole
drive in memory gives, whatever the blocks; spools give back what was written, to the bit;
and memory does not grow with the drive's length."""

from __future__ import annotations

from dataclasses import replace

import pickle
import tracemalloc

import numpy as np
import pytest

from mca_cli.analysis.path_limits import path_limit_watch
from mca_cli.analysis.report import replay_report
from mca_cli.commands import pipeline
from mca_cli.commands.compare import compare_drive
from mca_cli.commands.options import TraceOptions
from mca_cli.commands.regress import measure_drive, metrics
from mca_cli.commands.runin import runin_drives
from mca_cli.config.loaded_setup import load_setup
from mca_cli.io.drive import Drive
from mca_cli.io.drive_spool import ColumnSpool, spool_drive
from mca_cli.io.stream import Blocks, drive_blocks
from mca_cli.render.figuredata import figure5_data
from mca_cli.render.style import FigureStyle
from synthetic import synthetic_motion
from test_streaming import assert_reports_equal

RATE = 100.0
SETUP = load_setup(rate_hz=RATE)


def _drive(seconds: float, seed: int = 3) -> Drive:
    m = synthetic_motion(0, int(seconds * RATE), RATE, seed)
    m[:, 1:3] *= 2.5   # hard enough that the adaptive factor latches and classical leaves a limit
    return Drive(m[:, 0], m[:, 1:4], m[:, 4:7], "synthetic.csv", ("a note",))


def _spooled(drive: Drive, folder, block_rows: int):
    """The drive through a spool, replayed in blocks of block_rows (not the engine's size)."""
    spooled = spool_drive(drive_blocks(drive, 1000), folder)
    blocks = spooled.blocks

    class Small:
        source, samples, notes = spooled.source, spooled.samples, spooled.notes

        def blocks(self):
            return blocks(block_rows)
    return Small()


def test_a_spool_gives_back_its_rows_to_the_bit_in_any_blocks(tmp_path):
    rng = np.random.default_rng(0)
    rows = rng.standard_normal((1000, 5))
    spool = ColumnSpool(tmp_path / "s.f64", 5)
    for a, b in ((0, 7), (7, 400), (400, 1000)):
        spool.append(rows[a:b])
    np.testing.assert_array_equal(np.vstack(list(spool.read(64))), rows)
    with spool.reader() as take:
        assert take(3).shape == (3, 5) and take(2000).shape == (997, 5) and take(5).shape == (0, 5)
    again = pickle.loads(pickle.dumps(spool))   # a task on another process reads the same file
    np.testing.assert_array_equal(np.vstack(list(again.read())), rows)
    with pytest.raises(ValueError, match="5 columns"):
        ColumnSpool(tmp_path / "t.f64", 5).append(rows[:, :4])


@pytest.mark.parametrize("algorithm", ["classical", "adaptive"])
def test_streamed_report_equals_the_whole_drives(tmp_path, algorithm):
    drive = _drive(40.0)
    whole = pipeline.run(SETUP, drive, adaptive=algorithm == "adaptive")
    rep_w = replay_report(whole, SETUP.geometry, algorithm=algorithm, inputs={})
    rep_s, run = pipeline.report_run(SETUP, _spooled(drive, tmp_path, 331), algorithm)
    assert run.samples == drive.n and run.latched == whole.latched
    assert_reports_equal(rep_s.to_json(), rep_w.to_json())
    assert pipeline.violated(SETUP, drive, adaptive=algorithm == "adaptive") == rep_w.violated


def test_compare_streamed_equals_whole_arrays(tmp_path, monkeypatch):
    """compare over a spool in small blocks: each report is the whole run's, and Figure 5 is
    the figure of the whole runs' arrays."""
    import mca_cli.render.timeplots as timeplots

    drive = _drive(60.0)
    drawn = {}
    monkeypatch.setattr(timeplots, "plot_figure5", lambda path, data, **kw: drawn.update(data=data, **kw))
    style = FigureStyle(zoom_beyond_s=30.0)
    c = compare_drive(SETUP, _spooled(drive, tmp_path, 517), tmp_path / "out",
                      options=TraceOptions(style=style, html=False))
    classical = pipeline.run(SETUP, drive, adaptive=False, start=(1.0, 1.0))
    adaptive = pipeline.run(SETUP, drive, adaptive=True)
    for name, res in (("classical", classical), ("adaptive", adaptive)):
        paths = path_limit_watch(SETUP.washout, SETUP.map) if name == "adaptive" else None
        want = replay_report(res, SETUP.geometry, algorithm=name, inputs={"drive": "synthetic.csv", **SETUP.inputs()},
                             notes=drive.notes, cost=SETUP.cost, paths=paths,
                             mode=SETUP.washout.adaptive.mode if name == "adaptive" else None)
        assert_reports_equal(c.reports[name].to_json(), want.to_json())
    assert c.reports["classical"].violated and c.reports["adaptive"].scale_min < 0.99
    exc = np.abs(classical.block.lengths_m - SETUP.geometry.mid_length_m).max(axis=0)
    assert c.figure5_actuator == int(np.argmax(exc)) + 1
    want = figure5_data(drive.time_s, RATE, classical.block, adaptive.block, SETUP.geometry, c.figure5_actuator - 1,
                        1.0, style, mode=SETUP.washout.adaptive.mode)
    got = drawn["data"]
    np.testing.assert_allclose(got.rows, want.rows, rtol=0, atol=1e-12)
    assert [(e.key, e.time_s) for e in got.events] == [(e.key, e.time_s) for e in want.events]
    assert len(got.zooms) == len(want.zooms) > 0 and got.extra == want.extra
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "adaptive_traces.csv", "classical_traces.csv", "comparison.json", "comparison.md"]   # figure drawn elsewhere


def test_runin_and_regress_stream_what_the_whole_drives_give(tmp_path):
    drives = [_drive(30.0, seed=5), _drive(20.0, seed=6)]
    (scale, filt), records = runin_drives(SETUP, [_spooled(d, tmp_path, 257) for d in drives])
    start = SETUP.start_factors
    latch = replace(SETUP, washout=replace(SETUP.washout, adaptive=replace(SETUP.washout.adaptive, mode="latch")))
    for d, rec in zip(drives, records):   # the run-in latches, whatever the washout's mode
        res = pipeline.run(latch, d, adaptive=True, start=start)
        rep = replay_report(res, SETUP.geometry, algorithm="adaptive", inputs={})
        assert rec["samples"] == d.n and rec["length_violation_samples"] == rep.violations.length.samples
        start = res.latched
    assert (scale, filt) == start and scale < 1.0
    got = measure_drive(SETUP, _spooled(drives[0], tmp_path, 999))
    for alg in ("classical", "adaptive"):
        res = pipeline.run(SETUP, drives[0], adaptive=alg == "adaptive")
        want = metrics(replay_report(res, SETUP.geometry, algorithm=alg, inputs={}))
        assert got[alg] == pytest.approx(want, rel=1e-9, abs=1e-12)


def _generated_blocks(samples: int, block: int = 4096) -> Blocks:
    """A long synthetic drive made block by block: nothing of it is held but the block."""
    def gen():
        for a in range(0, samples, block):
            m = synthetic_motion(a, min(block, samples - a), RATE, 7)
            yield m[:, 0], m[:, 1:4], m[:, 4:7]
    return Blocks("generated", RATE, gen(), samples)


def _peak_through_the_sinks(samples: int, folder) -> int:
    from mca_cli.render.figuredata import replay_reducer

    blocks = _generated_blocks(samples)
    sinks = [pipeline.ReportSink(SETUP), pipeline.TraceSink(folder / f"t{samples}.parquet", "parquet", 50),
             pipeline.FigureSink(replay_reducer(SETUP.geometry, samples, RATE, True, 1.0, FigureStyle(),
                                                           mode=SETUP.washout.adaptive.mode),
                                 lambda s: np.hstack([s.block.lengths_m, s.block.velocities_mps, s.block.scale[:, None]])),
             pipeline.SpoolSink(folder / f"s{samples}.f64")]
    tracemalloc.start()
    try:
        pipeline.stream(blocks, pipeline.MCAStage(SETUP, adaptive=True), sinks)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_memory_through_the_sinks_does_not_grow_with_the_drive(tmp_path):
    """A drive 16 times longer through the report, the traces, the figure and a spool: the peak
    of what numpy holds stays that of a few blocks (~10 MB, give or take the sink threads'
    overlap), where holding the longer drive's engine output alone would take 100 MB more. Each
    the least of two runs: how many blocks wait between the threads at the peak depends on the
    machine's other load (a loaded run once held 4 MB more), a growth with the drive shows in both.
    The bound is on the difference: a ratio of 1.5 failed twice in loaded CI runs at 1.50 and 1.53
    (7.2 against 11.0 MB), a block or two of overlap, where the drive's growth is 100 MB."""
    _peak_through_the_sinks(8192, tmp_path)   # compiled kernels and imports out of the count
    short, long = (min(_peak_through_the_sinks(n, tmp_path) for _ in range(2)) for n in (20_000, 320_000))
    assert long - short < 8e6, (short, long)
