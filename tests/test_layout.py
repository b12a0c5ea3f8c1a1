"""The package's layout holds: no module imports one that imports it back (directly or
round a loop), counting imports inside functions too."""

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
            "print(sorted(m for m in ('numpy', 'pandas', 'matplotlib', 'numba', 'scipy', 'pyarrow') if m in sys.modules))")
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


def test_no_function_over_100_lines_but_the_kernel_loop_under_150():
    """Functions a reader can hold: the compiled per-sample loop calls its step functions."""
    lengths = dict((name, n) for n, name in function_lengths())
    assert lengths["mca_cli.core.kernel:run"] < 150
    long = sorted((n, name) for name, n in lengths.items() if n > 100 and name != "mca_cli.core.kernel:run")
    assert long == []
