"""Benchmark: the expected criterion over heterogeneous drivers against the peer route.

Workload: MSL with M = 4 at v* = 15 m/s, OVM drivers from the soc-ucsd box
(alpha ~ U[0.5, 0.7], beta ~ U[0.8, 1.0], s_max ~ U[30, 40]); the spectra of every sub-system
kind on the 2000-point grid and the verdicts at the paper's nine rates.

- homogeneous: ``StringStabilityAnalysis`` of the nominal setup (the cost of one criterion);
- expected: the same with ``setup.with_drivers(box, samples=S, max_nodes=1)`` (every kind
  sampled with S drivers per HDV seat, vectorised linearization, nominal gains);
- peer route: what a user without the population would write: a Python loop over the same S
  draws of one homogeneous analysis each (``TrafficSetup(hdv=ovm(...))``: one sympy
  linearization and one design per draw), every HDV of the flow taking that draw's parameters.
  (It answers a different question, a common driver per flow, at the same number of spectra.)

Also the vectorised linearization of S drivers against S calls of
``model.with_parameters(...).linearize(v)``. Best of ``--repeat``; ratios printed, nothing asserted.
Run: ``python benchmarks/bench_hetero.py [--samples 16] [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from symplatoon import StringStabilityAnalysis, Topology, TrafficSetup
from symplatoon.drivers import Uniform, VectorLinearizer
from symplatoon.models import ovm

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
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

    def vectorised() -> None:
        VectorLinearizer(ovm()).linearize(15.0, **draws)

    def scalar() -> None:
        for i in range(args.samples):
            ovm().with_parameters(**{name: float(values[i]) for name, values in draws.items()}).linearize(15.0)

    t = {name: best(f, args.repeat) for name, f in
         (("homogeneous", homogeneous), ("expected", expected), ("peer", peer),
          ("vectorised", vectorised), ("scalar", scalar))}
    print(f"MSL M = 4, {args.samples} drivers per HDV seat, 9 rates (best of {args.repeat}):")
    print(f"  homogeneous criterion      {t['homogeneous']:.3f} s")
    print(f"  expected criterion         {t['expected']:.3f} s  ({t['expected'] / t['homogeneous']:.1f} x homogeneous)")
    print(f"  peer loop of analyses      {t['peer']:.3f} s  (expected is {t['peer'] / t['expected']:.1f} x faster)")
    print(f"  linearization: vectorised {t['vectorised']:.4f} s, with_parameters loop {t['scalar']:.3f} s "
          f"({t['scalar'] / t['vectorised']:.0f} x)")


if __name__ == "__main__":
    main()
