"""`mca batch`: many drives, each replayed (or compared) by a task of its own, in local
processes or on a Dask cluster (`--scheduler`): one task function, either executor.

Each drive's outputs go to a folder of its own inside --out, beside a summary table
(summary.csv, summary.md: one row per drive and algorithm, in the order of the drives). The
batch is staged as a whole: nothing appears in --out until every drive has run. A drive
with bad input does not stop the others; its row carries the error.

A task may run more than once (a cluster reruns the tasks of a worker it lost), so a task
writes its drive into a folder made for this attempt alone and renames the complete folder
into the batch's staging folder; the first attempt to finish stands, a later one is
dropped, and a lost attempt leaves only its own folder, removed with the batch's scratch.
The summary is made from the tasks' results, one per drive.
"""

from __future__ import annotations

import csv
import errno
import io
import os
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from mca_cli.commands.common import (DEFAULT_ALGORITHM, KERNEL_ALGORITHMS, MAP_ALGORITHMS, Outcome, Progress,
                                     check_algorithm, drive_specs, unique_name)
from mca_cli.commands.options import SetupOptions, TraceOptions
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.io.repair import Repair
from mca_cli.errors import InputError, MCAError
from mca_cli.io.outputs import KNOWN_OUTPUTS, beside_name, existing_parents_only, remove_tree, staged_output
from mca_cli.commands.executors import open_executor
from mca_cli.config.profile import InputProfile
from mca_cli.config.loaded_setup import Setup
from mca_cli.render.tables import cell, degrees, table

COMMANDS = ("replay", "compare")
SUMMARY_COLUMNS = ["drive", "folder", "algorithm", "status", "length_violation_samples", "velocity_violation_samples",
                   "first_violation_s", "max_excursion", "scale_final", "filter_factor_final",
                   "sf_rmse_mean_mps2", "w_rmse_mean_radps", "perceived_sf_rmse_mean_mps2", "cost_per_s", "error"]

SHOWN_ERRORS = 20   # the bad drives a batch names on stderr; summary.csv holds every one


def batch(drives: str | Path | list, out: str | Path, *, command: str = "replay", jobs: int | None = None,
          algorithm: str = DEFAULT_ALGORITHM, setup: SetupOptions = SetupOptions(),
          profile: str | Path | None = None, repair: Repair = Repair(), traces: TraceOptions = TraceOptions(),
          progress: Progress = None, scheduler: str | None = None, security: object | None = None,
          insecure: bool = False) -> Outcome:
    """`command` (replay or compare) on every drive (a folder: its *.csv) in up to `jobs`
    processes, or on the Dask cluster `scheduler` (with `security`, a distributed.Security;
    docs/scaling.md), into a folder per drive inside `out` beside summary.csv/.md. `Outcome.result`
    is the summary rows; exit code 2 when a drive had bad input (the others are written),
    `violated` when a run left a limit. setup, profile, repair, traces: as for replay."""
    from mca_cli.io.outputs import check_out_dir

    command = getattr(command, "value", command)
    if command not in COMMANDS:
        raise InputError(None, "--command", f"expected one of {', '.join(COMMANDS)}, got {command!r}")
    algorithm = check_algorithm(getattr(algorithm, "value", algorithm))
    setup.check_for([algorithm] if command == "replay" else ["classical", "adaptive"])
    out = Path(out)
    check_out_dir(out)
    loaded = setup.load(uses_map=command == "compare" or algorithm in MAP_ALGORITHMS)
    specs = drive_specs(drives, profile)
    files = [s.log for s in specs]
    rows = run_batch(loaded, files, out, command=command, algorithm=algorithm, profiles=[s.profile for s in specs],
                     repair=repair, options=traces, jobs=jobs, progress=progress, scheduler=scheduler, security=security,
                     insecure=insecure)
    bad = [r for r in rows if r["status"] != "ok"]
    hit = [r for r in rows if r["status"] == "ok" and (r["length_violation_samples"] or r["velocity_violation_samples"])]
    # each bad drive's line, up to SHOWN_ERRORS: a list of 10 000 missing files printed 10 000 lines
    errors = tuple(r["error"] for r in bad[:SHOWN_ERRORS])
    if len(bad) > SHOWN_ERRORS:
        errors += (f"... and {len(bad) - SHOWN_ERRORS} more drive(s) with bad input: each is a row of "
                   f"{out / 'summary.csv'}",)
    return Outcome(rows, f"batch: {len(files)} drive(s), {len(bad)} with bad input, {len(hit)} run(s) left a limit -> {out}",
                   violated=bool(hit), exit_code=2 if bad else 0, errors=errors)


