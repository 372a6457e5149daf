"""Compare LQR, H2, H-infinity and structured designs on the string-stability criterion.

Prints, for MPF and MSL at M = 4, 6, 8, each design's platoon norm ||G_M||inf and its peak
frequency, the H2 norm from v_p to u (control effort), the strict critical penetration rate
and the design time; then plots the aggregate Bode magnitude of every design side by side
(MPF | MSL) at one penetration rate and writes it as a PNG.

    python examples/compare_controllers.py [results/compare_controllers.png] [--penetration 0.3]

``--smoke`` runs M = 2 only (the smoke test, tests/test_examples.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from symplatoon import Topology, compare_designs, default_designs, format_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", nargs="?", default="results/compare_controllers.png", help="PNG path")
    parser.add_argument("--penetration", type=float, default=0.3, help="rate of the Bode plot (default 0.3)")
    parser.add_argument("--mps", type=int, nargs="+", default=[4, 6, 8], help="maximum platoon sizes")
    parser.add_argument("--smoke", action="store_true", help="a tiny size for the smoke test: M = 2 only")
    args = parser.parse_args()
    if args.smoke:
        args.mps = [2]

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    designs = default_designs()
    evaluated = {}
    for mps in args.mps:
        rows = compare_designs(designs, (Topology.mpf(mps), Topology.msl(mps)))
        print(f"M = {mps}")
        for line in format_table([row for row, _ in rows]):
            print("  " + line)
        evaluated[mps] = rows

    mps = args.mps[-1]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    top = 10.0
    for ax, topology in zip(axes, (Topology.mpf(mps), Topology.msl(mps))):
        for row, analysis in evaluated[mps]:
            if row.topology == topology:
                result = analysis.at(args.penetration)
                top = max(top, 1.3 * result.peak_db)
                ax.semilogx(result.omega, result.magnitude_db, label=f"{row.design} (peak {result.peak_db:.2g} dB)")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlim(1e-3, 10.0)  # above ~2 rad/s every curve falls by thousands of dB
        ax.set(title=f"{topology.label}, p = {args.penetration:g}", xlabel="frequency (rad/s)")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("aggregate magnitude (dB)")
    axes[0].set_ylim(-2.0 * top, top)
    fig.tight_layout()
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=120)
    print(f"wrote {output}")


if __name__ == "__main__":
    main()
