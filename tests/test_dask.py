"""`--scheduler`: the per-drive work on a Dask cluster started here (a scheduler and two worker
processes on 127.0.0.1, stopped at the end) gives what the local process pool gives, file for
file; a worker killed mid-run, a bad drive, Ctrl-C and a TLS cluster included."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed", reason="the [dask] extra (CI installs it with [test])")

from commandline import mca_command  # noqa: E402
from mca_cli.cli import main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_drives"
STARTUP_S = 60   # bound on a scheduler or worker start on a loaded 2-core machine


def _cut(src: Path, dst: Path, rows: int) -> Path:
    """The header and the first `rows` rows of a sample drive (short drives keep CI fast)."""
    with open(src) as fh:
        lines = [next(fh) for _ in range(rows + 1)]
    dst.write_text("".join(lines))
    return dst


@pytest.fixture(scope="module")
def drives(tmp_path_factory) -> Path:
    """Six drives of 9-40 s at 10-104 Hz, one of them broken (a cell that is not a number)."""
    d = tmp_path_factory.mktemp("drives")
    shutil.copy(SAMPLES / "racekeeper_mettet_r8.csv", d)
    _cut(SAMPLES / "comma2k19_highway.csv", d / "highway_20s.csv", 2000)
    _cut(SAMPLES / "monza_qss_lap.csv", d / "monza_30s.csv", 3000)
    _cut(SAMPLES / "spielberg_qss_lap.csv", d / "spielberg_25s.csv", 2500)
    _cut(SAMPLES / "krp_kart_essay.csv", d / "kart_40s.csv", 400)
    lines = (SAMPLES / "monza_qss_lap.csv").read_text().splitlines()[:1500]
    lines[700] = ",".join(["oops"] + lines[700].split(",")[1:])
    (d / "broken.csv").write_text("\n".join(lines) + "\n")
    return d


def _start(args: list[str], log: Path, cwd: Path) -> subprocess.Popen:
    with open(log, "wb") as fh:
        return subprocess.Popen([sys.executable, "-m", *args], stdout=fh, stderr=subprocess.STDOUT, cwd=cwd)


def _stop(procs, timeout_s: float = 10) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class Cluster:
    """`dask scheduler` and `dask worker` processes (no nanny: a worker is one process, so a
    SIGKILL loses it for good), all on 127.0.0.1; tls: certificates of Security.temporary()."""

    def __init__(self, folder: Path, workers: int, tls: dict[str, Path] | None = None):
        self.folder, self.tls = folder, tls
        self.file = folder / "scheduler.json"
        sec = ["--tls-ca-file", str(tls["ca"]), "--tls-cert", str(tls["cert"]), "--tls-key", str(tls["key"])] if tls else []
        self.scheduler = _start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                                 "--no-dashboard", "--scheduler-file", str(self.file), "--idle-timeout", "600",
                                 *(["--protocol", "tls"] if tls else []), *sec], folder / "scheduler.log", folder)
        self.sec = sec
        self.workers: list[subprocess.Popen] = []
        deadline = time.monotonic() + STARTUP_S
        while not self.file.exists():
            assert self.scheduler.poll() is None and time.monotonic() < deadline, (folder / "scheduler.log").read_text()
            time.sleep(0.1)
        time.sleep(0.2)   # the file is written whole before it is renamed? not promised: read again
        self.address = json.loads(self.file.read_text())["address"]
        self.client = distributed.Client(self.address, security=self.security(), timeout=STARTUP_S)
        for _ in range(workers):
            self.add_worker()

    def security(self):
        if not self.tls:
            return None
        t = self.tls
        return distributed.Security(tls_ca_file=str(t["ca"]), tls_client_cert=str(t["cert"]),
                                    tls_client_key=str(t["key"]), require_encryption=True)

    def add_worker(self) -> subprocess.Popen:
        n = len(self.workers)
        w = _start(["distributed.cli.dask_worker", self.address, "--name", f"worker{n}", "--nthreads", "1", "--no-nanny",
                    "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60", *self.sec],
                   self.folder / f"worker{n}.log", self.folder)
        self.workers.append(w)
        self.client.wait_for_workers(sum(p.poll() is None for p in self.workers), timeout=STARTUP_S)
        return w

    def close(self) -> None:
        self.client.close()
        _stop(self.workers)   # before the scheduler: a worker whose scheduler is gone first may hang on closing
        _stop([self.scheduler])


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"), workers=2)
    yield c
    c.close()


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def everything(folder: Path) -> dict[str, bytes]:
    """Every entry below folder, hidden ones and folders included (folders as b'<dir>')."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"<dir>")
            for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def local_run(drives, tmp_path_factory):
    """The reference: `mca batch` in two local processes."""
    out = tmp_path_factory.mktemp("local") / "out"
    code = main(["batch", str(drives), "--out", str(out), "-q", "--jobs", "2"])
    return code, out


