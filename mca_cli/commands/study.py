"""The study table (`mca study`): the honest comparison over a set of drives.

For each drive the rows: classical with the defaults, classical tuned for the worst case
over the whole set (`mca tune --free scale`), classical and adaptive with every washout
parameter tuned over the set (`mca tune`, docs/tuning.md; when a tuning budget is given),
adaptive fresh on each drive, adaptive after a run-in over the set (starting from the
latched factors, adaptation still on), and the optimal-cueing bound (docs/optimal.md),
against which each causal MCA's share of the achievable gain is given — measured from the
fully tuned classical washout when it is in the study, the honest baseline.
"""

from __future__ import annotations

import json
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from mca_cli.commands.common import Outcome, Progress, drive_specs, label_stem, spool_drives, unique_name
from mca_cli.commands.options import Repair, SetupOptions, TraceOptions
from mca_cli.commands.pipeline import (ReportSink, SpoolSink, blocks_of, engine_stage, solver_blocks, spooled_block,
                                       stream)
from mca_cli.commands.runin import runin_drives
from mca_cli.analysis.replay_report import ReplayReport
from mca_cli.analysis.report import json_safe
from mca_cli.conventions import specific_force
from mca_cli.io.drive_spool import spool_path
from mca_cli.config.loaded_setup import MAX_PREVIEW_S, Setup, with_preview
from mca_cli.errors import InputError
from mca_cli.commands.tune import worst_case_tune
from mca_cli.render.tables import MISSING, cell, degrees, formatter, table as md_table

CONFIGS = ("classical-default", "classical-worst-case", "adaptive-fresh", "adaptive-after-runin")
TUNED = ("classical-tuned", "adaptive-tuned")   # every washout parameter tuned over the set (docs/tuning.md)
CAUSAL = ("classical-default", "classical-worst-case", "adaptive-fresh", "adaptive-after-runin") + TUNED


def mpc_config(preview_s: float) -> str:
    """The study's name of the model-predictive cueing at a preview."""
    return f"mpc-preview-{preview_s:g}s"


def configs(optimal: bool, previews: tuple[float, ...] = (), tuned: bool = False) -> tuple[str, ...]:
    """The study's configurations: the fully tuned rows (with `tuned`), the MPC at each preview,
    the optimal bound last if asked for."""
    return (CONFIGS[:2] + (TUNED if tuned else ()) + CONFIGS[2:] + tuple(mpc_config(p) for p in previews)
            + (("optimal",) if optimal else ()))


def gain_baseline(names) -> str:
    """The honest baseline of the share of the gain: the fully tuned classical washout when the
    study has it, else the uniform worst-case tuning."""
    return "classical-tuned" if "classical-tuned" in names else "classical-worst-case"


@dataclass(frozen=True)
class StudyTuning:
    """The full tunings of the study (commands/tune_search.py): their budget (evaluations
    and/or seconds, each tuning), seeded; they minimise the setup's cue cost."""

    evaluations: int | None = None   # None (and no time_s): tune_budget.DEFAULT_EVALUATIONS per algorithm
    time_s: float | None = None
    seed: int = 1
    adaptive_evaluations: int | None = None   # the adaptive tuning's, when not `evaluations`

    def __post_init__(self):
        from mca_cli.commands.tune_budget import check_budget

        check_budget(self.evaluations, self.time_s)
        check_budget(self.adaptive_evaluations, None)

    def budget(self, algorithm: str) -> int | None:
        from mca_cli.commands.tune_budget import DEFAULT_EVALUATIONS

        if algorithm == "adaptive" and self.adaptive_evaluations is not None:
            return self.adaptive_evaluations
        if self.evaluations is None and self.time_s is None:
            return DEFAULT_EVALUATIONS[algorithm]
        return self.evaluations


def gain_share(c_baseline: float | None, c_mca: float | None, c_optimal: float | None) -> float | None:
    """The share of the achievable improvement an MCA captures on the cue cost:
    (C_baseline − C_MCA) / (C_baseline − C_optimal), the baseline the fully tuned classical when
    the study has it, else the worst-case tuned one (gain_baseline); None when the bound is not
    better than the baseline (no improvement to share)."""
    if None in (c_baseline, c_mca, c_optimal) or c_baseline - c_optimal <= 1e-12 * max(abs(c_baseline), 1.0):
        return None
    return (c_baseline - c_mca) / (c_baseline - c_optimal)


