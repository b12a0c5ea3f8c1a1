"""A log's first pass forked beside other work (io/scan_elsewhere.py) gives what the pass run
here gives: the same blocks, notes and warnings, the same refusal of a bad log.

Each case runs in a fresh single-threaded interpreter (a pytest worker has threads, so it
never forks): once with the pass forked, once run here, and the two are compared."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mca_cli.io.drive import Drive, write_drive_csv
from test_interrupt import mca_command

SCRIPT = r"""
import hashlib, json, os, sys, warnings
import numpy as np
from mca_cli.errors import InputError
from mca_cli.io.stream import file_blocks

forks = []
real_fork = os.fork
def counted_fork():
    forks.append(1)
    return real_fork()
os.fork = counted_fork
path, rate, forked = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "1"
ran = []
out = {}
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    try:
        b = file_blocks(path, rate, meanwhile=(lambda: ran.append(os.getpid()),) if forked else ())
        parts = list(b)
        data = np.hstack([np.concatenate([p[0] for p in parts])[:, None],
                          np.vstack([p[1] for p in parts]), np.vstack([p[2] for p in parts])])
        out = {"sha": hashlib.sha256(data.tobytes()).hexdigest(), "n": data.shape[0], "notes": b.notes,
               "expected": b.expected_samples}
    except InputError as err:
        out = {"error": str(err), "source": err.source, "place": err.place}
out["warnings"] = [str(w.message) for w in caught]
out["forks"] = len(forks)
out["meanwhile_here"] = ran == [os.getpid()]
print(json.dumps(out))
"""


def _read(path: Path, rate_hz: float, forked: bool) -> dict:
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(path), str(rate_hz), "1" if forked else "0"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def _both(path: Path, rate_hz: float = 100.0) -> tuple[dict, dict]:
    forked, here = _read(path, rate_hz, True), _read(path, rate_hz, False)
    assert forked["forks"] == 1 and forked["meanwhile_here"], forked
    assert here["forks"] == 0
    forked.pop("forks"), here.pop("forks"), forked.pop("meanwhile_here"), here.pop("meanwhile_here")
    return forked, here


def test_a_forked_first_pass_gives_the_same_blocks_and_notes(tmp_path):
    rng = np.random.default_rng(3)
    n = 30_000   # 30 s at 1 kHz, a little irregular: box-averaged onto the 100 Hz grid
    t = np.cumsum(np.full(n, 1e-3) + 1e-6 * rng.standard_normal(n))
    t -= t[0] - 5.0   # starts at 5 s: the time shift is a note
    acc = rng.standard_normal((n, 3))
    om = 0.05 * rng.standard_normal((n, 3))
    path = tmp_path / "irregular.csv"
    write_drive_csv(Drive(t, acc, om, "x"), path)
    forked, here = _both(path)
    assert forked == here
    assert forked["n"] == forked["expected"] > 2900
    assert any("time shifted" in line for line in forked["notes"])


def test_the_passes_warnings_are_raised_here_in_order(tmp_path):
    n = 1200   # whole-number stamps one apart: the milliseconds warning of the time rules
    t = np.arange(n, dtype=float)
    path = tmp_path / "whole_seconds.csv"
    write_drive_csv(Drive(t, 0.1 * np.ones((n, 3)), np.zeros((n, 3)), "x"), path)
    forked, here = _both(path, rate_hz=1.0)
    assert forked == here
    assert any("whole numbers 1 apart" in w for w in forked["warnings"]), forked["warnings"]


def test_a_bad_log_is_refused_the_same_way(tmp_path):
    path = tmp_path / "bad.csv"
    rows = [f"{k * 0.01:.2f},0.1,0.2,0.3,0,0,0" for k in range(2000)]
    rows[1500] = "15.00,0.1,oops,0.3,0,0,0"
    path.write_text("time,ax,ay,az,wx,wy,wz\n" + "\n".join(rows) + "\n")
    forked, here = _both(path)
    assert forked == here
    assert forked["place"] == "row 1502, column 'ay'" and "oops" in forked["error"]


CRASH = r"""
import hashlib, json, os, sys
import numpy as np
from mca_cli.io import log as L
from mca_cli.io.stream import file_blocks

