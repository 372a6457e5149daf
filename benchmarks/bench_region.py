"""Benchmark: the LCC gain-region map, symplatoon against LCC's per-point ``fminbound`` search.

Setup of the done-when: OVM with ``s_min = 5, s_max = 35`` at v* = 15 m/s (alpha1 = 0.3 pi,
alpha2 = 1.5, alpha3 = 0.9), two HDVs ahead of the CAV and two behind, vehicle ``--vary``'s
``(mu, k)`` on the 1001 x 1001 grid of [-10, 10]^2 (step 0.02).

- symplatoon: :func:`symplatoon.lcc.regions.region_map` on the whole grid (quadratic forms on a
  251-point log grid over 1e-3..1e2 rad/s, zoom refinement of every local maximum, the
  w -> 0 side analytic).
- LCC's method, fairly: per grid point, ``scipy.optimize.fminbound`` of ``-|G(jw)|`` over
  ``w`` in [1e-8, 100] (the bounds of LCC's scripts), ``G`` evaluated from its closed form:
  numerator and denominator polynomials, each affine in ``(mu, k)`` and built once (so one
  evaluation is two ``polyval`` calls, as cheap as LCC's formula). It runs on a random
  ``--subset`` of the grid; its time per point, times the grid size, is compared with the
  map's time.

``--delays TAU ...`` then maps vehicle 1 (behind the CAV) on the same grid with a reaction time
``tau`` on the HDVs (exact ``e^{-jw tau}``; plant stability by D-subdivision instead of
Routh-Hurwitz) and prints the time against the delay-free map and the area fractions.

Where the two verdicts disagree the script decides by a dense sweep (``--dense`` log-spaced
frequencies over 1e-4..1e2 rad/s of the closed loop's state space, plus the analytic w -> 0
coefficient) and prints the points. Run: ``python benchmarks/bench_region.py [--vary -2 1]
[--subset 2000] [--seed 0] [--show 15] [--delays 0.2 0.4]``; ``--smoke`` (the smoke test,
tests/test_benchmarks.py) maps the 41 x 41 grid (step 0.5), 200 fminbound points, 2001 dense frequencies,
tau = 0.2 s. Timings are printed, never asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import scipy.optimize

from symplatoon import (
    LCC_GRID,
    Delays,
    Platoon,
    StateSpaceResponse,
    StaticGainDesign,
    TrafficSetup,
    grid_axis,
    ovm,
    region_map,
)

SHAPE = Platoon(2, 2, "add")


def polynomial_parts(plant, vary):
    """``(num parts, den parts)``: ``num = n0 + mu n1 + k n2``, ``den = d0 + mu d1 + k d2`` (numpy poly order)."""
    position = vary + SHAPE.ahead
    B = plant.B.ravel()
    parts = []
    for shift in (np.zeros_like(plant.A), plant.H @ plant.C):
        base = plant.A - shift
        polys = [np.real(np.poly(base))]
        for index in (2 * position, 2 * position + 1):
            e = np.zeros(plant.n_states)
            e[index] = 1.0
            polys.append(np.real(np.poly(base + np.outer(B, e))) - polys[0])
        parts.append(np.array(polys))
    den, shifted = parts
    return shifted - den, den  # num = det(sI - A + HC) - det(sI - A)


def fminbound_verdict(num, den, limit):
    """LCC's search: the peak of |G| by a bounded local search over [1e-8, 100]."""
    def objective(w):
        s = 1j * w
        return -abs(np.polyval(num, s) / np.polyval(den, s))

    w = scipy.optimize.fminbound(objective, 1e-8, 100.0)
    peak = -objective(w)
    return peak <= limit, peak, w


def dense_peak(plant, vary, mu, k, omega):
    design = StaticGainDesign({vary: (mu, k)})
    loop = StateSpaceResponse(plant.closed_loop_matrix(design(plant)), plant.H, plant.C)
    magnitude = np.abs(loop.frequency_response(omega))
    i = int(np.argmax(magnitude))
    return float(magnitude[i]), float(omega[i]), float(loop.low_frequency_coefficient), loop.is_internally_stable


