"""`mca tune` (docs/tuning.md): the washout that gives the least cue cost over a set of drives
and keeps every one of them inside the actuator limits.

- `--free scale`: the paper's worst-case tuning, the largest uniform factor k on every input
  scale that keeps all drives inside the limits, by bisection (`worst_case_tune`).
- By default every parameter of the tune space (configs/tune_space.yaml) is free; the search
  (commands/tune_search.py) starts from the uniform tuning, so it can only improve on it.
- `--algorithm adaptive` tunes the washout with the high-level unit on and writes the map
  derived for it beside it.
- `--holdout` scores the result on drives the search never saw.

Writes the washout YAML (`out`), and beside it `<stem>.tune.json`, `.tune.md` and `.tune_convergence.png`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace
from pathlib import Path

from mca_cli.commands.common import Outcome, Progress, drive_specs, spool_drives
from mca_cli.commands.options import Repair, SetupOptions
from mca_cli.commands.tune_budget import DEFAULT_EVALUATIONS, check_budget, check_budget_searches
from mca_cli.config.loaded_setup import Setup
from mca_cli.config.tune_space import UNIFORM_SCALE, TuneSpace, load_tune_space
from mca_cli.config.washout import WashoutConfig, scaled_uniformly
from mca_cli.errors import InputError

ALGORITHMS = ("classical", "adaptive")
@dataclass(frozen=True)
class TuneOptions:
    """What `mca tune` searches and how long (docs/tuning.md), checked when made.

    algorithm : 'classical' or 'adaptive' (--algorithm)
    free : parameter names or prefixes of the tune space (--free); None: all; ('scale',): the
        uniform worst-case scale alone (bisection); a comma-separated string is split
    space : a tune-space YAML (--space; default configs/tune_space.yaml)
    evaluations, time_s : the budget (--evaluations, --time); both None: DEFAULT_EVALUATIONS
    seed : the search's seed (--seed); jobs : local processes (--jobs; None: one per core)
    """
    algorithm: str = "classical"
    free: tuple[str, ...] | None = None
    space: Path | None = None
    evaluations: int | None = None
    time_s: float | None = None
    seed: int = 1
    jobs: int | None = 1

    def __post_init__(self):
        algorithm = getattr(self.algorithm, "value", self.algorithm)
        if algorithm not in ALGORITHMS:
            raise InputError(None, "--algorithm", f"expected one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
        free = self.free
        free = tuple(n.strip() for item in ([free] if isinstance(free, str) else free or ())
                     for n in str(item).split(",") if n.strip()) or None
        if free and UNIFORM_SCALE in free and free != (UNIFORM_SCALE,):
            raise InputError(None, "--free", f"'{UNIFORM_SCALE}' (the uniform scale) is searched alone; got {free!r}")
        if free == (UNIFORM_SCALE,) and algorithm == "adaptive":
            raise InputError(None, "--free", "the uniform scale is the classical worst-case tuning: "
                             "use it without --algorithm adaptive")
        check_budget(self.evaluations, self.time_s)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(None, "--seed", f"expected a whole number >= 0, got {self.seed!r}")
        if self.jobs is not None and (isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1):
            raise InputError(None, "--jobs", f"expected a whole number >= 1, got {self.jobs!r}")
        object.__setattr__(self, "algorithm", algorithm)
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "space", None if self.space is None else Path(self.space))

    @property
    def uniform_only(self) -> bool:
        return self.free == (UNIFORM_SCALE,)

    @property
    def budget(self) -> int | None:
        if self.evaluations is None and self.time_s is None:
            return DEFAULT_EVALUATIONS[self.algorithm]
        return self.evaluations


def tune(drives: str | Path | list, out: str | Path, *, setup: SetupOptions = SetupOptions(),
         profile: str | Path | None = None, repair: Repair = Repair(), cutoff_shift: float = 1.0,
         scheduler: str | None = None, security: object | None = None, insecure: bool = False,
         options: TuneOptions = TuneOptions(), holdout: str | Path | list | None = None,
         progress: Progress = None) -> Outcome:
    """Tune the washout over `drives` (logs, folders, drive lists) and write it to `out` (YAML),
    with the tuning report beside it; `options` says what is searched and within which budget,
    `holdout` names drives scored but not tuned on; `setup.cost` is the cue cost minimised
    (default configs/cost.yaml). `Outcome.result` is the report (tune.json's content).
    `scheduler`: the evaluations as tasks on a Dask cluster (executors.open_executor)."""
    from mca_cli.commands.executors import open_executor
    from mca_cli.io.drive_spool import scratch_folder
    from mca_cli.io.outputs import check_out_file

    out = check_out_file(_washout_file(out))
    setup = setup.only("tune", "geometry", "washout", "rate_hz", "cost").load(uses_map=options.algorithm == "adaptive")
    if cutoff_shift != 1.0:
        setup = replace(setup, washout=shifted_cutoffs(setup.washout, cutoff_shift))
    algorithm, uniform_only = options.algorithm, options.uniform_only
    tspace = None if uniform_only else _space(options.space, options.free, setup.washout.rate_hz)
    if tspace is not None:
        check_budget_searches(options.evaluations, len(tspace.parameters))
    train_specs = drive_specs(drives, profile)
    hold_specs = drive_specs(holdout, profile) if holdout else []
    _refuse_seen(train_specs, hold_specs)
    # each drive read once into a spool that every evaluation replays (beside the output for a
    # cluster, whose workers read it there)
    with scratch_folder(out if scheduler else None) as scratch, \
            open_executor(scheduler, options.jobs, security=security, insecure=insecure) as ex:
        train_x = spool_drives(train_specs, setup.washout.rate_hz, repair, scratch)
        held_x = spool_drives(hold_specs, setup.washout.rate_hz, repair, scratch)
        uniform = worst_case_tune(setup, train_x, executor=ex)
        if uniform_only:
            found = None
            tuned = uniform.washout
        else:
            from mca_cli.commands.tune_search import full_tune

            start = uniform.washout if algorithm == "classical" else setup.washout
            found = full_tune(setup.geometry, start, setup.map, train_x, tspace, setup.cost,
                              name=f"{setup.washout.name}-tuned-{algorithm}", adaptive=algorithm == "adaptive",
                              seed=options.seed, evaluations=options.budget, time_s=options.time_s, executor=ex,
                              progress=progress)
            tuned = found.washout
        report = tuning_report(setup, algorithm, tspace, uniform, found, tuned, train_x, held_x, ex,
                               budget={"budget_evaluations": options.budget, "budget_time_s": options.time_s,
                                       "seed": options.seed})
    report["washout_file"] = out.name
    report["replay"] = replay_command(Path(out.name), algorithm, "DRIVE.csv", setup)
    _write(out, setup, algorithm, uniform, found, tuned, report, train_specs)
    _warn_unimproved(report)
    tot = report["training"]["totals"]
    if uniform_only:
        msg = (f"worst-case factor {uniform.factor:.4f} over {len(train_specs)} drive(s), cue cost "
               f"{_fmt(tot['after']['cost'])}" + (", the largest scale at 1 (1:1 cueing; the drives keep every limit there)"
                                                  if uniform.at_cap else ""))
    else:
        msg = (f"tuned {algorithm} washout: cue cost {_fmt(tot['after']['cost'])} (uniform worst case "
               f"{_fmt(tot['uniform']['cost'])}, x{_fmt(report['training']['cost_ratio_to_uniform'])}), "
               f"{tot['after']['length_violation_samples'] + tot['after']['velocity_violation_samples']} violating "
               f"samples on {len(train_specs)} drive(s)")
    if report["holdout"]:
        left = report["holdout"]["left_stroke"]
        msg += f"; held out x{_fmt(report['holdout']['cost_ratio_to_uniform'])}" + (
            f", left the limits on {', '.join(left)}" if left else ", all inside")
    return Outcome(report, f"{msg} ({report['search']['evaluations']} evaluations) -> {out}; replay with: "
                   + replay_command(out, algorithm, "DRIVE", setup))


def replay_command(out: Path, algorithm: str, drive: str, setup: Setup) -> str:
    """The `mca replay` of a drive with the washout `mca tune` wrote (and for adaptive its map), on
    the geometry and with the cue cost the tuning used where they are not the shipped ones."""
    import shlex

    from mca_cli.config import defaults

    words = ["mca", "replay", drive] + ([] if algorithm == "adaptive" else ["--algorithm", "classical"])
    words += ["--washout", str(out)] + (["--map", str(map_file(out))] if algorithm == "adaptive" else [])
    for flag, path, shipped in (("--geometry", setup.geometry_path, defaults.geometry_path()),
                                ("--cost", setup.cost_path, defaults.cost_path())):
        if path is not None and Path(path).resolve() != Path(shipped).resolve():
            words += [flag, str(path)]
    return " ".join(shlex.quote(w) for w in words)


def map_file(out: Path) -> Path:
    """Where `mca tune --algorithm adaptive` writes the map derived for the washout `out`."""
    return out.with_name(out.stem + ".map.yaml")


def report_file(out: Path, report: str) -> Path:
    """Where the tuning report `report` ("tune.json", "tune.md", "tune_convergence.png") of the
    washout `out` is written:
    `<stem>.tune.md` beside `<stem>.yaml`, so that tunings into one folder keep their own."""
    return out.with_name(f"{out.stem}.{report}")


def _washout_file(out) -> Path:
    """--out as the tuned washout's file: a YAML file name (a folder, or a name without the suffix,
    would take the washout and put the reports beside it in the folder above)."""
    if Path(out).suffix.lower() not in (".yaml", ".yml") or str(out).endswith(("/", "\\")):
        raise InputError(str(out), "--out", "expected the tuned washout's file name, ending in .yaml (its "
                         "<name>.tune.md, .tune.json and .tune_convergence.png are written beside it)")
    return Path(out)


def _refuse_seen(train: list, held: list) -> None:
    """InputError when a held-out drive is also a training drive (the same file, by any path):
    its score would not say how the washout does on a drive the search did not see. A file that
    cannot be looked at is left to the reader, which names it."""
    def key(p: Path):
        try:
            st = p.stat()
        except OSError:
            return None
        return st.st_dev, st.st_ino

    if not held:
        return
    seen = {key(s.log) for s in train} - {None}
    for s in held:
        if key(s.log) in seen:
            raise InputError(str(s.log), "--holdout", "is also a training drive (expected drives the search "
                             "does not see, so that their scores show how the washout does on new ones)")


def _warn_unimproved(report: dict) -> None:
    """A warning when the search's budget gave no candidate better than its start: the washout
    written is the start (the uniform tuning for classical, the input washout for adaptive)."""
    import warnings

    from mca_cli.errors import MCAWarning

    s, hist = report["search"], report["history"]
    if not hist or s.get("improved", True):
        return
    ran = "no whole generation of the search" if not s.get("generations") else f"{s['generations']} generation(s)"
    warnings.warn(MCAWarning(f"the budget ran {ran} ({s['evaluations']} evaluations) and no candidate "
                             "beat the start: the washout written is the start; raise --evaluations or --time"),
                  stacklevel=2)


def _fmt(x) -> str:
    return "–" if x is None else f"{x:.4g}"


def _space(path, free, rate_hz: float) -> TuneSpace:
    space = load_tune_space(path).subset(list(free) if free else None)
    space.check_rate(rate_hz)
    return space


@dataclass(frozen=True)
class TuneResult:
    """What `mca tune` found: the largest feasible uniform scale factor, the washout tuned with it,
    and every factor tried."""

    factor: float                 # the largest feasible uniform scale factor found
    washout: WashoutConfig        # the tuned config (classical scales × factor)
    evaluations: list[dict]       # every factor tried: {"factor", "feasible", "worst_drive"}
    at_cap: bool = False          # the factor is the cap (the largest scale at 1), not a limit's edge


def shifted_cutoffs(cfg: WashoutConfig, shift: float) -> WashoutConfig:
    """High-pass cut-offs (translation, its 1st-order corner, rotation) multiplied by `shift`."""
    from mca_cli.config.washout import slow_cutoff

    if not 0 < shift < float("inf"):
        raise InputError(None, "--cutoff-shift", f"expected a positive finite factor, got {shift:g}")
    t, r = cfg.translation, cfg.rotation
    shifted = replace(cfg, translation=replace(t, cutoff_hz=t.cutoff_hz * shift,
                                               first_order_cutoff_hz=t.first_order_cutoff_hz * shift),
                      rotation=replace(r, cutoff_hz=r.cutoff_hz * shift))
    bad = slow_cutoff(shifted)   # the washout file's own rule, for the shifted cut-offs
    if bad is not None:
        key, hz = bad
        raise InputError(None, "--cutoff-shift", f"{shift:g} puts {key} at {hz:g} Hz; expected a factor that "
                         f"keeps every cut-off below rate_hz/10 = {cfg.rate_hz / 10:g} Hz")
    # and the other way: cut-offs so low that the platform would not come back within a drive
    # (mca omct's rule for a washout it can test: its slowest pole settles within MAX_SETTLE_S)
    from mca_cli.analysis.omct import MAX_SETTLE_S, SETTLE_TIME_CONSTANTS, slowest_pole

    key, rate = slowest_pole(shifted)
    if SETTLE_TIME_CONSTANTS / rate > MAX_SETTLE_S:
        raise InputError(None, "--cutoff-shift", f"{shift:g} slows {key}'s filter to a decay of {rate:.3g} 1/s: "
                         f"the platform would take {SETTLE_TIME_CONSTANTS / rate:.3g} s to wash out (expected a "
                         f"factor that keeps every pole's decay at or above {SETTLE_TIME_CONSTANTS / MAX_SETTLE_S:g} "
                         f"1/s, settling within {MAX_SETTLE_S:g} s)")
    return shifted


def violates(setup: Setup, drive) -> bool:
    """Whether the classical run of one drive (spooled, or a Drive) leaves a limit (a task of
    one bisection step), streamed."""
    from mca_cli.commands.pipeline import violated

    return violated(setup, drive, adaptive=False)


def _first_violating(setup: Setup, washout: WashoutConfig, drives: list, names: list[str], executor) -> str | None:
    """Name of the first drive (in their order) whose classical run leaves a limit, or None if
    all stay inside; the drives are evaluated as independent tasks of `executor`."""
    trial = replace(setup, washout=washout, latched=None)
    hits = executor.map(violates, [(trial, d) for d in drives])
    return next((name for name, hit in zip(names, hits) if hit), None)


def worst_case_tune(setup: Setup, drives: list, *, cutoff_shift: float = 1.0,
                    tolerance: float = 0.005, max_factor: float | None = None, executor=None) -> TuneResult:
    """Bisection on k ∈ [0, max_factor] for the largest k with no violation on any drive
    (Drives, or spooled drives: io/drive_spool.py). max_factor (default) is the k that brings
    the washout's largest scale to 1: beyond it the simulator would cue more than the vehicle
    felt (configs/tune_space.yaml), so drives mild enough to allow more stop there.

    k = 0 (no motion) is always feasible; feasibility is taken as monotone in k, which holds
    for this washout (the soft input limits are monotone, the tilt is rate- and angle-limited).
    Each step's drives are replayed as independent tasks of `executor` (executors.py; default:
    one after another here), the drives sent to it once for all steps.
    """
    from mca_cli.commands.executors import Inline

    if not drives:
        raise InputError(None, "mca tune", "expected at least one drive")
    base = shifted_cutoffs(setup.washout, cutoff_shift) if cutoff_shift != 1.0 else setup.washout
    executor = executor or Inline()
    shared, names = executor.share(list(drives)), [d.source for d in drives]
    evaluations = []

    def feasible(k: float) -> bool:
        worst = _first_violating(setup, scaled_uniformly(base, k), shared, names, executor)
        evaluations.append({"factor": k, "feasible": worst is None, "worst_drive": worst})
        return worst is None

    if max_factor is None:
        w = setup.washout
        largest = max((*w.translation.scale, *w.tilt.scale, *w.rotation.scale), default=0.0)
        max_factor = 1.0 / largest if largest > 0 else 1.0
    lo, hi = 0.0, min(1.0, max_factor)
    at_cap = False
    while feasible(hi):
        lo = hi
        if hi >= max_factor:
            at_cap = True
            break
        hi = min(2.0 * hi, max_factor)
    else:
        while hi - lo > tolerance:
            mid = 0.5 * (lo + hi)
            if feasible(mid):
                lo = mid
            else:
                hi = mid
    tuned = replace(scaled_uniformly(base, lo), name=f"{setup.washout.name}-worst-case")
    return TuneResult(lo, tuned, evaluations, at_cap)


def _score(ex, setup: Setup, configs: dict, drives: list) -> dict:
    """{label: CandidateScore} of each (washout, adaptive, map or None) in `configs` over `drives`."""
    from mca_cli.commands.tune_search import score_candidate

    if not drives:
        return {}
    shared = ex.share(list(drives))
    labels = list(configs)
    scores = ex.map(score_candidate, [(setup.geometry, w, m or setup.map, shared, setup.cost, adaptive, False)
                                      for w, adaptive, m in configs.values()])
    return dict(zip(labels, scores))


def _totals(score) -> dict:
    ds = score.drives
    duration = sum(d.duration_s for d in ds)
    return {"cost": score.cost if ds else None, "cost_per_s": score.cost / duration if ds and duration else None,
            "length_violation_samples": int(sum(d.length_samples for d in ds)),
            "velocity_violation_samples": int(sum(d.velocity_samples for d in ds)),
            "max_excursion": max((d.max_excursion for d in ds), default=None),
            "sf_rmse_mean_mps2": (sum(d.sf_rmse_mps2 for d in ds) / len(ds)) if ds else None}


def _side(scores: dict) -> dict | None:
    """One drive set's before / uniform / after: per drive, totals, the cost ratio to the uniform tuning."""
    if not scores:
        return None
    totals = {k: _totals(s) for k, s in scores.items()}
    u, a = totals["uniform"]["cost"], totals["after"]["cost"]
    return {"drives": [d.source for d in scores["after"].drives],
            "per_drive": {k: [d.to_json() for d in s.drives] for k, s in scores.items()},
            "totals": totals, "cost_ratio_to_uniform": (a / u) if u else None,
            "left_stroke": [d.source for d in scores["after"].drives if not d.feasible]}


