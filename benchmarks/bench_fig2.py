"""Benchmark: the full Fig. 2 analysis, symplatoon vs the same numbers through python-control.

Fig. 2 = 3 values of M (4, 6, 8) x 3 topologies (CACC, MPF, MSL) x 9 penetration rates, on
the 2000-point frequency grid from 1e-4 to 1e2 rad/s, LQR designs included.

- symplatoon: one ``StringStabilityAnalysis`` per topology at M = 8 (LQR + batched solves for the
  platoons m = 2..8, once), then ``at(p, M)`` for the 27 (M, p) pairs, peak refinement included.
  Timed also without the refinement (grid peaks only, the python-control routes' work); the
  ratios are printed against both.
- python-control, fair: what a competent python-control user writes. The HDV and CAV responses
  once, then per topology one ``control.lqr`` and one ``control.frequency_response`` per platoon
  size m = 2..8 (14 LQR designs in all); every (M, p) is a weighted sum of these stored
  log-magnitudes.
- python-control, naive: for every (topology, M, p), every sub-system of the mixture is rebuilt
  with ``control.lqr`` / ``control.ss`` / ``control.tf`` and evaluated by
  ``control.frequency_response`` (kept to show what the reuse itself is worth).

The script checks (``assert``, this is not a test) that the three routes give the same grid
peaks to 1e-9 (relative), the same verdict for all 81 points and the same first stable rate
on the 10 % grid for every (topology, M). Run: ``python benchmarks/bench_fig2.py [--repeat 3]``
(best of ``repeat`` for symplatoon and the fair route, of ``repeat - 1`` for the naive one; the
routes take turns, so that a load from other jobs weighs on all of them alike); ``--smoke`` (the smoke
test, tests/test_benchmarks.py) runs M = 4 at p = 0.3 and 0.6 once. Timings are not asserted anywhere.
Every timed call gets a fresh :class:`TrafficSetup` (its linearizations computed before the timer
starts), so no route reuses designs that a setup cached during an earlier call.
"""

from __future__ import annotations

import argparse
import math
import time
from functools import partial

import control
import numpy as np

from symplatoon import FrequencyGrid, StringStabilityAnalysis, Topology, TrafficSetup

MPS = (4, 6, 8)
#: The three columns of Fig. 2 at the largest M; smaller M by ``Topology.resized``.
TOPOLOGIES = (Topology.cacc(), Topology.mpf(max(MPS)), Topology.msl(max(MPS)))
STRATEGIES = tuple(t.name for t in TOPOLOGIES)
OPTIONS = FrequencyGrid()
RATES = tuple(k / 10 for k in range(1, 10))
#: Relative agreement required between the grid peaks of the routes.
PEAK_AGREEMENT = 1e-9


def symplatoon_route(setup: TrafficSetup, refine: bool = True, sizes: tuple[int, ...] = MPS,
                     rates: tuple[float, ...] = RATES) -> dict:
    """Peak (dB) and verdict per (topology name, M, p)."""
    out = {}
    for strategy, topology in zip(STRATEGIES, TOPOLOGIES):
        analysis = StringStabilityAnalysis(topology, setup)
        for mps in sizes:
            for p in rates:
                result = analysis.at(p, mps, refine=refine)
                out[strategy, mps, p] = (result.magnitude_db.max(), result.string_stable)
    return out


def _log_mag(sys, omega):
    """Natural log of |G(jw)| on ``omega``."""
    return np.log(np.abs(np.asarray(control.frequency_response(sys, omega).complex).ravel()))


def _hdv_cav(setup: TrafficSetup):
    hdv, cav = setup.hdv_linearization, setup.cav_linearization
    return (control.tf([hdv.alpha3, hdv.alpha1], [1, hdv.alpha2, hdv.alpha1]),
            control.tf([cav.alpha3, cav.alpha1], [1, cav.alpha2, cav.alpha1]))


def _platoon(setup: TrafficSetup, shape):
    """Closed loop of one platoon shape under the LQR gain (Q = I, R = 1)."""
    plant = setup.plant(shape)
    gain, _, _ = control.lqr(plant.A, plant.B, np.eye(plant.n_states), np.eye(1))
    return control.ss(plant.A - plant.B @ gain, plant.H, plant.C, 0)


def _verdict(peak_db: float, setup: TrafficSetup) -> bool:
    """Grid verdict: the aggregate (with its 0 dB limit at w -> 0) never exceeds the tolerance."""
    return max(peak_db, 0.0) <= OPTIONS.tolerance_db


def fair_control_route(setup: TrafficSetup, sizes: tuple[int, ...] = MPS, rates: tuple[float, ...] = RATES) -> dict:
    """Every sub-system's response computed once and reused across M and p."""
    omega, scale = OPTIONS.omega, setup.n_vehicles * 20 / math.log(10)
    hdv_tf, cav_tf = _hdv_cav(setup)
    hdv, cav = _log_mag(hdv_tf, omega), _log_mag(cav_tf, omega)
    out = {}
    for strategy, topology in zip(STRATEGIES, TOPOLOGIES):
        platoons = {}
        for mps in sizes:
            for p in rates:
                w = topology.resized(mps).weights(p)
                total = w.hdv * hdv + w.cav * cav
                for shape, weight in w.platoons.items():
                    if shape not in platoons:
                        platoons[shape] = _log_mag(_platoon(setup, shape), omega)
                    total = total + weight * platoons[shape]
                peak = float((scale * total).max())
                out[strategy, mps, p] = (peak, _verdict(peak, setup))
    return out


