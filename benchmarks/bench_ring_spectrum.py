"""Benchmark: the ring's spectrum and verdict at N = 1000, mode by mode against numpy's dense eig.

Three rings, same run:

- N identical IDM drivers at Flow's density (s* = 230 / 22 - 5 m, Flow's ring made N / 22 times
  longer): :func:`~symplatoon.ring.spectrum.ring_spectrum` on the :class:`RingRoad` takes the
  closed form, ``O(N)`` (no matrix is built); the peer route is numpy's dense ``eigvals`` of the
  same ring reduced by its conserved mode (``plant.reduced().A``, ``2N - 1`` states, ``O(N^3)``).
  The routes take turns (best of ``--repeat``); the eigenvalues are compared (largest distance of
  each to the nearest of the other set) and the ratio printed. Building the dense matrices is
  timed apart (the closed form does not need them);
- the same ring with a reaction delay tau, mode by mode through the quasi-polynomial roots;
- a mixed ring of N with a CAV every 20th position (``"replace"``, a local gain on its own gap,
  its velocity and its leader's velocity): the dense route, ``eig(A_r - B_r K T)``.

Timings are not asserted anywhere. Run: ``python benchmarks/bench_ring_spectrum.py [--n 1000]
[--repeat 3] [--tau 0.3]``; ``--smoke`` (tests/test_benchmarks.py) runs N = 20 once.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from symplatoon.models import idm
from symplatoon.ring.plant import RingRoad
from symplatoon.ring.spectrum import RING_STABILITY_RTOL, ring_spectrum
from symplatoon.traffic.delays import Delays

FLOW_IDM = dict(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0)
GAP = 230.0 / 22 - 5.0
CAV_EVERY = 20


def set_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance from a point of either set to the nearest point of the other (blocks of rows)."""
    worst = 0.0
    for x, y in ((a, b), (b, a)):
        for start in range(0, x.size, 256):
            worst = max(worst, float(np.abs(x[start:start + 256, None] - y[None, :]).min(axis=1).max()))
    return worst


def local_gain(plant, gains=(-0.4, 1.2, -0.6)) -> np.ndarray:
    """``u = 0.4 s~_c - 1.2 v~_c + 0.6 v~_{c-1}`` for every CAV: the law of a calmer driver."""
    n = plant.n_vehicles
    K = np.zeros((len(plant.cav_positions), 2 * n))
    for j, c in enumerate(plant.cav_positions):
        K[j, 2 * c], K[j, 2 * c + 1], K[j, 2 * ((c - 1) % n) + 1] = gains
    return K


def verdict(abscissa: float, tolerance: float) -> str:
    return "asymptotically stable" if abscissa < -tolerance else ("unstable" if abscissa > tolerance else "marginal")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="vehicles on the ring")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--tau", type=float, default=0.3, help="reaction delay of the delayed ring, s")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: N = 20, once")
    args = parser.parse_args()
    if args.smoke:
        args.n, args.repeat = 20, 1
    n = args.n
    model = idm(**FLOW_IDM)
    ring = RingRoad(n, hdv=model, s_eq=GAP)
    ring.linearizations  # the symbolic linearization is not part of the timing

    start = time.perf_counter()
    reduced = ring.plant.reduced().A
    build = time.perf_counter() - start
    times: dict[str, list[float]] = {"closed": [], "dense": []}
    for _ in range(args.repeat):
        start = time.perf_counter()
        closed = ring_spectrum(ring)
        times["closed"].append(time.perf_counter() - start)
        start = time.perf_counter()
        dense = np.linalg.eigvals(reduced)
        times["dense"].append(time.perf_counter() - start)
    t_closed, t_dense = min(times["closed"]), min(times["dense"])
    dense_abscissa = float(dense.real.max())
    tolerance = RING_STABILITY_RTOL * float(np.abs(ring.plant.A).sum(axis=1).max())
    print(f"ring of N = {n} identical IDM drivers (Flow's density, s* = {GAP:.4f} m), best of {args.repeat}:")
    print(f"  closed form, mode by mode        {t_closed:8.4f} s   spectral abscissa {closed.spectral_abscissa:+.6e} "
          f"1/s, {closed.verdict}")
    print(f"  numpy dense eig, reduced ring    {t_dense:8.4f} s   spectral abscissa {dense_abscissa:+.6e} 1/s, "
          f"{verdict(dense_abscissa, tolerance)}   ratio {t_dense / t_closed:.1f}x")
    print(f"  largest distance closed form - dense: {set_distance(closed.eigenvalues, dense):.1e} "
          f"({dense.size} eigenvalues); building the dense matrices (not timed above): {build:.3f} s")

    start = time.perf_counter()
    delayed = ring_spectrum(ring, delays=Delays(hdv=args.tau))
    t_delayed = time.perf_counter() - start
    print(f"  delayed closed form, tau = {args.tau:g} s   {t_delayed:8.4f} s   spectral abscissa "
          f"{delayed.spectral_abscissa:+.6e} 1/s, {delayed.verdict}")

    cavs = tuple(range(CAV_EVERY - 1, n, CAV_EVERY))
    mixed = RingRoad(n, cavs, hdv=model, s_eq=GAP)
    start = time.perf_counter()
    plant = mixed.plant
    K = local_gain(plant)
    spectrum = ring_spectrum(plant, K)
    t_mixed = time.perf_counter() - start
    print(f"mixed ring of N = {n}, {len(cavs)} CAVs (every {CAV_EVERY}th), local gain, dense route "
          f"(matrices included): {t_mixed:.3f} s   spectral abscissa {spectrum.spectral_abscissa:+.6e} 1/s, "
          f"{spectrum.verdict}")


if __name__ == "__main__":
    main()
