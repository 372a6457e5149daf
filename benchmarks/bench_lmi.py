"""Time the H-infinity and H2 syntheses on platoon plants m = 2..10 (states 4..20): LMI against Riccati route.

Each design is timed by both routes of :func:`synthesis.hinf_synthesis` / :func:`synthesis.h2_synthesis`
(``method="lmi"`` with Clarabel, ``method="riccati"``; both certified), plus SCS for the H-infinity
LMI. Target: m = 8 under 1 s with Clarabel. Best of ``--repeat`` runs; ``nan`` marks a solve that
raised (SCS cannot certify the MSL optimum, which needs gains of order 1e7).

    python benchmarks/bench_lmi.py [--repeat 3] [--no-scs]

``--smoke`` (the smoke test, tests/test_benchmarks.py) runs m = 2 and 3 once.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import synthesis
from symplatoon import LQRDesign, Topology, assemble, ovm


def best_of(repeat: int, run: Callable[[], object]) -> float:
    """Best wall time of ``repeat`` runs; NaN when the solve fails (reported as such, not hidden)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        try:
            run()
        except synthesis.SolverError:
            return float("nan")
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-scs", action="store_true", help="skip the SCS peer (slow)")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: m = 2, 3, once")
    args = parser.parse_args()
    sizes = range(2, 4) if args.smoke else range(2, 11)
    if args.smoke:
        args.repeat = 1
    lin = ovm().linearize(15.0)
    synthesis.hinf_synthesis(synthesis.GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))  # warm-up
    print(f"{'topology':<8} {'m':>2} {'n':>3} {'Hinf LMI':>9} {'Hinf Ric':>9} {'LMI/Ric':>7} {'Hinf SCS':>9} "
          f"{'H2 LMI':>8} {'H2 Ric':>8} {'LMI/Ric':>7}")
    for topology in ("MPF", "MSL"):
        for m in sizes:
            plant = assemble(Topology.parse(topology, m), lin)
            Q, R = LQRDesign().weights(plant)
            gp = synthesis.GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)
            hinf = best_of(args.repeat, lambda: synthesis.hinf_synthesis(gp, solver="CLARABEL", method="lmi"))
            hinf_ric = best_of(args.repeat, lambda: synthesis.hinf_synthesis(gp, method="riccati"))
            scs = float("nan") if args.no_scs else best_of(1, lambda: synthesis.hinf_synthesis(gp, solver="SCS"))
            h2 = best_of(args.repeat, lambda: synthesis.h2_synthesis(gp, solver="CLARABEL", method="lmi"))
            h2_ric = best_of(args.repeat, lambda: synthesis.h2_synthesis(gp, method="riccati"))
            print(f"{topology:<8} {m:>2} {2 * m:>3} {hinf:>8.3f}s {hinf_ric:>8.4f}s {hinf / hinf_ric:>7.0f} {scs:>8.3f}s "
                  f"{h2:>7.3f}s {h2_ric:>7.4f}s {h2 / h2_ric:>7.0f}")

if __name__ == "__main__":
    main()
