"""Streaming (issue 6): a drive replayed block by block from its file gives the traces and
the report of the whole-drive replay, and the report's accumulators over many blocks equal
the whole-array computations."""

from __future__ import annotations


import numpy as np
import pyarrow.csv as pacsv
import pytest

from mca_cli.commands import pipeline
from mca_cli.commands.options import TraceOptions
from mca_cli.io.drive import Drive, write_drive_csv
from mca_cli.core.engine import Engine, run_drive
from mca_cli.analysis.fidelity import FidelitySums, fidelity
from mca_cli.render.envelope import EnvelopeSums
from mca_cli.analysis.report import ReportSums, replay_report
from mca_cli.config.loaded_setup import load_setup
from mca_cli.io.stream import load_drive
from mca_cli.io.stream import file_blocks
from synthetic import synthetic_motion
from mca_cli.io.traces import TraceWriter
from mca_cli.analysis.violations import ViolationCounter, violations

RATE = 100.0


def _drive(n=3000, rate=RATE, jitter=0.0, seed=1):
    m = synthetic_motion(0, n, rate, seed)
    m[:, 1:3] *= 2.5
    if jitter:
        m[:, 0] += np.random.default_rng(seed).uniform(-jitter, jitter, n) / rate
        m[0, 0] = 0.0
    return Drive(m[:, 0], m[:, 1:4], m[:, 4:7], "synthetic.csv")


def _flat(d, p=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, f"{p}.{k}")
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _flat(v, f"{p}[{i}]")
    else:
        yield p, d


def assert_reports_equal(a, b, tol=1e-9):
    fa, fb = dict(_flat(a)), dict(_flat(b))
    assert fa.keys() == fb.keys()
    for k, x in fa.items():
        y = fb[k]
        if isinstance(x, float) and isinstance(y, float):
            assert abs(x - y) <= tol * max(1.0, abs(x)), (k, x, y)
        else:
            assert x == y, (k, x, y)


# uniform (passed through), resampled linearly, and a 1 kHz log averaged to the MCA rate
@pytest.mark.parametrize("jitter, log_rate", [(0.0, RATE), (0.3, RATE), (0.0, 1000.0), (0.3, 1000.0)])
def test_streamed_replay_equals_whole(tmp_path, jitter, log_rate, monkeypatch):
    setup = load_setup(rate_hz=RATE)
    path = tmp_path / "synthetic.csv"
    write_drive_csv(_drive(n=int(30 * log_rate), rate=log_rate, jitter=jitter), path)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 4096)  # many small reader chunks
    opts = TraceOptions(fmt="csv", plots=False)
    blocks = file_blocks(path, RATE, block_samples=97)   # and engine blocks not aligned to them
    rep_s = pipeline.replay_blocks(setup, blocks, tmp_path / "stream", algorithm="adaptive", options=opts)
    whole = load_drive(path, None, RATE)
    rep_w = pipeline.replay(setup, whole, tmp_path / "whole", algorithm="adaptive", options=opts)
    assert rep_s.scale_min < 0.99
    assert_reports_equal(rep_s.to_json(), rep_w.to_json())
    ts = pacsv.read_csv(tmp_path / "stream" / "traces.csv")
    tw = pacsv.read_csv(tmp_path / "whole" / "traces.csv")
    assert ts.num_rows == tw.num_rows == whole.n
    for c in tw.column_names:
        np.testing.assert_allclose(ts[c].to_numpy(), tw[c].to_numpy(), rtol=0, atol=1e-12, err_msg=c)


@pytest.mark.parametrize("log_rate, mca_rate, start_s", [(1000.0, 100.0, 0.0), (1000.0, 200.0, 12.345),
                                                        (997.0, 100.0, -3.0), (250.0, 100.0, 0.0)])
def test_averaged_blocks_equal_resample_drive_to_the_bit(tmp_path, log_rate, mca_rate, start_s, monkeypatch):
    """A log at least twice the MCA rate, box-averaged chunk by chunk (the running integral
    carried), gives exactly the whole drive's resample_drive, notes included."""
    from mca_cli.io.drive import read_drive
    from mca_cli.io.resample import resample_drive

    d = _drive(n=int(40 * log_rate), rate=log_rate, jitter=0.2, seed=4)
    d = Drive(d.time_s + start_s, d.accel_mps2, d.omega_radps, d.source)
    path = tmp_path / "fast.csv"
    write_drive_csv(d, path)
    whole = resample_drive(read_drive(path), mca_rate)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 1 << 15)
    blocks = file_blocks(path, mca_rate, block_samples=333)
    parts = list(blocks)
    assert len(parts) > 5
    for i, want in enumerate((whole.time_s, whole.accel_mps2, whole.omega_radps)):
        np.testing.assert_array_equal(np.concatenate([p[i] for p in parts]), want)
    assert blocks.notes == list(whole.notes) and any("averaged over each" in n for n in whole.notes)


