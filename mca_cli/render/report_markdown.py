"""report.md of a replay and the Markdown tables of its cue fidelity (docs/conventions.md,
docs/fidelity.md), from the typed report."""

from __future__ import annotations

from mca_cli.analysis.fidelity import AXES
from mca_cli.analysis.replay_report import Fidelity, ReplayReport
from mca_cli.core.cue_cost import TERMS
from mca_cli.render.tables import DEG_PER_RAD, MISSING, cell, seconds, table


def _table(fid: Fidelity, quantity: str) -> list[str]:
    if quantity == "specific_force":
        title, unit, scale = "Specific force (z: f_z − g)", "m/s²", 1.0
    else:
        title, unit, scale = "Angular rate", "deg/s", DEG_PER_RAD
    header = ["axis", f"RMSE [{unit}]", "Pearson r [–]", "gain [–]", "delay [ms]", "false cues [samples]",
              "false cues [s]"]
    blocks = [("", fid.quantity(quantity))]
    if fid.perceived:
        blocks.append(("perceived ", fid.perceived.specific_force if quantity == "specific_force"
                       else fid.perceived.angular_rate))
    rows = [[f"{label}{ax}", cell(m.rmse, scale=scale), cell(m.pearson), cell(m.gain),
             cell(m.delay_s, 0, scale=1000.0), m.false_cue_samples, cell(m.false_cue_duration_s, 2)]
            for label, block in blocks for ax in AXES for m in [block.axis(ax)]]
    out = [f"**{title}**", "", *table(header, rows)]
    if any(MISSING in (r[2], r[3], r[4]) for r in rows):
        out += ["", "–: undefined (docs/fidelity.md): on that axis the vehicle's or the simulator's cue never "
                    "exceeds its perception threshold, so there is no shape to correlate, scale or delay; a delay "
                    "also where no lag correlates at 0.5 or more."]
    faint = [ax for ax in AXES for m in [fid.quantity(quantity).axis(ax)] if m.gain is not None and abs(m.gain) < FAINT_GAIN]
    if faint:
        out += ["", f"{', '.join(faint)}: the simulator gives almost none of this cue (|gain| below {FAINT_GAIN:g}): a "
                    "platform cannot hold a sustained rotation, nor more sustained horizontal force than its tilt "
                    "gives, so what it cues of them is their onsets (docs/fidelity.md)."]
    return out


# |gain| below this: the simulator gives next to none of the vehicle's cue on that axis
FAINT_GAIN = 0.05


def fidelity_table_md(fid: Fidelity) -> str:
    """Compact Markdown tables of a report's fidelity (a :func:`fidelity` result read by
    `Fidelity.from_json`), one row per axis.

    Specific force in m/s² (z row = heave part f_z − g), rates in deg/s, delay in ms;
    rows marked "perceived" follow when the result has them.
    """
    lines = _table(fid, "specific_force") + [""] + _table(fid, "angular_rate")
    s = fid.summary
    if s.sf_rmse_mean is not None:
        lines += ["", f"Mean RMSE: specific force (x, y) {cell(s.sf_rmse_mean)} m/s²; "
                      f"angular rate (x, y, z) {cell(s.w_rmse_mean, scale=DEG_PER_RAD)} deg/s."]
    return "\n".join(lines) + "\n"


def _limit_sentence(kind: str, v) -> str:
    return f"{kind} on {v.samples} samples ({seconds(v.duration_s)}, first at {seconds(v.first_time_s)})"


def report_markdown(rep: ReplayReport, title: str, label: str | None = None) -> str:
    """report.md; `label` names the algorithm as run (default: the report's algorithm)."""
    v = rep.violations
    lines = [f"# {title}", ""]
    lines.append(f"Algorithm **{label or rep.algorithm}**, {rep.samples} samples at {rep.rate_hz:g} Hz "
                 f"({cell(rep.duration_s, 1)} s).")
    for key, value in rep.inputs.items():
        lines.append(f"- {key}: `{value}`")
    for note in rep.notes:
        lines.append(f"- note: {note}")
    lines.append("")
    lines.append("**All actuators stayed inside their length and velocity limits.**" if not v.violated else
                 f"**Limits violated:** {_limit_sentence('length', v.length)}, "
                 f"{_limit_sentence('velocity', v.velocity)}.")
    lines += ["", f"Largest normalised excursion |e| = {cell(rep.max_excursion)} (1 = stroke limit), "
              f"actuator {rep.critical_actuator}. {factor_sentence(rep)}", ""]
    if rep.leg_acceleration is not None:
        lines += [acceleration_sentence(rep.leg_acceleration), ""]
    if rep.optimal:
        o = rep.optimal
        lines += [f"Optimal cueing: solver {o.solver}, status **{o.status}**, {o.windows} window(s), "
                  f"{o.qp_solves} QP solves (at most {o.linearisations_max} linearisations in a window), "
                  f"{o.tightenings} tightenings after the exact check, smallest fine-part gain "
                  f"{cell(o.fine_gain_min, 2)} (docs/optimal.md).", ""]
    if rep.mpc:
        lines += [mpc_line(rep.mpc), ""]
    header = ["actuator", "max \\|e\\|", "length samples", "length time", "first", "overshoot [mm]",
              "velocity samples", "velocity time", "first", "overshoot [m/s]"]
    rows = [[i + 1, cell(rep.max_excursion_per_actuator[i]), pl.samples, seconds(pl.duration_s),
             seconds(pl.first_time_s), cell(pl.max_overshoot_m, 1, scale=1000.0), pv.samples,
             seconds(pv.duration_s), seconds(pv.first_time_s), cell(pv.max_overshoot_mps)]
            for i, (pl, pv) in enumerate(zip(v.length.per_actuator, v.velocity.per_actuator))]
    lines += ["## Violations per actuator", "", *table(header, rows)]
    lines += ["", "## Cue fidelity", "", cost_line(rep), "", fidelity_table_md(rep.fidelity), ""]
    return "\n".join(lines)