real_scan = L.DriveLog.scan
parent = os.getpid()
def scan_that_dies_in_the_child(self):
    if os.getpid() != parent:   # the child writes rows of its own into the spool, then dies
        junk = np.full((50_000, 8), 3.0)
        junk[:, 0] = np.linspace(0.0, 19.0, 50_000)   # over the drive's own time
        self._spool.fh.write(np.int64(50_000).tobytes() + np.int64(8).tobytes() + junk.tobytes())
        self._spool.fh.flush()
        os._exit(9)
    return real_scan(self)
L.DriveLog.scan = scan_that_dies_in_the_child
path, forked = sys.argv[1], sys.argv[2] == "1"
b = file_blocks(path, 100.0, meanwhile=(lambda: None,) if forked else ())
parts = list(b)
data = np.hstack([np.concatenate([p[0] for p in parts])[:, None], np.vstack([p[1] for p in parts])])
print(hashlib.sha256(data.tobytes()).hexdigest())
"""


def test_a_child_that_dies_mid_pass_leaves_the_pass_to_this_process(tmp_path):
    """If the forked pass ends without a result, the command reads the log itself, into a new
    spool: nothing the child wrote into the old one is read back."""
    rng = np.random.default_rng(5)
    n = 20_000
    t = np.arange(n) / 1000.0
    path = tmp_path / "log.csv"
    write_drive_csv(Drive(t, rng.standard_normal((n, 3)), 0.01 * rng.standard_normal((n, 3)), "x"), path)
    out = [subprocess.run([sys.executable, "-c", CRASH, str(path), flag], capture_output=True, text=True,
                          timeout=120) for flag in ("1", "0")]
    assert [r.returncode for r in out] == [0, 0], out[0].stderr
    assert out[0].stdout == out[1].stdout


# --- the child never outlives or confuses the command ---------------------------------------

HIGHWAY = Path(__file__).resolve().parents[1] / "sample_drives" / "comma2k19_highway.csv"

SLOW_PASS = r"""
import os, sys, time
from mca_cli.io import log as L

real_scan = L.DriveLog.scan
parent = os.getpid()
def slow_in_the_child(self):   # the forked pass holds the log open for half a minute first
    if os.getpid() != parent:
        with open(self.path):
            time.sleep(30)
    return real_scan(self)
