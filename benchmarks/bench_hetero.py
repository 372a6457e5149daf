"""Benchmark: the expected criterion over heterogeneous drivers against the peer route.

Workload: MSL with M = 4 at v* = 15 m/s, OVM drivers from the soc-ucsd box
(alpha ~ U[0.5, 0.7], beta ~ U[0.8, 1.0], s_max ~ U[30, 40]); the spectra of every sub-system
kind on the 2000-point grid and the verdicts at the paper's nine rates.

- homogeneous: ``StringStabilityAnalysis`` of the nominal setup (the cost of one criterion);
- expected: the same with ``setup.with_drivers(box, samples=S, max_nodes=1)`` (every kind
  sampled with S drivers per HDV seat, vectorized linearization, nominal gains);
- peer route: what a user without the population would write: a Python loop over the same S
  draws of one homogeneous analysis each (``TrafficSetup(hdv=ovm(...))``: one sympy
  linearization and one design per draw), every HDV of the flow taking that draw's parameters.
  (It answers a different question, a common driver per flow, at the same number of spectra.)

Also the vectorized linearization of S drivers against S calls of
``model.with_parameters(...).linearize(v)``.

Full workload (the README's table): the same box around ``s_max = 35`` with the default
population (quadrature for the 1- and 2-HDV kinds, ``--full-samples`` Monte Carlo samples for
the 3-HDV platoon), at tau = 0 and 0.3 s: building the expected spectra, the critical-rate
search, and the nodes' frequency responses on the grid and at refinement size (3 x 33 points)
batched (``ExpectedSubsystem.log_moments``) against the per-node loop over
``ExpectedSubsystem.responses`` it replaced. ``--baseline DIR`` runs the full workload once more
in a subprocess importing the package from ``DIR`` (e.g. ``git archive main | tar -x -C DIR``)
and prints the ratios.

Best of ``--repeat`` (the full workload: of ``--full-repeat``); ratios printed, nothing asserted.
Run with single-threaded BLAS (``OPENBLAS_NUM_THREADS=1``, see the README):
``python benchmarks/bench_hetero.py [--samples 16] [--repeat 2] [--full-samples 256] [--baseline DIR]``.
``--smoke`` (the smoke test, tests/test_benchmarks.py): 2 drivers, once; the full workload with 4 samples
and quadrature for the 1-HDV kind only (``max_nodes=27``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from symplatoon import Delays, StringStabilityAnalysis, Topology, TrafficSetup, Uniform, VectorLinearizer, ovm

BOX = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0), "s_max": Uniform(30.0, 40.0)}
RATES = [k / 10 for k in range(1, 10)]
TOPOLOGY = Topology.msl(4)


def best(function, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def full_workload(samples: int, repeat: int, **population: int) -> dict[str, float]:
    """Seconds of each step of the full workload (module docs), keyed ``"<step> tau=<tau>"``.

    ``population``: more options of the drivers' population (the smoke test's ``max_nodes``).
    """
    t: dict[str, float] = {}
    refinement = np.logspace(-1.0, -0.5, 99)
    for tau in (0.0, 0.3):
        setup = TrafficSetup(hdv=ovm(s_max=35.0), delays=Delays(hdv=tau)).with_drivers(BOX, samples=samples,
                                                                                      **population)
        setup.hdv_linearization  # noqa: B018 - the nominal sympy linearization (cached on the setup) outside the timing
        analyses: list[StringStabilityAnalysis] = []

        def build() -> None:  # the expected sub-systems and their spectra
            analyses.append(StringStabilityAnalysis(TOPOLOGY, setup))

        t[f"build tau={tau}"] = best(build, repeat)
        analysis = analyses[-1]
        t[f"critical tau={tau}"] = best(analysis.critical_penetration, repeat)
        models = [m for m in analysis.spectra.models.values() if hasattr(m, "responses")]
        t[f"nodes tau={tau}"] = float(sum(m.weights.size for m in models))
        for name, omega in (("grid", analysis.spectra.omega), ("refine", refinement)):
            t[f"batched {name} tau={tau}"] = best(lambda: [m.log_moments(omega) for m in models], repeat)
            t[f"per-node {name} tau={tau}"] = best(
                lambda: [[np.log(np.abs(r.frequency_response(omega))) for r in m.responses] for m in models], repeat)
    return t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--full-samples", type=int, default=256)
    parser.add_argument("--full-repeat", type=int, default=1)
    parser.add_argument("--baseline", help="package directory to time the full workload against (subprocess)")
    parser.add_argument("--full-json", action="store_true", help="only time the full workload; print JSON")
    parser.add_argument("--smoke", action="store_true",
                        help="a tiny size for the smoke test: 2 drivers, once, a full workload of 4 samples")
    args = parser.parse_args()
    population = {}
    if args.smoke:
        args.samples, args.repeat, args.full_samples, args.full_repeat = 2, 1, 4, 1
        population = {"max_nodes": 27}
    if args.full_json:
        print(json.dumps(full_workload(args.full_samples, args.full_repeat)))
        return
    draws = {name: d.sample(np.random.default_rng(0), args.samples) for name, d in BOX.items()}

    def homogeneous() -> None:
        StringStabilityAnalysis(TOPOLOGY, TrafficSetup()).verdicts(RATES)

    def expected() -> None:
        setup = TrafficSetup().with_drivers(BOX, samples=args.samples, max_nodes=1)
        StringStabilityAnalysis(TOPOLOGY, setup).verdicts(RATES)

    def peer() -> None:
        for i in range(args.samples):
            model = ovm(**{name: float(values[i]) for name, values in draws.items()})
            StringStabilityAnalysis(TOPOLOGY, TrafficSetup(hdv=model)).verdicts(RATES)

    def vectorized() -> None:
        VectorLinearizer(ovm()).linearize(15.0, **draws)

    def scalar() -> None:
        for i in range(args.samples):
            ovm().with_parameters(**{name: float(values[i]) for name, values in draws.items()}).linearize(15.0)

    t = {name: best(f, args.repeat) for name, f in
         (("homogeneous", homogeneous), ("expected", expected), ("peer", peer),
          ("vectorized", vectorized), ("scalar", scalar))}
    print(f"MSL M = 4, {args.samples} drivers per HDV seat, 9 rates (best of {args.repeat}):")
    print(f"  homogeneous criterion      {t['homogeneous']:.3f} s")
    print(f"  expected criterion         {t['expected']:.3f} s  ({t['expected'] / t['homogeneous']:.1f} x homogeneous)")
    print(f"  peer loop of analyses      {t['peer']:.3f} s  (expected is {t['peer'] / t['expected']:.1f} x faster)")
    print(f"  linearization: vectorized {t['vectorized']:.4f} s, with_parameters loop {t['scalar']:.3f} s "
          f"({t['scalar'] / t['vectorized']:.0f} x)")
    full = full_workload(args.full_samples, args.full_repeat, **population)
    before = None
    if args.baseline:
        command = [sys.executable, __file__, "--full-json", "--full-samples", str(args.full_samples),
                   "--full-repeat", str(args.full_repeat)]
        env = dict(os.environ, PYTHONPATH=os.path.abspath(args.baseline))
        before = json.loads(subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout)
    print(f"MSL M = 4, soc-ucsd box around s_max = 35, {args.full_samples} samples (best of {args.full_repeat}):")
    for tau in (0.0, 0.3):
        print(f"  tau = {tau} s, {full[f'nodes tau={tau}']:.0f} nodes and samples:")
        for step in ("build", "critical"):
            line = f"    {step + ' (spectra)' if step == 'build' else step + ' search':16s} {full[f'{step} tau={tau}']:.3f} s"
            if before is not None:
                line += f"  (baseline {before[f'{step} tau={tau}']:.3f} s: {before[f'{step} tau={tau}'] / full[f'{step} tau={tau}']:.1f} x)"
            print(line)
        for name in ("grid", "refine"):
            batched, loop = full[f"batched {name} tau={tau}"], full[f"per-node {name} tau={tau}"]
            print(f"    responses, {name:6s}   batched {batched:.3f} s, per-node loop {loop:.3f} s ({loop / batched:.1f} x)")


if __name__ == "__main__":
    main()