def test_cluster_batch_equals_the_local_batch_file_for_file(cluster, drives, local_run, tmp_path, capsys):
    code_local, local = local_run
    out = tmp_path / "out"
    capsys.readouterr()
    code = main(["batch", str(drives), "--out", str(out), "-q", "--scheduler", cluster.address])
    err = capsys.readouterr().err
    # the bad drive: one row with its error, the others written, the local batch's exit code
    assert code == code_local == 2
    assert err.count("mca: error:") == 1 and "broken.csv" in err and "oops" in err
    summary = (out / "summary.csv").read_text()
    assert summary == (local / "summary.csv").read_text()
    assert (out / "summary.md").read_text() == (local / "summary.md").read_text()
    names = sorted(p.stem for p in drives.glob("*.csv"))
    assert [line.split(",")[0] for line in summary.splitlines()[1:]] == [f"{n}.csv" for n in names]
    assert sorted(p.name for p in out.iterdir()) == sorted([n for n in names if n != "broken"]
                                                           + ["summary.csv", "summary.md"])
    # every file of every drive folder (traces, reports, plot) byte for byte
    assert tree(out) == tree(local)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]   # no staging or attempt folder left


def test_compare_on_the_cluster_equals_local_and_the_progress_follows_the_tasks(cluster, drives, tmp_path):
    from mca_cli.commands.batch import run_batch
    from mca_cli.commands.options import TraceOptions
    from mca_cli.config.loaded_setup import load_setup

    picked = [drives / "racekeeper_mettet_r8.csv", drives / "kart_40s.csv", drives / "highway_20s.csv"]
    setup, opts = load_setup(), TraceOptions(plots=False)
    seen = []
    local = run_batch(setup, picked, tmp_path / "a", command="compare", options=opts, jobs=1)
    remote = run_batch(setup, picked, tmp_path / "b", command="compare", options=opts, scheduler=cluster.address,
                       progress=lambda done, total: seen.append((done, total)))
    assert remote == local and [r["algorithm"] for r in remote] == ["classical", "adaptive"] * 3
    assert tree(tmp_path / "a") == tree(tmp_path / "b")
    assert seen == [(1, 3), (2, 3), (3, 3)]   # one step per finished task


def test_scheduler_local_starts_a_cluster_of_this_machine(drives, local_run, tmp_path):
    picked = [str(drives / "racekeeper_mettet_r8.csv"), str(drives / "kart_40s.csv")]
    assert main(["batch", *picked, "--out", str(tmp_path / "o"), "-q", "--scheduler", "local"]) == 0
    for name in ("racekeeper_mettet_r8", "kart_40s"):
        assert tree(tmp_path / "o" / name) == tree(local_run[1] / name)