def naive_control_route(setup: TrafficSetup, sizes: tuple[int, ...] = MPS, rates: tuple[float, ...] = RATES) -> dict:
    """Every sub-system rebuilt and evaluated again for every (strategy, M, p)."""
    omega, scale = OPTIONS.omega, setup.n_vehicles * 20 / math.log(10)
    out = {}
    for strategy, topology in zip(STRATEGIES, TOPOLOGIES):
        for mps in sizes:
            for p in rates:
                w = topology.resized(mps).weights(p)
                hdv_tf, cav_tf = _hdv_cav(setup)
                total = w.hdv * _log_mag(hdv_tf, omega) + w.cav * _log_mag(cav_tf, omega)
                for shape, weight in w.platoons.items():
                    total = total + weight * _log_mag(_platoon(setup, shape), omega)
                peak = float((scale * total).max())
                out[strategy, mps, p] = (peak, _verdict(peak, setup))
    return out


def grid_critical(route: dict) -> dict:
    """First stable rate on the 10 % grid (the route's rates) per (topology, M), None when there is none."""
    sizes, rates = sorted({m for _, m, _ in route}), sorted({p for _, _, p in route})
    return {(s, m): next((p for p in rates if route[s, m, p][1]), None) for s in STRATEGIES for m in sizes}


def check_agreement(name: str, route: dict, grid_route: dict, refined_route: dict) -> float:
    """Assert that ``route`` matches symplatoon; return the largest relative peak difference."""
    diff = max(abs(grid_route[k][0] - route[k][0]) / max(1.0, abs(route[k][0])) for k in route)
    assert diff < PEAK_AGREEMENT, f"{name}: grid peaks differ from symplatoon's by {diff:.1e} (relative)"
    verdicts = {k: refined_route[k][1] for k in route}
    differing = [k for k in route if route[k][1] != verdicts[k]]
    assert not differing, f"{name}: verdicts differ from symplatoon's at {differing}"
    assert grid_critical(route) == grid_critical(refined_route), f"{name}: grid critical rates differ"
    return diff


def fresh_setup() -> TrafficSetup:
    """A new default setup with its linearizations done (symbolic linearization is not part of any timing)."""
    setup = TrafficSetup()
    setup.hdv_linearization, setup.cav_linearization
    return setup


def interleaved_best_of(repeat: int, routes: dict) -> tuple[dict, dict]:
    """Best wall time and result per route, the routes taking turns so that they share the machine's load.

    Each call gets a :func:`fresh_setup`, made before its timer starts. The naive route runs
    ``max(1, repeat - 1)`` times (it is the slow one).
    """
    times: dict = {name: [] for name in routes}
    results: dict = {}
    for turn in range(repeat):
        for name, func in routes.items():
            if name == "naive" and turn >= max(1, repeat - 1):
                continue
            setup = fresh_setup()
            start = time.perf_counter()
            results[name] = func(setup)
            times[name].append(time.perf_counter() - start)
    return {name: min(t) for name, t in times.items()}, results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: M = 4, p = 0.3, 0.6, once")
    args = parser.parse_args()
    sizes, rates = ((4,), (0.3, 0.6)) if args.smoke else (MPS, RATES)
    if args.smoke:
        args.repeat = 1
    times, routes = interleaved_best_of(
        args.repeat, {"symplatoon": partial(symplatoon_route, sizes=sizes, rates=rates),
                      "grid": partial(symplatoon_route, refine=False, sizes=sizes, rates=rates),
                      "fair": partial(fair_control_route, sizes=sizes, rates=rates),
                      "naive": partial(naive_control_route, sizes=sizes, rates=rates)})
    ours, grid, fair, naive = times["symplatoon"], times["grid"], times["fair"], times["naive"]
    our_route, grid_route = routes["symplatoon"], routes["grid"]  # grid: the python-control routes' grid
    fair_route, naive_route = routes["fair"], routes["naive"]
    diffs = {name: check_agreement(name, route, grid_route, our_route)
             for name, route in (("fair", fair_route), ("naive", naive_route))}
    gain = max(our_route[k][0] - grid_route[k][0] for k in grid_route)
    critical = grid_critical(our_route)
    print(f"Fig. 2 analysis: {len(sizes)} M x {len(STRATEGIES)} topologies x {len(rates)} rates, "
          f"{OPTIONS.n_omega} frequencies, LQR included (best of {args.repeat})")
    print(f"  symplatoon                        {ours:8.3f} s   (peak refinement included)")
    print(f"  symplatoon, grid peaks only       {grid:8.3f} s   (the work the python-control routes do)")
    print(f"  python-control, responses reused  {fair:8.3f} s   ratio {fair / ours:5.1f}x "
          f"(grid peaks only: {fair / grid:.1f}x)")
    print(f"  python-control, rebuilt per point {naive:8.3f} s   ratio {naive / ours:5.1f}x "
          f"(grid peaks only: {naive / grid:.1f}x)")
    print(f"  grid peaks, largest relative difference to symplatoon: fair {diffs['fair']:.1e}, "
          f"naive {diffs['naive']:.1e}")
    print(f"  verdicts agree at all {len(our_route)} points; first stable rate on the 10 % grid: "
          + ", ".join(f"{s} M={m} {'none' if p is None else f'{p:.0%}'}" for (s, m), p in critical.items()))
    print(f"  peak refinement raised a grid peak by at most {gain:.2e} dB")


if __name__ == "__main__":
    main()
