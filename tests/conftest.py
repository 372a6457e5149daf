"""Shared fixtures: the paper's linearization and setup, and the ``reproduce`` pipeline, built once per session.

Tests that take seconds of CPU (measured with the suite on 2 cores) are marked ``slow`` (the marker is declared in
pyproject.toml): the ``reproduce`` pipeline, the notebooks, the IPOPT/SLSQP gain searches, the
process-pool and dask sweeps, the CLI simulation pipelines, the entry-point subprocesses, and the
fine-step convergence and cross-backend runs of the simulator. They run in
the default ``python -m pytest -n auto --dist loadgroup``, and ``-m "not slow"`` leaves them out
for a quick loop. Doctests cannot carry a decorator, so the slow ones are marked here
(``SLOW_DOCTESTS``).

Under pytest-xdist a session fixture is built once per worker that needs it: the tests that share
the ``reproduce`` run are put into one ``xdist_group`` so that ``--dist loadgroup`` runs them on
one worker and the pipeline runs once (without ``--dist loadgroup``, or without xdist, the group
is ignored).
"""

from __future__ import annotations

import os

# One BLAS thread for the suite (before numpy is first imported, here through matplotlib): the
# analyses solve many small systems, where OpenBLAS's threads only contend for the 2 cores of
# the CI machine. Measured (default threads -> 1 thread): tests/test_delays.py 12-24 s -> 9 s,
# tests/test_hetero_delays.py 17-21 s -> 14 s. A setting of the test run only: the package
# never sets it, and a user's environment wins (setdefault).
for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # not OMP_*: numba keeps its threads
    os.environ.setdefault(_variable, "1")

import io
import linecache
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

from symplatoon import TrafficSetup, ovm  # noqa: E402

_checkcache = linecache.checkcache


def _checkcache_tolerant(filename: str | None = None) -> None:
    """``linecache.checkcache``, passing again when an entry vanishes mid-pass.

    sympy's ``lambdify`` puts each generated function's source into ``linecache`` and a weakref finalizer removes it
    when the function is collected (sympy/sympy#27223); ``checkcache``, which doctest's debugger reset calls before
    every doctest, lists the keys and then indexes the cache, so a collection in between raises ``KeyError`` on
    Python 3.11 (python/cpython#126775, fixed in 3.12 and 3.13 only). It failed a doctest of a full run once
    (``KeyError: '<lambdifygenerated-756>'``). Finalizers only remove entries, so the passes end.
    """
    while True:
        try:
            return _checkcache(filename)
        except KeyError:
            continue


linecache.checkcache = _checkcache_tolerant


#: doctests (by their item name) that take several seconds: the whole ``reproduce_figures`` pipeline
SLOW_DOCTESTS = frozenset({
    "symplatoon.simulation.reproduce.reproduce_figures",
    "symplatoon.criterion.critical_delay.critical_delay",
    "symplatoon.criterion.delay_charts.CriticalRateChart.advantage_lost_at",
    "symplatoon.design.precomputed.PrecomputedDesign.save",
    "symplatoon.models.base.CarFollowingModel",
    "symplatoon.optimal.plots.plot_aggregate",
    "symplatoon.traffic.plant.assemble",
    "symplatoon.lcc.regions.region_map",
    "symplatoon.simulation._row_law.row_law",
    "symplatoon.criterion.spectra.subsystem_model",
    "symplatoon.criterion.splits.SplitStudy",
    "symplatoon.criterion.splits.plot_splits",
    "symplatoon.criterion.splits.split_study",
    "symplatoon.criterion.stability.StringStabilityAnalysis.critical_band",
    "symplatoon.criterion.stability.critical_penetration",
    "symplatoon.simulation.sweep.run_sweep",
    "symplatoon.simulation.ring.RingSimulator",
})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if isinstance(item, pytest.DoctestItem) and item.name in SLOW_DOCTESTS:
            item.add_marker(pytest.mark.slow)
        if "reproduction" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("reproduce"))


@pytest.fixture(scope="session")
def paper_lin():
    """OVM at v* = 15 m/s with Table I parameters."""
    return ovm().linearize(15.0)


@pytest.fixture(scope="session")
def paper_setup():
    """The paper's setup (Table I, v* = 15 m/s, N = 1000, LQR with Q = I, R = 1)."""
    return TrafficSetup()


@dataclass(frozen=True)
class FiguresCall:
    """One call of ``reproduce_figures``: what it returned and what its folder held around it."""

    names: tuple[str, ...]  #: names of the returned paths, in order
    sizes: dict[str, int]  #: size in bytes of each returned file when the call returned
    before: frozenset[str]  #: names in the folder just before the call
    after: frozenset[str]  #: names in the folder just after it
    fig4_text: str  #: content of the written fig4.txt


@dataclass(frozen=True)
class Reproduction:
    """``symplatoon reproduce --out <parent>/results``: exit status, printed text and files."""

    code: int
    out: str
    err: str
    parent: Path  #: the folder that holds ``out_dir`` (and would hold a leftover staging folder)
    out_dir: Path
    figures_calls: tuple[FiguresCall, ...]  #: every ``reproduce_figures`` call made by the command


@pytest.fixture(scope="session")
def reproduction(tmp_path_factory):
    """The whole ``reproduce`` command (Fig. 2, the critical table, Fig. 3 and Fig. 4), run once.

    It is the slowest pipeline of the suite, so the CLI test and the ``reproduce_figures`` test
    share this one run; ``reproduce_figures`` is observed (not replaced) to record its result.
    """
    import symplatoon.simulation as simulation

    real = simulation.reproduce_figures
    calls: list[FiguresCall] = []

    def observed(out_dir, *args, **kwargs):
        folder = Path(out_dir)
        before = frozenset(p.name for p in folder.iterdir()) if folder.is_dir() else frozenset()
        paths = real(out_dir, *args, **kwargs)
        calls.append(FiguresCall(names=tuple(p.name for p in paths), sizes={p.name: p.stat().st_size for p in paths},
                                 before=before, after=frozenset(p.name for p in folder.iterdir()),
                                 fig4_text=(folder / "fig4.txt").read_text(encoding="utf-8")))
        return paths

    from symplatoon.cli import main

    parent = tmp_path_factory.mktemp("reproduce")
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch, redirect_stdout(out), redirect_stderr(err):
        patch.setattr(simulation, "reproduce_figures", observed)
        code = main(["reproduce", "--out", str(parent / "results")])
    return Reproduction(code=code, out=out.getvalue(), err=err.getvalue(), parent=parent,
                        out_dir=parent / "results", figures_calls=tuple(calls))
