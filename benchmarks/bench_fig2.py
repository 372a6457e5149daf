"""Benchmark: the full Fig. 2 analysis, symplatoon vs the same numbers through python-control.

Fig. 2 = 3 values of M (4, 6, 8) x 3 strategies (CACC, MPF, MSL) x 9 penetration rates, on
the 2000-point frequency grid from 1e-4 to 1e2 rad/s, LQR designs included.

- symplatoon: one ``StringStabilityAnalysis`` per strategy (LQR + batched solves for the
  platoons m = 2..8, once), then ``at(p, M)`` for the 27 (M, p) pairs, peak refinement included.
- python-control: for every (strategy, M, p), every sub-system of the mixture is rebuilt with
  ``control.lqr`` / ``control.ss`` / ``control.tf`` and evaluated by ``control.frequency_response``.

Both routes print the largest difference of the grid peaks, so the ratio compares equal work.
Run: ``python benchmarks/bench_fig2.py [--repeat 3]``. Timings are not asserted anywhere.
"""

from __future__ import annotations

import argparse
import math
import time

import control
import numpy as np

from symplatoon import StringStabilityAnalysis, TrafficSetup, mixture_weights

MPS = (4, 6, 8)
STRATEGIES = ("CACC", "MPF", "MSL")
RATES = tuple(k / 10 for k in range(1, 10))


def symplatoon_route(setup: TrafficSetup, refine: bool = True) -> dict:
    peaks = {}
    for strategy in STRATEGIES:
        analysis = StringStabilityAnalysis(strategy, max(MPS), setup)
        for mps in MPS:
            for p in RATES:
                peaks[strategy, mps, p] = analysis.at(p, mps, refine=refine).magnitude_db.max()
    return peaks


def control_route(setup: TrafficSetup) -> dict:
    omega = setup.omega
    hdv, cav = setup.hdv_linearization, setup.cav_linearization

    def log_mag(sys):
        return np.log(np.abs(np.asarray(control.frequency_response(sys, omega).complex).ravel()))

    peaks = {}
    for strategy in STRATEGIES:
        for mps in MPS:
            for p in RATES:
                w = mixture_weights(p, mps, strategy)
                total = w.hdv * log_mag(control.tf([hdv.alpha3, hdv.alpha1], [1, hdv.alpha2, hdv.alpha1]))
                total += w.cav * log_mag(control.tf([cav.alpha3, cav.alpha1], [1, cav.alpha2, cav.alpha1]))
                for m, weight in w.platoons.items():
                    plant = setup.plant(strategy, m)
                    K, _, _ = control.lqr(plant.A, plant.B, np.eye(2 * m), np.eye(1))
                    total += weight * log_mag(control.ss(plant.A - plant.B @ K, plant.H, plant.C, 0))
                peaks[strategy, mps, p] = (setup.n_vehicles * 20 / math.log(10) * total).max()
    return peaks


def best_of(repeat: int, func, *args):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func(*args)
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    setup = TrafficSetup()
    setup.hdv_linearization, setup.cav_linearization  # symbolic linearization is not part of the timing
    ours, our_peaks = best_of(args.repeat, symplatoon_route, setup)
    theirs, their_peaks = best_of(max(1, args.repeat - 1), control_route, setup)
    grid_peaks = symplatoon_route(setup, refine=False)  # same grid as the peer route, untimed
    diff = max(abs(grid_peaks[k] - their_peaks[k]) / max(1.0, abs(their_peaks[k])) for k in grid_peaks)
    gain = max(our_peaks[k] - grid_peaks[k] for k in grid_peaks)
    print(f"Fig. 2 analysis: {len(MPS)} M x {len(STRATEGIES)} strategies x {len(RATES)} rates, "
          f"{setup.n_omega} frequencies, LQR included")
    print(f"  symplatoon      {ours:8.3f} s")
    print(f"  python-control  {theirs:8.3f} s")
    print(f"  ratio           {theirs / ours:8.1f} x faster")
    print(f"  grid peaks, largest relative difference between the routes: {diff:.1e}")
    print(f"  peak refinement raised a grid peak by at most {gain:.2e} dB")


if __name__ == "__main__":
    main()