@dataclass(frozen=True)
class Job:
    """Everything one drive's task needs; pickled and sent with it."""
    index: int                     # the drive's place in the batch
    command: str
    drive: Path                    # absolute: a worker may run in another folder
    folder: str                    # its output folder's name inside --out
    algorithm: str
    setup: Setup
    profile: InputProfile | None   # loaded once, by the command
    options: TraceOptions
    repair: Repair | None = None   # the --repair-* options, or None: no repairs


class Abandoned(Exception):
    """The batch this task belongs to was given up (Ctrl-C): its staging folder is gone."""


def _row(drive: str, algorithm: str, rep: ReplayReport) -> dict:
    v, s = rep.violations, rep.fidelity.summary
    return {"drive": drive, "algorithm": algorithm, "status": "ok",
            "length_violation_samples": v.length.samples, "velocity_violation_samples": v.velocity.samples,
            "first_violation_s": v.first_time_s, "max_excursion": rep.max_excursion,
            "scale_final": rep.scale_final, "filter_factor_final": rep.filter_factor_final,
            "sf_rmse_mean_mps2": s.sf_rmse_mean, "w_rmse_mean_radps": s.w_rmse_mean,
            "perceived_sf_rmse_mean_mps2": s.perceived_sf_rmse_mean,
            "cost_per_s": rep.cost.per_second if rep.cost else None, "error": None}


def run_job(job: Job, stage_dir: Path, attempts_dir: Path) -> list[dict]:
    """One drive, in whichever process or worker runs it: its outputs into
    stage_dir/<job.folder> (whole, or not at all); returns its rows for the summary."""
    # mkdtemp fails once the batch's scratch folder is gone (a batch given up): nothing is
    # made again in a folder the command has removed
    try:
        attempt = Path(tempfile.mkdtemp(prefix=f"drive-{job.index}-", dir=attempts_dir))
    except FileNotFoundError:
        raise Abandoned(str(attempts_dir)) from None
    try:
        with existing_parents_only():
            rows = _run_drive(job, attempt, _abandon_check(attempts_dir))
        if rows[0]["status"] == "ok":
            try:
                os.rename(attempt, stage_dir / job.folder)
            except OSError as err:   # another attempt at this drive finished first: it stands
                if err.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
        return rows
    finally:
        if attempt.exists():
            remove_tree(attempt)


def _abandon_check(attempts_dir: Path):
    """A progress callback (called after each block) that stops a task whose batch is gone."""
    def check(done: int, total: int) -> None:
        if not attempts_dir.is_dir():
            raise Abandoned(str(attempts_dir))
    return check


def _run_drive(job: Job, out: Path, progress) -> list[dict]:
    import mca_cli.commands.pipeline as pipeline
    from mca_cli.commands.compare import compare_file

    name = job.drive.name
    try:
        if job.command == "replay":
            rep = pipeline.replay_file(job.setup, job.drive, out, algorithm=job.algorithm, profile=job.profile,
                                       repair=job.repair, options=job.options, progress=progress)
            return [{**_row(name, job.algorithm, rep), "folder": job.folder}]
        c = compare_file(job.setup, job.drive, out, profile=job.profile, repair=job.repair, options=job.options,
                         progress=progress)
        return [{**_row(name, alg, rep), "folder": job.folder} for alg, rep in c.reports.items()]
    except MCAError as err:
        return [{**{k: None for k in SUMMARY_COLUMNS}, "drive": name, "folder": job.folder,
                 "algorithm": job.algorithm, "status": "bad input", "error": str(err)}]


def _folder_names(drives: list[Path]) -> list[str]:
    """One output folder per drive: the file stem, made unique when two drives share it, or
    when it is the name of a file the batch writes beside them (a drive summary.csv.csv gets
    the folder summary.csv-2: the name is settled before the work, never clashes after it)."""
    taken = {name.lower() for name in KNOWN_OUTPUTS}   # lower: a case-blind file system too
    # lap.csv, lap.txt, lap-2.csv: lap, lap-2, lap-2-2
    return [unique_name(d.stem if d.stem.strip(".") else "drive", taken)   # "..", "." or "": not a folder
            for d in drives]


@contextmanager
def _scratch_beside(folder: Path):
    """A hidden folder beside `folder` (so on its file system) for the tasks' attempts."""
    scratch = Path(tempfile.mkdtemp(prefix=f"{beside_name(folder.name)}.attempts-", dir=folder.parent))
    try:
        yield scratch
    finally:
        remove_tree(scratch)


