"""The derivation notebooks: each jupytext source executes without error, and each .ipynb matches it.

The reviewed source of a notebook is ``notebooks/NN_name.py`` (jupytext percent format); the
committed ``NN_name.ipynb`` is generated from it by ``python notebooks/build.py``, which executes it
in a Jupyter kernel. The tests run each ``.py`` source cell by cell in one namespace of this
process (as a kernel would, ``display`` included; matplotlib's settings restored afterwards), with
a temporary folder as the working directory, so nothing is written into the repository: the
notebooks share this interpreter's imports and numba's kernels, where a fresh kernel per notebook
paid 3-7 s of start-up each. The kernel route of the build is checked on a broken notebook.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
from pathlib import Path

import nbformat
import pytest
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def _load_build():
    spec = importlib.util.spec_from_file_location("notebooks_build", NOTEBOOKS / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build = _load_build()
SOURCES = build.sources()


def test_notebooks_exist():
    assert [p.name[:3] for p in SOURCES] == ["01_", "02_", "03_", "04_", "05_", "06_", "07_", "08_", "09_", "10_", "11_", "12_", "13_"]


@pytest.mark.slow
@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_executes(source, tmp_path):
    import matplotlib
    import matplotlib.pyplot as plt
    from IPython.display import display

    notebook = build.load(source)
    namespace = {"__name__": "__main__", "display": display}
    folder = os.getcwd()
    os.chdir(tmp_path)
    try:
        with matplotlib.rc_context(), contextlib.redirect_stdout(io.StringIO()):
            for index, cell in enumerate(notebook.cells):
                if cell.cell_type == "code":  # ``%matplotlib inline`` is the kernel's; here the backend is Agg
                    code = "\n".join(line for line in cell.source.splitlines() if line.strip() != "%matplotlib inline")
                    exec(compile(code, f"{source.name}, code cell {index}", "exec"), namespace)  # noqa: S102
    finally:
        os.chdir(folder)
        plt.close("all")
    assert list(tmp_path.iterdir()) == [], "a notebook should not write files"


@pytest.mark.parametrize("source", SOURCES, ids=[p.stem for p in SOURCES])
def test_committed_notebook_matches_source(source):
    assert build.out_of_sync(source) == "", "run `python notebooks/build.py` to regenerate"
    committed = nbformat.read(source.with_suffix(".ipynb"), as_version=4)
    code = [cell for cell in committed.cells if cell.cell_type == "code"]
    assert all(cell.execution_count is not None for cell in code), "the .ipynb must be saved executed"
    assert not any(out.output_type == "error" for cell in code for out in cell.outputs)


@pytest.mark.slow
def test_broken_cell_fails_the_runner(tmp_path):
    source = tmp_path / "99_broken.py"
    source.write_text("# %% [markdown]\n# A notebook with a failing cell.\n\n"
                      "# %%\nx = 1\n\n# %%\nraise RuntimeError('deliberately broken cell')\n\n# %%\ny = 2\n")
    notebook = build.load(source)
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with pytest.raises(CellExecutionError, match="deliberately broken cell"):
        build.execute(notebook, run_dir)
    assert "y = 2" in notebook.cells[-1].source and not notebook.cells[-1].get("outputs")


def test_out_of_sync_is_detected(tmp_path):
    source = tmp_path / "98_pair.py"
    source.write_text("# %%\nx = 1\n")
    assert "missing" in build.out_of_sync(source)
    stale = build.load(source)
    stale.cells[0].source = "x = 2"
    nbformat.write(stale, source.with_suffix(".ipynb"))
    assert "differs" in build.out_of_sync(source)
    nbformat.write(build.load(source), source.with_suffix(".ipynb"))
    assert build.out_of_sync(source) == ""
