"""The worked notebooks of examples/notebooks: each runs top to bottom (its own checks pass), and the
files in the repository carry no outputs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples" / "notebooks").glob("*.ipynb"))
STRIP = ROOT / "scripts" / "strip_notebook_outputs.py"
CELL_TIMEOUT = 600  # s: a guard against a hung kernel, not a speed check (benchmarks/notebooks.py times them)


def test_the_four_notebooks_are_there():
    assert [p.name for p in NOTEBOOKS] == [
        "01_paper_straight_line.ipynb",
        "02_your_rig_to_lqr.ipynb",
        "03_identification.ipynb",
        "04_sweep_on_dask.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_notebooks_have_no_outputs(path):
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code
    assert all(cell.outputs == [] and cell.execution_count is None for cell in code)


def strip(text: str) -> str:
    """The notebook text through scripts/strip_notebook_outputs.py as the git filter runs it (stdin -> stdout)."""
    done = subprocess.run([sys.executable, str(STRIP)], input=text, capture_output=True, text=True, check=True)
    return done.stdout


def test_the_strip_script_clears_outputs_and_run_metadata_and_keeps_a_clean_notebook_as_it_is():
    nbformat = pytest.importorskip("nbformat")
    path = NOTEBOOKS[0]
    text = path.read_text()
    assert strip(text) == text
    nb = nbformat.reads(text, as_version=4)
    cell = next(c for c in nb.cells if c.cell_type == "code")
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text="2 links\n")]
    cell.execution_count = 3
    cell.metadata["execution"] = {"iopub.status.busy": "2026-12-23T23:00:00Z"}
    nb.metadata["language_info"] = {"name": "python", "version": "3.11.2", "mimetype": "text/x-python"}
    assert strip(nbformat.writes(nb)) == text


def run_notebook(path: Path, cwd: Path):
    """Execute ``path`` top to bottom with the working directory ``cwd``; the executed notebook."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom(path, tmp_path):
    nb = run_notebook(path, tmp_path)
    errors = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs if o.output_type == "error"]
    assert not errors
    assert (tmp_path / "out").is_dir()  # what it wrote stays in its working directory
    nbformat = pytest.importorskip("nbformat")
    assert any(cell.get("outputs") for cell in nb.cells if cell.cell_type == "code")
    assert strip(nbformat.writes(nb)) == path.read_text()  # run, then stripped: the committed file again