def tuning_report(setup: Setup, algorithm: str, space: TuneSpace | None, uniform: TuneResult, found,
                  tuned: WashoutConfig, train: list, held: list, ex, budget: dict) -> dict:
    """tune.json's content (docs/tuning.md): parameters before and after with their bounds, the
    cost and violations per drive of the input washout, the uniform tuning and the tuned one,
    on the training drives and the held-out ones, and the search's history."""
    adaptive = algorithm == "adaptive"
    tuned_map = found.best.smap if found is not None and adaptive else None
    configs = {"before": (setup.washout, adaptive, None), "uniform": (uniform.washout, False, None),
               "after": (tuned, adaptive, tuned_map)}
    full = load_tune_space(None)
    # every parameter, free or not (the search starts from the uniform tuning, so a parameter left
    # out of --free may still differ from the input washout: its scales), each with the bounds of
    # the space searched (--space) where it was searched
    searched = {p.name: p for p in space.parameters} if space is not None else {}
    shown = [searched.get(p.name, p) for p in full.parameters]
    before, after = full.values_of(setup.washout), full.values_of(tuned)
    free = set(searched)
    params = [{"name": p.name, "unit": p.unit, "low": p.low, "high": p.high, "log": p.log, "free": p.name in free,
               "before": before[p.name], "after": after[p.name],
               "at_bound": p.at_bound(after[p.name]) if p.name in free else None} for p in shown]
    report = {"algorithm": algorithm, "objective": f"the cue cost {setup.cost.name} (docs/fidelity.md)",
              "inputs": setup.inputs(), "free": sorted(free, key=full.names.index) if free else [UNIFORM_SCALE],
              "uniform_factor": uniform.factor, "parameters": params,
              "at_bound": [p["name"] for p in params if p["at_bound"]],
              "training": _side(_score(ex, setup, configs, train)),
              "holdout": _side(_score(ex, setup, configs, held))}
    if found is None:
        report["search"] = {"method": "bisection of the uniform scale", "evaluations": len(uniform.evaluations)}
        report["history"] = []
    else:
        import cma

        s = found.search
        report["search"] = {"method": f"CMA-ES (cma {cma.__version__}) from the uniform tuning" if not adaptive
                            else f"CMA-ES (cma {cma.__version__}) from the input washout, a map derived per candidate",
                            "evaluations": len(s.trials), "generations": s.trials[-1].generation,
                            "improved": s.best.unit != s.trials[0].unit, "stopped": s.stopped, **budget}
        best = float("inf")
        history = []
        for t in s.trials:
            if t.feasible:
                best = min(best, t.cost)
            history.append({"evaluation": t.index, "generation": t.generation, "cost": t.cost,
                            "feasible": t.feasible, "best_feasible_cost": best if best < float("inf") else None})
        report["history"] = history
        if adaptive:
            smap = found.best.smap   # and what the derivation's numbers do not say: the tilt's room, the exit's reach
            top = None if smap.tilt_angle_at_full_scale_rad is None else round(math.degrees(smap.tilt_angle_at_full_scale_rad), 3)
            report["map"] = {**found.best.derivation, "tilt_angle_at_full_scale_deg": top,
                             "tilt_speed_budget": smap.tilt_speed_budget, "exit_reach": smap.exit_reach}
    from mca_cli.analysis.report import json_safe

    return json_safe(report)


