"""The loaded setup: what a run needs — geometry, washout, map, latched start — with the defaults.

The drive itself is read by `mca_cli.io.stream.load_drive`."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import mca_cli.config.defaults as defaults
from mca_cli.errors import InputError, MCAWarning
from mca_cli.config.cost import DEFAULT_COST, CostConfig, load_cost
from mca_cli.config.geometry import Geometry, load_geometry
from mca_cli.config.latched import Latched, load_latched
from mca_cli.config.scalemap import ScaleMap, load_map
from mca_cli.config.washout import MAX_RATE_HZ, MODE_RANK, WashoutConfig, load_washout, slow_cutoff


@dataclass(frozen=True)
class Setup:
    """The loaded setup of a run: geometry, washout, scale map (validated, frozen), the files they
    came from, and latched factors if `--params` gave them."""

    geometry: Geometry
    washout: WashoutConfig
    map: ScaleMap
    geometry_path: Path
    washout_path: Path
    map_path: Path
    latched: Latched | None = None
    notes: tuple[str, ...] = ()  # what the reports should say about these inputs
    cost: CostConfig = DEFAULT_COST   # the cue cost every report gives and the optimisers minimise
    cost_path: Path | None = None

    @property
    def start_factors(self) -> tuple[float, float]:
        """(scale, filter factor) the adaptive MCA starts from: the latched ones, else (1, 1)."""
        return (self.latched.scale, self.latched.filter_factor) if self.latched else (1.0, 1.0)

    def inputs(self) -> dict:
        """The input files by role (geometry, washout, map, params), as a report names them."""
        out = {"geometry": self.geometry_path.name, "washout": self.washout_path.name, "map": self.map_path.name}
        if self.latched:
            out["params"] = Path(self.latched.source).name
        if self.cost_path is not None:
            out["cost"] = self.cost_path.name
        return out


def load_setup(geometry: Path | None = None, washout: Path | None = None, smap: Path | None = None,
               params: Path | None = None, rate_hz: float | None = None, mode: str | None = None,
               force_params: bool = False, cost: Path | None = None, preview_s: float | None = None,
               preview_error: float | None = None, uses_map: bool = True) -> Setup:
    """Every file of a run loaded and validated; None: the shipped default (the cost: configs/cost.yaml).
    preview_s, preview_error: the model-predictive cueing's preview [s] and its error's growth
    [m/s² per s of lead] (--preview, --preview-error), overriding the washout's `mpc` section.
    uses_map: False for a run that reads nothing of the map (classical): no note on whether the
    map fits the geometry and washout, which would warn of what the run does not use."""
    gp = Path(geometry) if geometry else defaults.geometry_path()
    wp = Path(washout) if washout else defaults.washout_path()
    mp = Path(smap) if smap else defaults.map_path()
    geo = load_geometry(gp)
    wash = load_washout(wp)
    if rate_hz is not None:
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) or not (0 < rate_hz < float("inf")):
            raise InputError(None, "--rate-hz", f"expected a positive, finite rate in Hz, got {rate_hz!r}")
        if rate_hz > MAX_RATE_HZ:
            raise InputError(None, "--rate-hz", f"expected at most {MAX_RATE_HZ:g} Hz, got {rate_hz:g}")
        wash = wash.with_rate(rate_hz)
        bad = slow_cutoff(wash)
        if bad:
            key, hz = bad
            raise InputError(None, "--rate-hz", f"{rate_hz:g} Hz is too slow for {key} = {hz:g} Hz of "
                             f"{wp.name} (expected a rate above 10 x every cut-off, > {10 * hz:g} Hz)")
    if mode is not None:
        wash = replace(wash, adaptive=replace(wash.adaptive, mode=mode))
    wash = with_preview(wash, preview_s, preview_error)
    the_map = load_map(mp)
    lat = load_latched(params, geometry_path=gp, force=force_params) if params else None
    cp = Path(cost) if cost else defaults.cost_path()
    notes = _input_notes(gp, wp, mp, the_map if uses_map else None, lat, wash.adaptive.mode)
    return Setup(geo, wash, the_map, gp, wp, mp, lat, notes, load_cost(cp), cp)


def _other(path: Path, file_sha: str, content_sha: str) -> bool:
    """A file is recorded (by its hashes), and not this one (yamlio.same_input)."""
    from mca_cli.config.yamlio import same_input

    return bool(file_sha) and not same_input(path, file_sha, content_sha)


def _map_notes(gp: Path, wp: Path, mp: Path, the_map: ScaleMap, mode: str) -> list[str]:
    """The map's lines of `_input_notes`."""
    notes = []
    if _other(gp, the_map.geometry_sha256, the_map.geometry_content_sha256):
        notes.append(f"map {mp.name} was generated from another geometry than {gp.name} "
                     "(its corridor was not derived from this simulator's limits; derive one with "
                     f"mca map generate --geometry {gp.name} (and the run's --washout) --out MAP, and run with --map MAP)")
    if _other(wp, the_map.washout_sha256, the_map.washout_content_sha256):
        notes.append(f"map {mp.name} was derived for another washout than {wp.name} "
                     "(its path limits, floors and corridor were not derived for these gains; derive one with "
                     f"mca map generate --washout {wp.name} (and the run's --geometry) --out MAP, and run with --map MAP)")
    derived = the_map.derived_mode
    if derived is not None and MODE_RANK[mode] > MODE_RANK[derived]:
        notes.append(f"map {mp.name} was derived in {derived} mode, and {mode} mode gives the factor back "
                     f"sooner than its battery was run with (derive one for {mode} mode with mca map generate, "
                     f"or run --mode {derived})")
    return notes


