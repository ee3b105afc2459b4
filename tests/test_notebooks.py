"""The tutorial notebooks in ``notebooks/``: each one runs top to bottom at its default parameters, and
each one is committed clean (no outputs, a first code cell tagged ``parameters``).

Every ``notebooks/*.ipynb`` is picked up (sorted by name). A notebook runs in a fresh ``python3`` kernel
of this interpreter with its working directory in a temporary folder, so whatever it writes under
relative paths (its ``OUT_DIR`` parameter) lands there and not in the repository; a notebook that
needs a file of the repository finds it from ``rearrange.__file__``. A failing cell fails the test
with that cell's source and traceback.
"""

from __future__ import annotations

import ast
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT_S = 600  # per cell; the notebooks are sized to finish in a few minutes on 2 CPU cores
KERNEL_STARTUP_TIMEOUT_S = 180


def _code_cells(nb) -> list:
    return [cell for cell in nb.cells if cell.cell_type == "code"]


def test_notebooks_exist():
    assert NOTEBOOKS, f"no notebooks found in {ROOT / 'notebooks'}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_committed_clean(path: Path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    cells = _code_cells(nb)
    assert cells, f"{path.name} has no code cells"

    first = cells[0]
    assert "parameters" in first.metadata.get("tags", []), (
        f'{path.name}: the first code cell must be tagged \'parameters\' (cell metadata {{"tags": ["parameters"]}})'
    )
    for node in ast.parse(first.source).body:
        plain = (isinstance(node, ast.Assign) and all(isinstance(t, ast.Name) for t in node.targets)) or (
            isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        )
        assert plain, (
            f"{path.name}: the parameters cell may only hold plain assignments (NAME = value), "
            f"found {ast.unparse(node)!r}"
        )

    dirty = [i for i, cell in enumerate(cells) if cell.get("outputs") or cell.get("execution_count") is not None]
    assert not dirty, (
        f"{path.name}: code cells {dirty} carry outputs or an execution count; clear them "
        f"(jupyter nbconvert --clear-output --inplace {path.relative_to(ROOT)})"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path: Path, tmp_path: Path):
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        startup_timeout=KERNEL_STARTUP_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    try:
        client.execute()
    except CellExecutionError as err:
        pytest.fail(f"{path.name}: a cell failed\n{err}", pytrace=False)
