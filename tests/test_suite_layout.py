"""The suite collects from any folder: its folders are packages, so none shadows ``synthesis``.

Before ``tests/__init__.py`` and ``tests/synthesis/__init__.py`` existed, pytest's default
``prepend`` import mode put ``tests/`` on ``sys.path`` and ``import synthesis`` found the test
folder ``tests/synthesis`` (a namespace package) before an editable install's finder, so
``cd /tmp && python -m pytest /abs/path/tests`` failed to collect.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"

# The child process sees the packages only through a meta-path finder placed after the path
# finder, as setuptools' editable install (``pip install -e .``) does, whatever way this run found
# them (PYTHONPATH, an editable install of another checkout, ...).
_CHILD = """
import importlib.abc, importlib.machinery, importlib.util, os, sys
root, paths, args = sys.argv[1], sys.argv[2].split(os.pathsep), sys.argv[3:]
sys.path[:] = [""] + paths


class Editable(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name not in ("symplatoon", "synthesis"):
            return None
        return importlib.util.spec_from_file_location(
            name, f"{root}/{name}/__init__.py", submodule_search_locations=[f"{root}/{name}"])


sys.meta_path.insert(sys.meta_path.index(importlib.machinery.PathFinder) + 1, Editable())
import pytest
sys.exit(pytest.main(args))
"""


def _foreign_paths() -> list[str]:
    """``sys.path`` without the entries through which this run imports symplatoon or synthesis."""
    return [p for p in sys.path if p and not any((Path(p) / name).is_dir() for name in ("symplatoon", "synthesis"))]


def test_every_folder_of_tests_is_a_package():
    folders = {path.parent for path in TESTS.rglob("*.py") if "__pycache__" not in path.parts}
    assert folders >= {TESTS, TESTS / "synthesis"}
    assert sorted(str(f.relative_to(ROOT)) for f in folders if not (f / "__init__.py").is_file()) == []


@pytest.mark.slow
def test_tests_collect_from_another_folder_with_an_editable_install(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTEST_ADDOPTS")}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    args = [str(TESTS / "synthesis" / "test_plant.py"), "--collect-only", "-q",
            "-p", "no:cacheprovider"]
    done = subprocess.run([sys.executable, "-S", "-c", _CHILD, str(ROOT), os.pathsep.join(_foreign_paths()), *args],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "tests/synthesis/test_plant.py::" in done.stdout
