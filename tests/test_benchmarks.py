"""Every script of ``benchmarks/`` runs at its tiny size (``--smoke``) and prints its ratio lines, so none can rot.

The same runner as ``tests/test_examples.py``: each script found in ``benchmarks/`` runs as
``__main__`` in this process, in a temporary folder and must exit with status 0 and print the lines of
:data:`EXPECTED`: its comparison against the peer route with the ratio. Timings are matched as
numbers of any value, never asserted. A new script is collected by the glob and fails until it has
a ``--smoke`` flag and an entry here.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from .test_examples import ROOT, Expected, check_run, run_smoke

SCRIPTS = sorted((ROOT / "benchmarks").glob("bench_*.py"))
T = r"\d+\.\d+"  #: a time or a ratio, of any value

def _backends_agree(done: subprocess.CompletedProcess, cwd: Path) -> None:
    """The numba and the numpy engine print the same SD and MAD (to the printed digits)."""
    figures = re.findall(r"^(numba|numpy) MPF \(M = 4\) +(.*); ", done.stdout, flags=re.M)
    assert [backend for backend, _ in figures] == ["numba", "numpy"] and figures[0][1] == figures[1][1], figures


def _ring_routes_agree(done: subprocess.CompletedProcess, cwd: Path) -> None:
    """The closed form and numpy's dense eig print the same abscissa and verdict, their eigenvalues 1e-10 apart."""
    routes = re.findall(r"^  (?:closed form, mode by mode|numpy dense eig, reduced ring) +\S+ s   spectral abscissa "
                        r"(\S+) 1/s, (\w+)", done.stdout, flags=re.M)
    assert len(routes) == 2 and routes[0][1] == routes[1][1], routes
    assert abs(float(routes[0][0]) - float(routes[1][0])) < 1e-10, routes
    distance = re.search(r"largest distance closed form - dense: (\S+) ", done.stdout)
    assert distance and float(distance.group(1)) < 1e-10, distance


ABSCISSA = r"[+-]\d\.\d{6}e[+-]\d\d"  #: a spectral abscissa, of any value
VERDICT = r"(?:asymptotically stable|unstable|marginal)"

