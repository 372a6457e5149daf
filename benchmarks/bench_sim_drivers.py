"""Heterogeneous drivers in the simulator: SD / MAD and the cost against homogeneous runs, both backends (by hand).

    python benchmarks/bench_sim_drivers.py [--runs B] [--repeat R] [--smoke]

Paper set-up (OVM HDVs, LQR gains designed on the nominal OVM, eq. 30 head, dt = 0.1 s, 1500
steps, N = 100), MPF(4) and MSL(4) at p = 0.3 over ``B`` placements (default 20), homogeneous
and with the soc-ucsd box (alpha ~ U[0.5, 0.7], beta ~ U[0.8, 1.0], s_max ~ U[30, 40]) drawn per
placement with its seed (:func:`symplatoon.simulation.draw_hdv_parameters`). Prints the mean SD
and MAD of each, then the cost: each route timed as the best of ``--repeat`` (taking turns;
the heterogeneous time includes the checks and the equilibrium solve), and the ratio
heterogeneous / homogeneous. The numba compile (or cache load) is done before timing. ``--smoke`` (the
smoke test, tests/test_benchmarks.py): MPF(4) only, B = 1, once.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from symplatoon import (
    DriverPopulation,
    SimulationConfig,
    Simulator,
    Topology,
    Uniform,
    draw_hdv_parameters,
    ovm,
    random_placement,
)

BOX = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0), "s_max": Uniform(30.0, 40.0)})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: MPF(4), B = 1, once")
    args = parser.parse_args()
    topologies = (Topology.mpf(4),) if args.smoke else (Topology.mpf(4), Topology.msl(4))
    if args.smoke:
        args.runs, args.repeat = 1, 1
    seeds = range(args.runs)
    placements = np.vstack([random_placement(100, 0.3, seed=seed) for seed in seeds])
    draws = [draw_hdv_parameters(BOX, 100, seed) for seed in seeds]
    drivers = {name: np.vstack([d[name] for d in draws]) for name in BOX.names}
    print(f"N = 100, 1500 steps, p = 0.3, B = {args.runs} placements (seeds 0..{args.runs - 1})")
    for backend in ("numba", "numpy"):
        for topology in topologies:
            sim = Simulator(topology, config=SimulationConfig(backend=backend))
            sim.run(placements[:1]), sim.run(placements[:1], hdv_parameters={k: v[:1] for k, v in drivers.items()})
            times: dict[str, list[float]] = {"homogeneous": [], "heterogeneous": []}
            results = {}
            for _ in range(args.repeat):
                for name, parameters in (("homogeneous", None), ("heterogeneous", drivers)):
                    started = time.perf_counter()
                    results[name] = sim.run(placements, hdv_parameters=parameters)
                    times[name].append(time.perf_counter() - started)
            figures = ", ".join(f"{name} SD {r.sd.mean():.3f} MAD {r.mad.mean():.2f} ({int(r.failed.sum())} failed)"
                                for name, r in results.items())
            t_hom, t_het = min(times["homogeneous"]), min(times["heterogeneous"])
            print(f"{backend:5s} {topology.label:12s} {figures}; {t_hom:.3f} s vs {t_het:.3f} s, "
                  f"heterogeneous / homogeneous {t_het / t_hom:.2f}x")


if __name__ == "__main__":
    main()