def study(drives: str | Path | list, out: str | Path, *, setup: SetupOptions = SetupOptions(),
          geometries: list[str | Path] = (), profile: str | Path | None = None, repair: Repair = Repair(),
          traces: TraceOptions = TraceOptions(), optimal: bool = True, progress: Progress = None,
          scheduler: str | None = None, security: object | None = None,
          insecure: bool = False, previews: tuple[float, ...] = (),
          tuning: StudyTuning | None = StudyTuning()) -> Outcome:
    """The study over `drives` (a folder: its logs; a drive list: a profile per drive) into the
    folder `out`: study.json, study.md, report.html and a specific-force plot per drive.
    `Outcome.result` is the table (study.json's content).

    optimal: the optimal-cueing bound and each causal MCA's share of the achievable gain (the
    default; False leaves the bound out, which saves its solve time on long drives).
    geometries: several geometry files (hardware sizing; else setup.geometry): the study on
    each platform, a table comparing them first in study.md, study.json {"geometries": [...],
    "studies": [...]}. traces: its plots and report.html (no traces are written).
    scheduler: a Dask cluster runs the independent work (executors.open_executor).
    previews: a model-predictive cueing row per preview [s] (docs/mpc.md), side by side: the
    worth of each preview is one table.
    tuning: the fully tuned classical and adaptive rows (docs/tuning.md) within its budget,
    minimising the cue cost every row reports (setup.cost); None leaves them out."""
    out = Path(out)
    setup = setup.only("study", "geometry", "washout", "scale_map", "rate_hz", "cost")
    previews = tuple(check_previews(previews))
    # the adaptive rows in the mode a replay runs (restore by default); the run-in latches
    setups = [setup.with_geometry(g).load() for g in geometries] or [setup.load()]
    for s in setups:   # a preview beyond the horizon refused now, not after the tunings
        for p in previews:
            with_preview_setup(s, p)
    if tuning is not None:   # and a budget that would tune nothing
        from mca_cli.commands.tune_budget import check_budget_searches
        from mca_cli.config.tune_space import load_tune_space

        n_free = len(load_tune_space().parameters)
        for algorithm in ("classical", "adaptive"):
            check_budget_searches(tuning.budget(algorithm), n_free, "--tune-evaluations")
    specs = drive_specs(drives, profile)
    from mca_cli.commands.executors import open_executor
    from mca_cli.io.drive_spool import scratch_folder

    # each drive read once into a spool every run replays, each run's figure columns spooled
    # beside it (beside the output for a cluster)
    with scratch_folder(out if scheduler else None) as scratch, \
            open_executor(scheduler, security=security, insecure=insecure) as ex:
        ds = spool_drives(specs, setups[0].washout.rate_hz, repair, scratch)
        runs = [study_table(setup, ds, progress=progress, optimal=optimal, executor=ex,
                            figures=scratch if traces.plots else None, previews=previews,
                            tuning=tuning) for setup in setups]
        several = len(setups) > 1
        if several:
            doc = {"geometries": [s.geometry_path.name for s in setups], "studies": [t for t, _ in runs]}
            md = sizing_markdown([t for t, _ in runs]) + "\n" + "\n".join(study_markdown(t) for t, _ in runs)
        else:
            doc, md = runs[0][0], study_markdown(runs[0][0])
        write_study(setups, ds, runs, doc, md, out, traces, profile)
    lines = []
    for setup, (table, _) in zip(setups, runs):
        tot = {r["config"]: r for r in table["totals"]}
        lines.append((f"{setup.geometry.name}: " if several else "")
                     + " | ".join(f"{k}: {tot[k]['length_violation_samples']}+{tot[k]['velocity_violation_samples']} "
                                  f"viol., f RMSE {tot[k]['sf_rmse_mean_mps2']:.3f}"
                                  for k in configs(optimal, previews, tuning is not None)))
    return Outcome(doc, "\n".join(lines) + f" -> {out}")


