"""`mca runin`: the adaptive MCA in latch mode over drives in sequence; the latched factors,
with the hashes of everything they were made with, written to a YAML file (config/latched.py)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from mca_cli.commands.common import Outcome, Progress, drive_specs
from mca_cli.commands.options import Repair, SetupOptions
from mca_cli.commands.pipeline import MCAStage, ViolationSink, blocks_of, stream
from mca_cli.config.loaded_setup import Setup
from mca_cli.config.profile import as_profile
from mca_cli.io.stream import Blocks, file_blocks


def runin(drives: str | Path | list, out: str | Path, *, setup: SetupOptions = SetupOptions(),
          profile: str | Path | None = None, repair: Repair = Repair(), progress: Progress = None) -> Outcome:
    """Run-in over `drives` (paths; a folder stands for its logs, sorted; a drive list gives each
    its profile) and write the latched file `out`. `Outcome.result` is the mapping written
    (config/latched.py's form). The run-in always latches: `setup.mode` is not an option of it."""
    from mca_cli.config.latched import Latched, latched_to_mapping
    from mca_cli.io.latched_file import write_latched
    from mca_cli.config.yamlio import content_sha256, file_sha256
    from mca_cli.io.outputs import check_out_file

    out = Path(out)
    check_out_file(out)
    setup = setup.only("runin", "geometry", "washout", "scale_map", "params", "force_params", "rate_hz").load(
        mode="latch")
    specs = drive_specs(drives, profile)
    check_out_file(out)   # again, now that the inputs are known: it must be none of them
    files = [s.log for s in specs]
    # each log read once, block by block, as it is run: a first pass of every log up front would
    # hold a spool file of each open at once (a few hundred logs exhaust the open files)
    logs = (file_blocks(s.log, setup.washout.rate_hz, profile=as_profile(s.profile), repair=repair) for s in specs)
    (scale, filt), records = runin_drives(setup, logs, progress=progress, count=len(specs))
    for rec, p in zip(records, files):
        rec["file"] = p.name
        rec["sha256"] = file_sha256(p)
    g, w, m = setup.geometry_path, setup.washout_path, setup.map_path
    lat = Latched(scale, filt, setup.geometry.name, file_sha256(g), file_sha256(w), file_sha256(m),
                  tuple(p.name for p in files), geometry_content_sha256=content_sha256(g),
                  washout_content_sha256=content_sha256(w), map_content_sha256=content_sha256(m))
    data = latched_to_mapping(lat, geometry_path=setup.geometry_path, washout_path=setup.washout_path,
                              map_path=setup.map_path, drives=records)
    write_latched(out, data)
    return Outcome(data, f"run-in over {len(files)} drive(s): latched scale {scale:.3f}, "
                         f"filter factor {filt:.3f} -> {out}")


def runin_drives(setup: Setup, drives, progress: Progress = None,
                 count: int | None = None) -> tuple[tuple[float, float], list[dict]]:
    """Drives in sequence through the adaptive MCA in latch mode, latched state carried across;
    each drive streamed (Blocks, a spooled drive or a Drive in memory: pipeline.blocks_of).
    count: how many drives there are (default: len(drives)), for the progress over all of them.

    Returns the final latched (scale, filter factor) and a record per drive.
    """
    start = setup.start_factors
    if setup.washout.adaptive.mode != "latch":   # the run-in is the paper's: it latches
        setup = replace(setup, washout=replace(setup.washout, adaptive=replace(setup.washout.adaptive, mode="latch")))
    records = []
    count = count if count is not None else len(drives)
    before = 0
    for k, d in enumerate(drives):
        blocks = d if isinstance(d, Blocks) else blocks_of(d)
        # the progress over every drive (it ended at the first drive's own count): the drives not
        # read yet counted at the mean length of those read, exact once the last one is read
        rest = round((before + blocks.expected_samples) / (k + 1) * (count - k - 1))
        each = None if progress is None else (lambda done, total, at=before, rest=rest:
                                              progress(at + done, at + total + rest))
        run_ = stream(blocks, MCAStage(setup, adaptive=True, start=start), [ViolationSink(setup)], each)
        before += run_.samples
        v = run_.results[0].result()
        records.append({"file": blocks.source, "samples": run_.samples, "scale_after": round(run_.latched[0], 9),
                        "filter_factor_after": round(run_.latched[1], 9),
                        "length_violation_samples": v["length"]["samples"],
                        "velocity_violation_samples": v["velocity"]["samples"]})
        start = run_.latched
    return start, records
