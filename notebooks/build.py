"""Regenerate the notebooks: every ``NN_name.py`` (jupytext percent script) -> executed ``NN_name.ipynb``.

Usage (from the repository root, with the ``notebooks`` extra installed)::

    python notebooks/build.py              # all notebooks
    python notebooks/build.py 01 04        # only those whose name starts with 01 or 04
    python notebooks/build.py --check      # only check that every .ipynb matches its .py

The ``.py`` file is the reviewed source; the ``.ipynb`` is generated from it, executed in a
fresh kernel (working directory: a temporary folder, so nothing is written next to the
sources) and saved with its outputs so that it renders where people browse the repository.
``tests/test_notebooks.py`` uses the same functions to execute the ``.py`` sources.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import jupytext
import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
#: Seconds a single notebook may take (also the per-cell limit given to nbclient).
NOTEBOOK_TIMEOUT = 120
KERNEL = "python3"


def sources() -> list[Path]:
    """The notebook sources ``NN_name.py`` in this folder, in order."""
    return sorted(HERE.glob("[0-9][0-9]_*.py"))


def load(path: Path) -> nbformat.NotebookNode:
    """A jupytext percent script as an (unexecuted) notebook."""
    notebook = jupytext.read(path, fmt="py:percent")
    notebook.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": KERNEL}
    return notebook


def execute(notebook: nbformat.NotebookNode, cwd: Path, timeout: int = NOTEBOOK_TIMEOUT) -> float:
    """Run every cell in place in a fresh kernel started in ``cwd``; return the wall time in seconds.

    Raises ``nbclient.exceptions.CellExecutionError`` on the first cell that raises, and
    ``TimeoutError`` when the notebook as a whole takes longer than ``timeout``.
    """
    client = NotebookClient(notebook, timeout=timeout, kernel_name=KERNEL, record_timing=False,
                            resources={"metadata": {"path": str(cwd)}})
    start = time.perf_counter()
    client.execute()
    elapsed = time.perf_counter() - start
    if elapsed > timeout:
        raise TimeoutError(f"notebook took {elapsed:.1f} s; the budget is {timeout} s")
    return elapsed


def cell_sources(notebook: nbformat.NotebookNode) -> list[tuple[str, str]]:
    """``(cell_type, source)`` of every cell: what must agree between a .py and its .ipynb."""
    return [(cell.cell_type, cell.source.strip()) for cell in notebook.cells]


def out_of_sync(path: Path) -> str:
    """Why ``path.with_suffix('.ipynb')`` does not match the script ``path``, or ``""``."""
    target = path.with_suffix(".ipynb")
    if not target.exists():
        return f"{target.name} is missing"
    if cell_sources(nbformat.read(target, as_version=4)) != cell_sources(load(path)):
        return f"{target.name} differs from {path.name}"
    return ""


def build(path: Path) -> float:
    """Execute the script ``path`` and write ``path.with_suffix('.ipynb')`` with outputs."""
    notebook = load(path)
    with tempfile.TemporaryDirectory() as cwd:
        elapsed = execute(notebook, Path(cwd))
    nbformat.write(notebook, path.with_suffix(".ipynb"))
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("prefixes", nargs="*", help="only notebooks whose name starts with one of these")
    parser.add_argument("--check", action="store_true", help="only check that each .ipynb matches its .py")
    args = parser.parse_args(argv)
    chosen = [p for p in sources() if not args.prefixes or any(p.name.startswith(x) for x in args.prefixes)]
    if not chosen:
        print("no notebook matches", args.prefixes, file=sys.stderr)
        return 2
    failures = 0
    for path in chosen:
        if args.check:
            problem = out_of_sync(path)
            failures += bool(problem)
            print(f"{path.name}: {problem or 'in sync'}")
        else:
            print(f"{path.name}: executed in {build(path):.1f} s -> {path.with_suffix('.ipynb').name}", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
