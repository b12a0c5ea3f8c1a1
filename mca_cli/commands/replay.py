"""`mca replay`: one drive through one algorithm; traces, report.json, report.md, report.html
and the actuator plot (with --actuator-plots also one row per actuator) in the output folder."""

from __future__ import annotations

from pathlib import Path

from mca_cli.commands.common import (DEFAULT_ALGORITHM, Outcome, Progress, algorithm_label, check_algorithm,
                                     figure_style, repair_from, setup_from, trace_options)


def replay(drive, out, *, algorithm: str = DEFAULT_ALGORITHM, geometry=None, washout=None, map=None,
           params=None, force_params: bool = False, profile=None, rate_hz: float | None = None, mode=None,
           fmt="auto", decimate: int = 1, columns=None, no_plots: bool = False, plot_format: str = "png",
           dpi: int = 120, title: str | None = None, display_lowpass_hz: float = 2.0, zoom_beyond: float = 90.0,
           actuator_plots: bool = False, no_html: bool = False, repair_nan_gap: float | None = None, drop_duplicate_times: bool = False,
           progress: Progress = None, cost=None) -> Outcome:
    """Replay `drive` into the folder `out`; `Outcome.result` is the report, a ReplayReport
    (analysis/replay_report.py; `.to_json()` is report.json's content).

    Streamed block by block whatever the log's form (memory independent of its length); a bad
    log is refused before anything is written."""
    from mca_cli.io.outputs import check_out_dir

    drive, out = Path(drive), Path(out)
    algorithm = check_algorithm(getattr(algorithm, "value", algorithm))
    check_out_dir(out)
    repair = repair_from(repair_nan_gap, drop_duplicate_times)
    setup = setup_from(geometry, washout, map, params, rate_hz, mode, force_params, cost)
    options = trace_options(fmt, decimate, columns, no_plots, plot_format,
                            figure_style(dpi, title, display_lowpass_hz, zoom_beyond), no_html, actuator_plots)
    from mca_cli.commands import pipeline  # after the configs are validated: bad configs fail without the heavy imports

    rep = pipeline.replay_file(setup, drive, out, algorithm=algorithm, profile=profile, repair=repair,
                               options=options, progress=progress)
    v = rep.violations
    message = (f"{drive.name}: {algorithm_label(algorithm, setup)}, {rep.samples} samples, "
               f"max |e| {rep.max_excursion:.3f}, length violations {v.length.samples}, "
               f"velocity violations {v.velocity.samples}, scale {rep.scale_final:.3f} -> {out}")
    return Outcome(rep, message, violated=rep.violated)
