"""The study table (`mca study`): the honest comparison over a set of drives.

For each drive four rows: classical with the defaults, classical tuned for the worst case
over the whole set (`mca tune`), adaptive fresh on each drive, and adaptive after a run-in
over the set (starting from the latched factors, adaptation still on).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from mca_cli.io.drive import Drive
from mca_cli.commands.common import Outcome, drive_files, load_drives, plot_format as check_plot_format, repair_from, setup_from
from mca_cli.commands.pipeline import run, table_cell
from mca_cli.commands.runin import runin_drives
from mca_cli.analysis.report import json_safe, replay_report
from mca_cli.config.setup import Setup
from mca_cli.commands.tune import worst_case_tune

CONFIGS = ("classical-default", "classical-worst-case", "adaptive-fresh", "adaptive-after-runin")


def study(drives, out, *, geometry=None, washout=None, map=None, profile=None, rate_hz: float | None = None,
          no_plots: bool = False, plot_format: str = "png", repair_nan_gap: float | None = None,
          drop_duplicate_times: bool = False, progress=None) -> Outcome:
    """The study over `drives` (a folder: its *.csv) into the folder `out`: study.json, study.md
    and a specific-force plot per drive. `Outcome.result` is the table (study.json's content)."""
    from mca_cli.io.outputs import staged_output

    out = Path(out)
    suffix = check_plot_format(plot_format)
    setup = setup_from(geometry, washout, map, None, rate_hz, "latch")
    files = drive_files(drives)
    ds = load_drives(files, profile, setup.washout.rate_hz, repair_from(repair_nan_gap, drop_duplicate_times))
    table, traces = study_table(setup, ds, progress=progress)
    with staged_output(out) as stage:
        stage.path("study.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
        stage.path("study.md").write_text(study_markdown(table), encoding="utf-8")
        if not no_plots:
            from mca_cli.render.plots import plot_specific_force

            for d in ds:
                res = traces[d.source]
                first = res[CONFIGS[0]]
                plot_specific_force(stage.path(f"specific_force_{Path(d.source).stem}.{suffix}"), first.time_s,
                                    first.veh_f_mps2, {k: r.block.sim_f_mps2 for k, r in res.items()},
                                    title=f"{d.source}: vehicle vs simulator specific force")
    tot = {r["config"]: r for r in table["totals"]}
    message = " | ".join(f"{k}: {tot[k]['length_violation_samples']}+{tot[k]['velocity_violation_samples']} viol., "
                         f"f RMSE {tot[k]['sf_rmse_mean_mps2']:.3f}" for k in CONFIGS) + f" -> {out}"
    return Outcome(table, message)


def _row(rep: dict) -> dict:
    v = rep["violations"]
    f = rep["fidelity"]
    sf = f["specific_force"]
    per = f.get("perceived") or {}
    return {
        "length_violation_samples": v["length"]["samples"],
        "velocity_violation_samples": v["velocity"]["samples"],
        "max_excursion": rep["max_excursion"],
        "scale_final": rep["scale_final"],
        "sf_rmse_mean_mps2": f["summary"]["sf_rmse_mean"],
        "sf_rmse_x_mps2": sf["x"]["rmse"], "sf_rmse_y_mps2": sf["y"]["rmse"],
        "sf_pearson_x": sf["x"]["pearson"], "sf_pearson_y": sf["y"]["pearson"],
        "sf_gain_x": sf["x"]["gain"], "sf_gain_y": sf["y"]["gain"],
        "sf_false_cue_s": sum(sf[a]["false_cue_duration_s"] for a in "xyz"),
        "w_rmse_mean_radps": f["summary"]["w_rmse_mean"],
        "perceived_sf_rmse_mean_mps2": f["summary"].get("perceived_sf_rmse_mean"),
        "perceived_sf_false_cue_s": (sum(per["specific_force"][a]["false_cue_duration_s"] for a in "xyz")
                                     if per else None),
    }


def study_table(setup: Setup, drives: list[Drive], progress=None) -> tuple[dict, dict]:
    """Returns (table, traces): table is JSON-ready; traces[drive][config] = ReplayResult."""
    tuned = worst_case_tune(setup, drives)
    (lat_s, lat_f), runin_records = runin_drives(setup, drives)
    tuned_setup = replace(setup, washout=tuned.washout, latched=None)
    rows, traces = [], {}
    for i, d in enumerate(drives):
        results = {
            "classical-default": run(setup, d, adaptive=False, start=(1.0, 1.0)),
            "classical-worst-case": run(tuned_setup, d, adaptive=False, start=(1.0, 1.0)),
            "adaptive-fresh": run(setup, d, adaptive=True, start=(1.0, 1.0)),
            "adaptive-after-runin": run(setup, d, adaptive=True, start=(lat_s, lat_f)),
        }
        traces[d.source] = results
        for name, res in results.items():
            rep = replay_report(res, setup.geometry, algorithm=name, inputs={})
            row = _row(rep)
            # the input scale at the end relative to the default washout's: the adaptive factor,
            # times the uniform factor the worst-case tuning put into the washout itself
            row["input_scale_final"] = row["scale_final"] * (tuned.factor if name == "classical-worst-case" else 1.0)
            rows.append({"drive": d.source, "config": name, **row})
        if progress:
            progress(i + 1, len(drives))
    means = []
    for name in CONFIGS:
        sel = [r for r in rows if r["config"] == name]
        m = {"drive": "mean", "config": name}
        for key in sel[0]:
            if key in ("drive", "config"):
                continue
            vals = [r[key] for r in sel if r[key] is not None]
            m[key] = float(np.mean(vals)) if vals else None
        m["length_violation_samples"] = int(sum(r["length_violation_samples"] for r in sel))
        m["velocity_violation_samples"] = int(sum(r["velocity_violation_samples"] for r in sel))
        means.append(m)
    table = {"drives": [d.source for d in drives], "inputs": setup.inputs(),
             "worst_case_factor": tuned.factor, "runin_latched": {"scale": lat_s, "filter_factor": lat_f},
             "runin": runin_records, "rows": rows, "totals": means}
    return json_safe(table), traces


COLUMNS = [("length viol.", "length_violation_samples", "{}"), ("velocity viol.", "velocity_violation_samples", "{}"),
           ("max \\|e\\|", "max_excursion", "{:.3f}"), ("scale vs default", "input_scale_final", "{:.3f}"),
           ("f RMSE x,y [m/s²]", "sf_rmse_mean_mps2", "{:.3f}"),
           ("r x", "sf_pearson_x", "{:.3f}"), ("r y", "sf_pearson_y", "{:.3f}"),
           ("gain x", "sf_gain_x", "{:.3f}"), ("gain y", "sf_gain_y", "{:.3f}"),
           ("false cues f [s]", "sf_false_cue_s", "{:.2f}"),
           ("ω RMSE [deg/s]", "w_rmse_mean_radps", "deg"),
           ("perceived f RMSE [m/s²]", "perceived_sf_rmse_mean_mps2", "{:.3f}")]


def study_markdown(table: dict) -> str:
    lines = ["# mca study", "",
             f"Drives: {', '.join(table['drives'])}. Worst-case tuned classical: uniform scale factor "
             f"**{table['worst_case_factor']:.3f}** on the default washout. Run-in over the set latched scale "
             f"**{table['runin_latched']['scale']:.3f}**, filter factor {table['runin_latched']['filter_factor']:.3f}.",
             "", "## Totals (violations summed, metrics averaged over the drives)", ""]
    head = "| config | " + " | ".join(c[0] for c in COLUMNS) + " |"
    sep = "|---|" + "---|" * len(COLUMNS)
    lines += [head, sep]
    for r in table["totals"]:
        lines.append(f"| {r['config']} | " + " | ".join(table_cell(r[k], f) for _, k, f in COLUMNS) + " |")
    lines += ["", "## Per drive", "", "| drive | config | " + " | ".join(c[0] for c in COLUMNS) + " |",
              "|---|---|" + "---|" * len(COLUMNS)]
    for r in table["rows"]:
        lines.append(f"| {r['drive']} | {r['config']} | " + " | ".join(table_cell(r[k], f) for _, k, f in COLUMNS) + " |")
    lines += ["", "scale vs default: the input scale at the end of the drive as a multiple of the default "
              "washout's (the adaptive factor, or the worst-case tuning's uniform factor); "
              "f: specific force (vehicle vs simulator, platform frame); r: Pearson correlation; gain: least "
              "squares simulator ≈ gain·vehicle; false cues: time the simulator cue exceeds the perception "
              "threshold with the opposite sign (docs/fidelity.md).", ""]
    return "\n".join(lines)
