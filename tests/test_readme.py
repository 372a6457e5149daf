"""The README's Python examples run as written, and its quick-start commands match .ci/run."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```python\n(.*?)```", README, flags=re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_python_blocks_run(index, capsys):
    exec(compile(BLOCKS[index], f"README block {index}", "exec"), {"__name__": "readme"})


def test_there_are_examples():
    assert len(BLOCKS) >= 2


def test_quick_start_test_command_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    command = re.search(r'pip install -e "\.\[test\]" && (python -m pytest[^\n`]*)\n', README).group(1)
    assert 'pip install --quiet -e ".[test]"' in ci and ci.rstrip().splitlines()[-1] == command
    assert "symplatoon reproduce" in README.split("## Quick start", 1)[1].split("##", 1)[0]
