"""Nothing lost or half-written (docs/conventions.md): an interrupted or failing run leaves --out as it
was (or complete), never a truncated file, a staging folder, or an old report beside new
traces."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from commandline import mca_command
from mca_cli.io.drive import Drive, write_drive_csv

ROOT = Path(__file__).resolve().parents[1]
LAP = ROOT / "sample_drives" / "monza_qss_lap.csv"


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every entry below folder, hidden ones included, with file bytes."""
    if not folder.exists():
        return {}
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def long_drive(tmp_path_factory) -> Path:
    """Four minutes at 1 kHz (240 000 rows): long enough that a replay runs for seconds."""
    path = tmp_path_factory.mktemp("long") / "long_1khz.csv"
    rng = np.random.default_rng(7)
    n = 240_000
    t = np.arange(n) / 1000.0
    accel = np.column_stack([2.0 * np.sin(0.5 * t), 3.0 * np.sin(0.31 * t), 0.3 * rng.standard_normal(n)])
    omega = np.column_stack([0.02 * rng.standard_normal(n), 0.02 * rng.standard_normal(n), 0.2 * np.sin(0.31 * t)])
    write_drive_csv(Drive(t, accel, omega, "long"), path)
    return path


def _reading(proc: subprocess.Popen, path: Path) -> bool:
    """True while the process holds `path` open: it is reading that log (Linux /proc)."""
    try:
        fds = list(Path(f"/proc/{proc.pid}/fd").iterdir())
    except OSError:
        return False
    for fd in fds:
        try:
            if Path(fd.readlink()) == path.resolve():
                return True
        except OSError:
            continue
    return False


def _interrupt(args, cwd: Path, when, sig=signal.SIGINT, timeout=120) -> subprocess.CompletedProcess:
    """Start `mca args`, wait until when(proc) is true (or the process ends), send sig."""
    proc = subprocess.Popen([*mca_command(), *map(str, args)], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    sent = False
    while proc.poll() is None and time.monotonic() < deadline:
        if when(proc):
            proc.send_signal(sig)
            sent = True
            break
        time.sleep(0.002)
    out, err = proc.communicate(timeout=timeout)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), sent


def _staging_in(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if ".staging-" in p.name or p.name.endswith(".tmp")]


@pytest.mark.parametrize("phase", ["while reading", "while writing outputs"])
def test_sigint_leaves_the_previous_complete_run_untouched(tmp_path, long_drive, phase):
    out = tmp_path / "out"
    # a previous complete run (of another drive) in --out
    first = subprocess.run([*mca_command(), "replay", str(LAP), "--out", str(out), "--quiet"],
                           capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    before = snapshot(tmp_path)
    assert {"traces.csv", "report.json", "report.md", "actuators.png"} <= set(snapshot(out))

    if phase == "while reading":
        when = lambda proc: _reading(proc, long_drive)  # noqa: E731  (the log is open: parsing it)
    else:
        when = lambda proc: bool(_staging_in(tmp_path))  # noqa: E731  (the staging folder exists: writing)
    res, sent = _interrupt(["compare", long_drive, "--out", out, "--quiet"], tmp_path, when)
    assert sent, f"the run ended before it could be interrupted: {res.stderr}"
    assert res.returncode == 130, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr
    assert res.stderr.strip() == "mca: interrupted; no output was written"
    assert snapshot(tmp_path) == before, "the output folder changed, or a staging folder was left"


def test_sigint_into_a_new_folder_leaves_nothing(tmp_path, long_drive):
    out = tmp_path / "deep" / "er" / "out"
    res, sent = _interrupt(["replay", long_drive, "--out", out, "--quiet"], tmp_path,
                           lambda proc: bool(list(tmp_path.rglob("*.staging-*"))))
    assert sent and res.returncode == 130, (res.returncode, res.stderr)
    assert list(tmp_path.iterdir()) == [], "created folders or staging left behind"


def test_sigterm_is_a_clean_stop_too(tmp_path, long_drive):
    out = tmp_path / "out"
    res, sent = _interrupt(["replay", long_drive, "--out", out, "--quiet"], tmp_path,
                           lambda proc: bool(_staging_in(tmp_path)), sig=signal.SIGTERM)
    assert sent and res.returncode == 143, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr and "terminated" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_sigint_on_runin_keeps_the_old_latched_file(tmp_path, long_drive):
    lat = tmp_path / "latched.yaml"
    lat.write_text("# an older run-in\n", encoding="utf-8")
    # the long drive four times: when the first is being read, three more are still to come
    res, sent = _interrupt(["runin", LAP, *[long_drive] * 4, "--out", lat, "--quiet"], tmp_path,
                           lambda proc: _reading(proc, long_drive))
    assert sent and res.returncode == 130, (res.returncode, res.stderr)
    assert lat.read_text(encoding="utf-8") == "# an older run-in\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latched.yaml"]


