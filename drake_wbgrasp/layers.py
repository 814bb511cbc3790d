"""The package's layers, bottom to top, and the imports between its folders.

Each folder is one layer of the architecture; a folder may import its own
modules and those of folders below it, never one above (`upward_imports`),
and the method (`grasp/`) imports nothing of pydrake or of the package
(`foreign_imports`). `python -m drake_wbgrasp.layers` prints the folder tree
and the import graph between folders; tests/test_layout.py checks both rules
with these functions. Standard library only (the source is read with `ast`).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

#: The package's folders, bottom first, with what each holds. A folder's rank
#: is its index here; folders of one tuple share a rank and do not import
#: each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("grasp",),  # the method: errors, gradients, virtual fingers, search (numpy, scipy)
    ("scenario",),  # the typed scenario, its layers, names and errors
    ("station",),  # the world: robot and object, contact and touch, exported by port name
    ("controller",),  # the grasp controller: state machine, sensing, speed laws, sequencer
    ("trial",),  # the grasp diagram, the trial runner, the logger, the outcome, the hold test
    ("visualization",),  # Meshcat drawing, HTML replays, inspection
    ("experiments",),  # the experiments command: runs, records, claims, figures, report
    ("sweep", "bench", "landscape", "twoarm"),  # sweeps; timing benchmarks; the error
    # landscape; the two-armed experiments
)

#: What the method may import: the standard library, numpy and scipy.
METHOD_FOLDER = "grasp"
METHOD_ALLOWED = ("numpy", "scipy")

PACKAGE = "drake_wbgrasp"


def rank(folder: str) -> int:
    """A folder's layer, 0 at the bottom; -1 for the package's top level."""
    for index, folders in enumerate(LAYERS):
        if folder in folders:
            return index
    return -1


def modules(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package under
    `root` (the folder holding drake_wbgrasp/)."""
    found = {}
    for path in sorted((root / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imported_names(name: str, path: Path, known: dict[str, Path]) -> tuple[set[str], set[str]]:
    """(the package's modules that `name` imports, the top-level names of
    everything else it imports), anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    inside, outside = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, *([base] if base else [])])
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known
                       else base for alias in node.names]
        for target in targets:
            if target in known:
                if target != name:
                    inside.add(target)
            elif target.split(".")[0] == PACKAGE:
                inside.add(target)
            else:
                outside.add(target.split(".")[0])
    return inside, outside


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its body (an
    import inside a function is a dependency too). `from P import m` names
    module P.m where there is one; importing a submodule is not counted as
    importing its package's __init__ (Python runs it, but so does every
    package)."""
    known = modules(root)
    return {name: _imported_names(name, path, known)[0] for name, path in known.items()}


def folder_of(module: str) -> str:
    """The folder (layer) of a dotted module name; "" for the top level."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in _all_folders()) \
        else ""


def _all_folders() -> set[str]:
    return {folder for folders in LAYERS for folder in folders}


def folder_graph(root: Path) -> dict[str, set[str]]:
    """Folder -> the other folders its modules import."""
    graph: dict[str, set[str]] = {}
    for module, imported in import_graph(root).items():
        source = folder_of(module)
        targets = graph.setdefault(source, set())
        targets.update(folder_of(target) for target in imported if folder_of(target) != source)
    return graph


def upward_imports(root: Path) -> list[tuple[str, str]]:
    """(module, imported module) for every import of a folder at its own rank
    or above (but its own folder's), and of a folder no layer names."""
    found = []
    for module, imported in sorted(import_graph(root).items()):
        source = folder_of(module)
        for target in sorted(imported):
            folder = folder_of(target)
            if folder == source or source == "":
                continue
            if rank(folder) < 0 or rank(source) < 0 or rank(folder) >= rank(source):
                found.append((module, target))
    return found


def foreign_imports(root: Path) -> list[tuple[str, str]]:
    """(module, import) for every import of the method folder outside the
    standard library, numpy and scipy, and of the package itself outside
    the method folder."""
    known = modules(root)
    found = []
    stdlib = set(sys.stdlib_module_names)
    for name, path in sorted(known.items()):
        if folder_of(name) != METHOD_FOLDER:
            continue
        inside, outside = _imported_names(name, path, known)
        found += [(name, target) for target in sorted(inside)
                  if folder_of(target) != METHOD_FOLDER]
        found += [(name, target) for target in sorted(outside)
                  if target not in stdlib and target not in METHOD_ALLOWED
                  and target != "__future__"]
    return found


def describe(root: Path) -> str:
    """The folder tree (modules per folder) and the import graph between
    folders, bottom layer first."""
    by_folder: dict[str, list[str]] = {}
    for module, path in modules(root).items():
        if path.name != "__init__.py":
            by_folder.setdefault(folder_of(module), []).append(module.rsplit(".", 1)[-1])
    graph = folder_graph(root)
    lines = [f"{PACKAGE}/"]
    lines += [f"  {name}.py" for name in sorted(by_folder.get("", []))]
    for folders in LAYERS:
        for folder in folders:
            members = sorted(by_folder.get(folder, []))
            lines.append(f"  {folder}/  " + " ".join(members))
    lines.append("")
    lines.append("imports between folders (bottom layer first):")
    for folders in LAYERS:
        for folder in folders:
            below = sorted(graph.get(folder, set()), key=lambda f: (rank(f), f))
            lines.append(f"  {folder:13s} -> {', '.join(below) if below else '(nothing)'}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(describe(Path(__file__).resolve().parents[1]))