def _write(out: Path, setup: Setup, algorithm: str, uniform: TuneResult, found, tuned: WashoutConfig,
           report: dict, specs) -> None:
    """The washout YAML (and for adaptive its map, `<stem>.map.yaml`), `<stem>.tune.json`, `.tune.md`
    and `.tune_convergence.png` beside it; each file staged, so a failure leaves none half-written."""
    import json

    import yaml

    from mca_cli.config.washout import washout_to_mapping
    from mca_cli.io.outputs import staged_file
    from mca_cli.render.tune_report import plot_convergence, tune_markdown

    files = "".join(f"#   {s.log.name}\n" for s in specs)
    if found is None:
        head = (f"# Worst-case tuned classical washout written by `mca tune`: every input scale of\n"
                f"# {setup.washout_path.name} times {uniform.factor:.4f} (bisection, {len(uniform.evaluations)} "
                f"trials), the largest that keeps these drives inside the limits of {setup.geometry_path.name}:\n")
    else:
        head = (f"# Tuned {algorithm} washout written by `mca tune` (docs/tuning.md): free parameters of\n"
                f"# {setup.washout_path.name} searched for the least cue cost ({report['search']['method']},\n"
                f"# {report['search']['evaluations']} evaluations, seed {report['search'].get('seed')}) with no "
                f"limit of {setup.geometry_path.name} left on these drives:\n")
    text = head + files + yaml.safe_dump(washout_to_mapping(tuned), sort_keys=False, default_flow_style=None)
    written = []
    try:
        if found is not None and algorithm == "adaptive":
            written.append(_write_map(out, setup, found, text))
        for name, body in (("tune.json", json.dumps(report, indent=2) + "\n"), ("tune.md", tune_markdown(report))):
            with staged_file(report_file(out, name)) as tmp:
                tmp.write_text(body, encoding="utf-8")
            written.append(report_file(out, name))
        if report["history"]:
            with staged_file(report_file(out, "tune_convergence.png")) as tmp:
                plot_convergence(tmp, report)
            written.append(report_file(out, "tune_convergence.png"))
        with staged_file(out) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except BaseException:
        for p in written:   # all or nothing: the washout last, and what came before it removed
            p.unlink(missing_ok=True)
        raise


