"""report.html of a command (replay, compare, study, omct): its Markdown report, its figures and the
configuration files it ran with, as one self-contained page (render/html.py)."""

from __future__ import annotations

from pathlib import Path

from mca_cli.config.loaded_setup import Setup
from mca_cli.config.yamlio import file_sha256
from mca_cli.render.html import BROWSER_FORMATS, ConfigFile, Figure, report_html

HTML_NAME = "report.html"


def config_files(setups: Setup | list[Setup], profile: Path | None = None) -> list[ConfigFile]:
    """The files the runs used, with their hashes: geometry, washout, map, and the profile and
    latched parameters when given; each file once (omct overlays several washouts)."""
    files = []
    for setup in ([setups] if isinstance(setups, Setup) else setups):
        files += [("geometry", setup.geometry_path), ("washout", setup.washout_path), ("map", setup.map_path)]
        if setup.latched is not None:
            files.append(("params", Path(setup.latched.source)))
    if isinstance(profile, (str, Path)):   # a profile file (not one built in code), or a shipped one's name
        from mca_cli.config.profile import profile_file

        files.append(("profile", profile_file(profile)))
    seen, out = set(), []
    for role, p in files:
        key = Path(p).resolve()
        if key not in seen:
            seen.add(key)
            out.append(ConfigFile(role, Path(p), file_sha256(p)))
    return out


def html_image(path: Path) -> tuple[Path, Path | None]:
    """(what report.html embeds, the extra PNG the plot must also write, or None): a figure in a
    format browsers show is embedded as it is; another (PDF, EPS, TIFF …) is also drawn as PNG
    under a hidden name in the staging folder, which is discarded with it."""
    if path.suffix.lstrip(".").lower() in BROWSER_FORMATS:
        return path, None
    extra = path.with_name(f".html-{path.stem}.png")
    return extra, extra


def write_report_html(path: Path, title: str, markdown: str, figures: list[tuple[str, Path]],
                      setup: Setup | list[Setup], profile: Path | None = None, notes: list[str] = ()) -> None:
    """report.html at `path`: the Markdown, the figures that exist (caption, file) and the
    configuration files the setup(s) and profile came from."""
    page = report_html(title, markdown, [Figure(c, p) for c, p in figures if p.exists()],
                       config_files(setup, profile), list(notes))
    path.write_text(page, encoding="utf-8")