def test_a_log_whose_rate_falls_after_its_first_chunk_streams_as_the_whole(tmp_path, monkeypatch):
    """The first chunk at 1 kHz (averaging), the rest at 120 Hz: the whole log's mean rate is
    below twice the MCA's, so resample_drive interpolates; the stream, which knows the whole
    log's rate from its first pass, does the same to the bit."""
    from mca_cli.io.drive import read_drive
    from mca_cli.io.resample import resample_drive

    fast = np.arange(0, 2.0, 0.001)
    slow = 2.0 + np.arange(1, 40 * 120) / 120.0
    t = np.concatenate([fast, slow])
    m = synthetic_motion(0, t.size, 1000.0, 2)
    path = tmp_path / "mixed.csv"
    write_drive_csv(Drive(t, m[:, 1:4], m[:, 4:7], "mixed.csv"), path)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 1 << 15)
    whole = resample_drive(read_drive(path), RATE)
    parts = list(file_blocks(path, RATE, block_samples=333))
    for i, want in enumerate((whole.time_s, whole.accel_mps2, whole.omega_radps)):
        np.testing.assert_array_equal(np.concatenate([p[i] for p in parts]), want)
    setup = load_setup(rate_hz=RATE)
    opts = TraceOptions(fmt="csv", plots=False)
    rep = pipeline.replay_file(setup, path, tmp_path / "out", algorithm="classical", options=opts)
    assert rep.inputs["drive"] == "mixed.csv" and any("linear" in n for n in rep.notes)


def test_a_bad_cell_is_refused_before_anything_is_written(tmp_path):
    setup = load_setup(rate_hz=RATE)
    path = tmp_path / "bad.csv"
    path.write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n0.01,0,0,x,0,0,0\n")
    with pytest.raises(ValueError, match="bad.csv"):
        pipeline.replay_file(setup, path, tmp_path / "out", algorithm="classical")
    assert not (tmp_path / "out").exists()


def test_report_sums_over_blocks_equal_whole():
    setup = load_setup(rate_hz=RATE)
    d = _drive(4000)
    eng = Engine(setup.geometry, setup.washout, setup.map, adaptive=True)
    res = run_drive(eng, d.time_s, d.accel_mps2, d.omega_radps)
    whole = replay_report(res, setup.geometry, algorithm="adaptive", inputs={})
    sums = ReportSums(setup.geometry, RATE)
    for a in range(0, res.n, 333):
        sl = slice(a, a + 333)
        sums.add(res.time_s[sl], res.block.rows(a, a + 333), res.veh_f_mps2[sl], res.veh_w_radps[sl])
    assert_reports_equal(sums.report(res.latched, algorithm="adaptive", inputs={}).to_json(), whole.to_json())


def _xcorr_delay_direct(veh, sim, max_lag):
    """Slow oracle: the Pearson r of the overlap at every lag, by direct sums."""
    best, lag = -np.inf, 0
    for k in sorted(range(-max_lag, max_lag + 1), key=lambda k: (abs(k), k > 0)):
        v, s = (veh[:veh.size - k], sim[k:]) if k >= 0 else (veh[-k:], sim[:sim.size + k])
        r = np.corrcoef(v, s)[0, 1]
        if r > best + 1e-12:
            best, lag = r, k
    return lag


def test_fidelity_sums_equal_whole_and_oracle():
    rng = np.random.default_rng(4)
    n = 3000
    vf = np.column_stack([np.sin(np.arange(n) / 40), rng.standard_normal(n), 9.80665 + rng.standard_normal(n)])
    sf = 0.6 * np.roll(vf, 23, axis=0) + 0.1 * rng.standard_normal((n, 3))
    vw = 0.1 * rng.standard_normal((n, 3))
    sw = 0.5 * np.roll(vw, -7, axis=0)
    whole = fidelity(vf, vw, sf, sw, RATE, max_delay_s=0.5)
    sums = FidelitySums(RATE, max_delay_s=0.5)
    for a in range(0, n, 41):  # blocks shorter than the 50-sample lag window
        sums.add(vf[a:a + 41], vw[a:a + 41], sf[a:a + 41], sw[a:a + 41])
    assert_reports_equal(sums.result(), whole)
    assert round(whole["specific_force"]["x"]["delay_s"] * RATE) == _xcorr_delay_direct(vf[:, 0], sf[:, 0], 50) == 23
    assert round(whole["angular_rate"]["y"]["delay_s"] * RATE) == -7