def acceleration_sentence(a) -> str:
    """The legs' acceleration (analysis/replay_report.LegAcceleration) in one sentence."""
    when = f" at {cell(a.max_time_s, 2)} s" if a.max_time_s is not None else ""
    over = (f"above it on {a.samples_over} sample{'s' if a.samples_over != 1 else ''}" if a.samples_over
            else "never above it")
    return (f"Largest leg acceleration {cell(a.max_mps2, 2)} m/s²{when}, from the velocity's change between "
            f"samples, against the geometry's max_acceleration {cell(a.limit_mps2, 2)} m/s²: {over} (not counted "
            "as a violation: the geometry's value is the stopping deceleration `mca map generate` plans with; "
            "a velocity step of the tilt's rate limit or a log's vibration shows here).")


def factor_sentence(rep: ReplayReport) -> str:
    """What report.md says of the factors: none for the optimal and the model-predictive cueing
    (they run no washout), fixed ones for classical, the latched ones for adaptive, and whether
    the map's path limits acted (so that an adaptive run whose factors stayed at 1 is not taken
    for classical)."""
    if rep.algorithm == "optimal":
        return "The optimal cueing runs no washout: it has no scale or filter factor."
    if rep.algorithm.startswith("mpc"):
        return "The model-predictive cueing runs no washout: it has no scale or filter factor."
    factors = f"scale {cell(rep.scale_final)}, filter {cell(rep.filter_factor_final)}"
    if rep.algorithm != "adaptive":
        return f"Fixed factors (no adaptation): {factors}."
    mode = rep.adaptive.mode if rep.adaptive is not None else "latch"
    never_lowered = rep.filter_factor_final is None or rep.filter_factor_final >= 1.0
    if rep.scale_min is not None and rep.scale_min >= 1.0 and never_lowered:
        text = (f"Mode {mode} (docs/algorithm.md): the map never lowered the factors (no leg reached its "
                f"corridor): {factors} throughout.")
    elif mode == "latch":
        text = f"Final latched factors: {factors} (smallest scale during the drive {cell(rep.scale_min)})."
    else:
        given = rep.adaptive.scale_rises
        how = ("the map lowers the factors, and they are given back once the motion stored in the filters is "
               "small enough for the map's guarantee" if mode == "release" else
               "the map lowers the factors, and they follow it back up as the legs leave its corridor")
        last = rep.adaptive.scale_last
        applied = f"applied scale at the end {cell(last)}, " if last is not None else ""
        text = (f"Mode {mode} (docs/algorithm.md): {how}; the "
                f"scale factor rose again {given} time{'s' if given != 1 else ''}. "
                f"Final targets (the applied factors follow them at a limited rate): {factors} "
                f"({applied}smallest scale during the drive {cell(rep.scale_min)}).")
    if rep.path_limits_acted:
        acted = ", ".join(f"{k} on {n} samples" for k, n in rep.path_limits_acted.items())
        text += (f" The map's path limits acted ({acted}): narrower than the washout's "
                 "own, they change the motion even while the factors stay at 1, so this run is not classical's "
                 "(docs/algorithm.md).")
    elif rep.path_limits_acted is not None:
        text += " The map's path limits did not act."
    return text


_TERM_LABELS = {"f_x": "f x", "f_y": "f y", "f_z": "f z − g", "w_x": "roll rate", "w_y": "pitch rate",
                "w_z": "yaw rate", "false_rotation": "false rotation"}


def mpc_line(m) -> str:
    """What the model-predictive cueing did, its preview named (docs/mpc.md)."""
    preview = (f"preview **{m.preview_s:g} s**" + (f" with an error growing {m.preview_error_mps2_per_s:g} m/s² per "
                                                  f"second of lead (seed {m.seed})" if m.preview_error_mps2_per_s else
                                                  " (exact)")
               if m.preview_s else "no preview (**causal**: the prediction decays toward zero)")
    t = m.step_time_ms
    rtf = "–" if m.real_time_factor is None else f"{m.real_time_factor:.2f}"
    hf = (f"; high-frequency channel on ({m.hf_clipped_samples} samples clipped to its reserve)"
          if m.hf_channel else "")
    return (f"Model-predictive cueing: {preview}; controller {m.controller_rate_hz:g} Hz, horizon "
            f"{m.horizon_s:g} s in {m.intervals} intervals, solver {m.solver}; {m.steps} steps, {m.fallbacks} went on "
            f"with the last plan{hf}; step time median {t['median']:.1f} ms, p99 {t['p99']:.1f} ms, max "
            f"{t['max']:.1f} ms; real-time factor {rtf} (docs/mpc.md).")


def cost_line(rep: ReplayReport) -> str:
    """The cue cost per second of drive, in total and per cue (docs/fidelity.md)."""
    c = rep.cost
    if c is None:
        return "Cue cost: not computed."
    parts = ", ".join(f"{_TERM_LABELS[k]} {cell(c.per_cue[k])}" for k in TERMS)
    return f"**Cue cost {cell(c.per_second)} per second of drive** ({parts}; docs/fidelity.md)."
