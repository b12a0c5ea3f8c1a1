"""report.html of a command (replay, compare, study): its Markdown report, its figures and the
configuration files it ran with, as one self-contained page (render/html.py)."""

from __future__ import annotations

from pathlib import Path

from mca_cli.config.setup import Setup
from mca_cli.config.yamlio import file_sha256
from mca_cli.render.html import BROWSER_FORMATS, ConfigFile, Figure, report_html

HTML_NAME = "report.html"


def config_files(setup: Setup, profile: Path | None = None) -> list[ConfigFile]:
    """The files a run used, with their hashes: geometry, washout, map, and the profile and
    latched parameters when given."""
    files = [("geometry", setup.geometry_path), ("washout", setup.washout_path), ("map", setup.map_path)]
    if isinstance(profile, (str, Path)):   # a profile file (not one built in code)
        files.append(("profile", Path(profile)))
    if setup.latched is not None:
        files.append(("params", Path(setup.latched.source)))
    return [ConfigFile(role, Path(p), file_sha256(p)) for role, p in files]


def html_image(path: Path) -> tuple[Path, Path | None]:
    """(what report.html embeds, the extra PNG the plot must also write, or None): a figure in a
    format browsers show is embedded as it is; another (PDF, EPS, TIFF …) is also drawn as PNG
    under a hidden name in the staging folder, which is discarded with it."""
    if path.suffix.lstrip(".").lower() in BROWSER_FORMATS:
        return path, None
    extra = path.with_name(f".html-{path.stem}.png")
    return extra, extra


def write_report_html(path: Path, title: str, markdown: str, figures: list[tuple[str, Path]], setup: Setup,
                      profile: Path | None = None, notes: list[str] = ()) -> None:
    page = report_html(title, markdown, [Figure(c, p) for c, p in figures if p.exists()],
                       config_files(setup, profile), list(notes))
    path.write_text(page, encoding="utf-8")