def test_violation_counter_over_blocks_equals_whole():
    setup = load_setup()
    g = setup.geometry
    rng = np.random.default_rng(5)
    n = 2000
    lengths = g.mid_length_m + 0.3 * rng.standard_normal((n, 6))
    vel = 0.4 * rng.standard_normal((n, 6))
    t = np.arange(n) / RATE
    counter = ViolationCounter(g, 1 / RATE)
    for a in range(0, n, 123):
        counter.add(t[a:a + 123], lengths[a:a + 123], vel[a:a + 123])
    assert counter.result() == violations(t, lengths, vel, g, 1 / RATE)


def test_trace_writer_decimates_across_blocks(tmp_path):
    n = 1000
    cols = {c: np.arange(n, dtype=float) for c in __import__("mca_cli.io.traces", fromlist=["x"]).TRACE_COLUMNS}
    cols["critical"] = np.arange(n)
    with TraceWriter(tmp_path / "t.parquet", "parquet", decimate=7, columns=["l1"]) as w:
        for a in range(0, n, 33):
            w.write({k: v[a:a + 33] for k, v in cols.items()})
    import pyarrow.parquet as pq

    t = pq.read_table(tmp_path / "t.parquet")
    assert t.column_names == ["time", "l1"]
    np.testing.assert_array_equal(t["time"].to_numpy(), np.arange(0, n, 7))


def test_envelope_keeps_extremes():
    t = np.arange(50_000) / RATE
    y = np.column_stack([np.sin(t), np.cos(3 * t)])
    y[31_337, 0] = 5.0
    env = EnvelopeSums(t.size)
    for a in range(0, t.size, 4097):
        env.add(t[a:a + 4097], y[a:a + 4097])
    te, ye = env.arrays()
    assert te.size <= 4100 and np.all(np.diff(te) >= 0)
    np.testing.assert_array_equal(ye.max(axis=0), y.max(axis=0))
    np.testing.assert_array_equal(ye.min(axis=0), y.min(axis=0))


def _stream_equals_whole(path, rate, monkeypatch, chunk_bytes):
    from mca_cli.io.drive import read_drive
    from mca_cli.io.resample import resample_drive

    whole = resample_drive(read_drive(path), rate)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", chunk_bytes)
    blocks = file_blocks(path, rate, block_samples=97)
    parts = list(blocks)
    assert len(parts) >= 2
    for i, want in enumerate((whole.time_s, whole.accel_mps2, whole.omega_radps)):
        np.testing.assert_array_equal(np.concatenate([p[i] for p in parts]), want)
    assert blocks.notes == list(whole.notes)


@pytest.mark.parametrize("log_rate", [50.0, 150.0])
def test_slow_log_ending_on_a_grid_point_streams(tmp_path, log_rate, monkeypatch):
    """A log slower than twice the MCA rate whose last stamp is a grid point (a 50 Hz log at
    100 Hz always is): the final point interpolates in the last chunk with its carried sample."""
    n = int(30 * log_rate) + 1
    m = synthetic_motion(0, n, log_rate, 3)
    path = tmp_path / "slow.csv"
    write_drive_csv(Drive(np.arange(n) / log_rate, m[:, 1:4], m[:, 4:7], "slow.csv"), path)
    _stream_equals_whole(path, RATE, monkeypatch, 2000)


def test_box_average_counts_grid_points_as_resample_drive(tmp_path, monkeypatch):
    """The last stamp just below a grid point (1.1999999999887998 s at 100 Hz): the number of
    output samples is resample_drive's, from the same expression."""
    t = np.arange(1201) / 1000.0
    t[-1] = 1.1999999999887998   # t/step and t*rate floor to different counts here
    m = synthetic_motion(0, t.size, 1000.0, 5)
    rows = ["time,ax,ay,az,wx,wy,wz"] + [f"{float(ti)!r}," + ",".join(f"{v:.7g}" for v in r)
                                           for ti, r in zip(t, m[:, 1:7])]
    path = tmp_path / "edge.csv"
    path.write_text("\n".join(rows) + "\n")
    _stream_equals_whole(path, RATE, monkeypatch, 4000)


def test_a_gap_after_the_first_chunk_is_reported_by_the_stream(tmp_path, monkeypatch):
    """2 s at 250 Hz, then 1 kHz with a 31 ms hole: by the whole log's median (1 ms) a gap,
    though not by the first chunk's (4 ms). The stream's first pass reports it, with its row;
    nothing is written."""
    from mca_cli.errors import InputError

    t = np.concatenate([np.arange(0, 2.0, 0.004), 2.031 + np.arange(0, 20.0, 0.001)])
    m = synthetic_motion(0, t.size, 1000.0, 6)
    path = tmp_path / "gap.csv"
    write_drive_csv(Drive(t, m[:, 1:4], m[:, 4:7], "gap.csv"), path)
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 2000)
    with pytest.raises(InputError, match="row 502, column 'time': gap"):
        file_blocks(path, RATE)
    setup = load_setup(rate_hz=RATE)
    with pytest.raises(InputError, match="gap"):
        pipeline.replay_file(setup, path, tmp_path / "out", algorithm="classical",
                             options=TraceOptions(plots=False))
    assert not (tmp_path / "out").exists()