def _input_notes(gp: Path, wp: Path, mp: Path, the_map: ScaleMap | None, lat: Latched | None,
                 mode: str) -> tuple[str, ...]:
    """Mismatches worth a line in the report, though not an error: the map and the latched
    factors are in normalised units, so they apply to any geometry, but were tuned on another;
    a map derived in a mode that gives the factor back later than the run's `mode`. the_map None:
    the run does not use the map (no note on it)."""
    from mca_cli.config.yamlio import same_input

    notes = [] if the_map is None else _map_notes(gp, wp, mp, the_map, mode)
    for line in notes:  # the user may mean it: a line on stderr, not an error
        warnings.warn(MCAWarning(line), stacklevel=3)
    if lat is not None:
        if not same_input(gp, lat.geometry_sha256, lat.geometry_content_sha256):
            notes.append(f"latched parameters {Path(lat.source).name} were made for another geometry "
                         "(accepted with --force-params)")
        if not same_input(wp, lat.washout_sha256, lat.washout_content_sha256):
            notes.append(f"latched parameters {Path(lat.source).name} were made with another washout than {wp.name}")
        if not same_input(mp, lat.map_sha256, lat.map_content_sha256):
            notes.append(f"latched parameters {Path(lat.source).name} were made with another map than {mp.name}")
    return tuple(notes)


MAX_PREVIEW_S = 30.0


def with_preview(wash: WashoutConfig, preview_s: float | None, preview_error: float | None) -> WashoutConfig:
    """The washout with its mpc preview replaced where given (checked: finite, 0 to the maximum)."""
    changes = {}
    for option, key, value, hi in (("--preview", "preview_s", preview_s, MAX_PREVIEW_S),
                                   ("--preview-error", "preview_error_mps2_per_s", preview_error, 1000.0)):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= hi:
            raise InputError(None, option, f"expected a number from 0 to {hi:g}, got {value!r}")
        changes[key] = float(value)
    if changes.get("preview_s", 0.0) > wash.mpc.horizon_s:
        raise InputError(None, "--preview", f"{preview_s:g} s is beyond the controller's horizon of "
                         f"{wash.mpc.horizon_s:g} s (the washout's mpc.horizon_s), and a plan sees no further: "
                         f"expected at most {wash.mpc.horizon_s:g} s, or a washout with a longer horizon_s")
    return replace(wash, mpc=replace(wash.mpc, **changes)) if changes else wash
