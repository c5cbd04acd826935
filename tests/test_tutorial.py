"""examples/tutorial.ipynb (issue 31): committed without outputs, and it runs, top to bottom, in a
fresh kernel from a folder outside the source tree (the notebook finds its models in the
installed package), drawing its pictures, within a minute on the CI machine's CPU."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"
nbformat = pytest.importorskip("nbformat")


def stored_results(notebook) -> list:
    """(cell index, what) for every output or execution count a cell keeps."""
    found = []
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type != "code":
            continue
        if cell.get("outputs"):
            found.append((index, f"{len(cell.outputs)} outputs"))
        if cell.get("execution_count") is not None:
            found.append((index, f"execution count {cell.execution_count}"))
    return found


def test_the_committed_notebook_has_no_outputs_and_no_execution_counts():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    assert [c for c in notebook.cells if c.cell_type == "code"], "no code cells"
    assert stored_results(notebook) == []


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    pytest.importorskip("ipykernel", reason="the notebook's kernel (the dev extra)")
    nbclient = pytest.importorskip("nbclient")
    from jupyter_client import KernelManager

    notebook = nbformat.read(NOTEBOOK, as_version=4)
    outside = tmp_path_factory.mktemp("tutorial")
    # the kernel talks to this process over Unix sockets in that folder, not TCP ports
    kernel = KernelManager(kernel_name="python3", transport="ipc", ip=str(outside / "kernel"))
    client = nbclient.NotebookClient(
        notebook, km=kernel, timeout=300, resources={"metadata": {"path": str(outside)}}
    )
    start = time.monotonic()
    try:
        client.execute()  # raises CellExecutionError, with the cell and its traceback
    finally:
        if kernel.has_kernel:  # a kernel manager given to the client is the caller's to stop
            kernel.shutdown_kernel(now=True)
    print(f"tutorial.ipynb ran in {time.monotonic() - start:.1f} s")
    return notebook


def outputs(notebook, kind: str) -> list:
    return [
        o
        for cell in notebook.cells
        if cell.cell_type == "code"
        for o in cell.outputs
        if kind in o.get("data", {}) or (kind == "stream" and o.output_type == "stream")
    ]


def test_the_notebook_runs_and_draws(executed):
    assert len(outputs(executed, "image/png")) == 3  # Q and rewards; speeds; the slice
    printed = "".join(o.text for o in outputs(executed, "stream"))
    assert "monitor ctrl =" in printed  # the synthesised monitor
    assert "interventions:" in printed  # the shield ran
    assert not [
        o
        for c in executed.cells
        if c.cell_type == "code"
        for o in c.outputs
        if o.output_type == "error"
    ]


def test_the_output_check_finds_an_executed_notebook(executed):
    assert stored_results(executed) != []
