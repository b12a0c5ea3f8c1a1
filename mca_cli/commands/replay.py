"""`mca replay`: one drive through one algorithm; traces, report.json, report.md, report.html
and the actuator plot (with --actuator-plots also one row per actuator) in the output folder."""

from __future__ import annotations

from pathlib import Path

from mca_cli.commands.common import (DEFAULT_ALGORITHM, KERNEL_ALGORITHMS, Outcome, Progress, algorithm_label,
                                     MAP_ALGORITHMS, check_algorithm, factor_note)
from mca_cli.commands.options import Repair, SetupOptions, TraceOptions


def replay(drive: str | Path, out: str | Path, *, algorithm: str = DEFAULT_ALGORITHM,
           setup: SetupOptions = SetupOptions(), profile: str | Path | None = None, repair: Repair = Repair(),
           traces: TraceOptions = TraceOptions(), progress: Progress = None) -> Outcome:
    """Replay `drive` into the folder `out`; `Outcome.result` is the report, a ReplayReport
    (analysis/replay_report.py; `.to_json()` is report.json's content).

    setup: the files to load (commands/options.py); profile: the input profile of a foreign
    log; repair: the repairs the log may get; traces: what is written besides the report.
    Streamed block by block whatever the log's form (memory independent of its length); a bad
    log is refused before anything is written."""
    from mca_cli.io.outputs import check_out_dir

    drive, out = Path(drive), Path(out)
    algorithm = check_algorithm(getattr(algorithm, "value", algorithm))
    setup.check_for([algorithm])
    check_out_dir(out)
    loaded = setup.load(uses_map=algorithm in MAP_ALGORITHMS)
    from mca_cli.commands import head_start
    from mca_cli.render.plot_process import plot_worker

    # the plot process first (if the CLI has not started it): its import of matplotlib is
    # what a replay waits for longest
    with plot_worker(traces.plots, started=head_start.take()) as plotter:
        if algorithm in KERNEL_ALGORITHMS:   # a first command: the kernel compiled by a second process meanwhile
            from mca_cli.core.engine import start_compiling

            start_compiling()
        from mca_cli.commands import pipeline  # after the configs are validated: bad configs fail without the heavy imports

        rep = pipeline.replay_file(loaded, drive, out, algorithm=algorithm, profile=profile, repair=repair,
                                   options=traces, progress=progress, plotter=plotter)
    v = rep.violations
    message = (f"{drive.name}: {algorithm_label(algorithm, loaded)}, {rep.samples} samples, "
               f"max |e| {rep.max_excursion:.3f}, length violations {v.length.samples}, "
               f"velocity violations {v.velocity.samples}{factor_note(rep)} -> {out}")
    return Outcome(rep, message, violated=rep.violated)
