"""Criterion-optimal critical penetration rates, M = 2..8: MPF, MSL, LCC (0 ahead, M-1 behind, replace), CACC.

For every topology and M: LQR and H-infinity critical rates, and the optimised gains
started from each (:func:`symplatoon.optimal.optimize_gains`, default options). Writes
``docs/optimal_rates/{mpf,msl,lcc}.json`` (rates, seconds, solver statuses) and the M = 4 MPF / MSL
gains files ``docs/gains/{mpf,msl}4.json`` (from the better start); ``--plot`` then draws
``docs/figures/optimal_rates.png``. Run from the repository root:
``python examples/optimal_rates.py MSL`` (one family per process), ``python examples/optimal_rates.py --plot``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import symplatoon as sp
from symplatoon._files import atomic_write_text, save_figure
from symplatoon.optimal import optimize_gains

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = {"MPF": sp.Topology.mpf, "MSL": sp.Topology.msl, "LCC": lambda m: sp.Topology.lcc(0, m - 1, "replace")}


def main(families: list[str], sizes: range = range(2, 9)) -> dict:
    rows = []
    cacc = sp.critical_penetration(sp.Topology.cacc()).critical
    for name in families:
        family = FAMILIES[name]
        for m in sizes:
            topology = family(m)
            row = {**topology.to_dict()}
            for start in ("lqr", "hinf"):
                result = optimize_gains(topology, start=start)
                print(f"{topology.label} from {start}: {result.start_critical_penetration:.4f} -> "
                      f"{result.critical_penetration:.4f} ({result.seconds:.1f} s, {len(result.trials)} solves)",
                      file=sys.stderr, flush=True)
                row[f"{start}_critical_penetration"] = result.start_critical_penetration
                row[f"optimised_from_{start}"] = result.critical_penetration
                row[f"seconds_from_{start}"] = round(result.seconds, 2)
                row[f"solver_status_from_{start}"] = result.solver_status
                row[f"_{start}"] = result
            best = min((row["_lqr"], row["_hinf"]), key=lambda r: r.critical_penetration)
            if m == 4 and name in ("MPF", "MSL"):
                best.save(ROOT / "docs" / "gains" / f"{name.lower()}4.json")
            row.pop("_lqr"), row.pop("_hinf")
            rows.append(row)
    payload = {"cacc_critical_penetration": cacc, "rows": rows}
    for name in families:
        part = {"cacc_critical_penetration": cacc, "rows": [r for r in rows if _family(r) == name]}
        atomic_write_text(ROOT / "docs" / "optimal_rates" / f"{name.lower()}.json", json.dumps(part, indent=1) + "\n")
    return payload


def _family(row: dict) -> str:
    return row["topology"]


def merged() -> dict:
    """The per-family files of ``docs/optimal_rates/`` as one table."""
    parts = [json.loads(path.read_text()) for path in sorted((ROOT / "docs" / "optimal_rates").glob("*.json"))]
    return {"cacc_critical_penetration": parts[0]["cacc_critical_penetration"],
            "rows": [row for part in parts for row in part["rows"]]}


def plot(payload: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, name in zip(axes, FAMILIES):
        rows = sorted((r for r in payload["rows"] if _family(r) == name), key=lambda r: r["mps"])
        if not rows:
            continue
        ms = [r["mps"] for r in rows]
        for key, label, style in (("lqr_critical_penetration", "LQR", "o-"),
                                  ("hinf_critical_penetration", "H-infinity", "s-"),
                                  ("optimised_from_lqr", "optimised (from LQR)", "^-"),
                                  ("optimised_from_hinf", "optimised (from H-inf)", "v--")):
            ax.plot(ms, [r[key] for r in rows], style, label=label)
        ax.axhline(payload["cacc_critical_penetration"], color="grey", ls=":", label="CACC")
        ax.set_title(name if name != "LCC" else "LCC (0 ahead, M-1 behind)")
        ax.set_xlabel("maximum platoon size M")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("critical penetration rate")
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    save_figure(figure, ROOT / "docs" / "figures" / "optimal_rates.png")


if __name__ == "__main__":
    # python examples/optimal_rates.py [MPF MSL LCC] (one process per family runs them side by side), then --plot
    if sys.argv[1:] == ["--plot"]:
        plot(merged())
    else:
        main(sys.argv[1:] or list(FAMILIES))
