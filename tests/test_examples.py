"""Every script of ``examples/`` runs at its tiny size (``--smoke``) and prints its table, so none can rot.

Each script found in ``examples/`` runs as ``__main__`` in this process (``runpy``, a temporary folder
as the working directory) and must exit with status 0, print the
lines of :data:`EXPECTED` and write its files under the working directory. A new script is collected
by the glob and fails until it has a ``--smoke`` flag and an entry here.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import runpy
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "examples").glob("*.py"))


@dataclass(frozen=True)
class Expected:
    """What a script's smoke run prints (regular expressions, one line each) and writes (paths in its cwd)."""

    stdout: tuple[str, ...] = ()
    stderr: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    check: Callable[[subprocess.CompletedProcess, Path], None] | None = None  #: more checks: the run, its cwd


def _one_optimized_row(done: subprocess.CompletedProcess, cwd: Path) -> None:
    """The smoke table holds the one row it optimized (not the repository's), better than its LQR start."""
    rows = json.loads((cwd / "optimal_rates" / "mpf_slsqp.json").read_text(encoding="utf-8"))["rows"]
    assert [(row["topology"], row["mps"], row["solver"]) for row in rows] == [("MPF", 2, "slsqp")]
    assert rows[0]["best_critical_penetration"] < rows[0]["lqr_critical_penetration"]


EXPECTED = {
    "compare_controllers.py": Expected(
        stdout=(r"M = 2",
                r"  design +topology +\|\|G_M\|\|inf +peak w +effort H2 +critical p +seconds",
                r"  LQR +MPF \(M = 2\) +1\.000000 +0\.0000 +0\.4870 +0\.3660 +\d+\.\d\d",
                r"  Hinf +MSL \(M = 2\) +1\.000000 +0\.0000 +1\.5236 +0\.4612 +\d+\.\d\d",
                r"wrote results/compare_controllers\.png"),
        files=("results/compare_controllers.png",)),
    "delay_aware_design.py": Expected(
        stdout=(r"\| tau \(s\) \| MPF 4 LQR \| MPF 4 delay-LQR \| MSL 4 LQR \| MSL 4 delay-LQR \|",
                r"\| 0 \| 0\.3427 \| 0\.3427 \| 0\.2254 \| 0\.2254 \|",
                r"\| 1 \| 1 \| no gain \| 1 \| 1 \|",
                r"LQR chart: \d+\.\d s; delay-aware \(designs included\): \d+\.\d s")),
    "effort_bound.py": Expected(
        stdout=(r"\| HDV delay \| p \| design \| worst case \| accel\. gain \(over the set\) \| SD \| smallest gap \| collisions \|",
                r"\| 0 s \| 0\.5 \| LQR \| 0\.3680 \| 0\.92 \(0\.92\) \| \d+\.\d\d \| \d+\.\d\d m \| 0/2 \|",
                r"\| 0 s \| 0\.5 \| A <= 1 \| 0\.0\d+ \| (0\.\d\d|1\.00) \((0\.\d\d|1\.00)\) \| \d+\.\d\d \| \d+\.\d\d m \| 0/2 \|"),
        files=("optimal_rates/effort.csv",)),
    "optimal_rates.py": Expected(
        stderr=(r"MPF \(M = 2\) from lqr: 0\.\d+ -> 0\.0\d+ \(\d+\.\d s, \d+ solves\)",
                r"MPF \(M = 2\) from hinf: 0\.\d+ -> 0\.0\d+ \(\d+\.\d s, \d+ solves\)"),
        files=("optimal_rates/mpf_slsqp.json", "figures/optimal_rates.png"), check=_one_optimized_row),
    "practical_rates.py": Expected(
        stdout=(r"topology,ahead,behind,cav_law,mps,max_time_gap,set,.*",
                r"MPF,1,0,replace,2,2\.0,nominal,0\.0,,0\.0\d+,0\.0\d+,.*"),
        files=("optimal_rates/practical.csv", "gains/practical/mpf2_h2_nominal.json")),
}


def run_smoke(script: Path, cwd: Path) -> subprocess.CompletedProcess:
    """``python SCRIPT --smoke`` in ``cwd``, run in this process (``runpy``); stdout and stderr captured.

    In-process, the scripts share this interpreter's imports and numba's compiled kernels: a
    subprocess per script paid 2-5 s of start-up each. The script runs as ``__main__`` with
    ``sys.argv`` and ``sys.path[0]`` set as ``python SCRIPT --smoke`` would; an exit status comes from ``SystemExit``.
    """
    out, err = io.StringIO(), io.StringIO()
    argv, path, folder = sys.argv[:], sys.path[:], os.getcwd()
    code = 0
    try:
        sys.argv = [str(script), "--smoke"]
        sys.path.insert(0, str(script.parent))  # as ``python SCRIPT`` does: its folder's modules import
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                runpy.run_path(str(script), run_name="__main__")
            except SystemExit as stop:
                code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    finally:
        sys.argv, sys.path[:] = argv, path
        os.chdir(folder)
        import matplotlib.pyplot as plt

        plt.close("all")
    return subprocess.CompletedProcess([sys.executable, str(script), "--smoke"], code, out.getvalue(), err.getvalue())


def check_run(done: subprocess.CompletedProcess, expected: Expected, cwd: Path) -> None:
    """Exit status 0, every expected line (a full-line match) printed, every expected file written."""
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for stream, patterns in (("stdout", expected.stdout), ("stderr", expected.stderr)):
        text = getattr(done, stream)
        missing = [p for p in patterns if not re.search(rf"^{p}$", text, flags=re.M)]
        assert not missing, f"not in {stream}: {missing}\n{text[-3000:]}"
    empty = [name for name in expected.files if not (cwd / name).is_file() or (cwd / name).stat().st_size == 0]
    assert not empty, f"not written under the working directory: {empty}"
    if expected.check is not None:
        expected.check(done, cwd)


def test_every_entry_names_an_example():
    assert {path.name for path in SCRIPTS} >= set(EXPECTED)


@pytest.mark.slow  # each a process importing the whole stack: 3-10 s
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: path.name)
def test_example_runs_at_its_smoke_size(script, tmp_path):
    assert "--smoke" in script.read_text(encoding="utf-8"), f"{script.name} has no --smoke flag"
    assert script.name in EXPECTED, f"add the lines {script.name} prints with --smoke to EXPECTED"
    check_run(run_smoke(script, tmp_path), EXPECTED[script.name], tmp_path)


@pytest.mark.parametrize("unbounded", [False, True], ids=["bounded", "unbounded"])
def test_the_practical_tables_in_the_docs_are_the_csv(unbounded):
    """docs/optimal.md holds ``practical_rates.py --markdown`` (the table and its progress line) and the table of the
    rows made before the effort bound as the CSVs give them today: a row added without the docs fails here."""
    script = runpy.run_path(str(ROOT / "examples" / "practical_rates.py"))
    table = script["markdown"](ROOT / "docs", unbounded)
    assert table.count("\n| ") > 20  # a table, not an empty string
    assert table in (ROOT / "docs" / "optimal.md").read_text(encoding="utf-8")