L.DriveLog.scan = slow_in_the_child
from mca_cli.cli import run
sys.argv = ["mca", *sys.argv[1:]]
run()
"""


def _holders(path: Path) -> list[int]:
    """The processes that hold `path` open (Linux /proc)."""
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if any(Path(fd.readlink()) == path.resolve() for fd in (proc / "fd").iterdir()):
                out.append(int(proc.name))
        except OSError:
            continue
    return out


def _slow_replay(tmp_path: Path):
    """`mca replay` of the highway drive whose forked first pass takes half a minute; returns
    (the command's process, its child) once the child holds the log open."""
    proc = subprocess.Popen([sys.executable, "-c", SLOW_PASS, "replay", str(HIGHWAY), "--out", str(tmp_path / "out"),
                             "-q"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        try:
            kids = [int(k) for k in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
        except OSError:
            kids = []
        reading = [k for k in kids if k in _holders(HIGHWAY)]
        if reading:
            return proc, reading[0]
        time.sleep(0.005)
    proc.kill()
    raise AssertionError(f"no forked first pass seen: {proc.communicate()[1]}")


def _gone(pid: int, within_s: float) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return True
        if state == "Z":   # ended, waiting to be reaped by whoever is its parent now
            return True
        time.sleep(0.01)
    return False


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("after_s", [0.0, 2.0])   # while the command loads its loops, and once it waits
def test_a_stop_sent_to_the_command_alone_ends_its_child_at_once(tmp_path, sig, code, after_s):
    proc, child = _slow_replay(tmp_path)
    time.sleep(after_s)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == code, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert _gone(child, within_s=5.0), "the forked first pass outlived the command"
    assert not (tmp_path / "out").exists()


def test_a_killed_command_takes_its_child_with_it(tmp_path):
    proc, child = _slow_replay(tmp_path)
    proc.kill()
    proc.communicate(timeout=20)
    assert _gone(child, within_s=5.0), "the forked first pass outlived a killed command"


def test_a_child_stopped_alone_stops_the_command(tmp_path):
    """Ctrl-C that reaches the child only (the command missed it): the command stops as if it
    had been interrupted, instead of reading the log itself."""
    proc, child = _slow_replay(tmp_path)
    os.kill(child, signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    assert err.strip() == "mca: interrupted; no output was written"


def test_an_ignored_sigchld_changes_nothing(tmp_path):
    """A caller that ignores SIGCHLD (its children are reaped by the kernel) gets the replay."""
    res = subprocess.run([*mca_command(), "replay", str(HIGHWAY), "--out", str(tmp_path / "out"), "-q",
                          "--no-plots"], capture_output=True, text=True, timeout=120,
                         preexec_fn=lambda: signal.signal(signal.SIGCHLD, signal.SIG_IGN))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "out" / "report.json").exists()


WARN_TWICE = r"""
import sys
from mca_cli.cli import main
sys.exit(max(main(["replay", sys.argv[1], "--out", sys.argv[2], "-q", "--no-plots"]) for _ in range(2)))
"""


def test_the_passes_warnings_show_every_time_and_whatever_the_filters(tmp_path):
    """An MCAWarning of the first pass is shown at every call of main() in one process, and
    `-W error` does not turn it into a failure (io/log._warn raises it under "always")."""
    n = 1200
    path = tmp_path / "whole_seconds.csv"
    write_drive_csv(Drive(np.arange(n, dtype=float), 0.1 * np.ones((n, 3)), np.zeros((n, 3)), "x"), path)
    res = subprocess.run([sys.executable, "-W", "error::UserWarning", "-c", WARN_TWICE, str(path),
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("mca: warning: ") and "whole numbers 1 apart" in line
                                   for line in lines), res.stderr


def test_a_log_the_child_reads_is_an_input_no_output_replaces(tmp_path):
    """The inputs the forked pass records come back: `mca compare` of a log named like one of
    its outputs, in its --out folder, is refused, and the log kept."""
    out = tmp_path / "o"
    out.mkdir()
    log = out / "summary.csv"
    log.write_bytes(HIGHWAY.read_bytes())
    res = subprocess.run([*mca_command(), "compare", str(log), "--out", str(out), "-q", "--no-plots"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "input" in res.stderr, res.stderr
    assert log.read_bytes() == HIGHWAY.read_bytes()


def test_a_log_given_as_an_inherited_descriptor_is_read(tmp_path):
    with open(HIGHWAY, "rb") as fh:
        fd = fh.fileno()
        res = subprocess.run([*mca_command(), "replay", f"/dev/fd/{fd}", "--out", str(tmp_path / "out"), "-q",
                              "--no-plots"], capture_output=True, text=True, timeout=120, pass_fds=(fd,))
    assert res.returncode == 0, res.stderr


MANY_FILES = r"""
import os, resource, sys
soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
if hard != resource.RLIM_INFINITY and hard < 1200:
    print("skip"); sys.exit(0)
resource.setrlimit(resource.RLIMIT_NOFILE, (max(soft, 1200), hard))
held = [os.open(os.devnull, os.O_RDONLY) for _ in range(1100)]   # the pipe's descriptors then pass 1024
from mca_cli.cli import main
print(main(["replay", sys.argv[1], "--out", sys.argv[2], "-q", "--no-plots"]))
"""


def test_a_caller_with_many_files_open_gets_the_replay(tmp_path):
    res = subprocess.run([sys.executable, "-c", MANY_FILES, str(HIGHWAY), str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split()[-1] in ("0", "skip"), res.stdout + res.stderr


STOP_AT_FORK = r"""
import os, signal, sys
real_fork = os.fork
def fork_then_stop():   # Ctrl-C arrives right at the fork, while the stop signals are blocked
    pid = real_fork()
    if pid:
        os.kill(os.getpid(), signal.SIGINT)
    return pid
os.fork = fork_then_stop
from mca_cli.cli import main
code = main(["replay", sys.argv[1], "--out", sys.argv[2], "-q", "--no-plots"])
kids = open(f"/proc/{os.getpid()}/task/{os.getpid()}/children").read().split()
print(code, len(kids))
"""


def test_a_stop_at_the_fork_still_reaps_the_child(tmp_path):
    res = subprocess.run([sys.executable, "-c", STOP_AT_FORK, str(HIGHWAY), str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=120)
    assert res.stdout.split() == ["130", "0"], res.stdout + res.stderr