# --- failures mid-way (Python API) ----------------------------------------------------------

def test_a_failure_while_plotting_leaves_out_as_it_was(tmp_path, monkeypatch):
    from mca_cli.commands import pipeline
    from mca_cli.commands.compare import compare_drive
    from mca_cli.render import timeplots
    from mca_cli.config.loaded_setup import load_setup
    from mca_cli.io.stream import load_drive

    setup = load_setup()
    drive = load_drive(LAP, None, setup.washout.rate_hz)
    out = tmp_path / "out"
    pipeline.replay(setup, drive, out, algorithm="classical")
    before = snapshot(tmp_path)

    def broken(*args, **kwargs):
        Path(args[0]).write_bytes(b"half a png")  # something half-written in the staging folder
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(timeplots, "plot_actuators", broken)
    monkeypatch.setattr(timeplots, "plot_figure5", broken)
    with pytest.raises(RuntimeError, match="disk on fire"):
        pipeline.replay(setup, drive, out, algorithm="adaptive")
    assert snapshot(tmp_path) == before
    with pytest.raises(RuntimeError, match="disk on fire"):
        compare_drive(setup, drive, out)
    assert snapshot(tmp_path) == before
    fresh = tmp_path / "fresh"
    with pytest.raises(RuntimeError):
        compare_drive(setup, drive, fresh)
    assert not fresh.exists() and snapshot(tmp_path) == before


