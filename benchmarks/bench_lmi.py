"""Time the H-infinity and H2 LMIs on platoon plants m = 2..10 (states 4..20).

Peers in the same run: the Riccati LQR for the H2 LMI (same gain, see tests) and SCS for the
H-infinity LMI. Target: m = 8 under 1 s with Clarabel. Best of ``--repeat`` runs; ``nan`` marks
a solve that raised (SCS cannot certify the MSL optimum, which needs gains of order 1e7).

    python benchmarks/bench_lmi.py [--repeat 3] [--no-scs]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import synthesis
from symplatoon.design import LQRDesign
from symplatoon.models import ovm
from symplatoon.platoon import assemble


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
    args = parser.parse_args()
    lin = ovm().linearize(15.0)
    synthesis.hinf_synthesis(synthesis.GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))  # warm-up
    print(f"{'topology':<8} {'m':>2} {'n':>3} {'Hinf Clarabel':>13} {'Hinf SCS':>9} {'SCS/Clar':>8} "
          f"{'H2 Clarabel':>11} {'LQR Riccati':>11} {'H2/LQR':>7}")
    for topology in ("MPF", "MSL"):
        for m in range(2, 11):
            plant = assemble(Topology.parse(topology, m), lin)
            Q, R = LQRDesign().weights(plant)
            gp = synthesis.GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)
            hinf = best_of(args.repeat, lambda: synthesis.hinf_synthesis(gp, solver="CLARABEL"))
            scs = float("nan") if args.no_scs else best_of(1, lambda: synthesis.hinf_synthesis(gp, solver="SCS"))
            h2 = best_of(args.repeat, lambda: synthesis.h2_synthesis(gp, solver="CLARABEL"))
            riccati = best_of(args.repeat, lambda: synthesis.lqr(plant.A, plant.B, Q, R))
            print(f"{topology:<8} {m:>2} {2 * m:>3} {hinf:>12.3f}s {scs:>8.3f}s {scs / hinf:>8.1f} "
                  f"{h2:>10.3f}s {riccati:>10.4f}s {h2 / riccati:>7.0f}")


if __name__ == "__main__":
    main()
