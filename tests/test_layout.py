"""The package's shape: its folders are layers that import only downward, the
method imports no pydrake, every module at most 500 lines, no function over 80
lines, no import cycle among drake_wbgrasp's modules, and every package and data
file listed for a non-editable install. Checked with `ast` on the source files
(`drake_wbgrasp.layers`)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from drake_wbgrasp import layers

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "drake_wbgrasp"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    return layers.modules(ROOT)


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
    """Module -> the package's modules it imports (`layers.import_graph`)."""
    return layers.import_graph(ROOT)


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
    assert "scenarios.yaml" in config["package-data"]["drake_wbgrasp.scenario"]
    assert (PACKAGE / "scenario" / "scenarios.yaml").is_file()


def test_every_folder_is_a_layer_and_imports_only_below_it():
    """Each folder of the package is one of `layers.LAYERS`, and no module imports
    a module of a folder at its own rank or above (but its own folder's)."""
    folders = {path.parent.name for path in PACKAGE.glob("*/__init__.py")}
    assert folders == {folder for tier in layers.LAYERS for folder in tier}
    assert layers.upward_imports(ROOT) == []


def test_the_method_imports_no_pydrake_and_nothing_of_the_package_above_it():
    """grasp/ imports the standard library, numpy and scipy only."""
    assert layers.foreign_imports(ROOT) == []
    method = [name for name in modules() if layers.folder_of(name) == "grasp"]
    assert "drake_wbgrasp.grasp.grasp_math" in method


def _planted(tmp_path: Path, files: dict[str, str]) -> Path:
    """A copy of the package's tree shape under tmp_path, with `files`."""
    for relative_path, text in files.items():
        path = tmp_path / "drake_wbgrasp" / relative_path
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_the_layer_check_catches_a_planted_upward_import(tmp_path):
    """The check itself: a station module importing the trial layer, a method module
    importing pydrake or the scenario, and a folder no layer names are all found; a
    downward import is not."""
    root = _planted(tmp_path, {
        "__init__.py": "",
        "grasp/__init__.py": "",
        "grasp/maths.py": "import numpy\nfrom pydrake.math import RigidTransform\n"
                          "from drake_wbgrasp.scenario import schema\n",
        "scenario/__init__.py": "",
        "scenario/schema.py": "from drake_wbgrasp.grasp import maths\n",
        "station/__init__.py": "",
        "station/scene.py": "def f():\n    from drake_wbgrasp.trial.runner import TrialRunner\n",
        "trial/__init__.py": "",
        "trial/runner.py": "from drake_wbgrasp.station import scene\n",
        "stray/__init__.py": "",
        "stray/thing.py": "from drake_wbgrasp.grasp import maths\n",
    })
    assert layers.upward_imports(root) == [
        ("drake_wbgrasp.grasp.maths", "drake_wbgrasp.scenario.schema"),
        ("drake_wbgrasp.station.scene", "drake_wbgrasp.trial.runner"),
        ("drake_wbgrasp.stray.thing", "drake_wbgrasp.grasp.maths"),
    ]
    assert layers.foreign_imports(root) == [
        ("drake_wbgrasp.grasp.maths", "drake_wbgrasp.scenario.schema"),
        ("drake_wbgrasp.grasp.maths", "pydrake"),
    ]
    assert "station       -> trial" in layers.describe(root)
