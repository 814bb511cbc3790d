"""The package's shape: every module at most 500 lines, no function over 80 lines,
no import cycle among drake_wbgrasp's modules, and every package and data file
listed for a non-editable install. Checked with `ast` on the source files."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_wbgrasp"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def relative(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def module_lengths() -> dict[str, int]:
    return {relative(path): len(path.read_text().splitlines()) for path in modules().values()}


def function_lengths() -> dict[tuple[str, str], int]:
    """(file, qualified name) -> lines, decorators included, of every function."""
    lengths = {}

    def visit(node, prefix, file):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    start = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                    lengths[(file, name)] = child.end_lineno - start + 1
                visit(child, f"{name}.", file)
            else:
                visit(child, prefix, file)

    for path in modules().values():
        visit(ast.parse(path.read_text()), "", relative(path))
    return lengths


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its body (an import
    inside a function is a dependency too). `from P import m` names module P.m
    where there is one; importing a submodule is not counted as importing its
    package's __init__ (Python runs it, but so does every package)."""
    names = modules()
    graph = {name: set() for name in names}
    for name, path in names.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join([*parent, *([base] if base else [])])
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in names
                           else base for alias in node.names]
            graph[name].update(target for target in targets
                               if target in names and target != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def connect(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph[node]):
            if other not in index:
                connect(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return found


def test_every_module_is_at_most_500_lines():
    """No module of the package is longer than MAX_MODULE_LINES (but the exempt)."""
    long = {file: n for file, n in module_lengths().items()
            if n > MAX_MODULE_LINES}
    assert not long, long


def test_no_function_is_over_80_lines():
    """No function or method is longer than MAX_FUNCTION_LINES (but the exempt)."""
    long = {key: n for key, n in function_lengths().items()
            if n > MAX_FUNCTION_LINES}
    assert not long, long


def test_no_import_cycle():
    """The package's modules import each other without a cycle."""
    graph = import_graph()
    assert graph["drake_wbgrasp.experiments.runner"] >= {
        "drake_wbgrasp.experiments.records", "drake_wbgrasp.experiments.executors"}
    assert cycles(graph) == []


def test_the_cycle_check_finds_a_cycle():
    """The check itself: a two-module cycle and a longer one are found."""
    assert cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_package_and_data_file_is_listed_for_installation():
    """pyproject's packages are the package's folders, and the named scenarios
    ship (a non-editable install has them)."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 and later
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {name for name, path in modules().items() if path.name == "__init__.py"}
    listed = {name for name in config["packages"] if not name.startswith("drake_wbgrasp.models")}
    assert listed == folders
    assert "scenarios.yaml" in config["package-data"]["drake_wbgrasp"]
    assert (PACKAGE / "scenarios.yaml").is_file()