def test_study_tune_and_regress_on_the_cluster_equal_their_local_runs(cluster, drives, tmp_path):
    """Their per-drive work (tune: each bisection step's drives) as tasks: the same files."""
    picked = [str(drives / "racekeeper_mettet_r8.csv"), str(drives / "kart_40s.csv"), str(drives / "highway_20s.csv")]
    on = ["--scheduler", cluster.address]
    for where, extra in (("local", []), ("cluster", on)):
        assert main(["tune", *picked, "--out", str(tmp_path / where / "tuned.yaml"), "-q", "--evaluations", "15",
                     *extra]) == 0
        assert main(["study", *picked, "--out", str(tmp_path / where / "study"), "-q", "--no-plots", "--no-optimal",
                     "--no-tuned", *extra]) == 0
        assert main(["regress", *picked, "--baseline", str(tmp_path / where / "base.json"), "--update", "-q",
                     *extra]) == 0
    assert tree(tmp_path / "local") == tree(tmp_path / "cluster")
    study = json.loads((tmp_path / "cluster" / "study" / "study.json").read_text())
    assert [r["drive"] for r in study["rows"][::4]] == [Path(p).name for p in picked]
    assert 0 < study["worst_case_factor"] < 4
    # regress against the baseline, on the cluster: nothing moved, exit 0
    assert main(["regress", *picked, "--baseline", str(tmp_path / "local" / "base.json"), *on]) == 0


def test_no_dask_unless_a_scheduler_is_named(drives, tmp_path):
    """`mca --help` and a local batch never import dask (it would cost them a second)."""
    code = ("import sys; from mca_cli.cli import main; "
            f"assert main(['batch', {str(drives / 'racekeeper_mettet_r8.csv')!r}, '--out', {str(tmp_path / 'o')!r}, "
            "'-q', '--no-plots']) == 0; main(['batch', '--help']); "
            "assert not any(m.split('.')[0] in ('dask', 'distributed') for m in sys.modules), 'dask imported'")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "--scheduler" in run.stdout