EXPECTED = {
    "bench_delays.py": Expected(stdout=(
        r"Fig\. 2 analysis: 1 M x 3 topologies x 2 rates, 2000 frequencies, LQR and peak refinement included "
        r"\(best of 1\)",
        rf"  delay-free +{T} s",
        rf"  delays tau = 0\.6 s, sigma = 0\.2 s +{T} s   ratio +{T}x",
        r"  first stable rate on the 10 % grid, delay-free: CACC M=4 60%, MPF M=4 60%, MSL M=4 30%",
        r"  first stable rate on the 10 % grid, delayed: CACC M=4 none, MPF M=4 60%, MSL M=4 none")),
    "bench_fig2.py": Expected(stdout=(
        r"Fig\. 2 analysis: 1 M x 3 topologies x 2 rates, 2000 frequencies, LQR included \(best of 1\)",
        rf"  symplatoon +{T} s   \(peak refinement included\)",
        rf"  python-control, responses reused +{T} s   ratio +{T}x \(grid peaks only: {T}x\)",
        rf"  python-control, rebuilt per point +{T} s   ratio +{T}x \(grid peaks only: {T}x\)",
        r"  grid peaks, largest relative difference to symplatoon: fair \S+, naive \S+",
        r"  verdicts agree at all 6 points; first stable rate on the 10 % grid: CACC M=4 60%, MPF M=4 60%, "
        r"MSL M=4 30%")),
    "bench_hetero.py": Expected(stdout=(
        r"MSL M = 4, 2 drivers per HDV seat, 9 rates \(best of 1\):",
        rf"  expected criterion +{T} s  \({T} x homogeneous\)",
        rf"  peer loop of analyses +{T} s  \(expected is {T} x faster\)",
        rf"  linearization: vectorized {T} s, with_parameters loop {T} s \(\d+ x\)",
        r"MSL M = 4, soc-ucsd box around s_max = 35, 4 samples \(best of 1\):",
        r"  tau = 0\.3 s, \d+ nodes and samples:",
        rf"    critical search +{T} s",
        rf"    responses, refine   batched {T} s, per-node loop {T} s \({T} x\)")),
    "bench_kernels.py": Expected(stdout=(
        rf"load average at the start: {T} {T} {T} on \d+ cores",
        r"Fig\. 2 analysis \(1 M x 3 topologies x 2 rates, LQR included, best of 1\):",
        rf"  symplatoon +{T} s, grid peaks only +{T} s; python-control, responses reused +{T} s; ratio {T}x "
        rf"\(grid peaks only: {T}x\)",
        r"critical_penetration in-process, a fresh setup per call \(best of 1\):",
        *(rf"  {name}\(8\) +{T} s   critical 0\.\d{{6}} \(grid 0\.\d\); Hessenberg sweeps and QZ designs +{T} s, "
          rf"ratio {T}x" for name in ("MSL", "MPF")),
        rf"CLI wall time \(best of 1\): symplatoon critical --topology MSL --mps 4 +{T} s; --help +{T} s; ratio {T}x",
        rf"load average at the end: {T} {T} {T} on \d+ cores")),
    "bench_lmi.py": Expected(stdout=(
        r"topology +m +n +Hinf LMI +Hinf Ric +LMI/Ric +Hinf SCS +H2 LMI +H2 Ric +LMI/Ric",
        *(rf"{name} +{m} +{2 * m} +{T}s +{T}s +\d+ +(?:{T}|nan)s +{T}s +{T}s +\d+"
          for name in ("MPF", "MSL") for m in (2, 3)))),
    "bench_optimize.py": Expected(stdout=(
        *(rf"MSL \(M = 2\), {solver}: optimize_gains {T} s, \d+ solves, critical 0\.3680 \(LQR\) -> 0\.0\d+ "
          r"\(searches \[0\.0\d+\]\)" for solver in ("IPOPT", "SLSQP")),
        rf"  whole search, time ratio SLSQP / IPOPT: {T}",
        rf"    SLSQP, finite differences +{T} s  t = [+-]{T}  \(.*\)",
        rf"  ratio SLSQP exact / IPOPT: {T}; SLSQP \+ finite differences / IPOPT: {T}")),
    "bench_region.py": Expected(stdout=(
        *(rf"vary {vary}: symplatoon map of 1681 points in {T} s \(.*\)" for vary in (-2, 1)),
        rf"  fminbound: {T} ms per point on 200 random points -> \d+ s for the grid; ratio \d+x",
        r"  verdicts differ at \d+ of 200 points:?",
        rf"vary 1, delays: tau = 0 in {T} s \(.*\)",
        rf"  tau = 0\.2 s in {T} s, ratio {T}x \(.*\)")),
    "bench_ring_design.py": Expected(stdout=(
        r"ring H2 designs: OVM alpha 0\.6, beta 0\.9, s\* = 20 m, two CAVs N/2 apart, weights \(0\.01, 0\.05, 0\.1\), "
        r"BLAS threads 1",
        r" +N +states +Schur s +scipy QZ s +QZ/Schur +design s +objective",
        rf" +20 +39 +{T} +{T} +{T}x +{T} +\S+",
        rf"SDP N = 8 \((?:SCS|CLARABEL)\) {T} s, reduced Riccati {T} s, ratio \d+x; SDP optimum 0\.434760 "
        r"\(mixed-traffic 0\.434760\), relative lift over the Riccati optimum \S+")),
    "bench_ring_spectrum.py": Expected(stdout=(
        r"ring of N = 20 identical IDM drivers \(Flow's density, s\* = 5\.4545 m\), best of 1:",
        rf"  closed form, mode by mode +{T} s   spectral abscissa {ABSCISSA} 1/s, {VERDICT}",
        rf"  numpy dense eig, reduced ring +{T} s   spectral abscissa {ABSCISSA} 1/s, {VERDICT}   ratio {T}x",
        rf"  largest distance closed form - dense: \S+ \(39 eigenvalues\); building the dense matrices \(not timed "
        rf"above\): {T} s",
        rf"  delayed closed form, tau = 0\.3 s +{T} s   spectral abscissa {ABSCISSA} 1/s, {VERDICT}",
        rf"mixed ring of N = 20, 1 CAVs \(every 20th\), local gain, dense route \(matrices included\): {T} s   "
        rf"spectral abscissa {ABSCISSA} 1/s, {VERDICT}"),
        check=_ring_routes_agree),
    "bench_sim_delays.py": Expected(stdout=(
        r"N = 100, 1500 steps, delays Delays\(hdv=0\.25, cav=0\.2, actuation=0\.1\)",
        *(rf"{backend} MSL \(M = 6\) +B = +{runs}: delay-free +{T} s, delayed +{T} s \(\S+ vehicle-steps/s\), "
          rf"delayed / delay-free {T}x" for backend, runs in (("numba", 2), ("numpy", 1))))),
    "bench_sim_drivers.py": Expected(stdout=(
        r"N = 100, 1500 steps, p = 0\.3, B = 1 placements \(seeds 0\.\.0\)",
        *(rf"{backend} MPF \(M = 4\) +homogeneous SD {T} MAD {T} \(0 failed\), heterogeneous SD {T} MAD {T} "
          rf"\(0 failed\); {T} s vs {T} s, heterogeneous / homogeneous {T}x" for backend in ("numba", "numpy"))),
        check=_backends_agree),
    "bench_sumo.py": Expected(stdout=(
        rf"load average at the start: {T} {T} {T} on \d+ cores",
        r"MSL \(M = 4\), p = 0\.3, N = 10, 100 steps of 0\.1 s, IDM HDVs \(best of 1\):",
        *(rf"  {re.escape(name)} +{T} s +\d+ vehicle-steps/s   ratio {T}x"
          for name in ("symplatoon numpy, recorded", "symplatoon default backend", "SUMO libsumo",
                       "SUMO TraCI socket")),
        r"  largest \|v_SUMO - v_symplatoon\| over every vehicle and step: (?:\d\.\de-1\d|0\.0e\+00) m/s",
        r"ring: 22 IDM drivers on 230 m, one FollowerStopper CAV \(on at 5 s\), 100 steps of 0\.1 s \(best of 1\):",
        rf"load average at the end: {T} {T} {T} on \d+ cores")),
    "bench_simulation.py": Expected(stdout=(
        rf"numba JIT compile \(or cache load\) of the laws and the loop, both strategies: {T} s",
        r"threads = 2; per-vehicle Python loop \(N = 100, 30 steps\): \S+ vehicle-steps/s",
        r"case +numba s +numba v-s/s +numpy s +numpy v-s/s +numba/numpy +numba/loop",
        *(rf"{re.escape(case)} +{T} +\S+ +{T} +\S+ +{T}x +\d+x"
          for case in ("1. one run, N = 100", "2. batch 4 x N = 100, MSL", "2. batch 4 x N = 100, MPF",
                       "3. one run, N = 1000")))),
}


def test_every_entry_names_a_benchmark():
    assert {path.name for path in SCRIPTS} >= set(EXPECTED)


@pytest.mark.slow  # each a process importing the whole stack: 3-8 s
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda path: path.name)
def test_benchmark_runs_at_its_smoke_size(script: Path, tmp_path):
    assert "--smoke" in script.read_text(encoding="utf-8"), f"{script.name} has no --smoke flag"
    assert script.name in EXPECTED, f"add the lines {script.name} prints with --smoke to EXPECTED"
    check_run(run_smoke(script, tmp_path), EXPECTED[script.name], tmp_path)
