"""`mca batch`: parallel processes, a folder per drive, a summary whose rows are the drives'
own reports, bad input isolated to its row."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from mca_cli.cli import main
from mca_cli.config.drivelist import drive_specs
from mca_cli.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
HIGHWAY = ROOT / "sample_drives" / "comma2k19_highway.csv"
TRACK = ROOT / "sample_drives" / "racekeeper_mettet_r8.csv"


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_batch_replay_in_two_processes(tmp_path, capsys, monkeypatch):
    """And the compiled loops are loaded once, here, before the pool's processes start (on a
    first batch each would compile them, side by side)."""
    from mca_cli.commands import executors
    from mca_cli.core import engine

    prepared = []
    real = executors.loops_before_workers

    def prepare():
        real()
        prepared.append(engine._compiled_kernel.cache_info().currsize)

    monkeypatch.setattr(executors, "loops_before_workers", prepare)
    bad = tmp_path / "broken.csv"
    bad.write_text("time,ax,ay,az,wx,wy,wz\n0,1,2,3,4,5,x\n")
    out = tmp_path / "out"
    code = main(["batch", str(HIGHWAY), str(TRACK), str(bad), "--jobs", "2", "--out", str(out), "-q",
                 "--no-plots", "--algorithm", "classical"])
    assert code == 2, "a drive with bad input makes the batch exit 2 ..."
    assert "broken.csv" in capsys.readouterr().err
    # ... but the others ran and were written
    assert sorted(p.name for p in out.iterdir()) == ["comma2k19_highway", "racekeeper_mettet_r8",
                                                     "summary.csv", "summary.md"]
    table = {r["drive"]: r for r in rows(out / "summary.csv")}
    assert table["broken.csv"]["status"] == "bad input" and "broken.csv" in table["broken.csv"]["error"]
    for name in ("comma2k19_highway", "racekeeper_mettet_r8"):
        rep = json.loads((out / name / "report.json").read_text())
        row = table[f"{name}.csv"]
        assert row["status"] == "ok" and row["algorithm"] == "classical"
        assert int(row["length_violation_samples"]) == rep["violations"]["length"]["samples"]
        assert float(row["max_excursion"]) == rep["max_excursion"]
        assert float(row["sf_rmse_mean_mps2"]) == rep["fidelity"]["summary"]["sf_rmse_mean"]
    assert "Bad input" in (out / "summary.md").read_text()
    assert prepared == [1]   # once, and the kernel is then loaded in this process
    main(["batch", str(HIGHWAY), "--jobs", "1", "--out", str(tmp_path / "one"), "-q", "--no-plots"])
    assert prepared == [1]   # one drive in this process: it loads them itself


def test_batch_compare_gives_two_rows_per_drive(tmp_path):
    out = tmp_path / "cmp"
    assert main(["batch", str(TRACK), "--command", "compare", "--out", str(out), "-q", "--no-plots"]) == 0
    table = rows(out / "summary.csv")
    assert [r["algorithm"] for r in table] == ["classical", "adaptive"]
    c = json.loads((out / "racekeeper_mettet_r8" / "comparison.json").read_text())
    assert float(table[1]["scale_final"]) == c["rows"]["adaptive"]["scale_final"]


def test_batch_fail_on_violation(tmp_path):
    lap = ROOT / "sample_drives" / "monza_qss_lap.csv"
    assert main(["batch", str(lap), "--algorithm", "classical", "--fail-on-violation", "--out",
                 str(tmp_path / "o"), "-q", "--no-plots"]) == 1
    assert main(["batch", str(lap), "--fail-on-violation", "--out", str(tmp_path / "a"), "-q", "--no-plots"]) == 0


def test_batch_rerun_leaves_no_stale_plot_in_a_drive_folder(tmp_path):
    """A second batch into the same --out in another plot format, then without plots: each
    drive's folder holds what the last run wrote, and a file of the user's stays."""
    out = tmp_path / "out"
    base = ["batch", str(HIGHWAY), "--out", str(out), "-q", "-j", "1"]
    assert main(base) == 0
    (out / "comma2k19_highway" / "notes.txt").write_text("mine")
    assert main(base + ["--plot-format", "svg"]) == 0
    assert sorted(p.name for p in (out / "comma2k19_highway").iterdir()) == [
        "actuators.svg", "notes.txt", "report.html", "report.json", "report.md", "traces.csv"]
    assert main(base + ["--no-plots", "--no-html"]) == 0
    assert sorted(p.name for p in (out / "comma2k19_highway").iterdir()) == [
        "notes.txt", "report.json", "report.md", "traces.csv"]


def test_batch_folders_stay_inside_out_and_a_failed_drive_leaves_no_stale_outputs(tmp_path):
    """A drive named "...csv" (stem "..") gets a folder inside --out; a drive that fails on a
    rerun loses its earlier outputs, so its folder does not contradict the summary."""
    parent = tmp_path / "parent"
    parent.mkdir()
    (parent / "report.md").write_text("mine")
    odd = tmp_path / "...csv"
    odd.write_bytes(HIGHWAY.read_bytes())
    out = parent / "out"
    assert main(["batch", str(odd), "--out", str(out), "-q", "-j", "1", "--no-plots"]) == 0
    assert (parent / "report.md").read_text() == "mine"
    assert (out / "drive" / "report.json").exists()
    odd.write_text("time,ax,ay,az,wx,wy,wz\n0,0,0,x,0,0,0\n")   # broken now
    assert main(["batch", str(odd), "--out", str(out), "-q", "-j", "1", "--no-plots"]) == 2
    assert not (out / "drive").exists() or not any((out / "drive").iterdir())
    assert "bad input" in (out / "summary.csv").read_text()


def test_an_output_folder_name_taken_by_a_file_changes_nothing(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(HIGHWAY), "--out", str(out), "-q", "-j", "1", "--no-plots"]) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    import shutil

    shutil.rmtree(out / "comma2k19_highway")
    (out / "comma2k19_highway").write_text("a file where the drive's folder goes")
    (out / "report.md").write_text("an earlier run's")   # a known output this run would clear
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main(["batch", str(HIGHWAY), "--out", str(out), "-q", "-j", "1", "--no-plots"]) == 2
    assert "comma2k19_highway" in capsys.readouterr().err
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def _job(tmp_path: Path):
    from mca_cli.commands.batch import Job
    from mca_cli.commands.options import TraceOptions
    from mca_cli.config.loaded_setup import load_setup

    return Job(0, "replay", TRACK, "racekeeper_mettet_r8", "adaptive", load_setup(), None, TraceOptions(plots=False))


def test_a_second_attempt_at_a_drive_is_dropped_and_the_first_stands(tmp_path):
    """A cluster may run a task twice (a worker it lost, that still finished): the drive's
    folder is the first complete attempt's, the second leaves nothing, both rows are equal."""
    from mca_cli.commands.batch import run_job

    stage, attempts = tmp_path / "stage", tmp_path / "attempts"
    stage.mkdir()
    attempts.mkdir()
    job = _job(tmp_path)
    first = run_job(job, stage, attempts)
    folder = stage / job.folder
    before = {p.name: (p.stat().st_ino, p.read_bytes()) for p in folder.iterdir()}
    assert set(before) == {"traces.csv", "report.json", "report.md", "report.html"}
    assert run_job(job, stage, attempts) == first
    assert {p.name: (p.stat().st_ino, p.read_bytes()) for p in folder.iterdir()} == before
    assert [p.name for p in stage.iterdir()] == [job.folder] and list(attempts.iterdir()) == []