def compare(setup, vary, subset, seed, dense, args_show=15, step=0.02):
    plant = setup.plant(SHAPE)
    axis = grid_axis(-10.0, 10.0, step)
    started = time.perf_counter()
    region = region_map(SHAPE, vary, axis, axis, setup)
    ours = time.perf_counter() - started
    (n0, n1, n2), (d0, d1, d2) = polynomial_parts(plant, vary)
    rng = np.random.default_rng(seed)
    picks = rng.choice(region.points, size=subset, replace=False)
    limit = LCC_GRID.magnitude_limit
    started = time.perf_counter()
    theirs = []
    for flat in picks:
        i, j = divmod(int(flat), axis.size)
        mu, k = axis[i], axis[j]
        theirs.append(fminbound_verdict(n0 + mu * n1 + k * n2, d0 + mu * d1 + k * d2, limit))
    per_point = (time.perf_counter() - started) / subset
    print(f"vary {vary}: symplatoon map of {region.points} points in {ours:.2f} s "
          f"(magnitude bounded {region.magnitude_bounded_fraction:.4f}, plant stable "
          f"{region.plant_stable_fraction:.4f}, string stable {region.string_stable_fraction:.4f})")
    print(f"  fminbound: {per_point * 1e3:.3f} ms per point on {subset} random points -> "
          f"{per_point * region.points:.0f} s for the grid; ratio {per_point * region.points / ours:.0f}x")
    omega = np.logspace(-4, 2, dense)
    disagree = [(int(f), t) for f, t in zip(picks, theirs) if t[0] != region.magnitude_bounded.flat[int(f)]]
    print(f"  verdicts differ at {len(disagree)} of {subset} points"
          + (":" if disagree else ""))
    right = {"symplatoon": 0, "fminbound": 0}
    for shown, (flat, (bounded, peak, w)) in enumerate(disagree):
        i, j = divmod(flat, axis.size)
        true_peak, where, c, internal = dense_peak(plant, vary, axis[i], axis[j], omega)
        truth = c <= 0 and true_peak <= limit
        winner = "symplatoon" if truth == region.magnitude_bounded.flat[flat] else "fminbound"
        right[winner] += 1
        if shown < args_show:
            ours = "bounded" if region.magnitude_bounded.flat[flat] else "unbounded"
            print(f"    mu = {axis[i]:+6.2f}, k = {axis[j]:+6.2f}: symplatoon {ours}, "
                  f"fminbound {'bounded' if bounded else 'unbounded'} (its peak {peak:.4f} at {w:.3g} rad/s); dense "
                  f"sweep: peak {true_peak:.4f} at {where:.4f} rad/s, c = {c:+.3g}, plant "
                  f"{'stable' if internal else 'unstable'} -> {winner} is right")
    if len(disagree) > args_show:
        print(f"    ... and {len(disagree) - args_show} more")
    if disagree:
        print(f"  right by the dense sweep: symplatoon {right['symplatoon']}, fminbound {right['fminbound']}")


def delayed(setup, vary, taus, step=0.02):
    """The delayed maps against the delay-free one: time ratio and area fractions."""
    axis = grid_axis(-10.0, 10.0, step)
    free = region_map(SHAPE, vary, axis, axis, setup)
    print(f"vary {vary}, delays: tau = 0 in {free.seconds:.2f} s (magnitude bounded "
          f"{free.magnitude_bounded_fraction:.4f}, plant stable {free.plant_stable_fraction:.4f}, string stable "
          f"{free.string_stable_fraction:.4f})")
    for tau in taus:
        region = region_map(SHAPE, vary, axis, axis, dataclasses.replace(setup, delays=Delays(hdv=tau)))
        print(f"  tau = {tau:g} s in {region.seconds:.2f} s, ratio {region.seconds / free.seconds:.2f}x "
              f"(magnitude bounded {region.magnitude_bounded_fraction:.4f}, plant stable "
              f"{region.plant_stable_fraction:.4f}, string stable {region.string_stable_fraction:.4f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vary", type=int, nargs="+", default=[-2, 1])
    parser.add_argument("--subset", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dense", type=int, default=200_001, help="frequencies of the deciding sweep")
    parser.add_argument("--show", type=int, default=15, help="disagreeing points printed per case")
    parser.add_argument("--delays", type=float, nargs="*", default=[0.2, 0.4], metavar="TAU",
                        help="reaction times of the delayed maps of vehicle 1 (none: skip them)")
    parser.add_argument("--smoke", action="store_true",
                        help="a tiny size for the smoke test: step 0.5, 200 points, 2001 frequencies, tau = 0.2 s")
    args = parser.parse_args()
    step = 0.5 if args.smoke else 0.02
    if args.smoke:
        args.subset, args.dense, args.delays = 200, 2001, [0.2]
    setup = TrafficSetup(hdv=ovm(s_min=5, s_max=35), v_eq=15.0)
    for vary in args.vary:
        compare(setup, vary, args.subset, args.seed, args.dense, args.show, step)
    if args.delays:
        delayed(setup, 1, args.delays, step)


if __name__ == "__main__":
    main()