def _write_map(out: Path, setup: Setup, found, washout_text: str) -> Path:
    """The map derived for the tuned washout, with the tuned washout's name and hash as its source."""
    import yaml

    from mca_cli.config.scalemap import map_to_mapping
    from mca_cli.config.yamlio import content_sha256, file_sha256, mapping_sha256
    from mca_cli.io.outputs import staged_file

    path = map_file(out)
    made = {"geometry": setup.geometry_path.name, "geometry_sha256": file_sha256(setup.geometry_path),
            "geometry_content_sha256": content_sha256(setup.geometry_path),
            "washout": out.name, "washout_sha256": hashlib.sha256(washout_text.encode("utf-8")).hexdigest(),
            "washout_content_sha256": mapping_sha256(yaml.safe_load(washout_text))}
    from mca_cli.core.map_derivation import rule_of

    smap = replace(found.best.smap, name=f"{setup.geometry.name}-{found.washout.name}-derived",
                   rule=rule_of(found.best.smap))
    with staged_file(path) as tmp:
        tmp.write_text("# Adaptive scale map derived by `mca tune --algorithm adaptive` for the tuned washout\n"
                       f"# {out.name} (docs/algorithm.md says how the map is derived).\n"
                       + yaml.safe_dump(map_to_mapping(smap, made, found.best.derivation), sort_keys=False,
                                        width=200, default_flow_style=None), encoding="utf-8")
    return path
