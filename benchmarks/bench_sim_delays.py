"""Cost of the simulator's delay buffers: delayed against delay-free runs, both backends (run by hand).

    python benchmarks/bench_sim_delays.py [--runs B] [--repeat R] [--smoke]

Paper set-up (OVM HDVs, LQR platoon gains, M = 6, p = 0.2, eq. 30 head, dt = 0.1 s, 1500
steps, N = 100), a batch of ``B`` placements (default 200; the numpy engine gets a fifth of
them), MSL and MPF, delay-free and with tau = 0.25 s (between samples: interpolated), sigma =
0.2 s and actuation 0.1 s (sample shifts). The routes take turns, each timed as the best of
``--repeat``; every line prints both times and the ratio delayed / delay-free. The numba
compile (or cache load) is done before timing. ``--smoke`` (the smoke test, tests/test_benchmarks.py):
MSL only, B = 2, once.
"""

from __future__ import annotations

import argparse

from bench_simulation import timed  # the same timing (best of R, every realization must finish)

from symplatoon import Delays, SimulationConfig, Simulator, Topology, TrafficSetup, random_placement

DELAYS = Delays(hdv=0.25, cav=0.2, actuation=0.1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: MSL, B = 2, once")
    args = parser.parse_args()
    topologies = (Topology.msl(6),) if args.smoke else (Topology.msl(6), Topology.mpf(6))
    if args.smoke:
        args.runs, args.repeat = 2, 1
    print(f"N = 100, 1500 steps, delays {DELAYS}")
    for backend, runs in (("numba", args.runs), ("numpy", max(1, args.runs // 5))):
        placements = random_placement(100, 0.2, seed=0, n_runs=runs)
        for topology in topologies:
            config = SimulationConfig(backend=backend)
            free = Simulator(topology, TrafficSetup(), config)
            delayed = Simulator(topology, TrafficSetup(delays=DELAYS), config)
            free.run(placements[:1]), delayed.run(placements[:1])  # compile / warm up
            times = {"free": [], "delayed": []}
            for _ in range(args.repeat):  # the two routes take turns
                times["free"].append(timed(free, placements)[0])
                times["delayed"].append(timed(delayed, placements)[0])
            t_free, t_delayed = min(times["free"]), min(times["delayed"])
            rate = runs * 100 * 1500 / t_delayed
            print(f"{backend:5s} {topology.label:12s} B = {runs:4d}: delay-free {t_free:7.3f} s, delayed "
                  f"{t_delayed:7.3f} s ({rate:.2e} vehicle-steps/s), delayed / delay-free {t_delayed / t_free:.2f}x")


if __name__ == "__main__":
    main()