def test_step_histogram_bounds_the_median_from_below_within_a_bin():
    """The stream judges gaps by a lower bound of the whole log's median step (np.median, as
    read_drive): never above it, and within a 1 % bin of the lower middle step."""
    from mca_cli.io.rules import StepHistogram

    rng = np.random.default_rng(1)
    for _ in range(500):
        dt = np.exp(rng.normal(np.log(1e-3), rng.uniform(0, 2), rng.integers(1, 400)))
        h = StepHistogram()
        for part in np.array_split(dt, rng.integers(1, 5)):
            h.add(part)
        bound = h.median_lower_bound()
        lower_middle = np.sort(dt)[(dt.size - 1) // 2]
        assert bound <= np.median(dt) and bound <= lower_middle < bound * 1.0102
    assert StepHistogram().median_lower_bound() == 0.0


def test_a_jittery_log_without_gaps_still_streams(tmp_path, monkeypatch):
    """Stamps jittered so that the smallest and largest steps differ 20-fold but no step is 10x
    the median: still streamed, equal to the whole-drive result."""
    rng = np.random.default_rng(8)
    t = np.arange(40000) / 1000.0 + rng.uniform(-0.00045, 0.00045, 40000)
    t[0] = 0.0
    t = np.sort(t)
    m = synthetic_motion(0, t.size, 1000.0, 9)
    path = tmp_path / "jitter.csv"
    write_drive_csv(Drive(t, m[:, 1:4], m[:, 4:7], "jitter.csv"), path)
    dt = np.diff(np.round(t, 9))
    assert dt.max() > 10 * dt.min() and dt.max() < 10 * np.median(dt)
    _stream_equals_whole(path, RATE, monkeypatch, 1 << 16)


def _clean_rows(n=151, rate=150.0, az=0.0):
    return [f"{k / rate!r},0,0,{az!r},0,0,0" for k in range(n)]


@pytest.mark.parametrize("case", ["blank_line_first", "column_twice", "nul_in_extra_column"])
def test_the_stream_refuses_what_read_drive_refuses(tmp_path, case):
    """pyarrow alone would let these pass; the one set of reading rules refuses them, with the
    same line whether the log is streamed or read whole."""
    from mca_cli.io.drive import read_drive
    from mca_cli.errors import InputError

    head, rows = "time,ax,ay,az,wx,wy,wz", _clean_rows()
    text = {"blank_line_first": "\n" + head + "\n" + "\n".join(rows),
            "column_twice": head + ",ax\n" + "\n".join(r + ",0" for r in rows),
            "nul_in_extra_column": head + ",note\n" + "\n".join(r + (",a\x00b" if i == 120 else ",x")
                                                              for i, r in enumerate(rows))}[case]
    path = tmp_path / f"{case}.csv"
    path.write_text(text + "\n")
    with pytest.raises(InputError) as whole:
        read_drive(path)
    with pytest.raises(InputError) as streamed:
        list(file_blocks(path, RATE))
    assert str(streamed.value) == str(whole.value)


def test_gravity_at_the_threshold_is_decided_once(tmp_path, monkeypatch):
    """Mean az within rounding of 0.5 g, summed chunk by chunk: the stream and the whole read
    are one pipeline, so they agree (here: accepted, as 0.5 g is not above 0.5 g)."""
    from mca_cli.conventions import G
    from mca_cli.io.drive import read_drive

    path = tmp_path / "g.csv"
    path.write_text("time,ax,ay,az,wx,wy,wz\n" + "\n".join(_clean_rows(231, 100.0, 0.5 * G)) + "\n")
    monkeypatch.setattr("mca_cli.io.csv_reader.READ_BLOCK_BYTES", 200)
    d = read_drive(path)
    parts = list(file_blocks(path, RATE))
    np.testing.assert_array_equal(np.concatenate([p[1] for p in parts]), d.accel_mps2)


def test_absurd_time_stamps_are_refused_as_implausible(tmp_path):
    from mca_cli.errors import InputError

    path = tmp_path / "t.csv"
    path.write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,0,0,0,0\n1e306,0,0,0,0,0,0\n2e306,0,0,0,0,0,0\n")
    with pytest.raises(InputError, match="time step .* longer than a motion logger's"):
        file_blocks(path, RATE)