def test_a_task_of_a_batch_given_up_writes_nothing(tmp_path):
    """Once the batch's scratch folder is gone (Ctrl-C on the client), a task still to run
    stops at once, and a staging folder removed under a writer is not made again."""
    import pytest

    from mca_cli.commands.batch import Abandoned, run_job
    from mca_cli.io.outputs import Staging, existing_parents_only, remove_tree

    stage = tmp_path / "stage"
    stage.mkdir()
    with pytest.raises(Abandoned):
        run_job(_job(tmp_path), stage, tmp_path / "gone")
    assert [p.name for p in tmp_path.iterdir()] == ["stage"] and list(stage.iterdir()) == []
    st = Staging(tmp_path / "out")
    remove_tree(st.dir)
    with pytest.raises(FileNotFoundError):
        st.path("drive/report.json")
    assert [p.name for p in tmp_path.iterdir()] == ["stage"]
    with existing_parents_only(), pytest.raises(FileNotFoundError):   # as inside a task
        Staging(tmp_path / "scratch-gone" / "attempt")
    assert [p.name for p in tmp_path.iterdir()] == ["stage"]


def test_a_second_batch_clears_the_folders_of_drives_it_does_not_have(tmp_path):
    """Batch A and B, then A alone into the same --out: B's outputs go with the summary that named
    them, and its folder with them unless something else was put in it; a folder no summary
    named (another command's --out inside) is left as it is."""
    out = tmp_path / "out"
    assert main(["batch", str(HIGHWAY), str(TRACK), "--jobs", "1", "--out", str(out), "-q", "--no-plots",
                 "--algorithm", "classical"]) == 0
    assert [r["folder"] for r in rows(out / "summary.csv")] == ["comma2k19_highway", "racekeeper_mettet_r8"]
    assert main(["replay", str(TRACK), "--out", str(out / "mine"), "-q", "--no-plots", "--algorithm", "classical"]) == 0
    assert main(["batch", str(HIGHWAY), "--jobs", "1", "--out", str(out), "-q", "--no-plots",
                 "--algorithm", "classical"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["comma2k19_highway", "mine", "summary.csv", "summary.md"]
    assert (out / "mine" / "report.json").is_file()
    # a file of the user's in an earlier drive's folder keeps the folder (and itself)
    assert main(["batch", str(TRACK), "--jobs", "1", "--out", str(out), "-q", "--no-plots",
                 "--algorithm", "classical"]) == 0
    (out / "racekeeper_mettet_r8" / "notes.txt").write_text("mine")
    assert main(["batch", str(HIGHWAY), "--jobs", "1", "--out", str(out), "-q", "--no-plots",
                 "--algorithm", "classical"]) == 0
    assert [p.name for p in (out / "racekeeper_mettet_r8").iterdir()] == ["notes.txt"]


def test_two_logs_of_one_name_are_two_drives_in_the_summary(tmp_path):
    """seg1/lap.csv and seg2/lap.csv get the folders lap and lap-2: summary.md counts two drives
    and names each row's folder."""
    for seg in ("seg1", "seg2"):
        (tmp_path / seg).mkdir()
        (tmp_path / seg / "lap.csv").write_bytes(TRACK.read_bytes())
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "seg1" / "lap.csv"), str(tmp_path / "seg2" / "lap.csv"), "--jobs", "1",
                 "--out", str(out), "-q", "--no-plots", "--algorithm", "classical"]) == 0
    md = (out / "summary.md").read_text()
    assert "2 drive(s); 0 with bad input" in md and "| lap.csv (lap) |" in md and "| lap.csv (lap-2) |" in md
    assert [r["folder"] for r in rows(out / "summary.csv")] == ["lap", "lap-2"]


