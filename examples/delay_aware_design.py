"""Critical penetration rate against the reaction time tau: delay-free LQR against the delay-aware LQR.

LQR (designed on the delay-free platoon) and :class:`~symplatoon.design.delay_aware.DelayAwareLQRDesign`
(designed knowing tau), both evaluated exactly with the delay, MPF and MSL at M = 4 and 6, on the
paper's setup (OVM, N = 1000, sigma = actuation = 0). Where no static gain stabilizes the
Pade-approximated platoon (MPF beyond tau = 0.7445 s: its HDVs ahead of the CAV, unreachable from
it, are then unstable themselves), the delay-aware cell reads "no gain". Prints a Markdown table
and the wall time::

    python examples/delay_aware_design.py [--order 3] [--step 0.05]

``--smoke`` runs M = 4 only at tau = 0 and 1 s (the smoke test, tests/test_examples.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from symplatoon import AnalysisError, DelayAwareLQRDesign, Delays, Topology, TrafficSetup, critical_rate_chart

FAMILIES = [[Topology.mpf(4), Topology.mpf(6)], [Topology.msl(4), Topology.msl(6)]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--order", type=int, default=3, help="Pade order (default: 3)")
    parser.add_argument("--step", type=float, default=0.05, help="tau grid step, s (default: 0.05)")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: M = 4, tau = 0 and 1 s")
    args = parser.parse_args()
    families = [family[:1] for family in FAMILIES] if args.smoke else FAMILIES
    topologies = [t for family in families for t in family]
    taus = [round(float(t), 4) for t in np.arange(0.0, 1.0 + 1e-9, 1.0 if args.smoke else args.step)]
    start = time.perf_counter()
    lqr = critical_rate_chart(topologies, taus)
    lqr_seconds = time.perf_counter() - start
    start = time.perf_counter()
    aware: list[list[float | None | str]] = []
    for tau in taus:
        design = DelayAwareLQRDesign(Delays(hdv=tau), order=args.order)
        setup = dataclasses.replace(TrafficSetup(), design=design)
        column: list[float | None | str] = []
        for family in families:
            try:
                column.extend(row[0] for row in critical_rate_chart(family, [tau], setup).rates)
            except AnalysisError:
                column.extend(["no gain"] * len(family))
        aware.append(column)
    aware_seconds = time.perf_counter() - start

    def cell(rate: float | None | str) -> str:
        if isinstance(rate, str):
            return rate
        return "none" if rate is None else ("1" if rate == 1.0 else f"{rate:.4f}")

    names = [f"{t.name} {t.mps}" for t in topologies]
    print("| tau (s) | " + " | ".join(f"{n} LQR | {n} delay-LQR" for n in names) + " |")
    print("|---" * (1 + 2 * len(names)) + "|")
    for j, tau in enumerate(taus):
        cells = [f"{cell(lqr.rates[i][j])} | {cell(aware[j][i])}" for i in range(len(topologies))]
        print(f"| {tau:g} | " + " | ".join(cells) + " |")
    print(f"\nLQR chart: {lqr_seconds:.1f} s; delay-aware (designs included): {aware_seconds:.1f} s")


if __name__ == "__main__":
    main()
