"""Worst-case tuning (`mca tune`): the conventional baseline the paper argues against.

The largest uniform factor k on every classical input scale (translation, tilt, rotation)
that keeps all given drives inside the actuator length and velocity limits, found by
bisection. Optionally the washout high-pass cut-offs are shifted by a fixed factor first.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from pathlib import Path

from mca_cli.commands.common import Outcome, drive_specs, spool_drives
from mca_cli.commands.options import Repair, SetupOptions
from mca_cli.io.drive import Drive
from mca_cli.errors import InputError
from mca_cli.config.loaded_setup import Setup
from mca_cli.config.washout import WashoutConfig, scaled_uniformly


def tune(drives: str | Path | list, out: str | Path, *, setup: SetupOptions = SetupOptions(),
         profile: str | Path | None = None, repair: Repair = Repair(), cutoff_shift: float = 1.0,
         scheduler: str | None = None, security: object | None = None,
          insecure: bool = False) -> Outcome:
    """Worst-case tune the washout over `drives` (a folder: its logs; a drive list: a profile per drive) and write it as YAML to
    `out`, headed by how it was made. `Outcome.result` is the TuneResult. `scheduler`: each
    bisection step's drives as tasks on a Dask cluster (executors.open_executor)."""
    import yaml

    from mca_cli.config.washout import washout_to_mapping
    from mca_cli.io.outputs import staged_file

    out = Path(out)
    setup = setup.only("tune", "geometry", "washout", "rate_hz").load()
    specs = drive_specs(drives, profile)
    files = [s.log for s in specs]
    from mca_cli.commands.executors import open_executor
    from mca_cli.io.drive_spool import scratch_folder

    # each drive read once into a spool that every trial replays (beside the output for a cluster)
    with scratch_folder(out if scheduler else None) as scratch, \
            open_executor(scheduler, security=security, insecure=insecure) as ex:
        ds = spool_drives(specs, setup.washout.rate_hz, repair, scratch)
        res = worst_case_tune(setup, ds, cutoff_shift=cutoff_shift, executor=ex)
    header = (f"# Worst-case tuned classical washout written by `mca tune`: every input scale of\n"
              f"# {setup.washout_path.name} times {res.factor:.4f} (bisection, {len(res.evaluations)} trials)"
              f"{f', high-pass cut-offs x {cutoff_shift:g}' if cutoff_shift != 1.0 else ''},\n"
              f"# the largest that keeps these drives inside the limits of {setup.geometry_path.name}:\n"
              + "".join(f"#   {p.name}\n" for p in files))
    with staged_file(out) as tmp:
        tmp.write_text(header + yaml.safe_dump(washout_to_mapping(res.washout), sort_keys=False,
                                               default_flow_style=None), encoding="utf-8")
    return Outcome(res, f"worst-case factor {res.factor:.4f} over {len(files)} drive(s) -> {out}")


@dataclass(frozen=True)
class TuneResult:
    """What `mca tune` found: the largest feasible uniform scale factor, the washout tuned with it,
    and every factor tried."""

    factor: float                 # the largest feasible uniform scale factor found
    washout: WashoutConfig        # the tuned config (classical scales × factor)
    evaluations: list[dict]       # every factor tried: {"factor", "feasible", "worst_drive"}


def shifted_cutoffs(cfg: WashoutConfig, shift: float) -> WashoutConfig:
    """High-pass cut-offs (translation, its 1st-order corner, rotation) multiplied by `shift`."""
    if not shift > 0:
        raise InputError(None, "--cutoff-shift", f"expected a positive factor, got {shift:g}")
    t, r = cfg.translation, cfg.rotation
    return replace(cfg, translation=replace(t, cutoff_hz=t.cutoff_hz * shift,
                                            first_order_cutoff_hz=t.first_order_cutoff_hz * shift),
                   rotation=replace(r, cutoff_hz=r.cutoff_hz * shift))


def violates(setup: Setup, drive: Drive) -> bool:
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


def worst_case_tune(setup: Setup, drives: list[Drive], *, cutoff_shift: float = 1.0,
                    tolerance: float = 0.005, max_factor: float = 4.0, executor=None) -> TuneResult:
    """Bisection on k ∈ [0, max_factor] for the largest k with no violation on any drive.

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

    lo, hi = 0.0, 1.0
    while feasible(hi):
        lo = hi
        if hi >= max_factor:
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
    return TuneResult(lo, tuned, evaluations)
