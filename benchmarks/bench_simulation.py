"""Vehicle-steps per second of the simulator (not a test: run it by hand).

    python benchmarks/bench_simulation.py [--threads T] [--quick]

Cases (paper set-up: OVM HDVs, MSL platoons with LQR gains, M = 6, p = 0.2, eq. 30 head):

1. one run, N = 100, 1500 steps;
2. a batch of 1000 runs, N = 100, 1500 steps each (platoon controllers active);
3. one run, N = 100 000, 1500 steps;
4. the peer route: a plain per-vehicle Python loop with the same laws (the model's own
   sympy expression compiled for scalars with ``math``), on N = 100, 300 steps; the ratio
   to case 1 is printed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import sympy as sp

from symplatoon import DS, S, TrafficSetup, V
from symplatoon.simulation import PaperPerturbation, SimulationConfig, Simulator
from symplatoon.traffic import Role, decompose, random_placement


def timed(simulator: Simulator, placements: np.ndarray) -> tuple[float, float]:
    started = time.perf_counter()
    result = simulator.run(placements)
    elapsed = time.perf_counter() - started
    assert not result.failed.any()
    steps = simulator.config.n_steps
    return elapsed, placements.reshape(-1, placements.shape[-1]).size * steps / elapsed


def python_loop(n: int, steps: int, seed: int = 0) -> float:
    """Vehicle-steps per second of a per-vehicle loop (semi-implicit Euler, same laws and gains)."""
    setup = TrafficSetup()
    d = decompose(random_placement(n, 0.2, seed=seed), "MSL", 6)
    hdv = sp.lambdify((S, DS, V), setup.hdv.numeric_acceleration, "math")
    cav = sp.lambdify((S, DS, V), setup.cav.numeric_acceleration, "math")
    gains = {m: setup.gain(setup.plant("MSL", m)).ravel() for m in range(2, 7)}
    platoons = {cav_i: (first, size) for cav_i, first, size in d.platoons}
    s_eq, v_eq, dt = setup.hdv_linearization.s_eq, setup.v_eq, 0.1
    head = PaperPerturbation().velocity(np.arange(steps + 1) * dt)
    x = [-(17.0 + 5.0) * i for i in range(n + 1)]
    v = [v_eq] * (n + 1)
    roles = d.roles.tolist()
    started = time.perf_counter()
    for k in range(steps):
        a = [0.0] * (n + 1)
        for i in range(1, n + 1):
            s, ds = x[i - 1] - x[i] - 5.0, v[i - 1] - v[i]
            if roles[i - 1] == Role.CAV:
                acc = cav(s, ds, v[i])
            else:
                acc = hdv(s, ds, v[i])
                if i in platoons:
                    first, size = platoons[i]
                    K = gains[size]
                    for j in range(size):
                        q = first + j
                        acc -= K[2 * j] * (x[q - 1] - x[q] - 5.0 - s_eq) + K[2 * j + 1] * (v[q] - v_eq)
            a[i] = min(2.0, max(-2.0, acc))
        for i in range(1, n + 1):
            v[i] = max(0.0, v[i] + dt * a[i])
        v[0] = float(head[k + 1])
        for i in range(n + 1):
            x[i] += dt * v[i]
    return n * steps / (time.perf_counter() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=1, help="threads over blocks of the batch (default: 1)")
    parser.add_argument("--quick", action="store_true", help="batch of 100 instead of 1000, N = 10 000 for case 3")
    args = parser.parse_args()
    config = SimulationConfig(threads=args.threads)
    simulator = Simulator("MSL", 6, config=config)
    simulator.run(random_placement(100, 0.2, seed=0))  # warm-up (lambdify, caches)

    elapsed, rate = timed(simulator, random_placement(100, 0.2, seed=1))
    print(f"1. one run, N = 100, 1500 steps:        {elapsed:7.3f} s  {rate:10.3g} vehicle-steps/s")
    batch = 100 if args.quick else 1000
    elapsed, rate = timed(simulator, random_placement(100, 0.2, seed=2, n_runs=batch))
    print(f"2. batch of {batch} runs, N = 100:        {elapsed:7.3f} s  {rate:10.3g} vehicle-steps/s "
          f"(threads = {args.threads})")
    big = 10_000 if args.quick else 100_000
    elapsed, rate = timed(simulator, random_placement(big, 0.2, seed=3))
    print(f"3. one run, N = {big}, 1500 steps:     {elapsed:7.3f} s  {rate:10.3g} vehicle-steps/s")
    loop = python_loop(100, 300)
    single = timed(simulator, random_placement(100, 0.2, seed=1))[1]
    print(f"4. per-vehicle Python loop, N = 100:              {loop:10.3g} vehicle-steps/s "
          f"(case 1 is {single / loop:.1f}x faster, the batch far more)")


if __name__ == "__main__":
    main()