def write_study(setups: list[Setup], drives: list, runs: list[tuple[dict, dict]], doc: dict, md: str,
                out_dir: Path, options: TraceOptions = TraceOptions(), profile: Path | None = None) -> None:
    """study.json (doc), study.md (md), report.html and a specific-force figure per drive (and
    platform, when several) in out_dir; runs: (table, spools) per setup, as study_table returns."""
    from mca_cli.commands.htmlreport import HTML_NAME, html_image, write_report_html
    from mca_cli.io.outputs import staged_output

    style, several = options.style, len(setups) > 1
    with staged_output(out_dir) as stage:
        stage.path("study.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        stage.path("study.md").write_text(md, encoding="utf-8")
        figures = []
        if options.plots:
            import mca_cli.render.timeplots as timeplots

            taken: set[str] = set()
            for setup, (_, spools) in zip(setups, runs):
                tag = f"_{Path(setup.geometry_path).stem}" if several else ""
                for d in drives:
                    data = specific_force_figure(setup, d, spools[d.source], style)
                    name = unique_name(f"specific_force_{label_stem(d.source)}{tag}", taken)
                    path = stage.path(f"{name}.{options.plot_format}")
                    shown, extra = html_image(path)
                    auto = f"{d.source}: vehicle vs simulator specific force ({setup.geometry.name})"
                    timeplots.plot_specific_force(path, data, list(spools[d.source]), style=style, also_png=extra,
                                                  title=style.titled(auto))
                    figures.append((f"{d.source} on {setup.geometry.name}: vehicle vs simulator specific force, "
                                    "each configuration", shown))
        if options.html:
            write_report_html(stage.path(HTML_NAME), style.titled("mca study"), md, figures, setups, profile)


def specific_force_figure(setup: Setup, drive, spools: dict, style):
    """One drive's specific-force FigureData from the drive and each configuration's spooled
    columns (study_drive), read side by side block by block."""
    from mca_cli.render.figuredata import (PairDifferences, specific_force_finish, specific_force_reducer,
                                           specific_force_rows)

    names = list(spools)
    blocks = blocks_of(drive)
    red = specific_force_reducer(blocks.expected_samples, setup.washout.rate_hz, names, style,
                                 adaptive_config="adaptive-fresh", mode=setup.washout.adaptive.mode)
    diffs = PairDifferences(names)
    with ExitStack() as files:
        takes = [files.enter_context(spools[n].reader()) for n in names]
        for t, acc, _ in blocks:   # each run's rows of the drive's block, side by side
            parts = [spooled_block(take(t.shape[0])) for take in takes]
            red.add(t, specific_force_rows(specific_force(acc), parts, setup.geometry,
                                           parts[names.index("adaptive-fresh")]))
            diffs.add({n: p.sim_f_mps2 for n, p in zip(names, parts)})
    return specific_force_finish(red, names, diffs)


def _row(rep: ReplayReport) -> dict:
    v = rep.violations
    f = rep.fidelity
    sf = f.specific_force
    per = f.perceived
    return {
        "length_violation_samples": v.length.samples,
        "velocity_violation_samples": v.velocity.samples,
        "max_excursion": rep.max_excursion,
        "scale_final": rep.scale_final,
        "sf_rmse_mean_mps2": f.summary.sf_rmse_mean,
        "sf_rmse_x_mps2": sf.x.rmse, "sf_rmse_y_mps2": sf.y.rmse,
        "sf_pearson_x": sf.x.pearson, "sf_pearson_y": sf.y.pearson,
        "sf_gain_x": sf.x.gain, "sf_gain_y": sf.y.gain,
        "sf_false_cue_s": sum(sf.axis(a).false_cue_duration_s for a in "xyz"),
        "w_rmse_mean_radps": f.summary.w_rmse_mean,
        "cost_per_s": rep.cost.per_second if rep.cost else None,
        "perceived_sf_rmse_mean_mps2": f.summary.perceived_sf_rmse_mean,
        "perceived_sf_false_cue_s": (sum(per.specific_force.axis(a).false_cue_duration_s for a in "xyz")
                                     if per else None),
    }


def study_drive(setup: Setup, tuned_setup: Setup, tuned_factor: float, latched: tuple[float, float],
                drive, optimal: bool = False, figures: Path | None = None,
                previews: tuple[float, ...] = (), full: dict | None = None) -> tuple[list[dict], dict]:
    """One drive's runs (a task of its own), each streamed from the drive (spooled, or a Drive
    in memory): its table rows, and with `figures` (a folder) each run's figure columns
    spooled there ({config: ColumnSpool}, for specific_force_figure). full: the fully tuned
    configurations, {name: (setup, adaptive)}."""
    configs_ = {"classical-default": (setup, "classical", (1.0, 1.0)),
                "classical-worst-case": (tuned_setup, "classical", (1.0, 1.0))}
    for name, (s, adaptive) in (full or {}).items():
        configs_[name] = (s, "adaptive" if adaptive else "classical", (1.0, 1.0))
    configs_["adaptive-fresh"] = (setup, "adaptive", (1.0, 1.0))
    configs_["adaptive-after-runin"] = (setup, "adaptive", latched)
    for p in previews:
        configs_[mpc_config(p)] = (with_preview_setup(setup, p), "mpc", None)
    if optimal:
        configs_["optimal"] = (setup, "optimal", None)
    reports, spools = {}, {}
    for name, (s, algorithm, start) in configs_.items():
        blocks = blocks_of(drive)
        sinks = [ReportSink(s)] + ([SpoolSink(spool_path(figures, name))] if figures is not None else [])
        r = stream(blocks, engine_stage(s, algorithm, start=start, expected_samples=blocks.expected_samples), sinks)
        reports[name] = r.results[0].report(r.latched, algorithm=name, inputs={}, **solver_blocks(algorithm, r.solver))
        if figures is not None:
            spools[name] = r.results[1]
    rows = []
    for name, rep in reports.items():
        row = _row(rep)
        # the input scale at the end relative to the default washout's: the adaptive factor,
        # times the uniform factor the worst-case tuning put into the washout itself
        row["input_scale_final"] = row["scale_final"] * (tuned_factor if name == "classical-worst-case" else 1.0)
        if name == "optimal" or name.startswith("mpc"):   # no washout and no scale: they choose the poses
            row["scale_final"] = row["input_scale_final"] = None
        if name in TUNED:       # a scale per axis and path: no one multiple of the default's
            row["input_scale_final"] = None
        row["real_time_factor"] = rep.mpc.real_time_factor if rep.mpc else None
        rows.append({"drive": drive.source, "config": name, **row})
    _add_gain_shares(rows)
    return rows, spools


def full_tunings(setup: Setup, drives: list, uniform, tuning: StudyTuning, executor) -> tuple[dict, dict]:
    """The fully tuned classical and adaptive configurations over the drives: ({name: (setup,
    adaptive)}, {name: what the tuning found, JSON-ready})."""
    from mca_cli.commands.tune_search import full_tune
    from mca_cli.config.tune_space import load_tune_space

    space = load_tune_space()
    out, found = {}, {}
    for name, adaptive, start in (("classical-tuned", False, uniform.washout), ("adaptive-tuned", True, setup.washout)):
        res = full_tune(setup.geometry, start, setup.map, drives, space, setup.cost, name=f"{setup.washout.name}-{name}",
                        adaptive=adaptive, seed=tuning.seed,
                        evaluations=tuning.budget("adaptive" if adaptive else "classical"),
                        time_s=tuning.time_s, executor=executor)
        smap = res.best.smap if adaptive else setup.map
        out[name] = (replace(setup, washout=res.washout, map=smap, latched=None), adaptive)
        found[name] = {"cost": res.best.cost, "evaluations": len(res.search.trials), "values": res.values,
                       "improved": res.search.best.unit != res.search.trials[0].unit}
    return out, found


def study_table(setup: Setup, drives: list, progress=None, optimal: bool = False, previews: tuple[float, ...] = (),
                executor=None, figures: Path | None = None, tuning: StudyTuning | None = None) -> tuple[dict, dict]:
    """Returns (table, spools): table is JSON-ready; spools[drive][config]: the run's figure
    columns (with `figures`, the folder they are spooled to; else empty).

    The tuning's steps and the per-drive runs are independent tasks of `executor`
    (executors.py; default: one after another here); the run-in is sequential by nature.
    tuning: the fully tuned rows too (docs/tuning.md), the baseline of the share of the gain."""
    from mca_cli.commands.executors import Inline

    executor = executor or Inline()
    tuned = worst_case_tune(setup, drives, executor=executor)
    full, found = full_tunings(setup, drives, tuned, tuning, executor) if tuning is not None else ({}, {})
    (lat_s, lat_f), runin_records = runin_drives(setup, drives)
    tuned_setup = replace(setup, washout=tuned.washout, latched=None)
    per_drive = executor.map(study_drive, [(setup, tuned_setup, tuned.factor, (lat_s, lat_f), d, optimal, figures,
                                           previews, full)
                                           for d in executor.share(list(drives))], progress)
    rows, traces = [], {}
    for d, (drive_rows, results) in zip(drives, per_drive):
        rows += drive_rows
        traces[d.source] = results
    means = []
    for name in configs(optimal, previews, bool(full)):
        sel = [r for r in rows if r["config"] == name]
        m = {"drive": "all", "config": name}
        for key in sel[0]:
            if key in ("drive", "config"):
                continue
            vals = [r[key] for r in sel if r[key] is not None]
            m[key] = float(np.mean(vals)) if vals else None
        # a maximum over the drives is the largest of theirs (a mean of maxima is no excursion anyone saw)
        excursions = [r["max_excursion"] for r in sel if r["max_excursion"] is not None]
        m["max_excursion"] = max(excursions) if excursions else None
        m["length_violation_samples"] = int(sum(r["length_violation_samples"] for r in sel))
        m["velocity_violation_samples"] = int(sum(r["velocity_violation_samples"] for r in sel))
        means.append(m)
    _add_gain_shares(means)   # of the mean costs (not the mean of the shares)
    table = {"drives": [d.source for d in drives], "inputs": setup.inputs(), "geometry": setup.geometry.name,
             "worst_case_factor": tuned.factor, "runin_latched": {"scale": lat_s, "filter_factor": lat_f},
             "runin": runin_records, "gain_baseline": gain_baseline(full), "rows": rows, "totals": means}
    if found:
        table["tuned"] = found
    return json_safe(table), traces


def check_previews(previews) -> list[float]:
    """The study's previews [s], checked (finite, 0 to 30 s, none twice)."""
    out = []
    for p in previews:
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= MAX_PREVIEW_S:
            raise InputError(None, "--preview", f"expected a number from 0 to {MAX_PREVIEW_S:g}, got {p!r}")
        if float(p) in out:
            raise InputError(None, "--preview", f"{p:g} given twice")
        out.append(float(p))
    return out


def with_preview_setup(setup: Setup, preview_s: float) -> Setup:
    """The setup with the model-predictive cueing's preview set."""
    return replace(setup, washout=with_preview(setup.washout, preview_s, None))


def _add_gain_shares(rows: list[dict]) -> None:
    """Each row's share of the achievable gain in cue cost, against the rows of the same drive,
    from the honest baseline (gain_baseline) to the bound."""
    by = {r["config"]: r for r in rows}
    opt = by.get("optimal")
    base = gain_baseline(by)
    for r in rows:
        r["gain_share"] = (gain_share(by[base]["cost_per_s"], r["cost_per_s"], opt["cost_per_s"])
                           if opt is not None and r["config"] != base
                           and (r["config"] in CAUSAL or r["config"].startswith("mpc")) else None)


def sizing_markdown(tables: list[dict]) -> str:
    """Hardware sizing: each platform's mean f RMSE x,y per configuration, the bound included."""
    names = list(dict.fromkeys(r["config"] for t in tables for r in t["totals"]))
    lines = ["# mca study — platforms compared", "",
             "Mean specific-force RMSE x,y [m/s²] over the drives (violating samples in brackets); "
             "the optimal row is the bound any MCA could reach on that platform.", "",
             *md_table(["geometry", *names], [[f"{t['geometry']} ({t['inputs']['geometry']})", *_sizing_cells(t, names)]
                                           for t in tables])]
    return "\n".join(lines) + "\n"


def _sizing_cells(t: dict, names: list[str]) -> list[str]:
    tot = {r["config"]: r for r in t["totals"]}
    return [f"{cell(tot[n]['sf_rmse_mean_mps2'])} "
            f"({tot[n]['length_violation_samples'] + tot[n]['velocity_violation_samples']})" if n in tot else MISSING
            for n in names]


COLUMNS = [("length viol.", "length_violation_samples", formatter(None)),
           ("velocity viol.", "velocity_violation_samples", formatter(None)),
           ("max \\|e\\|", "max_excursion", cell), ("scale vs default", "input_scale_final", cell),
           ("f RMSE x,y [m/s²]", "sf_rmse_mean_mps2", cell),
           ("r x", "sf_pearson_x", cell), ("r y", "sf_pearson_y", cell),
           ("gain x", "sf_gain_x", cell), ("gain y", "sf_gain_y", cell),
           ("false cues f [s]", "sf_false_cue_s", formatter(2)),
           ("ω RMSE [deg/s]", "w_rmse_mean_radps", degrees),
           ("perceived f RMSE [m/s²]", "perceived_sf_rmse_mean_mps2", cell),
           ("cue cost [per s]", "cost_per_s", cell),
           ("share of achievable gain", "gain_share", formatter(2))]


def preview_markdown(table: dict) -> list[str]:
    """The worth of each preview: the mpc rows' mean cost, share of the achievable gain,
    violations and real-time factor (empty without mpc rows)."""
    tot = [r for r in table["totals"] if r["config"].startswith("mpc")]
    if not tot:
        return []
    rows = [[r["config"].removeprefix("mpc-preview-"), cell(r["cost_per_s"]), formatter(2)(r["gain_share"]),
             r["length_violation_samples"] + r["velocity_violation_samples"], formatter(2)(r["real_time_factor"])]
            for r in tot]
    return ["", "## What preview is worth (model-predictive cueing, docs/mpc.md)", "",
            *md_table(["preview", "cue cost [per s]", "share of achievable gain", "violating samples",
                       "real-time factor"], rows)]


def study_markdown(table: dict) -> str:
    """study.md: a row per configuration, totalled over the drives, then per drive."""
    lines = [f"# mca study — {table['geometry']}" if "geometry" in table else "# mca study", "",
             f"Drives: {', '.join(table['drives'])}. Worst-case tuned classical: uniform scale factor "
             f"**{table['worst_case_factor']:.3f}** on the default washout. Run-in over the set latched scale "
             f"**{table['runin_latched']['scale']:.3f}**, filter factor {table['runin_latched']['filter_factor']:.3f}."
             + (" Fully tuned (every washout parameter, docs/tuning.md): "
                + ", ".join(f"{k} {v['evaluations']} evaluation{'' if v['evaluations'] == 1 else 's'}"
                            + ("" if v.get("improved", True) else " (no candidate beat its start: the row is the start)")
                            for k, v in table["tuned"].items())
                + "; the share of the gain is measured from classical-tuned." if table.get("tuned") else ""),
             "", "## Totals (violations summed, max \\|e\\| the largest of any drive, the other metrics averaged over "
             "the drives)", ""]
    labels = [c[0] for c in COLUMNS]
    lines += md_table(["config", *labels], [[r["config"], *(f(r[k]) for _, k, f in COLUMNS)] for r in table["totals"]])
    lines += preview_markdown(table)
    lines += ["", "## Per drive", "",
              *md_table(["drive", "config", *labels],
                        [[r["drive"], r["config"], *(f(r[k]) for _, k, f in COLUMNS)] for r in table["rows"]])]
    lines += ["", "scale vs default: the input scale at the end of the drive as a multiple of the default "
              "washout's (the adaptive factor, or the worst-case tuning's uniform factor); "
              "f: specific force (vehicle vs simulator, platform frame); r: Pearson correlation; gain: least "
              "squares simulator ≈ gain·vehicle; false cues: time the simulator cue exceeds the perception "
              "threshold with the opposite sign (docs/fidelity.md); cue cost: per second of drive, the six cues' "
              "threshold-normalised squared errors and the false rotation (docs/fidelity.md); share of achievable "
              "gain: (C_baseline − C) / (C_baseline − C_optimal) of the cue cost, the baseline "
              f"{table.get('gain_baseline', 'classical-worst-case')} (docs/optimal.md).", ""]
    return "\n".join(lines)