def test_a_failure_while_writing_traces_via_the_cli_writes_nothing(tmp_path, monkeypatch, capsys):
    """An unexpected error is an internal error (exit 3), and still leaves nothing behind."""
    from mca_cli.io import traces
    from mca_cli.cli import main

    def broken(*args, **kwargs):
        raise MemoryError("out of memory")

    for name in ("write_traces", "TraceWriter"):
        if hasattr(traces, name):
            monkeypatch.setattr(traces, name, broken)
    import mca_cli.commands.pipeline as pipeline

    for name in ("write_traces", "TraceWriter"):
        if hasattr(pipeline, name):
            monkeypatch.setattr(pipeline, name, broken)
    rc = main(["replay", str(LAP), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3 and "internal error" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# --- stale outputs never stand beside new ones -----------------------------------------------

def test_an_older_runs_files_never_stand_beside_new_ones(tmp_path, capsys):
    from mca_cli.cli import main

    out = tmp_path / "out"
    assert main(["compare", str(LAP), "--out", str(out), "--quiet"]) == 0
    assert {"comparison.json", "figure5.png", "classical_traces.csv"} <= {p.name for p in out.iterdir()}
    assert main(["replay", str(LAP), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.json", "report.md", "traces.csv"]
    assert main(["replay", str(LAP), "--out", str(out), "--quiet", "--no-plots", "--format", "parquet",
                 "--algorithm", "adaptive", "--no-html"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["report.json", "report.md", "traces.parquet"]
    assert json.loads((out / "report.json").read_text())["algorithm"] == "adaptive"
    # a failed run afterwards changes nothing
    before = snapshot(out)
    assert main(["replay", str(LAP), "--out", str(out), "--columns", "nosuch", "--quiet"]) == 2
    assert snapshot(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    # files that are not ours are left alone
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["replay", str(LAP), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"


def test_a_stop_just_after_the_staging_folder_is_made_leaves_nothing(tmp_path, monkeypatch):
    """Ctrl-C arriving the instant the staging folder exists (before it is named): the folder
    still goes, and the stop is delivered."""
    import tempfile

    from mca_cli.io import outputs

    real = tempfile.mkdtemp

    def mkdtemp_then_sigint(*args, **kwargs):
        made = real(*args, **kwargs)
        signal.raise_signal(signal.SIGINT)
        return made

    monkeypatch.setattr(outputs.tempfile, "mkdtemp", mkdtemp_then_sigint)
    with pytest.raises(KeyboardInterrupt):
        with outputs.staged_output(tmp_path / "out") as stage:
            stage.path("report.md").write_text("x")
    assert list(tmp_path.iterdir()) == []
    assert not outputs.stopped_after_commit()


def _group_alive(pgid: int) -> list[str]:
    """The processes of a process group that have not ended (zombies aside)."""
    out = subprocess.run(["ps", "-o", "pid=,stat=", "-g", str(pgid)], capture_output=True, text=True).stdout
    return [ln for ln in out.splitlines() if ln.split() and not ln.split()[1].startswith("Z")]


@pytest.mark.parametrize("command, sig", [("batch", signal.SIGINT), ("batch", signal.SIGTERM), ("tune", signal.SIGINT)])
def test_ctrl_c_on_a_pool_of_processes_stops_every_worker_quietly(tmp_path, long_drive, command, sig):
    """Ctrl-C reaches the whole process group: the forked workers printed the command's stop
    as a traceback each (tune), and could outlive it for ever, each holding the other end of
    its task queue (batch)."""
    import os
    import shutil

    folder = tmp_path / "drives"
    folder.mkdir()
    for k in range(3):
        shutil.copy(long_drive if command == "batch" else LAP, folder / f"d{k}.csv")
    args = [str(folder), "--out", str(tmp_path / ("b" if command == "batch" else "t.yaml")), "--jobs", "2", "-q"]
    proc = subprocess.Popen([*mca_command(), command, *args], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline and len(_group_alive(proc.pid)) < 3:
        time.sleep(0.05)   # the command and its two workers
    time.sleep(0.5)
    assert proc.poll() is None, "the batch ended before it could be stopped"
    os.killpg(proc.pid, sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (proc.returncode, err)
    assert "Traceback" not in err and err.count("\n") == 1, err
    deadline = time.monotonic() + 2   # each worker ended its plot process before it ended
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _group_alive(proc.pid), "processes of the batch outlived it"
    assert [p.name for p in tmp_path.iterdir()] == ["drives"], "an output or a scratch folder was left"


POOL_STOPPED_WHILE_IT_WAITS = r"""
import time
from mca_cli.commands.executors import ProcessPool

def call(f):
    return f()

def fail():
    raise ValueError("a task's error")

def slow():
    time.sleep(60)

print("started", flush=True)
with ProcessPool(2, kernel=False) as pool:
    pool.map(call, [(fail,), (slow,)])
"""


def test_ctrl_c_while_the_pool_waits_for_its_running_tasks_after_an_error_ends_them(tmp_path):
    """One task fails, the other runs on: the pool waits for it, and a Ctrl-C then must end the
    workers, which ignore SIGINT (it left them running for good)."""
    import os
    import sys

    proc = subprocess.Popen([sys.executable, "-c", POOL_STOPPED_WHILE_IT_WAITS], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    assert proc.stdout.readline().strip() == "started"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and len(_group_alive(proc.pid)) < 3:
        time.sleep(0.05)
    time.sleep(1.0)   # the failing task has failed; the pool waits for the slow one
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert "KeyboardInterrupt" in err, err
    deadline = time.monotonic() + 2
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _group_alive(proc.pid), "a worker outlived the stopped pool"
