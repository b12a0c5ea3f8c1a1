"""The docs name code that exists: every module, file, dotted Python name and call that
README.md and docs/*.md cite in backticks (`io/log.py`, `drive.py`, `report.ReportSums`,
`mca_cli.commands.replay.replay(...)`, `DriveLog.scan()`, `read_drive(path)`) is in the tree."""

from __future__ import annotations

import ast
import builtins
import re
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mca_cli"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
TREES = ("mca_cli", "tests", "benchmarks", "sample_drives", "tools", "docs", "configs")
# a dotted name ending in one of these is a file name (report.json), not code
FILE_SUFFIXES = {"json", "md", "csv", "png", "svg", "pdf", "html", "yaml", "yml", "parquet", "pq", "mf4", "mdf",
                 "txt", "py", "zip", "gz", "zst", "xz", "bz2", "lz4", "pem", "key"}
# calls the docs write that are not Python: a correlation, CSS
NOT_CODE_CALLS = {"corr", "url"}
CALL = re.compile(r"^([A-Za-z_]\w*)\(.*\)$")
# files of other projects the docs cite by name
EXTERNAL_FILES = {"human_perception.py"}   # ZiGaMi/StewardPlatformEvaluation (docs/fidelity.md)
DOTTED = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)+)(?:\(.*\))?$")
FILE = re.compile(r"^(?:[\w-]+/)*[\w-]+\.(?:py|md)$")


def cited(text: str) -> list[str]:
    """The backticked spans of a Markdown text, code blocks left out."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return re.findall(r"`([^`\n]+)`", text)


@lru_cache(maxsize=None)
def modules() -> dict[str, Path]:
    """Every package module by its dotted name (`mca_cli.io.log`)."""
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


@lru_cache(maxsize=None)
def members(path: Path) -> dict[str, set[str]]:
    """The names a module defines (not those it imports: the docs cite a name where it lives),
    each with its members if it is a class (methods, class-level and dataclass fields)."""
    out: dict[str, set[str]] = {}
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = set()
        elif isinstance(node, ast.ClassDef):
            inner = set()
            for n in node.body:
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    inner.add(n.name)
                elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
                    inner.add(n.target.id)
                elif isinstance(n, ast.Assign):
                    inner |= {t.id for t in n.targets if isinstance(t, ast.Name)}
            out[node.name] = inner
        elif isinstance(node, ast.Assign):
            out.update({t.id: set() for t in node.targets if isinstance(t, ast.Name)})
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = set()
    return out


def module_candidates(dotted: str) -> list[Path]:
    """The modules a (possibly shortened) dotted module name may mean: `log`, `io.log`,
    `mca_cli.io.log`."""
    return [p for name, p in modules().items() if name == dotted or name.endswith("." + dotted)]


def resolves(parts: list[str], path: Path) -> bool:
    names = members(path)
    if not parts:
        return True
    if parts[0] not in names:
        return False
    return len(parts) == 1 or (len(parts) == 2 and parts[1] in names[parts[0]]) or len(parts) > 2


@lru_cache(maxsize=None)
def report_keys() -> set[str]:
    """The top-level keys of report.json (the typed report's fields): `violations.length` is a
    key path, not the module `violations`."""
    return members(PACKAGE / "analysis" / "replay_report.py")["ReplayReport"]


def dotted_problem(token: str) -> str | None:
    """Why a dotted code name does not resolve, or None (also for what is not package code)."""
    parts = token.split(".")
    if parts[-1] in FILE_SUFFIXES or parts[0] in report_keys():
        return None
    for k in range(len(parts), 0, -1):   # the longest prefix that names a module
        candidates = module_candidates(".".join(parts[:k]))
        if candidates:
            if any(resolves(parts[k:], p) for p in candidates):
                return None
            return f"`{token}`: no {'.'.join(parts[k:])} in {', '.join(str(p.relative_to(ROOT)) for p in candidates)}"
    if parts[0] == "mca_cli":
        return f"`{token}`: no such module"
    # a class named first (`DriveLog.scan`): its member must exist
    classes = [names[parts[0]] for p in modules().values() for names in [members(p)]
               if parts[0] in names and names[parts[0]]]
    if classes and len(parts) == 2 and not any(parts[1] in c for c in classes):
        return f"`{token}`: class {parts[0]} has no {parts[1]}"
    return None


@lru_cache(maxsize=None)
def file_names() -> set[str]:
    out = set()
    for tree in TREES:
        for p in (ROOT / tree).rglob("*"):
            if p.suffix in (".py", ".md"):
                out.add(p.name)
    return out


def file_problem(token: str) -> str | None:
    """Why a cited file is not in the tree, or None. A bare `name.md` is an output (report.md)."""
    if "/" not in token:
        if token.endswith(".md") or token in EXTERNAL_FILES or token in file_names():
            return None
        return f"`{token}`: no such file in the tree"
    for base in (ROOT, PACKAGE):
        if (base / token).is_file():
            return None
    return f"`{token}`: no such file"


@lru_cache(maxsize=None)
def defined_names() -> set[str]:
    """Every top-level name of the package and every member of its classes."""
    out: set[str] = set()
    for p in modules().values():
        for name, inner in members(p).items():
            out |= {name, *inner}
    return out


def call_problem(name: str) -> str | None:
    """Why a bare call `name(...)` names nothing of the package (a builtin is fine)."""
    if name in defined_names() or name in NOT_CODE_CALLS or hasattr(builtins, name):
        return None
    return f"`{name}(...)`: no function, class or method of that name in the package"


def problems(doc: Path) -> list[str]:
    out = []
    for token in cited(doc.read_text(encoding="utf-8")):
        token = token.strip()
        if FILE.match(token):
            err = file_problem(token)
        elif DOTTED.match(token):
            err = dotted_problem(DOTTED.match(token).group(1))
        elif CALL.match(token):
            err = call_problem(CALL.match(token).group(1))
        else:
            err = None
        if err:
            out.append(f"{doc.relative_to(ROOT)}: {err}")
    return out


def test_the_checker_finds_a_missing_name_and_file():
    assert dotted_problem("report.ReportSums") is None
    assert dotted_problem("mca_cli.commands.replay.replay") is None
    assert dotted_problem("log.DriveLog.scan") is None and dotted_problem("DriveLog.scan") is None
    assert dotted_problem("report.json") is None and dotted_problem("time.format") is None
    assert dotted_problem("violations.length") is None   # a key of report.json
    assert dotted_problem("report.NoSuchSums") and dotted_problem("DriveLog.no_such_pass")
    assert dotted_problem("mca_cli.nowhere.replay")
    assert file_problem("io/log.py") is None and file_problem("drive.py") is None
    assert file_problem("io/no_such.py") and file_problem("no_such_module.py")
    assert call_problem("read_drive") is None and call_problem("scan") is None and call_problem("len") is None
    assert call_problem("traces_frame_that_went")


def test_every_cited_module_file_and_name_exists():
    found = [p for doc in DOCS for p in problems(doc)]
    assert found == []
