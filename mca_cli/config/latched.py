"""Latched parameters (docs/conventions.md): what `mca runin` writes and `--params` reads."""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path


from mca_cli import __version__
from mca_cli.errors import InputError
from mca_cli.config.yamlio import Keys, read_yaml_mapping, same_input, shown


@dataclass(frozen=True)
class Latched:
    """Latched adaptive factors (scale, filter factor in (0, 1]) and what they were made with: the
    geometry, washout and map (by SHA-256 of their bytes and, where recorded, of their content:
    yamlio.same_input) and the run-in drives."""

    scale: float
    filter_factor: float
    geometry_name: str
    geometry_sha256: str
    washout_sha256: str
    map_sha256: str
    drives: tuple[str, ...]
    source: str = ""
    geometry_content_sha256: str = ""
    washout_content_sha256: str = ""
    map_content_sha256: str = ""


def latched_to_mapping(lat: Latched, *, geometry_path, washout_path, map_path, drives: list[dict]) -> dict:
    """The latched file's mapping (docs/conventions.md): the factors, the files and hashes they were
    made with, and the run-in drives."""
    return {
        "kind": "mca-latched-parameters",
        "mca_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "scale": round(lat.scale, 9),
        "filter_factor": round(lat.filter_factor, 9),
        "made_with": {
            "geometry": {"file": Path(geometry_path).name, "name": lat.geometry_name, "sha256": lat.geometry_sha256,
                         **_content(lat.geometry_content_sha256)},
            "washout": {"file": Path(washout_path).name, "sha256": lat.washout_sha256,
                        **_content(lat.washout_content_sha256)},
            "map": {"file": Path(map_path).name, "sha256": lat.map_sha256, **_content(lat.map_content_sha256)},
        },
        "drives": drives,
    }


def _content(sha: str) -> dict:
    return {"content_sha256": sha} if sha else {}


def _content_sha(section: Keys) -> str:
    """A made_with entry's content_sha256 ("" when the file was written before it was recorded)."""
    return section.text("content_sha256") if section.has("content_sha256") else ""


def load_latched(path: str | Path, *, geometry_path, force: bool = False) -> Latched:
    """Read a latched file; refuse one made for another geometry unless `force`."""
    src = str(path)
    keys = Keys(read_yaml_mapping(path), src)
    kind = keys.raw("kind", None)
    if kind != "mca-latched-parameters":
        got = "missing" if kind is None else f"got {shown(kind)}"
        raise keys.error("kind", f"{got}; expected 'mca-latched-parameters' (a file written by mca runin)")
    for k in ("mca_version", "created"):
        keys.raw(k, None)
    drive_list = keys.raw("drives", None)
    if drive_list is None:
        drive_list = []
    if not isinstance(drive_list, list):
        raise keys.error("drives", f"expected a list of the run-in drives, got {shown(drive_list)}")
    scale = keys.number("scale", lo=1e-6, hi=1.0)
    filt = keys.number("filter_factor", lo=1e-6, hi=1.0)
    made = keys.section("made_with")
    geo = made.section("geometry")
    geo.raw("file", None)
    gname = geo.text("name", "?")
    gsha, gcsha = geo.text("sha256"), _content_sha(geo)
    wash, mp = made.section("washout"), made.section("map")
    wsha, wcsha = wash.text("sha256"), _content_sha(wash)
    msha, mcsha = mp.text("sha256"), _content_sha(mp)
    keys.reject_unknown()
    if not same_input(geometry_path, gsha, gcsha) and not force:
        raise InputError(src, "key 'made_with.geometry.sha256'",
                         f"made for another geometry ('{gname}'), not for {Path(geometry_path).name}; "
                         "run `mca runin` again for this geometry, or pass --force-params")
    drives = tuple(str(d.get("file", d)) if isinstance(d, dict) else str(d) for d in drive_list)
    return Latched(scale, filt, gname, gsha, wsha, msha, drives, src, geometry_content_sha256=gcsha,
                   washout_content_sha256=wcsha, map_content_sha256=mcsha)