def test_a_batch_into_its_drives_folder_runs_again(tmp_path):
    """`mca batch logs --out logs`, twice: the second reads the logs again, not the summary.csv or a
    replay's traces.csv the first left there (mca's own outputs are no drives of a folder); a
    folder of nothing but those holds no drive log, and says so."""
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "lap.csv").write_bytes(TRACK.read_bytes())
    for _ in range(2):
        assert main(["batch", str(logs), "--jobs", "1", "--out", str(logs), "-q", "--no-plots",
                     "--algorithm", "classical"]) == 0
        assert [r["drive"] for r in rows(logs / "summary.csv")] == ["lap.csv"]
    only = tmp_path / "only"
    only.mkdir()
    (only / "traces.csv").write_bytes((logs / "lap" / "traces.csv").read_bytes())
    with pytest.raises(InputError, match="folder holds no drive log .*not mca's own traces.csv"):
        drive_specs([only])


def test_a_folder_of_a_data_set_skips_its_notes(tmp_path):
    """A data set's README.txt and SOURCE.txt beside its logs are not drives of the folder (a text
    log may end in .txt too, and one named so is read); named on their own they are read."""
    logs = tmp_path / "data"
    logs.mkdir()
    (logs / "lap.txt").write_bytes(TRACK.read_bytes())
    for note in ("SOURCE.txt", "README.txt", "licence.TXT", "Readme.md.txt", "notes.txt"):
        (logs / note).write_text("Recorded on a phone at 100 Hz; licence CC BY 4.0.\n")
    assert [s.log.name for s in drive_specs([logs])] == ["lap.txt"]
    assert [s.log.name for s in drive_specs([logs / "SOURCE.txt"])] == ["SOURCE.txt"]
    (logs / "lap.txt").unlink()
    with pytest.raises(InputError, match="folder holds no drive log .*nor a README.txt"):
        drive_specs([logs])


def test_a_folder_skips_the_traces_of_every_algorithm_compare_runs(tmp_path):
    """compare writes `<algorithm>_traces.csv|parquet` for each run (`--also optimal`, `--also mpc`
    included): none of them is a drive of the folder it was written into."""
    from mca_cli.commands.common import ALGORITHMS

    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "lap.csv").write_bytes(TRACK.read_bytes())
    for name in ALGORITHMS:
        for fmt in ("csv", "parquet"):
            (logs / f"{name}_traces.{fmt}").write_bytes(TRACK.read_bytes())
    assert [s.log.name for s in drive_specs([logs])] == ["lap.csv"]


def test_a_batch_of_many_bad_drives_names_twenty_and_counts_the_rest(tmp_path, capsys):
    """A drive list of 30 missing files: 20 lines name their drives, one says how many more and
    where each is; summary.csv has a row for each of the 30."""
    (tmp_path / "list.yaml").write_text("drives:\n" + "".join(f"  - missing_{k}.csv\n" for k in range(30)))
    assert main(["batch", str(tmp_path / "list.yaml"), "--out", str(tmp_path / "o"), "--jobs", "1", "-q",
                 "--no-plots"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 21 and all("file not found" in ln for ln in err[:20]), err
    assert err[20] == f"mca: error: ... and 10 more drive(s) with bad input: each is a row of {tmp_path / 'o' / 'summary.csv'}"
    assert len(rows(tmp_path / "o" / "summary.csv")) == 30