def test_no_scheduler_there_is_one_line_and_exit_2(drives, tmp_path, capsys):
    import dask

    with socket.socket() as s:   # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        code = main(["batch", str(drives / "racekeeper_mettet_r8.csv"), "--out", str(out), "-q",
                     "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"mca: error: tcp://127.0.0.1:{port}: --scheduler: no Dask scheduler answered")
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def _wait(cond, timeout: float, what: str, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the batch ended ({proc.returncode}) before {what}: {proc.stderr.read()}")
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def _running_tasks(cluster) -> dict[str, list]:
    return {w: list(keys) for w, keys in cluster.client.processing().items() if keys}


def test_ctrl_c_cancels_the_tasks_and_leaves_the_output_as_it_was(cluster, drives, local_run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(local_run[1], out)   # a complete earlier run
    (out / "notes.txt").write_text("mine")
    before = everything(tmp_path)
    proc = subprocess.Popen([*mca_command(), "batch", str(drives), "--out", str(out), "-q", "--scheduler",
                             cluster.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # on the cluster, and a task of it has begun writing its drive
        _wait(lambda: _running_tasks(cluster) and any(tmp_path.glob(".out.staging-*.attempts-*/drive-*")),
              STARTUP_S, "a task writing", proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err.strip() == "mca: interrupted; no output was written"
    assert everything(tmp_path) == before
    # the tasks were cancelled: the cluster goes idle, and a task that was already running
    # when Ctrl-C came ends without bringing any folder back
    _wait(lambda: not _running_tasks(cluster), 60, "the cluster to go idle")
    time.sleep(0.5)
    assert everything(tmp_path) == before


def test_tls_cluster_with_the_dask_security_configuration(drives, local_run, tmp_path):
    """A TLS-only scheduler (certificates of Security.temporary()): `--scheduler tls://…` with the
    client certificate from the Dask configuration works; without it nothing runs (exit 2)."""
    sec = distributed.Security.temporary()
    tls = {"ca": tmp_path / "ca.pem", "cert": tmp_path / "cert.pem", "key": tmp_path / "key.pem"}
    tls["ca"].write_text(sec.tls_ca_file)
    tls["cert"].write_text(sec.tls_client_cert)
    tls["key"].write_text(sec.tls_client_key)
    c = Cluster(tmp_path, workers=1, tls=tls)
    try:
        assert c.address.startswith("tls://127.0.0.1:")
        picked = [str(drives / "racekeeper_mettet_r8.csv"), str(drives / "kart_40s.csv")]
        env = {**os.environ, "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(tls["ca"]),
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(tls["cert"]),
               "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(tls["key"]),
               "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"}
        run = subprocess.run([*mca_command(), "batch", *picked, "--out", str(tmp_path / "b"), "-q", "--no-plots",
                              "--scheduler", c.address], env=env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr
        local = local_run[1]
        for name in ("racekeeper_mettet_r8", "kart_40s"):
            # --no-plots here: no actuators.png, and report.html without its figure
            mine = {k: v for k, v in tree(tmp_path / "b" / name).items() if k != "report.html"}
            assert mine == {k: v for k, v in tree(local / name).items() if k not in ("actuators.png", "report.html")}
        # without a client certificate, and with one the scheduler does not trust: refused
        no_cert = {k: v for k, v in env.items() if "__TLS__CLIENT" not in k}
        other = distributed.Security.temporary()
        (tmp_path / "other.pem").write_text(other.tls_client_cert)
        (tmp_path / "other.key").write_text(other.tls_client_key)
        untrusted = {**env, "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(tmp_path / "other.pem"),
                     "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(tmp_path / "other.key"),
                     "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"}
        for bad, says in ((no_cert, "needs certificates"), (untrusted, "no Dask scheduler answered")):
            run = subprocess.run([*mca_command(), "batch", *picked, "--out", str(tmp_path / "c"), "-q",
                                  "--scheduler", c.address], env=bad, capture_output=True, text=True, timeout=120)
            assert run.returncode == 2 and says in run.stderr, run.stderr
            assert len(run.stderr.strip().splitlines()) == 1
            assert not (tmp_path / "c").exists()
    finally:
        c.close()


def test_a_worker_killed_mid_run_changes_nothing_in_the_outputs(cluster, drives, local_run, tmp_path):
    """SIGKILL one of the two workers while it has tasks of the batch: the scheduler runs them
    again on the other, and the summary and every drive folder are those of the local run."""
    victim = cluster.workers[-1]
    victim_address = next(w for w, info in cluster.client.scheduler_info()["workers"].items()
                          if info["name"] == f"worker{len(cluster.workers) - 1}")
    # relative paths from another folder than the workers': the tasks get absolute ones
    shutil.copytree(drives, tmp_path / "drives")
    proc = subprocess.Popen([*mca_command(), "batch", "drives", "--out", "out", "-q", "--scheduler",
                             cluster.address], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the victim has tasks, and the batch's tasks have begun writing drive folders
        _wait(lambda: victim_address in _running_tasks(cluster)
              and any(tmp_path.glob(".out.staging-*.attempts-*/drive-*")), STARTUP_S, "a task on the victim", proc)
        time.sleep(0.2)   # into the task
        lost = _running_tasks(cluster).get(victim_address, [])
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=20)
        still_running = proc.poll() is None
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        cluster.add_worker()   # two workers again for any test after this one
    assert lost and still_running, "the kill came after the victim's tasks"
    assert proc.returncode == local_run[0] == 2, err   # the broken drive, as locally
    out = tmp_path / "out"
    assert (out / "summary.csv").read_text() == (local_run[1] / "summary.csv").read_text()
    assert tree(out) == tree(local_run[1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drives", "out"]


def test_a_worker_without_mca_joining_mid_run_does_not_hold_the_batch(cluster, drives, local_run, tmp_path):
    """A worker on which mca_cli cannot be imported joins while the batch runs (the good workers
    held by SIGSTOP meanwhile, so it joins mid-run for sure): it cannot start (the kernel warm-up
    plugin the batch registered does not load there), and the batch ends as the local run does."""
    code = ("import sys; sys.modules['mca_cli'] = None; "
            "from distributed.cli.dask_worker import main; main()")
    log_path = tmp_path / "bad_worker.log"
    log = open(log_path, "wb")
    picked = [str(drives / "racekeeper_mettet_r8.csv"), str(drives / "kart_40s.csv")]
    proc = subprocess.Popen([*mca_command(), "batch", *picked, "--out", str(tmp_path / "out"), "-q",
                             "--scheduler", cluster.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    bad, stopped = None, []
    try:
        _wait(lambda: _running_tasks(cluster) and any(tmp_path.glob(".out.staging-*.attempts-*/drive-*")),
              STARTUP_S, "the batch's tasks", proc)
        for w in cluster.workers:
            w.send_signal(signal.SIGSTOP)
            stopped.append(w)
        bad = subprocess.Popen([sys.executable, "-c", code, cluster.address, "--name", "nomca", "--nthreads", "1",
                                "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
                               stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path)
        _wait(lambda: bad.poll() is not None, STARTUP_S, "the worker without mca to give up", proc)
        for w in stopped:
            w.send_signal(signal.SIGCONT)
        stopped = []
        _, err = proc.communicate(timeout=120)
    finally:
        for w in stopped:
            w.send_signal(signal.SIGCONT)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if bad is not None:
            _stop([bad])
        log.close()
    said = log_path.read_text(errors="replace")
    assert "Worker failed to start" in said and "mca_cli" in said, said[-2000:]
    assert not any(i["name"] == "nomca" for i in cluster.client.scheduler_info()["workers"].values())
    assert proc.returncode == 0, err
    for name in ("racekeeper_mettet_r8", "kart_40s"):
        assert tree(tmp_path / "out" / name) == tree(local_run[1] / name)


def test_a_worker_that_leaves_during_its_check_is_dropped_and_a_silent_one_named(monkeypatch):
    """The version check of new workers (commands/cluster.py): a worker the scheduler listed that
    leaves before its check could run (one that failed to start) is dropped at the next poll, not
    waited for; one the scheduler still lists that never answers ends the run with one line."""
    from mca_cli import __version__
    from mca_cli.commands import cluster as C
    from mca_cli.errors import InputError

    class Future:
        def __init__(self, answer):
            self.answer = answer

        def done(self):
            return self.answer is not None

        def exception(self):
            return None

        def result(self):
            return self.answer

    class Client:
        def __init__(self, leaves: bool):
            self.listed, self.leaves, self.cancelled = ["good", "bad"], leaves, []

        def scheduler_info(self, n_workers):
            out = {w: {} for w in self.listed}
            if self.leaves:
                self.listed = ["good"]   # listed once, then gone
            return {"workers": out}

        def submit(self, fn, workers, allow_other_workers, pure):
            return Future(__version__ if workers == ["good"] else None)

        def cancel(self, futures):
            self.cancelled += list(futures)

    def wait(futures, timeout):
        if any(not f.done() for f in futures):
            time.sleep(timeout)
            raise TimeoutError

    monkeypatch.setattr(C, "wait", wait)
    monkeypatch.setattr(C, "POLL_S", 0.01)
    monkeypatch.setattr(C, "WORKER_WAIT_S", 0.2)
    ex = C.DaskExecutor("tcp://scheduler:8786")
    ex.client = Client(leaves=True)
    t0 = time.monotonic()
    ex._check_new_workers()
    assert ex.checked == {"good"} and len(ex.client.cancelled) == 1 and time.monotonic() - t0 < 0.15
    ex = C.DaskExecutor("tcp://scheduler:8786")
    ex.client = Client(leaves=False)
    with pytest.raises(InputError, match="worker bad did not answer within 0.2 s"):
        ex._check_new_workers()
