"""Benchmark: the criterion's kernels in one run (issue 24), with the machine's load average.

- **Fig. 2 analysis** (3 values of M x 3 topologies x 9 rates, 2000 frequencies, LQR included):
  symplatoon (peak refinement included, and grid peaks only) against the fair python-control
  route of ``bench_fig2.py`` (each sub-system's ``control.lqr`` and ``control.frequency_response``
  once, reused), best of ``--repeat``, the routes taking turns; every call on a fresh setup.
- **critical_penetration of MSL(50) and MPF(50)** in-process, a fresh :class:`TrafficSetup` per
  call (its linearization included), against the kernels they replace, run on the same setup
  type: every sub-system's response by the Hessenberg sweep (``method="hessenberg"``) and every
  gain by the QZ Riccati solve of each plant alone (no family). Both must give the same critical
  rate, grid critical rate and peak (asserted; this is not a test).
- **CLI wall time** of ``python -m symplatoon critical --topology MSL --mps 4`` (a subprocess,
  best of ``--repeat``, run the way a user does: ``.pyc`` files written, i.e. with
  ``PYTHONDONTWRITEBYTECODE`` unset, after one untimed run), against ``python -m symplatoon --help``
  (the start-up alone); then, in a fresh interpreter, the time of ``import symplatoon.cli``, of the
  command itself (``main``: its imports, models and analysis) and whether it imported sympy.

Run: ``python benchmarks/bench_kernels.py [--repeat 3]``. ``--smoke`` (tests/test_benchmarks.py):
Fig. 2 at M = 4 for p = 0.3 and 0.6, MSL(8) and MPF(8), the CLI, once each. Timings are not
asserted anywhere.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

from bench_fig2 import (
    MPS,
    RATES,
    check_agreement,
    fair_control_route,
    interleaved_best_of,
    symplatoon_route,
)

from symplatoon import (
    StringStabilityAnalysis,
    Topology,
    TrafficSetup,
    critical_penetration,
)
from symplatoon.criterion.spectra import SubsystemSpectra, subsystem_model
from symplatoon.design.lqr import LQRDesign
from symplatoon.linear.state_space import StateSpaceResponse

ROOT = Path(__file__).resolve().parent.parent
CLI = ("critical", "--topology", "MSL", "--mps", "4")


class HessenbergRoute:
    """A sub-system model answering through the Hessenberg sweep (or the dense solve with delays) only."""

    def __init__(self, model) -> None:
        self.model = model
        self.spectral_abscissa = model.spectral_abscissa
        self.low_frequency_coefficient = model.low_frequency_coefficient
        self.method = "hessenberg" if isinstance(model, StateSpaceResponse) else "solve"

    def frequency_response(self, omega):
        return self.model.frequency_response(omega, method=self.method)


def qz_alone(plant):
    """The LQR design by the QZ Riccati solve of this plant alone (no ``family``: no warm start, no reuse)."""
    return LQRDesign()(plant)


def previous_kernels(topology: Topology):
    """The critical rate through the Hessenberg sweep and per-plant QZ designs, on a fresh setup."""
    setup = TrafficSetup(design=qz_alone)
    keys = topology.subsystems()
    spectra = SubsystemSpectra(setup, keys, models={k: HessenbergRoute(subsystem_model(setup, k)) for k in keys})
    return StringStabilityAnalysis(topology, setup, spectra=spectra).critical_penetration()


def best_of(repeat: int, func) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return min(times), result


def user_environment() -> dict[str, str]:
    """This environment with this checkout first on the path and ``PYTHONDONTWRITEBYTECODE`` unset
    (an installed package has its ``.pyc`` files; without them every run recompiles the modules)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def cli_seconds(repeat: int, *args: str) -> float:
    """Best wall time of ``python -m symplatoon ARGS`` (this checkout first on the path), after one untimed run."""
    env, times = user_environment(), []
    command = [sys.executable, "-m", "symplatoon", *args]
    subprocess.run(command, env=env, cwd=ROOT, check=True, capture_output=True)  # writes the .pyc files
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(command, env=env, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return min(times)


_IN_PROCESS = """
import contextlib, io, sys, time
start = time.perf_counter()
import symplatoon.cli
imported = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    symplatoon.cli.main({args!r})
print(imported - start, time.perf_counter() - imported, "sympy" in sys.modules)
"""


def cli_in_process(repeat: int, *args: str) -> tuple[float, float, bool]:
    """Best ``import symplatoon.cli`` time and best ``main(ARGS)`` time in fresh interpreters, and whether sympy
    was imported."""
    env, runs = user_environment(), []
    for _ in range(repeat):
        done = subprocess.run([sys.executable, "-c", _IN_PROCESS.format(args=list(args))], env=env, cwd=ROOT,
                              check=True, capture_output=True, text=True)
        imported, command, sympy = done.stdout.split()
        runs.append((float(imported), float(command), sympy == "True"))
    return min(r[0] for r in runs), min(r[1] for r in runs), any(r[2] for r in runs)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, once: Fig. 2 at M = 4, MSL(8) and MPF(8)")
    args = parser.parse_args()
    repeat = 1 if args.smoke else args.repeat
    sizes, rates = ((4,), (0.3, 0.6)) if args.smoke else (MPS, RATES)
    mps = 8 if args.smoke else 50
    print(f"load average at the start: {load()}")

    times, routes = interleaved_best_of(repeat, {
        "symplatoon": partial(symplatoon_route, sizes=sizes, rates=rates),
        "grid": partial(symplatoon_route, refine=False, sizes=sizes, rates=rates),
        "fair": partial(fair_control_route, sizes=sizes, rates=rates)})
    check_agreement("fair", routes["fair"], routes["grid"], routes["symplatoon"])
    ours, grid, fair = times["symplatoon"], times["grid"], times["fair"]
    print(f"Fig. 2 analysis ({len(sizes)} M x 3 topologies x {len(rates)} rates, LQR included, best of {repeat}):")
    print(f"  symplatoon {ours:7.3f} s, grid peaks only {grid:7.3f} s; python-control, responses reused "
          f"{fair:7.3f} s; ratio {fair / ours:.1f}x (grid peaks only: {fair / grid:.1f}x)")

    TrafficSetup().hdv_linearization  # the models' first build (imports, compiled laws) is not timed
    print(f"critical_penetration in-process, a fresh setup per call (best of {repeat}):")
    for topology in (Topology.msl(mps), Topology.mpf(mps)):
        new, result = best_of(repeat, lambda: critical_penetration(topology, TrafficSetup()))
        old, reference = best_of(1, lambda: previous_kernels(topology))
        assert (result.critical, result.grid_critical) == (reference.critical, reference.grid_critical), (
            result, reference)
        assert abs(result.peak_db_at_critical - reference.peak_db_at_critical) < 1e-9
        print(f"  {topology.name}({mps}) {new:7.3f} s   critical {result.critical:.6f} (grid {result.grid_critical}); "
              f"Hessenberg sweeps and QZ designs {old:7.3f} s, ratio {old / new:.1f}x")

    critical = cli_seconds(repeat, *CLI)
    start_up = cli_seconds(repeat, "--help")
    print(f"CLI wall time (best of {repeat}): symplatoon {' '.join(CLI)} {critical:6.3f} s; "
          f"--help {start_up:6.3f} s; ratio {critical / start_up:.1f}x")
    imports, command, sympy = cli_in_process(repeat, *CLI)
    print(f"  PYTHONDONTWRITEBYTECODE unset; in a fresh interpreter: import symplatoon.cli {imports:6.3f} s, "
          f"main({' '.join(CLI)}) {command:6.3f} s (imports, models, analysis); sympy imported: {'yes' if sympy else 'no'}")
    print(f"load average at the end: {load()}")


if __name__ == "__main__":
    main()
