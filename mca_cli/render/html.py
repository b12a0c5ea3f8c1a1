"""report.html: one self-contained page beside report.md — the same summary, tables and notes, the
figures embedded (PNG, JPEG, GIF and WebP as base64 data, SVG inline) and the configuration
the run used (each file's name, SHA-256 and text).

It opens offline: no scripts, no external stylesheet, font or image, nothing fetched (the
tests check the page for any src/href that is not inline, and load it in a headless browser).
The Markdown it converts is the subset the reports write: headings, paragraphs, list items,
pipe tables, **bold** and `code`.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path

IMAGE_TYPES = {"png": "image/png", "jpg": "image/jpeg", "jpeg": "image/jpeg", "gif": "image/gif",
               "webp": "image/webp"}
BROWSER_FORMATS = tuple(IMAGE_TYPES) + ("svg",)   # what an <img> or inline <svg> shows

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; margin: 1.2em auto;
       max-width: 1250px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.45em; } h2 { font-size: 1.2em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.88em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.55em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
thead th { background: #eee; }
code { background: #f3f3f3; padding: 0 0.2em; }
figure { margin: 1em 0; } figure h3 { font-size: 1em; margin: 0.3em 0; } figure img, figure svg { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
details { margin: 0.4em 0; } pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; font-size: 0.8em; }
"""


@dataclass(frozen=True)
class Figure:
    """A figure of report.html: its file, caption and whether it is embedded."""

    caption: str
    path: Path          # the file to embed (a browser format)


@dataclass(frozen=True)
class ConfigFile:
    """A configuration file a report names: its name and SHA-256."""

    role: str           # geometry, washout, map, profile, params
    path: Path
    sha256: str


def _inline(text: str) -> str:
    """Escape, then **bold**, `code` and the Markdown escape \\| of the reports."""
    out = []
    for k, part in enumerate(re.split(r"(`[^`]*`)", text)):
        if k % 2:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
            continue
        part = html.escape(part.replace("\\|", "|"))
        out.append(re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", part))
    return "".join(out)


def _cells(line: str) -> list[str]:
    line = line.strip().strip("|")
    return [c.strip() for c in re.split(r"(?<!\\)\|", line)]


def markdown_to_html(md: str) -> str:
    """The reports' Markdown subset as HTML."""
    out: list[str] = []
    lines = md.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        s = line.strip()
        if not s:
            i += 1
            continue
        if s.startswith("#"):
            level = min(6, len(s) - len(s.lstrip("#")))
            out.append(f"<h{level}>{_inline(s[level:].strip())}</h{level}>")
            i += 1
        elif s.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            body = rows[2:] if len(rows) > 1 and all(set(c) <= set("-: ") for c in rows[1]) else rows[1:]
            out.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in rows[0])
                       + "</tr></thead><tbody>"
                       + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in body)
                       + "</tbody></table>")
        elif s.startswith("- "):
            items = []
            while i < len(lines) and lines[i].strip().startswith("- "):
                items.append(f"<li>{_inline(lines[i].strip()[2:])}</li>")
                i += 1
            out.append("<ul>" + "".join(items) + "</ul>")
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not lines[i].strip().startswith(("#", "|", "- ")):
                para.append(lines[i].strip())
                i += 1
            out.append(f"<p>{_inline(' '.join(para))}</p>")
    return "\n".join(out)


def figure_anchor(fig: Figure) -> str:
    """The figure's id in the page: its file's stem ("figure5", "specific_force_monza_qss_lap")."""
    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", fig.path.stem.lstrip(".").removeprefix("html-")) or "figure"
    return f"fig-{stem}"


def _figure_name(fig: Figure) -> str:
    """The figure's name: the file as the command wrote it (a PDF's PNG copy named as the PDF)."""
    return fig.path.name.lstrip(".").removeprefix("html-")


def _figure_html(fig: Figure) -> str:
    fmt = fig.path.suffix.lstrip(".").lower()
    anchor = figure_anchor(fig)
    head = f'<h3><a href="#{anchor}">{html.escape(_figure_name(fig))}</a></h3>'
    cap = f"<figcaption>{_inline(fig.caption)}</figcaption>"
    if fmt == "svg":
        svg = fig.path.read_text(encoding="utf-8")
        svg = svg[svg.index("<svg"):]   # drop the XML declaration and doctype
        return f'<figure id="{anchor}">{head}{svg}{cap}</figure>'
    data = base64.b64encode(fig.path.read_bytes()).decode("ascii")
    alt = html.escape(fig.caption, quote=True)
    return (f'<figure id="{anchor}">{head}<img alt="{alt}" src="data:{IMAGE_TYPES[fmt]};base64,{data}">'
            f"{cap}</figure>")


def _contents(figures: list[Figure]) -> str:
    """The list of figures, each a link to its anchor further down."""
    if not figures:
        return ""
    items = "".join(f'<li><a href="#{figure_anchor(f)}">{html.escape(_figure_name(f))}</a>: {_inline(f.caption)}</li>'
                    for f in figures)
    return f'<nav id="contents"><p><strong>Figures</strong> (below the report):</p><ul>{items}</ul></nav>'


def report_html(title: str, markdown: str, figures: list[Figure], configs: list[ConfigFile],
                notes: list[str] = ()) -> str:
    """The page: title, the report's summary, a list of the figures (links), the report's
    sections and tables, the notes, then the figures (each named by its file, with an anchor),
    then the configuration files: the numbers come before the megabytes of images."""
    body = markdown_to_html(markdown)
    # the report's own first heading repeats the title
    body = re.sub(r"^<h1>.*?</h1>\n?", "", body, count=1)
    cut = body.find("<h2>")
    intro, rest = (body, "") if cut < 0 else (body[:cut], body[cut:])
    parts = [f"<h1>{_inline(title)}</h1>", '<section id="summary">' + intro + "</section>", _contents(figures),
             '<section id="report">' + rest + "</section>"]
    if notes:
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_inline(n)}</li>" for n in notes) + "</ul>")
    if figures:
        parts.append('<section id="figures"><h2>Figures</h2>' + "".join(_figure_html(f) for f in figures)
                     + "</section>")
    if configs:
        parts.append("<h2>Configuration used</h2><table><thead><tr><th>role</th><th>file</th><th>SHA-256</th>"
                     "</tr></thead><tbody>"
                     + "".join(f"<tr><td>{html.escape(c.role)}</td><td><code>{html.escape(c.path.name)}</code></td>"
                               f"<td><code>{c.sha256}</code></td></tr>" for c in configs)
                     + "</tbody></table>")
        for c in configs:
            try:
                text = c.path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError):
                continue
            parts.append(f"<details><summary>{html.escape(c.role)}: <code>{html.escape(c.path.name)}</code>"
                         f"</summary><pre>{html.escape(text)}</pre></details>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{html.escape(title)}"
            f"</title><style>{CSS}</style></head><body>\n" + "\n".join(parts) + "\n</body></html>\n")
