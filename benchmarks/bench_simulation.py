"""Vehicle-steps per second of the simulator, numba and numpy backends side by side (run by hand).

    python benchmarks/bench_simulation.py [--threads T] [--quick] [--repeat R] [--smoke]

Paper set-up (OVM HDVs, LQR platoon gains, M = 6, p = 0.2, eq. 30 head, dt = 0.1 s, 1500 steps):

1. one run, N = 100 (MSL);
2. a batch of 1000 runs, N = 100, with platoon controllers: MSL and MPF;
3. one run, N = 100 000 (MSL);
4. the peer route: a plain per-vehicle Python loop with the same laws (the model's own sympy
   expression compiled for scalars with ``math``), N = 100, 300 steps.

Each line gives the numba and the numpy engine's seconds (the best of ``--repeat`` runs)
and rates and the ratios numba / numpy and numba / Python loop. The numba JIT compile time
(or the time to load the on-disk cache) is reported apart and not counted in the rates. ``--smoke``
(the smoke test, tests/test_benchmarks.py): a batch of 4, N = 1000 for case 3, a Python loop of 30 steps.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import sympy as sp

from symplatoon import (
    DS,
    PaperPerturbation,
    Role,
    S,
    SimulationConfig,
    Simulator,
    Topology,
    TrafficSetup,
    V,
    decompose,
    random_placement,
)


def timed(simulator: Simulator, placements: np.ndarray, repeat: int = 1) -> tuple[float, float]:
    """Best wall time of ``repeat`` runs and the matching vehicle-steps per second."""
    elapsed = []
    for _ in range(repeat):
        started = time.perf_counter()
        result = simulator.run(placements)
        elapsed.append(time.perf_counter() - started)
        if result.failed.any():
            raise RuntimeError("a benchmark realization failed")
    steps = simulator.config.n_steps
    return min(elapsed), placements.reshape(-1, placements.shape[-1]).size * steps / min(elapsed)


def python_loop(n: int, steps: int, seed: int = 0) -> float:
    """Vehicle-steps per second of a per-vehicle loop (semi-implicit Euler, same laws and gains)."""
    setup = TrafficSetup()
    d = decompose(random_placement(n, 0.2, seed=seed), Topology.msl(6))
    hdv = sp.lambdify((S, DS, V), setup.hdv.numeric_acceleration, "math")
    cav = sp.lambdify((S, DS, V), setup.cav.numeric_acceleration, "math")
    gains = {shape.size: setup.gain(setup.plant(shape)).ravel() for shape in Topology.msl(6).platoons}
    platoons = {int(c): (int(first), int(size)) for c, first, size in zip(d.platoon_cav, d.platoon_first, d.platoon_size)}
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
    parser.add_argument("--threads", type=int, default=2, help="threads of both backends (default: 2)")
    parser.add_argument("--quick", action="store_true", help="batch of 100 instead of 1000, N = 10 000 for case 3")
    parser.add_argument("--repeat", type=int, default=1, metavar="R",
                        help="time every case R times and report the best (default: 1; this machine is noisy)")
    parser.add_argument("--smoke", action="store_true",
                        help="a tiny size for the smoke test: batch of 4, N = 1000 for case 3, loop of 30 steps")
    args = parser.parse_args()
    if args.repeat < 1 or args.threads < 1:
        parser.error(f"--repeat and --threads must be >= 1; got {args.repeat} and {args.threads}")
    started = time.perf_counter()
    fast = {s: Simulator(Topology.parse(s, 6), config=SimulationConfig(threads=args.threads, backend="numba")) for s in ("MSL", "MPF")}
    for simulator in fast.values():  # one row runs the serial loop, several the prange loop
        simulator.run(random_placement(100, 0.2, seed=0))
        simulator.run(random_placement(100, 0.2, seed=0, n_runs=2))
    print(f"numba JIT compile (or cache load) of the laws and the loop, both strategies: "
          f"{time.perf_counter() - started:.2f} s")
    reference = {s: Simulator(Topology.parse(s, 6), config=SimulationConfig(threads=args.threads, backend="numpy"))
                 for s in ("MSL", "MPF")}
    reference["MSL"].run(random_placement(100, 0.2, seed=0))  # warm-up (lambdify, caches)
    loop_steps = 30 if args.smoke else 300
    loop = python_loop(100, loop_steps)
    print(f"threads = {args.threads}; per-vehicle Python loop (N = 100, {loop_steps} steps): {loop:.3g} vehicle-steps/s")
    print(f"{'case':34s} {'numba s':>8s} {'numba v-s/s':>12s} {'numpy s':>8s} {'numpy v-s/s':>12s} "
          f"{'numba/numpy':>11s} {'numba/loop':>10s}")
    batch = 4 if args.smoke else 100 if args.quick else 1000
    big = 1000 if args.smoke else 10_000 if args.quick else 100_000
    cases = [("1. one run, N = 100", "MSL", random_placement(100, 0.2, seed=1)),
             (f"2. batch {batch} x N = 100, MSL", "MSL", random_placement(100, 0.2, seed=2, n_runs=batch)),
             (f"2. batch {batch} x N = 100, MPF", "MPF", random_placement(100, 0.2, seed=2, n_runs=batch)),
             (f"3. one run, N = {big}", "MSL", random_placement(big, 0.2, seed=3))]
    for name, strategy, placements in cases:
        t_fast, r_fast = timed(fast[strategy], placements, args.repeat)
        t_ref, r_ref = timed(reference[strategy], placements, args.repeat)
        print(f"{name:34s} {t_fast:8.3f} {r_fast:12.3g} {t_ref:8.3f} {r_ref:12.3g} "
              f"{r_fast / r_ref:10.1f}x {r_fast / loop:9.0f}x")


if __name__ == "__main__":
    main()
