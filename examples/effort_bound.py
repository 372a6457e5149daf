"""What a bound on the CAV's control effort buys under reaction delays: MSL(4) at H = 1.5 s, robust to HDV delays up to
0.3 s, with and without ``max_acceleration_gain = 2`` 1/s, against LQR, in the simulator.

The practical design of ``practical_rates.py`` (no effort bound) asks its MSL(4) CAVs for up to 12 m/s^2 per m/s of
the lead's velocity when every HDV reacts after 0.3 s (LQR: 1.74); the simulator clips accelerations at +-2 m/s^2,
and those gains then collide at p = 0.2-0.4 where LQR does not. This script optimizes the same row with the bound
(the same gains as ``practical_rates.py``'s row), then simulates the three designs (the paper's 3 m/s head
dip, N = 100, 20 placements) at the bounded design's reported rate and at p = 0.2, 0.3, 0.4, delay-free and with
every HDV at 0.3 s, into ``docs/optimal_rates/effort.csv`` (the table of docs/optimal.md, ``--markdown``). The bound
is the default of :class:`~symplatoon.optimal.options.OptimizationOptions` now; the unbounded gains are those made
before it (``docs/gains/practical_unbounded/``).

Run from the repository root: ``python examples/effort_bound.py`` (about 3 min of optimization and 5 min of
simulation on one core), ``--markdown`` (the table only), ``--out DIR`` (instead of ``docs/``); ``--smoke``
(tests/test_examples.py): MSL(2), nominal, A = 1 1/s, one search, a tiny simulation, into the current folder.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

import symplatoon as sp
from symplatoon import OptimizationOptions, optimize_gains, simulate
from symplatoon.optimal.spacing import acceleration_gains
from symplatoon.optimal.uncertainty import WorstCase

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
COLUMNS = ("design", "worst_case", "acceleration_gain", "worst_case_acceleration_gain", "rate", "hdv_delay", "sd",
           "mad", "min_gap", "collisions", "runs")


def designs(docs: Path, smoke: bool) -> tuple[sp.Topology, float, dict[str, tuple[object, dict]]]:
    """The topology, the bounded design's reported (worst-case) rate and the three designs: LQR, the unbounded
    practical gains, the effort-bounded ones (optimized here), each with its facts (worst-case rate, acceleration
    gains nominal and over the set)."""
    topology = sp.Topology.msl(2 if smoke else 4)
    options = OptimizationOptions(max_time_gap=2.0, starts=1, max_acceleration_gain=1.0) if smoke else \
        OptimizationOptions(max_time_gap=1.5, robust_delay=0.3, max_acceleration_gain=2.0)
    bounded = optimize_gains(topology, options=options)
    shipped = docs / "gains" / "practical" / "msl4_h1.5_delay0.3.json"  # the same row of practical_rates.py
    if not smoke and shipped.exists():
        same = all(np.array_equal(K, sp.PrecomputedDesign.load(shipped)(p))
                   for K, p in zip(bounded.gains, bounded.design().plants))
        print(f"the same gains as {shipped.relative_to(docs.parent)}: {same}", file=sys.stderr)
    facts = {"worst_case": bounded.worst_case_critical_penetration,
             "acceleration_gain": max(bounded.acceleration_gains),
             "worst_case_acceleration_gain": max(bounded.worst_case_acceleration_gains)}
    setup = sp.TrafficSetup()
    plants = [setup.plant(shape) for shape in topology.platoons]
    worst = WorstCase(topology, setup, options, plants)

    def efforts(design: object) -> dict:
        gains = [design(plant) for plant in plants]
        return {"acceleration_gain": max(acceleration_gains(plants, gains)),
                "worst_case_acceleration_gain": max(a for a, _, _ in worst.acceleration_gains(gains))}

    lqr = {"worst_case": bounded.lqr_worst_case_critical_penetration, **efforts(sp.LQRDesign())}
    out: dict[str, tuple[object, dict]] = {"LQR": (sp.LQRDesign(), lqr),
                                           f"A <= {options.max_acceleration_gain:g}": (bounded.design(), facts)}
    if not smoke:
        path = docs / "gains" / "practical_unbounded" / "msl4_h1.5_delay0.3.json"
        unbounded = sp.PrecomputedDesign.load(path)
        shipped = json.loads(path.read_text(encoding="utf-8"))["metadata"]["worst_case_critical_penetration"]
        out["no effort bound"] = (unbounded, {"worst_case": shipped, **efforts(unbounded)})
    return topology, float(bounded.worst_case_critical_penetration), out


def main(docs: Path, smoke: bool) -> None:
    topology, reported, chosen = designs(docs, smoke)
    rates = (0.5,) if smoke else (round(reported, 4), 0.2, 0.3, 0.4)
    delays = (0.0,) if smoke else (0.0, 0.3)
    runs, vehicles = (2, 20) if smoke else (20, 100)
    path = docs / "optimal_rates" / "effort.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for delay in delays:
        for p in rates:
            for label, (design, facts) in chosen.items():
                setup = sp.TrafficSetup(design=design, delays=sp.Delays(hdv=delay))
                run = simulate(topology, p, seed=0, n_runs=runs, n_vehicles=vehicles, setup=setup)
                rows.append({"design": label, **facts, "rate": p, "hdv_delay": delay, "sd": float(np.mean(run.sd)),
                             "mad": float(np.mean(run.mad)), "min_gap": float(np.min(run.min_gap)),
                             "collisions": int(np.sum(run.collision)), "runs": runs})
                print(rows[-1], file=sys.stderr, flush=True)
    staged = path.with_suffix(".csv.part")
    with staged.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows({c: row.get(c, "") for c in COLUMNS} for row in rows)
    staged.replace(path)
    print(markdown(docs))


def markdown(docs: Path) -> str:
    """The simulator table: per HDV delay and rate, each design's SD, smallest gap and collisions."""
    with (docs / "optimal_rates" / "effort.csv").open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    lines = ["| HDV delay | p | design | worst case | accel. gain (over the set) | SD | smallest gap | collisions |",
             "|---|---|---|---|---|---|---|---|"]
    for row in rows:
        gain = f"{float(row['acceleration_gain']):.2f} ({float(row['worst_case_acceleration_gain']):.2f})" \
            if row["acceleration_gain"] else "-"
        worst = f"{float(row['worst_case']):.4f}" if row["worst_case"] else "-"
        lines.append(f"| {float(row['hdv_delay']):g} s | {float(row['rate']):g} | {row['design']} | {worst} | {gain} | "
                     f"{float(row['sd']):.2f} | {float(row['min_gap']):.2f} m | {row['collisions']}/{row['runs']} |")
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--markdown", action="store_true", help="print the table of docs/optimal_rates/effort.csv")
    parser.add_argument("--out", type=Path, metavar="DIR", help="the folder of the tables (default: docs/)")
    parser.add_argument("--smoke", action="store_true", help="MSL(2), nominal, A = 1 1/s, tiny simulation, in .")
    args = parser.parse_args()
    docs = Path(".") if args.smoke else (args.out or DOCS)
    if args.markdown:
        print(markdown(docs))
    else:
        main(docs, args.smoke)
