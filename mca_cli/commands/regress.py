"""Regression check (`mca regress`): replay drives, compare their metrics with a baseline.

The baseline is a JSON file of per-drive, per-algorithm metrics and the tolerances they are
held to. A run fails (exit 1) on a new or grown violation, or on a fidelity loss beyond the
tolerance; `--update` rewrites the baseline from the current run.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from mca_cli.commands.common import Outcome, Progress, drive_specs, label_file, spool_drives
from mca_cli.commands.options import Repair, SetupOptions
from mca_cli.config.yamlio import shown
from mca_cli.errors import InputError
from mca_cli.commands.pipeline import report_run
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.config.loaded_setup import Setup

ALGORITHMS = ("classical", "adaptive")
# Default tolerances: a metric may worsen by abs + rel·|baseline| before it counts as a loss.
DEFAULT_TOLERANCES = {
    "sf_rmse_mean_mps2": {"abs": 0.005, "rel": 0.02},
    "w_rmse_mean_radps": {"abs": 0.0005, "rel": 0.02},
    "perceived_sf_rmse_mean_mps2": {"abs": 0.005, "rel": 0.02},
    "max_excursion": {"abs": 0.02, "rel": 0.0},
    "scale_final": {"abs": 0.02, "rel": 0.0},
    "cost_per_s": {"abs": 0.2, "rel": 0.02},   # the cue cost (docs/fidelity.md), per second of drive
}
# How each metric worsens: +1 when larger is worse, -1 when smaller is worse.
DIRECTION = {"sf_rmse_mean_mps2": 1, "w_rmse_mean_radps": 1, "perceived_sf_rmse_mean_mps2": 1,
             "max_excursion": 1, "scale_final": -1, "cost_per_s": 1}
VIOLATIONS = ("length_violation_samples", "velocity_violation_samples")


def regress(drives: str | Path | list, baseline: str | Path, *, update: bool = False,
            setup: SetupOptions = SetupOptions(), profile: str | Path | None = None, repair: Repair = Repair(),
            progress: Progress = None, scheduler: str | None = None, security: object | None = None,
            insecure: bool = False) -> Outcome:
    """Replay `drives` (a folder: its logs; a drive list: a profile per drive) and check them against the `baseline` JSON, or with
    `update` rewrite it. `Outcome.result`: the changes (a list of Change), or the baseline
    document written; exit code 1 when a change fails the check. `scheduler`: the drives as
    tasks on a Dask cluster (executors.open_executor)."""
    from mca_cli.io.outputs import staged_file

    baseline = Path(baseline)
    setup = setup.only("regress", "geometry", "washout", "scale_map", "rate_hz").load()
    specs = drive_specs(drives, profile)
    files = [s.log for s in specs]
    old = _old_for_update(baseline) if update else load_baseline(baseline)
    from mca_cli.commands.executors import open_executor
    from mca_cli.io.drive_spool import scratch_folder

    with scratch_folder(baseline if scheduler else None) as scratch, \
            open_executor(scheduler, security=security, insecure=insecure) as ex:
        ds = spool_drives(specs, setup.washout.rate_hz, repair, scratch)
        current = measure(setup, ds, progress=progress, executor=ex)
    if update:
        doc = baseline_document(current, setup, old.get("tolerances") if old else None)
        with staged_file(baseline) as tmp:
            tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        return Outcome(doc, f"baseline of {len(files)} drive(s) written -> {baseline}")
    if not ({*current, *map(label_file, current)} & set(old["drives"])):
        raise InputError(str(baseline), "key 'drives'", "holds none of the drives replayed (expected a baseline "
                         "of these drives; write one with --update)")
    changes = compare_with_baseline(current, old, setup.inputs(), input_contents(setup))
    failed = [c for c in changes if c.failed]
    summary = f"regress: {len(files)} drive(s), {len(changes)} change(s), {len(failed)} failing"
    return Outcome(changes, "", exit_code=1 if failed else 0, details=f"{changes_text(changes)}\n{summary}")


def _old_for_update(baseline: Path) -> dict | None:
    """The baseline --update replaces, for its tolerances: None when there is none, or when it is
    not one regress can read (the update is the way out its error names), with a warning."""
    import warnings

    from mca_cli.errors import MCAWarning

    if not baseline.exists():
        return None
    if not baseline.is_file():   # a folder, a device, a FIFO: refused, not written over
        return load_baseline(baseline)
    try:
        return load_baseline(baseline)
    except InputError as err:
        warnings.warn(MCAWarning(f"{err}; rewritten with the default tolerances"), stacklevel=2)
        return None


def metrics(rep: ReplayReport) -> dict:
    """The metrics a baseline holds of one report (JSON-ready: the report's numbers are)."""
    s, v = rep.fidelity.summary, rep.violations
    return {"length_violation_samples": v.length.samples,
            "velocity_violation_samples": v.velocity.samples,
            "max_excursion": rep.max_excursion, "scale_final": rep.scale_final,
            "sf_rmse_mean_mps2": s.sf_rmse_mean, "w_rmse_mean_radps": s.w_rmse_mean,
            "perceived_sf_rmse_mean_mps2": s.perceived_sf_rmse_mean,
            "cost_per_s": rep.cost.per_second if rep.cost is not None else None}


def measure_drive(setup: Setup, drive) -> dict:
    """One drive's metrics per algorithm (a task of its own: drives are independent), each
    streamed from the drive (spooled, or a Drive in memory)."""
    return {alg: metrics(report_run(setup, drive, alg)[0]) for alg in ALGORITHMS}


def measure(setup: Setup, drives: list, progress=None, executor=None) -> dict:
    """Every drive's metrics, keyed by drive, the drives run by `executor` (executors.py;
    default: one after another here)."""
    from mca_cli.commands.executors import Inline

    results = (executor or Inline()).map(measure_drive, [(setup, d) for d in drives], progress)
    return {d.source: r for d, r in zip(drives, results)}


@dataclass(frozen=True)
class Change:
    """A metric of a drive and algorithm that differs from the baseline, and whether it fails the
    check."""

    drive: str
    algorithm: str
    metric: str
    baseline: float | None
    current: float | None
    failed: bool
    why: str
    warning: bool = False   # not a failure, but the comparison may not mean what it says (other inputs)


def compare_with_baseline(current: dict, baseline: dict, inputs: dict | None = None,
                          contents: dict | None = None) -> list[Change]:
    """Every metric that moved, with whether it fails the check (`inputs`: the files used now by
    name, `contents`: their contents' hashes, `input_contents`)."""
    tol = {**DEFAULT_TOLERANCES, **baseline.get("tolerances", {})}
    base = baseline["drives"]
    current = _rounded(current)   # as a baseline holds them: an unchanged drive has no change
    changes = []
    hashes = baseline.get("input_contents_sha256") or {}
    for key, was in (baseline.get("inputs") or {}).items():
        now = (inputs or {}).get(key)
        was_sha, now_sha = hashes.get(key), (contents or {}).get(key)
        other = was_sha is not None and now_sha is not None and was_sha != now_sha
        if now is not None and now != was:
            changes.append(Change("-", "-", key, None, None, False,
                                  f"baseline made with {was}, now {now}: the metrics below compare different inputs",
                                  warning=True))
        elif now is not None and other:   # the same name, edited (a washout tuned in place)
            changes.append(Change("-", "-", key, None, None, False,
                                  f"baseline made with {was} of other contents (sha256 {was_sha[:12]}…, now "
                                  f"{now_sha[:12]}…): the metrics below compare different inputs", warning=True))
    for drive, algs in current.items():
        if drive not in base:
            plain = label_file(drive)   # the key it had alone (common.drive_labels)
            if plain != drive and plain in base and plain not in current:
                changes.append(Change(drive, "-", "drive", None, None, True,
                                      f"the baseline's {plain} is now one of drives that share the name: which one it "
                                      "was is unknown (rewrite the baseline with --update)"))
            else:
                changes.append(Change(drive, "-", "drive", None, None, False, "not in the baseline (new drive)"))
            continue
        for alg, now in algs.items():
            was = base[drive].get(alg, {})
            for key in VIOLATIONS:
                b, c = was.get(key, 0), now[key]
                if c > b:
                    changes.append(Change(drive, alg, key, b, c, True,
                                          "new violation" if b == 0 else "more violating samples"))
                elif c < b:
                    changes.append(Change(drive, alg, key, b, c, False, "fewer violating samples"))
            for key, direction in DIRECTION.items():
                b, c = was.get(key), now.get(key)
                if b is None or c is None or b == c:
                    continue
                allowed = tol[key]["abs"] + tol[key]["rel"] * abs(b)
                worse = (c - b) * direction
                if worse > allowed:
                    changes.append(Change(drive, alg, key, b, c, True, f"worse by {abs(c - b):.4g} (tolerance {allowed:.4g})"))
                elif abs(c - b) > 1e-9:
                    changes.append(Change(drive, alg, key, b, c, False,
                                          "better" if worse < 0 else f"worse within tolerance {allowed:.4g}"))
    shared = {label_file(d) for d in current}   # a baseline drive now one of drives that share its name
    for drive in base:
        if drive not in current and drive not in shared:
            # a CI line that lost a drive would otherwise pass while it checks less than the baseline holds
            changes.append(Change(drive, "-", "drive", None, None, True,
                                  "in the baseline but not replayed: give every drive of the baseline, or rewrite "
                                  "it with --update"))
    return changes


MAX_BASELINE_BYTES = 64_000_000   # some 50 000 drives: a file past it is not one regress wrote
KIND = "mca-regress-baseline"


def load_baseline(path: Path) -> dict:
    """The baseline file at `path` (written by `mca regress --update`), checked: a regular file of
    at most MAX_BASELINE_BYTES, strict JSON (no NaN, no key twice), every metric a finite number
    (the violation counts whole and >= 0) and every tolerance finite and >= 0; InputError if
    missing or not one."""
    from mca_cli.config.inputs import read_bounded

    if not Path(path).exists():
        raise InputError(str(path), None, "baseline not found (create it with --update)")
    raw = read_bounded(path, "regress baseline", MAX_BASELINE_BYTES, record=False)   # --update rewrites it
    try:
        data = json.loads(raw.decode("utf-8"), object_pairs_hook=_no_twice, parse_constant=_no_constant)
    except (ValueError, UnicodeDecodeError, RecursionError) as err:   # JSONDecodeError is a ValueError
        raise InputError(str(path), None, f"not a JSON baseline ({str(err)[:120]})") from None
    if not isinstance(data, dict) or not isinstance(data.get("drives"), dict):
        raise InputError(str(path), "key 'drives'", "expected a baseline written by `mca regress --update`")
    if data.get("kind", KIND) != KIND:
        raise InputError(str(path), "key 'kind'", f"expected {KIND!r}, got {shown(data['kind'])}")
    tolerances = data.get("tolerances", {})
    if not isinstance(tolerances, dict):
        raise InputError(str(path), "key 'tolerances'", "expected a mapping of metric to abs/rel")
    for key, value in tolerances.items():
        if key not in DEFAULT_TOLERANCES or not isinstance(value, dict) or set(value) - {"abs", "rel"}:
            raise InputError(str(path), f"key 'tolerances.{key}'",
                             f"expected one of {', '.join(DEFAULT_TOLERANCES)} with abs/rel numbers")
        for part, x in value.items():
            if not _finite(x) or x < 0:
                raise InputError(str(path), f"key 'tolerances.{key}.{part}'", f"expected a number >= 0, got {shown(x)}")
    for section in ("inputs", "input_contents_sha256"):
        got = data.get(section, {})
        if not isinstance(got, dict) or not all(isinstance(v, str) for v in got.values()):
            raise InputError(str(path), f"key '{section}'", "expected a mapping of role to file name or hash")
    for drive, algs in data["drives"].items():
        _check_drive(path, drive, algs)
    return data


def _check_drive(path, drive: str, algs) -> None:
    """One drive's metrics per algorithm: counts whole and >= 0, the others finite (or null)."""
    if not isinstance(algs, dict):
        raise InputError(str(path), f"key 'drives.{drive}'", "expected a mapping of algorithm to metrics")
    for alg, metrics in algs.items():
        where = f"key 'drives.{drive}.{alg}'"
        if not isinstance(metrics, dict):
            raise InputError(str(path), where, "expected a mapping of metric to value")
        for key in VIOLATIONS:
            x = metrics.get(key, 0)
            if isinstance(x, bool) or not isinstance(x, int) or x < 0:
                raise InputError(str(path), f"{where[:-1]}.{key}'", f"expected a whole number >= 0, got {shown(x)}")
        for key in DIRECTION:
            x = metrics.get(key)
            if x is not None and not _finite(x):
                raise InputError(str(path), f"{where[:-1]}.{key}'", f"expected a finite number, got {shown(x)}")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _no_twice(pairs: list) -> dict:
    """A JSON object whose keys are unique (json keeps the last of a repeated key, silently)."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"key {key!r} given twice")
        out[key] = value
    return out


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number of a baseline")


def _rounded(value, digits: int = 10):
    """Metrics to `digits` significant digits: far finer than any tolerance, and a rounding
    change in the last bits of a float does not rewrite the baseline on `--update`."""
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    if isinstance(value, float):
        return float(f"{value:.{digits}g}")
    return value


def baseline_document(current: dict, setup: Setup, tolerances: dict | None = None) -> dict:
    """The baseline file's content: the inputs, the tolerances and the current metrics per drive,
    rounded."""
    return {"kind": "mca-regress-baseline", "inputs": setup.inputs(), "input_contents_sha256": input_contents(setup),
            "tolerances": {**DEFAULT_TOLERANCES, **(tolerances or {})}, "drives": _rounded(current)}


def input_contents(setup: Setup) -> dict:
    """The SHA-256 of each input's content by role (config/yamlio.content_sha256: comments and
    layout aside), so that a file edited under its own name is told from the one the baseline
    was made with."""
    from mca_cli.config.yamlio import content_sha256

    paths = {"geometry": setup.geometry_path, "washout": setup.washout_path, "map": setup.map_path}
    if setup.cost_path is not None:
        paths["cost"] = setup.cost_path
    return {role: content_sha256(path) for role, path in paths.items()}


def changes_text(changes: list[Change]) -> str:
    """The changes, one line each, FAIL or ok."""
    if not changes:
        return "no metric changed"
    lines = []
    for c in sorted(changes, key=lambda c: not c.warning):   # the warnings first: they qualify the rest
        mark = "FAIL" if c.failed else "WARN" if c.warning else "ok  "
        vals = "" if c.baseline is None and c.current is None else f": {_shown(c.baseline)} -> {_shown(c.current)}"
        lines.append(f"{mark} {c.drive} [{c.algorithm}] {c.metric}{vals} ({c.why})")
    return "\n".join(lines)


def _shown(value) -> str:
    """A metric as the text shows it: 4 significant digits (the tolerances are coarser), counts whole."""
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
