"""The notebooks in notebooks/ run top to bottom without error, in their fast mode (nbclient).

Each notebook asserts on what it computes, so an error here is either a broken cell or a failed
physical check. Fast mode (`JAXSPREAD_FAST=1`) uses coarse grids, short runs and few samples;
the kernel is the venv's own `python3`, working in a temporary folder. The notebooks are kept in
the repository without outputs, which is checked too (the only notebook check in the fast suite:
running them is `slow`).
"""

import pathlib
import time

import ipykernel  # noqa: F401  (the kernel; part of the test extras, so never skipped silently)
import nbclient
import nbformat
import pytest

NOTEBOOK_DIR = pathlib.Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
# A guard against hangs, not a speed test (speed is measured in benchmarks/): a fit cell compiles
# the batched simulator several times (minutes on 2 cores).
CELL_TIMEOUT_S = 900


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 1, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and (c.outputs or c.execution_count)]
    assert not dirty, f"{path.name}: cells {dirty} hold outputs (strip them before committing)"


# Even in fast mode each notebook compiles several simulators, gradients or fits (1.5 to over
# 10 minutes on 2 cores): long validation runs (`pytest -m slow`).
@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_fast_mode(path, tmp_path, monkeypatch):
    # The kernel inherits this process's environment, with the session's XLA cache (conftest.py).
    monkeypatch.setenv("JAXSPREAD_FAST", "1")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError (with the cell and traceback) on any error
    elapsed = time.perf_counter() - start
    print(f"{path.name}: {elapsed:.1f} s")
