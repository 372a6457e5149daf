"""Benchmark: the delayed criterion against the delay-free one on the Fig. 2 analysis.

Fig. 2 = 3 values of M (4, 6, 8) x 3 topologies (CACC, MPF, MSL) x 9 penetration rates, on
the 2000-point frequency grid from 1e-4 to 1e2 rad/s, LQR designs included, peak refinement
included (the route of ``benchmarks/bench_fig2.py``). The same run is timed twice per turn:

- delay-free: ``TrafficSetup()``, today's Hessenberg solves and eigenvalues;
- delayed: ``TrafficSetup(delays=Delays(hdv=TAU, cav=SIGMA))``: batched solves of
  ``jw I - sum A_k e^{-jw tau_k}`` and the rightmost roots of every sub-system's
  quasi-polynomial (Chebyshev collocation of the generator, then Newton).

The routes take turns (best of ``--repeat``), so a load from other jobs weighs on both alike;
the ratio delayed / delay-free is printed. Timings are not asserted anywhere.
Run: ``python benchmarks/bench_delays.py [--repeat 5] [--tau 0.6] [--sigma 0.2]``; ``--smoke`` (the
smoke test, tests/test_benchmarks.py) runs M = 4 at p = 0.3 and 0.6 once.
"""

from __future__ import annotations

import argparse
import time

from symplatoon import Delays, StringStabilityAnalysis, Topology, TrafficSetup

MPS = (4, 6, 8)
TOPOLOGIES = (Topology.cacc(), Topology.mpf(max(MPS)), Topology.msl(max(MPS)))
RATES = tuple(k / 10 for k in range(1, 10))


def fig2_route(setup: TrafficSetup, sizes: tuple[int, ...] = MPS, rates: tuple[float, ...] = RATES) -> dict:
    """Verdict per (topology name, M, p)."""
    out = {}
    for topology in TOPOLOGIES:
        analysis = StringStabilityAnalysis(topology, setup)
        for mps in sizes:
            for p in rates:
                out[topology.name, mps, p] = analysis.at(p, mps).string_stable
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--tau", type=float, default=0.6, help="HDV reaction time, s")
    parser.add_argument("--sigma", type=float, default=0.2, help="CAV communication delay, s")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: M = 4, p = 0.3, 0.6, once")
    args = parser.parse_args()
    sizes, rates = ((4,), (0.3, 0.6)) if args.smoke else (MPS, RATES)
    if args.smoke:
        args.repeat = 1
    setups = {"delay-free": TrafficSetup(), "delayed": TrafficSetup(delays=Delays(hdv=args.tau, cav=args.sigma))}
    for setup in setups.values():
        setup.hdv_linearization, setup.cav_linearization  # symbolic linearization is not part of the timing
    times: dict[str, list[float]] = {name: [] for name in setups}
    results = {}
    for _ in range(args.repeat):
        for name, setup in setups.items():
            start = time.perf_counter()
            results[name] = fig2_route(setup, sizes, rates)
            times[name].append(time.perf_counter() - start)
    free, delayed = min(times["delay-free"]), min(times["delayed"])
    print(f"Fig. 2 analysis: {len(sizes)} M x {len(TOPOLOGIES)} topologies x {len(rates)} rates, 2000 frequencies, "
          f"LQR and peak refinement included (best of {args.repeat})")
    print(f"  delay-free                          {free:8.3f} s")
    print(f"  delays tau = {args.tau:g} s, sigma = {args.sigma:g} s     {delayed:8.3f} s   ratio {delayed / free:4.2f}x")
    for name, route in results.items():
        stable = [f"{s} M={m} {next((f'{p:.0%}' for p in rates if route[s, m, p]), 'none')}"
                  for s in ("CACC", "MPF", "MSL") for m in sizes]
        print(f"  first stable rate on the 10 % grid, {name}: " + ", ".join(stable))


if __name__ == "__main__":
    main()
