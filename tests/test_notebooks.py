"""The notebooks: each runs top to bottom, and none is committed with outputs.

Each notebook is executed with nbclient in its own temporary directory, with
DRAKE_WBGRASP_NOTEBOOK_TEST=1 (the notebooks' "running as test" flag, which
shortens their runs) and the package's folder on the kernel's PYTHONPATH.
"""

import os
from pathlib import Path

import nbformat
import pytest

import drake_wbgrasp

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
# Longest any one cell may take under the test flag, s.
CELL_TIMEOUT = 120


def test_the_walkthroughs_are_there():
    """notebooks/ holds the six walkthroughs, 01 to 06."""
    assert [path.name[:3] for path in NOTEBOOKS] == ["01_", "02_", "03_", "04_", "05_", "06_"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_committed_without_outputs(path):
    """No code cell has outputs or an execution count; the notebook is valid."""
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        assert cell.outputs == [], f"{path.name} cell {index} has outputs"
        assert cell.execution_count is None, f"{path.name} cell {index} has a count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_is_thin_and_reads_the_test_flag(path):
    """It imports from the package, reads the test flag and says where the
    paper and the project differ."""
    notebook = nbformat.read(path, as_version=4)
    code = "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "code")
    text = "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "markdown")
    assert "from drake_wbgrasp" in code
    assert "DRAKE_WBGRASP_NOTEBOOK_TEST" in code
    assert "What the paper does" in text and "Where this project chose" in text
    assert "class " not in code, "a notebook defines no classes: the logic is the package's"


def _default_world(path: Path) -> str:
    """The world a notebook runs in when DRAKE_WBGRASP_WORLD is not set."""
    return "kinematic" if path.name.startswith("06_") else "hydroelastic"


def _runs(world: str):
    """A notebook's run in one world: the suite runs each notebook in the
    world a user gets by opening it (its default); the other world's run is a
    benchmark-sized check (`-m bench`, `make bench-tests`: about 35 s of the
    suite's time), which proves the same cells in the second world."""
    return [pytest.param(path, world, id=f"{path.stem}-{world}",
                         marks=() if _default_world(path) == world else pytest.mark.bench)
            for path in NOTEBOOKS]


def test_the_default_world_is_the_notebooks_own():
    """The split of `_runs` follows what each notebook reads when no world is set."""
    for path in NOTEBOOKS:
        notebook = nbformat.read(path, as_version=4)
        code = "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "code")
        assert f'"DRAKE_WBGRASP_WORLD", "{_default_world(path)}")' in code, path.name


@pytest.mark.slow
@pytest.mark.parametrize(("path", "world"), _runs("hydroelastic") + _runs("kinematic"))
def test_notebook_runs(path, world, tmp_path, monkeypatch):
    """The notebook executes top to bottom under the test flag, in a temp dir,
    in either world (its DRAKE_WBGRASP_WORLD), with no error and no pydrake
    deprecation warning in its outputs. Two arms run in the kinematic world
    only: the physics controller drives one hand (docs/twoarm.md, 'Physics')."""
    from nbclient import NotebookClient

    package_root = str(Path(drake_wbgrasp.__file__).resolve().parent.parent)
    python_path = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", package_root + (os.pathsep + python_path
                                                     if python_path else ""))
    monkeypatch.setenv("DRAKE_WBGRASP_NOTEBOOK_TEST", "1")
    monkeypatch.setenv("DRAKE_WBGRASP_WORLD", world)
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    for index, cell in enumerate(notebook.cells):
        for output in cell.get("outputs", []):
            text = output.get("text", "")
            assert "DeprecationWarning" not in text, f"{path.name} cell {index}: {text}"