def run_batch(setup: Setup, drives: list[Path], out_dir: Path, *, command: str = "replay",
              algorithm: str = DEFAULT_ALGORITHM, profile: Path | None = None, options: TraceOptions = TraceOptions(),
              jobs: int | None = None, progress=None, repair: Repair | None = None,
              scheduler: str | None = None, security=None, profiles: list | None = None,
              insecure: bool = False) -> list[dict]:
    """Every drive through `command`, in up to `jobs` local processes or, with `scheduler`,
    on a Dask cluster (executors.open_executor); returns the summary rows.

    profiles : a profile per drive (a drive list's; paths or loaded), else `profile` for all."""
    from mca_cli.config.profile import as_profile

    prof = as_profile(profile)
    profs = [as_profile(p) for p in profiles] if profiles is not None else [prof] * len(drives)
    folders = _folder_names(drives)
    earlier = [f for f in earlier_folders(out_dir) if f not in folders]
    with staged_output(out_dir) as stage, _scratch_beside(stage.dir.absolute()) as attempts:
        stage_dir = stage.dir.absolute()
        work = [Job(i, command, Path(d).absolute(), name, algorithm, setup, pr, options, repair)
                for i, (d, name, pr) in enumerate(zip(drives, folders, profs))]
        kernel = command == "compare" or algorithm in KERNEL_ALGORITHMS
        with open_executor(scheduler, jobs, len(work), security, insecure, kernel=kernel) as ex:
            results = ex.map(run_job, [(job, stage_dir, attempts) for job in work], progress)
        rows = [r for rs in results for r in rs]
        for job in work:  # register what the tasks wrote, so the commit moves it in
            stage.claim_folder(job.folder)   # a drive that failed: its old outputs go too
            done = stage.dir / job.folder
            if done.is_dir():
                for f in sorted(done.rglob("*")):
                    if f.is_file():
                        stage.path(str(f.relative_to(stage.dir)))
        for folder in earlier:   # an earlier batch's drives this one does not have: their outputs go
            stage.claim_folder(folder)
        stage.path("summary.csv").write_text(summary_csv(rows), encoding="utf-8")
        stage.path("summary.md").write_text(summary_markdown(rows, command), encoding="utf-8")
    for folder in earlier:   # and the folder with them, unless something else was put in it
        try:
            (Path(out_dir) / folder).rmdir()
        except OSError:
            pass
    return rows


def earlier_folders(out_dir: Path) -> list[str]:
    """The drive folders an earlier batch into `out_dir` wrote, as its summary.csv names them (none
    when there is no summary, or one this package did not write: only a folder it names, a plain
    name of a folder there, is ever cleared)."""
    path = Path(out_dir) / "summary.csv"
    try:
        if not path.is_file() or path.stat().st_size > (4 << 20):
            return []
        rows = list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))
    except (OSError, UnicodeDecodeError, csv.Error):
        return []
    names = {r.get("folder") or "" for r in rows}
    return sorted(n for n in names if n and n == Path(n).name and not n.startswith(".")
                  and (Path(out_dir) / n).is_dir() and not (Path(out_dir) / n).is_symlink())


def summary_csv(rows: list[dict]) -> str:
    """summary.csv of a batch: one row per drive and algorithm (SUMMARY_COLUMNS), empty cells for
    what is missing."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r[k]) for k in SUMMARY_COLUMNS})
    return buf.getvalue()


def summary_markdown(rows: list[dict], command: str) -> str:
    """summary.md of a batch run with `command`: the counts, then a row per drive and algorithm."""
    ok = [r for r in rows if r["status"] == "ok"]
    bad = [r for r in rows if r["status"] != "ok"]
    # drives are told apart by their folders: two logs of one name (seg1/lap.csv, seg2/lap.csv) get two
    names = {}
    for r in rows:
        names.setdefault(r["drive"], set()).add(r.get("folder") or r["drive"])

    def shown(r):
        return f"{r['drive']} ({r['folder']})" if len(names[r["drive"]]) > 1 else r["drive"]

    lines = [f"# mca batch ({command})", "",
             f"{len({r.get('folder') or r['drive'] for r in rows})} drive(s); {len(bad)} with bad input; "
             f"{sum(1 for r in ok if r['length_violation_samples'] or r['velocity_violation_samples'])} "
             "run(s) left a limit.", ""]
    lines += table(["drive", "algorithm", "length viol.", "velocity viol.", "first [s]", "max \\|e\\|",
                    "scale (target)", "filter", "f RMSE x,y [m/s²]", "ω RMSE [deg/s]", "cue cost [per s]"],
                   [[shown(r), r["algorithm"], r["length_violation_samples"], r["velocity_violation_samples"],
                     cell(r["first_violation_s"], 2), cell(r["max_excursion"]), cell(r["scale_final"]),
                     cell(r["filter_factor_final"]), cell(r["sf_rmse_mean_mps2"]), degrees(r["w_rmse_mean_radps"]),
                     cell(r.get("cost_per_s"))]
                    for r in ok])
    if bad:
        lines += ["", "## Bad input", ""]
        lines += [f"- {r['error']}" for r in bad]
    return "\n".join(lines) + "\n"
