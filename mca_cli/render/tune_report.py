"""The tuning report of `mca tune` (docs/tuning.md): tune.md from tune.json's content, and the
convergence plot (every candidate's cost, the best feasible one so far, the uniform tuning)."""

from __future__ import annotations

from pathlib import Path

from mca_cli.render.mpl import pyplot, save_figure
from mca_cli.render.tables import MISSING, cell, table

CONFIG_LABELS = {"before": "input washout", "uniform": "uniform worst case", "after": "tuned"}


def tilt_left_alone(ordinary_loss: float | None) -> str:
    """The words for a map whose factor leaves the tilt alone (step 6 of the map's derivation,
    docs/algorithm.md), with what ordinary driving gives up where it was measured."""
    return ", not scaled by the factor" + ("" if ordinary_loss is None else
                                           f" (ordinary driving gives up {100 * ordinary_loss:.1f} % of classical's cue)")


def _value(x) -> str:
    return cell(x, significant=4) if x is not None else MISSING


def _labels(report: dict) -> dict:
    """The configurations' names; with adaptive, the uniform worst case is the classical one."""
    if report["algorithm"] == "adaptive":
        return {**CONFIG_LABELS, "uniform": "uniform worst case (classical)"}
    return CONFIG_LABELS


def _side_lines(side: dict, title: str, labels: dict) -> list[str]:
    lines = [f"## {title}", "", "Totals over the drives (cue cost integrated over each drive and summed, per second "
             "of all of them, RMSE averaged):", ""]
    head = ["config", "cue cost", "cue cost [per s]", "length viol.", "velocity viol.", "max \\|e\\|",
            "f RMSE x,y [m/s²]"]
    rows = [[labels[k], _value(t["cost"]), _value(t["cost_per_s"]), t["length_violation_samples"],
             t["velocity_violation_samples"], cell(t["max_excursion"]), cell(t["sf_rmse_mean_mps2"])]
            for k, t in side["totals"].items()]
    lines += table(head, rows)
    ratio = side["cost_ratio_to_uniform"]
    lines += ["", f"Tuned cue cost / uniform worst case: **{cell(ratio)}**.", "", "Per drive:", ""]
    per = side["per_drive"]
    rows = []
    for i, name in enumerate(side["drives"]):
        cells = [name]
        for k in per:
            d = per[k][i]
            cells += [_value(d["cost_per_s"]), f"{d['length_violation_samples']}+{d['velocity_violation_samples']}"]
        rows.append(cells)
    head = ["drive"] + [f"{labels[k]} {what}" for k in per for what in ("cost [per s]", "viol.")]
    lines += table(head, rows)
    if side["left_stroke"]:
        lines += ["", f"**The tuned washout leaves the limits on: {', '.join(side['left_stroke'])}.**"]
    return lines + [""]


def tune_markdown(report: dict) -> str:
    """tune.md: what was searched and how, the parameters, the training and held-out results."""
    s = report["search"]
    labels = _labels(report)
    where = f": {report['washout_file']}" if report.get("washout_file") else ""
    lines = [f"# mca tune — {report['algorithm']}{where}", "",
             f"Objective: {report['objective']}, summed over the training drives; constraint: no length or "
             f"velocity violation on any of them. Search: {s['method']}, {s['evaluations']} evaluations"
             + (f", stopped by {s['stopped']}" if s.get("stopped") else "") + ". Uniform worst-case factor "
             f"**{report['uniform_factor']:.4f}** (the paper's baseline).", "", "## Parameters", ""]
    head = ["parameter", "unit", "low", "high", "input", "tuned", "free", "at bound"]
    rows = [[p["name"], p["unit"], _value(p["low"]), _value(p["high"]), _value(p["before"]), _value(p["after"]),
             "yes" if p["free"] else "", p["at_bound"] or ""] for p in report["parameters"]]
    lines += table(head, rows)
    lines += ["", _bound_note(report), ""]
    if s.get("improved") is False:
        lines += [f"**No candidate beat the start in {s['evaluations']} evaluations: the washout written is the "
                  "start. Raise --evaluations or --time.**", ""]
    lines += _side_lines(report["training"], "Training drives", labels)
    if report.get("holdout"):
        lines += _side_lines(report["holdout"], "Held-out drives (not seen by the search)", labels)
    if report.get("map"):
        m = report["map"]
        tilt = f"tilt limit {m['tilt_angle_limit_deg']}°"
        if m.get("tilt_angle_at_full_scale_deg") is not None:
            tilt += f" at the floor, {m['tilt_angle_at_full_scale_deg']}° at a factor of 1"
        if m.get("tilt_speed_budget") is not None:
            tilt += f", its rate beyond the limit within |v|/v_max {m['tilt_speed_budget']:.3f}"
        if m.get("scale_tilt") is False:
            tilt += tilt_left_alone(m.get("ordinary_loss"))
        reach = "; each leg looked up with its exit's reach" if m.get("exit_reach") else ""
        lines += ["## The map derived for the tuned washout", "",
                  f"Scale floor {m['scale_floor']}, trigger {m['trigger']} (full {m['full']}), velocity trigger "
                  f"{m['velocity_trigger']}, {tilt}{reach}; battery worst case |e| "
                  f"{m['battery_max_excursion']}, |v|/v_max {m['battery_max_velocity_ratio']} (docs/algorithm.md).", ""]
    if report.get("replay"):
        lines += ["## Using it", "", "Replay a drive with the tuned washout (from this folder):", "",
                  f"    {report['replay']}", ""]
    lines += ["cue cost: docs/fidelity.md; viol.: length + velocity violating samples; max \\|e\\|: the largest "
              "actuator excursion, 1 at the stroke's end; uniform worst case: every input scale times the uniform "
              "factor; docs/tuning.md says how the search works.", ""]
    return "\n".join(lines)


