"""The package's layout holds: the layers by rank (conventions/errors < config < core < io <
analysis < render < commands < cli), no module importing one of a higher rank or one that
imports it back (directly or round a loop), counting imports inside functions too; modules
and functions a reader can hold."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "mca_cli"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            for t in targets:
                if t in modules and t != name and t != "mca_cli":
                    graph[name].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_loop():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_package():
    graph = import_graph()
    assert "mca_cli.commands.pipeline" in graph and graph["mca_cli.cli"]
    assert cycles(graph) == []


def test_help_imports_no_numeric_library():
    """`mca --help` (and a command's --help) stays fast: nothing heavy is imported to print it."""
    import subprocess
    import sys

    code = ("import sys\nfrom mca_cli.cli import main\n"
            "for args in (['--help'], ['replay', '--help'], ['map', 'generate', '--help']):\n"
            "    assert main(args) == 0\n"
            "print(sorted(m for m in ('numpy', 'pandas', 'matplotlib', 'numba', 'scipy', 'pyarrow', 'pydantic')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def function_lengths() -> list[tuple[int, str]]:
    """(lines, module:function) of every function in the package, nested ones included."""
    out = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((node.end_lineno - node.lineno + 1, f"{module_name(path)}:{node.name}"))
    return out


# The layers, lowest first: a module may import from its own rank and the ranks below it.
RANKS = {"mca_cli": 0, "mca_cli.__init__": 0, "mca_cli.conventions": 0, "mca_cli.errors": 0,
         "mca_cli.config": 1, "mca_cli.core": 2, "mca_cli.io": 3, "mca_cli.analysis": 4,
         "mca_cli.render": 5, "mca_cli.commands": 6, "mca_cli.cli": 7, "mca_cli.cli_options": 7, "mca_cli.cli_progress": 7,
         "mca_cli.__main__": 7}
LAYER_NAMES = ["conventions/errors", "config", "core", "io", "analysis", "render", "commands", "cli"]


def rank_of(module: str) -> int | None:
    """The rank of a package module (by its layer: the first two parts of its name)."""
    parts = module.split(".")
    if parts[0] != "mca_cli":
        return None
    return RANKS.get(".".join(parts[:2]), RANKS["mca_cli"] if len(parts) == 1 else None)


def imports_of(source: str, module: str) -> list[tuple[int, str]]:
    """(line, imported module) of every import in `source`, at the top, inside functions or
    under `if TYPE_CHECKING`; relative imports resolved against `module`."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = module.split(".")[: -node.level]
                base = ".".join(package + ([base] if base else []))
            # `from mca_cli import io`: the names are the modules; else the module is
            out += [(node.lineno, f"{base}.{a.name}") for a in node.names] if base == "mca_cli" \
                else [(node.lineno, base)]
    return out


def rank_violations(sources: dict[str, str]) -> list[str]:
    """`module:line imports target` for every import of a higher-ranked package module."""
    bad = []
    for module, source in sources.items():
        own = rank_of(module)
        for line, target in imports_of(source, module):
            theirs = rank_of(target)
            if own is not None and theirs is not None and theirs > own:
                bad.append(f"{module}:{line} imports {target} ({LAYER_NAMES[theirs]} above "
                           f"{LAYER_NAMES[own]})")
    return sorted(set(bad))


def package_sources() -> dict[str, str]:
    return {module_name(p): p.read_text(encoding="utf-8") for p in PACKAGE.rglob("*.py")}


def test_every_module_has_a_rank():
    assert [m for m in package_sources() if rank_of(m) is None] == []


def test_the_rank_check_finds_imports_against_the_order():
    sources = {
        "mca_cli.core.a": "from mca_cli.io.csv_reader import Chunk\n",                 # at the top
        "mca_cli.config.b": "def f():\n    import mca_cli.core.engine as e\n",         # in a function
        "mca_cli.analysis.c": "if True:\n    from mca_cli.render import tables\n",     # in a block
        "mca_cli.io.d": "from ..commands import common\n",                             # relative
        "mca_cli.conventions": "class K:\n    def m(self):\n        from mca_cli.config import x\n",
        "mca_cli.render.e": "from mca_cli.analysis.omct import run\nfrom mca_cli.io import log\n",  # allowed
        "mca_cli.cli": "from mca_cli.commands.replay import replay\n",                 # allowed
        "mca_cli.errors": "from mca_cli import __version__, conventions\n",            # allowed
        "mca_cli.config.f": "from mca_cli import core\n",                              # a layer by name
    }
    bad = rank_violations(sources)
    assert [b.split(" ")[0] for b in bad] == ["mca_cli.analysis.c:2", "mca_cli.config.b:2", "mca_cli.config.f:1",
                                              "mca_cli.conventions:3", "mca_cli.core.a:1", "mca_cli.io.d:1"]


def test_no_module_imports_from_a_higher_rank():
    assert rank_violations(package_sources()) == []


def test_no_module_over_500_lines():
    lengths = {module_name(p): len(p.read_text(encoding="utf-8").splitlines()) for p in PACKAGE.rglob("*.py")}
    long = sorted((n, m) for m, n in lengths.items() if n > 500)
    assert long == []


def test_no_function_over_80_lines():
    """Functions a reader can hold, the compiled per-sample loop too: it calls its step functions."""
    long = sorted((n, name) for n, name in function_lengths() if n > 80)
    assert long == []