def _bound_note(report: dict) -> str:
    """Which free parameters the space's bounds stopped; a scale at a lower bound of 0 is that cue
    switched off (no bound to widen)."""
    if not report["at_bound"]:
        return "No free parameter sits at a bound."
    by = {p["name"]: p for p in report["parameters"]}
    off = [n for n in report["at_bound"] if ".scale" in n and by[n]["low"] == 0 and by[n]["at_bound"] == "low"]
    rest = [n for n in report["at_bound"] if n not in off]
    parts = []
    if rest:
        parts.append("At a bound: " + ", ".join(rest) + " (the space's bound, not the drives, stopped them: "
                     "docs/tuning.md).")
    if off:
        parts.append("At or near a scale of 0 (that cue switched off, or nearly): " + ", ".join(off) + ".")
    return " ".join(parts)


def plot_convergence(path: Path, report: dict, dpi: int = 120) -> None:
    """Every candidate's cue cost over the evaluations (feasible and not), the best feasible so
    far, and the uniform worst-case tuning's cost for reference."""
    plt = pyplot()
    hist = report["history"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    feas = [(h["evaluation"], h["cost"]) for h in hist if h["feasible"]]
    infeas = [(h["evaluation"], h["cost"]) for h in hist if not h["feasible"] and h["cost"] is not None]
    if infeas:
        ax.scatter(*zip(*infeas), s=8, color="tab:red", alpha=0.35, label="candidate leaving a limit")
    if feas:
        ax.scatter(*zip(*feas), s=8, color="tab:blue", alpha=0.5, label="candidate within the limits")
    best = [(h["evaluation"], h["best_feasible_cost"]) for h in hist if h["best_feasible_cost"] is not None]
    if best:
        ax.step(*zip(*best), where="post", color="k", lw=1.5, label="best within the limits")
    uniform = report["training"]["totals"]["uniform"]["cost"]
    if uniform is not None:   # drawn over the best line: a search that beat nothing shows both
        ax.axhline(uniform, color="tab:green", ls=(0, (5, 4)), lw=1.6, zorder=3,
                   label="uniform worst-case tuning" + (" (classical)" if report["algorithm"] == "adaptive" else ""))
    costs = [c for _, c in feas + infeas if c is not None]
    if costs and uniform:   # candidates far off would squash the curve that matters
        lo = min(costs + [uniform])
        top = max(1.6 * uniform, 1.05 * lo)
        ax.set_ylim(0.95 * lo, min(top, 1.05 * max(costs + [uniform])))
        above = sum(c > top for c in costs)
        if above:   # say so rather than drop them silently
            ax.text(0.01, 0.98, f"{above} candidate(s) above {top:.4g}, off the plot", transform=ax.transAxes,
                    fontsize=8, va="top")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("cue cost, summed over the training drives")
    ax.set_title(f"mca tune — {report['algorithm']}: convergence", fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    save_figure(fig, path, dpi)
    plt.close(fig)
