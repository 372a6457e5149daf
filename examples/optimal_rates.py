"""Criterion-optimal critical penetration rates, M = 2..8: MPF, MSL, LCC (0 ahead, M-1 behind, replace), CACC.

For every topology and M: LQR and H-infinity critical rates, and the optimized gains
started from each (:func:`symplatoon.optimal.search.optimize_gains`, default options without a spacing policy
or an effort bound, ``max_time_gap=None, max_acceleration_gain=None``, and the NLP solver of ``--solver``, by default the library's): the unconstrained limit of the
practical table of ``examples/practical_rates.py``. Writes ``docs/optimal_rates/{mpf,msl,lcc}.json`` (IPOPT) or
``docs/optimal_rates/{mpf,msl,lcc}_slsqp.json`` (SLSQP): rates, seconds, solver statuses, and the
M = 4 MPF / MSL gains files ``docs/gains/{mpf,msl}4.json`` when the better start beats the gains
already saved there (so they hold the best over all routes); ``--plot`` then draws
``docs/figures/optimal_rates.png``; ``--margins`` runs the margin study of MPF(4) and MSL(4)
(critical rate against the stability margin, with the gap deviations it costs; ``MARGIN_SOLVER``) into
``docs/optimal_rates/margins.json``. A family whose searches all fail is retried with more solver
iterations (``RETRY_MAX_ITER``; the row records ``max_iter_from_*``); rows are written as they
finish and an interrupted run resumes. Run from the repository root:
``python examples/optimal_rates.py [--solver ipopt] MSL`` (one family per process),
``python examples/optimal_rates.py --plot``. ``--out DIR`` writes (and resumes from) ``DIR`` in place of
``docs/``; ``--smoke`` (the smoke test, tests/test_examples.py) optimizes MPF at M = 2 only (or the
families given), one search per start, into ``--out`` (by default the current folder), then draws the
figure from those tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import symplatoon as sp
from symplatoon import (
    SOLVERS,
    AnalysisError,
    HinfDesign,
    OptimizationOptions,
    OptimizedGains,
    PrecomputedDesign,
    optimize_gains,
    spacing_peak,
    spectral_abscissa,
)
from symplatoon._files import atomic_write_text, save_figure

ROOT = Path(__file__).resolve().parents[1]
#: The folder of the tables, gains and figure (``--out`` replaces it).
DOCS = ROOT / "docs"
#: Stability margins (1/s) of the margin study, the simulated rate and placements.
MARGINS = (0.05, 0.1, 0.2, 0.5, 1.0)
SIMULATION_RATE = 0.35
SIMULATION_RUNS = 5
#: The solver of the margin study (the one it was made with; the README's margin table).
MARGIN_SOLVER = "ipopt"
#: Solver iterations per solve of the second attempt when every solve of the first failed.
RETRY_MAX_ITER = 1000
FAMILIES = {"MPF": sp.Topology.mpf, "MSL": sp.Topology.msl, "LCC": lambda m: sp.Topology.lcc(0, m - 1, "replace")}


def main(families: list[str], sizes: range = range(2, 9), solver: str = OptimizationOptions().solver,
         docs: Path = DOCS, starts: int | None = None) -> dict:
    rows = []
    cacc = sp.critical_penetration(sp.Topology.cacc()).critical
    for name in families:
        path = table_path(name, solver, docs)
        done = {r["mps"]: r for r in json.loads(path.read_text())["rows"]} if path.exists() else {}
        family_rows = []
        for m in sizes:
            if m in done:  # resume: a row written by an earlier (interrupted) run
                family_rows.append(done[m])
                continue
            topology = family(name, m)
            row = {**topology.to_dict(), "solver": solver}
            results = {}
            for start in ("lqr", "hinf"):
                clock = time.perf_counter()
                try:
                    result = optimize(topology, start, solver=solver, starts=starts)
                except AnalysisError as exc:  # every solve failed, twice: no gains, the statuses are the result
                    print(f"{topology.label} from {start}: {exc}", file=sys.stderr, flush=True)
                    row[f"optimized_from_{start}"] = None
                    row[f"seconds_from_{start}"] = round(time.perf_counter() - clock, 2)
                    row[f"solver_status_from_{start}"] = str(exc)
                    continue
                row[f"max_iter_from_{start}"] = result.options.max_iter
                print(f"{topology.label} from {start}: {result.start_critical_penetration} -> "
                      f"{result.critical_penetration} ({result.seconds:.1f} s, {len(result.trials)} solves)",
                      file=sys.stderr, flush=True)
                row[f"{start}_critical_penetration"] = result.start_critical_penetration
                row[f"optimized_from_{start}"] = result.critical_penetration
                row[f"seconds_from_{start}"] = round(result.seconds, 2)
                row[f"solver_status_from_{start}"] = result.solver_status
                row[f"searches_from_{start}"] = list(result.searches)
                row[f"spread_from_{start}"] = result.spread
                row[f"spectral_abscissa_from_{start}"] = max(result.spectral_abscissa)
                results[start] = result
            for start in ("lqr", "hinf"):  # the starting rates also when the optimizer failed
                row.setdefault(f"{start}_critical_penetration", start_rate(topology, start))
            row.update(best_of(row))
            best_start = min(results, key=lambda s: _rate(results[s].critical_penetration), default=None)
            if m == 4 and name in ("MPF", "MSL") and best_start is not None:
                save_if_better(results[best_start], docs / "gains" / f"{name.lower()}4.json")
            family_rows.append(row)
            # written after every row, so an interrupted run keeps what finished (rows of other M kept)
            kept = {**done, **{r["mps"]: r for r in family_rows}}
            part = {"cacc_critical_penetration": cacc, "rows": [kept[k] for k in sorted(kept)]}
            atomic_write_text(path, json.dumps(part, indent=1) + "\n")
        rows.extend(family_rows)
    return {"cacc_critical_penetration": cacc, "rows": rows}


def table_path(name: str, solver: str, docs: Path = DOCS) -> Path:
    """``docs/optimal_rates/mpf.json`` (IPOPT, the first table) or ``docs/optimal_rates/mpf_slsqp.json``."""
    return docs / "optimal_rates" / f"{name.lower()}{'' if solver == 'ipopt' else '_' + solver}.json"


def save_if_better(result: OptimizedGains, path: Path) -> None:
    """Save the gains unless ``path`` already holds gains with a lower (or equal) verified rate that keep
    their margin (eigenvalues of every ``A - B K``; gains that break it are replaced)."""
    if path.exists():
        saved = json.loads(path.read_text())["metadata"]
        design = PrecomputedDesign.load(path)
        keeps = all(spectral_abscissa(plant.closed_loop_matrix(K)) <= -saved["margin"]
                    for plant, K in zip(design.plants, design.gains))
        if keeps and saved["critical_penetration"] is not None \
                and saved["critical_penetration"] <= _rate(result.critical_penetration):
            return
    result.save(path)


def family(name: str, m: int) -> sp.Topology:
    """The topology of family ``name`` at maximum platoon size ``m``."""
    return FAMILIES[name](m)


def optimize(topology: sp.Topology, start: str = "lqr", margin: float | None = None,
             solver: str = OptimizationOptions().solver, starts: int | None = None) -> OptimizedGains:
    """:func:`optimize_gains` with the default options (or another ``margin``, or ``starts`` searches) and
    ``solver``, without a spacing policy or an effort bound (``max_time_gap=None, max_acceleration_gain=None``:
    these are the unconstrained tables, the limit of
    ``examples/practical_rates.py``); if every solve fails, once more with ``RETRY_MAX_ITER`` iterations per solve
    (the larger MPF platoons need more)."""
    options = OptimizationOptions(solver=solver, max_time_gap=None, max_acceleration_gain=None)
    if margin is not None:
        options = dataclasses.replace(options, margin=margin)
    if starts is not None:
        options = dataclasses.replace(options, starts=starts)
    try:
        return optimize_gains(topology, start=start, options=options)
    except AnalysisError as exc:
        print(f"{topology.label} from {start}: {exc}; again with max_iter = {RETRY_MAX_ITER}", file=sys.stderr, flush=True)
        return optimize_gains(topology, start=start, options=dataclasses.replace(options, max_iter=RETRY_MAX_ITER))


def best_of(row: dict) -> dict:
    """The lowest verified rate of a row, over both optimized designs and both starting designs.

    A start is a candidate too: where the optimizer failed from one start, the best design known
    may be that start itself. Returns ``best_critical_penetration`` and ``best_from``.
    """
    candidates = {"optimized from LQR": row["optimized_from_lqr"], "optimized from H-inf": row["optimized_from_hinf"],
                  "LQR": row["lqr_critical_penetration"], "H-inf": row["hinf_critical_penetration"]}
    source = min(candidates, key=lambda key: _rate(candidates[key]))
    return {"best_critical_penetration": candidates[source], "best_from": source}


def start_rate(topology: sp.Topology, start: str) -> float | None:
    """The verified critical rate of the starting design (LQR or H-infinity)."""
    design = sp.LQRDesign() if start == "lqr" else HinfDesign()
    return sp.critical_penetration(topology, sp.TrafficSetup(design=design)).critical


def _rate(value: float | None) -> float:
    """A critical rate for comparisons (None: never string stable)."""
    return math.inf if value is None else value


def _family(row: dict) -> str:
    return row["topology"]


def merged(docs: Path = DOCS) -> dict:
    """The per-family, per-solver files of ``docs/optimal_rates/`` as one table (rows carry ``solver``)."""
    parts = [(solver, json.loads(table_path(name, solver, docs).read_text())) for name in FAMILIES
             for solver in SOLVERS if table_path(name, solver, docs).exists()]
    return {"cacc_critical_penetration": parts[0][1]["cacc_critical_penetration"],
            "rows": [{"solver": solver, **row} for solver, part in parts for row in part["rows"]]}


def margin_study(margins: tuple[float, ...] = MARGINS, p_sim: float = SIMULATION_RATE, docs: Path = DOCS) -> dict:
    """MPF(4) and MSL(4) optimized from LQR at each stability margin, with the physical price.

    Per design: the verified critical rate, the slowest pole, the largest gap deviation per unit
    velocity deviation of the vehicle ahead (:func:`~symplatoon.optimal.spacing.spacing_peak`, worst
    platoon shape) and, in the nonlinear simulator at ``p_sim`` (the paper's 3 m/s dip of the
    head, N = 100, ``SIMULATION_RUNS`` placements), SD, MAD and the minimum gap.
    Writes ``docs/optimal_rates/margins.json``.
    """
    from symplatoon import simulate

    rows = []
    for topology in (sp.Topology.mpf(4), sp.Topology.msl(4)):
        designs: list[tuple[float | None, sp.TrafficSetup, float | None, float]] = []
        lqr_setup = sp.TrafficSetup()
        plants = [lqr_setup.plant(s) for s in topology.platoons]
        lqr_gains = [lqr_setup.gain(plant) for plant in plants]
        designs.append((None, lqr_setup, sp.critical_penetration(topology).critical,
                        max(spectral_abscissa(plant.closed_loop_matrix(K)) for plant, K in zip(plants, lqr_gains))))
        results = {}
        for margin in margins:
            try:
                result = optimize(topology, margin=margin, solver=MARGIN_SOLVER)
            except AnalysisError as exc:  # e.g. a margin beyond the uncontrollable HDV poles ahead of an MPF CAV
                print(f"{topology.label}, margin {margin:g}: {exc}", file=sys.stderr, flush=True)
                rows.append({**topology.to_dict(), "design": "optimized", "margin": margin,
                             "critical_penetration": None, "max_iter": RETRY_MAX_ITER, "solver_status": str(exc),
                             "uncontrollable_abscissa": uncontrollable_abscissa(plants)})
                continue
            print(f"{topology.label}, margin {margin:g}: {result.critical_penetration} ({result.seconds:.1f} s)",
                  file=sys.stderr, flush=True)
            results[margin] = result
            designs.append((margin, sp.TrafficSetup(design=result.design()), result.critical_penetration,
                            max(result.spectral_abscissa)))
        for margin, setup, critical, abscissa in designs:
            gains = lqr_gains if margin is None else results[margin].gains
            peak, frequency, vehicle, shape = max(spacing_peak(plant, K) + (str(plant.platoon),)
                                                  for plant, K in zip(plants, gains))
            run = simulate(topology, p_sim, seed=0, n_runs=SIMULATION_RUNS, n_vehicles=100, setup=setup)
            rows.append({**topology.to_dict(), "design": "LQR" if margin is None else "optimized", "margin": margin,
                         "max_iter": None if margin is None else results[margin].options.max_iter,
                         "critical_penetration": critical, "spectral_abscissa": abscissa,
                         "spacing_peak": peak, "spacing_peak_frequency": frequency,
                         "spacing_peak_vehicle": vehicle, "spacing_peak_shape": shape,
                         "simulated_rate": p_sim, "sd": float(np.mean(run.sd)), "mad": float(np.mean(run.mad)),
                         "min_gap": float(np.min(run.min_gap)), "collisions": int(np.sum(run.collision))})
            print(rows[-1], file=sys.stderr, flush=True)
    payload = {"s_eq": sp.TrafficSetup().hdv_linearization.s_eq, "rows": rows}
    atomic_write_text(docs / "optimal_rates" / "margins.json", json.dumps(payload, indent=1) + "\n")
    return payload


def uncontrollable_abscissa(plants: list) -> float | None:
    """The largest real part of the platoons' poles that no gain moves (eigenvalues of ``A - B K`` for
    every ``K``: those common to the open loop and to a random closed loop), or None if there are none."""
    rng = np.random.default_rng(0)
    fixed = []
    for plant in plants:
        open_loop = np.linalg.eigvals(plant.A)
        moved = np.linalg.eigvals(plant.closed_loop_matrix(rng.standard_normal((1, plant.n_states))))
        fixed += [z.real for z in open_loop if np.min(np.abs(moved - z)) < 1e-6]
    return max(fixed) if fixed else None


def plot(payload: dict, docs: Path = DOCS) -> None:
    """LQR, H-infinity and the optimized rates per solver (the better of its two starts), per family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, name in zip(axes, FAMILIES):
        by_solver = {solver: sorted((r for r in payload["rows"] if _family(r) == name and r["solver"] == solver),
                                    key=lambda r: r["mps"]) for solver in SOLVERS}
        first = by_solver["ipopt"] or by_solver["slsqp"]
        if not first:
            continue
        ms = [r["mps"] for r in first]
        for key, label, style in (("lqr_critical_penetration", "LQR", "o-"),
                                  ("hinf_critical_penetration", "H-infinity", "s-")):
            ax.plot(ms, [math.nan if r[key] is None else r[key] for r in first], style, label=label)
        for solver, style in zip(SOLVERS, ("^-", "v--")):
            rows = by_solver[solver]
            best = [min(_rate(r["optimized_from_lqr"]), _rate(r["optimized_from_hinf"])) for r in rows]
            ax.plot([r["mps"] for r in rows], [math.nan if math.isinf(b) else b for b in best], style,
                    label=f"optimized, {solver.upper()}")
        ax.axhline(payload["cacc_critical_penetration"], color="gray", ls=":", label="CACC")
        ax.set_title(name if name != "LCC" else "LCC (0 ahead, M-1 behind)")
        ax.set_xlabel("maximum platoon size M")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("critical penetration rate")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    save_figure(figure, docs / "figures" / "optimal_rates.png")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="criterion-optimal critical rates, M = 2..8 (see the module text)")
    parser.add_argument("families", nargs="*", metavar="FAMILY", help=f"of {list(FAMILIES)}; default: all")
    parser.add_argument("--solver", choices=SOLVERS, default=OptimizationOptions().solver,
                        help=f"the NLP solver (default: the library's, {OptimizationOptions().solver})")
    parser.add_argument("--mps", type=int, nargs="+", metavar="M", help="only these M (default: 2..8)")
    parser.add_argument("--plot", action="store_true", help="draw docs/figures/optimal_rates.png from the tables")
    parser.add_argument("--margins", action="store_true",
                        help=f"the margin study of MPF(4) and MSL(4) ({MARGIN_SOLVER.upper()})")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="the folder of the tables, gains and figure (default: docs/; with --smoke: .)")
    parser.add_argument("--smoke", action="store_true",
                        help="a tiny size for the smoke test: MPF at M = 2 (or --mps), one search, then the figure")
    args = parser.parse_args()
    if set(args.families) - set(FAMILIES):
        parser.error(f"FAMILY must be among {list(FAMILIES)}; got {args.families}")
    docs = args.out or (Path.cwd() if args.smoke else DOCS)
    if args.smoke:
        main(args.families or ["MPF"], sizes=args.mps or [2], solver=args.solver, docs=docs, starts=1)
        plot(merged(docs), docs)
    elif args.plot:
        plot(merged(docs), docs)
    elif args.margins:
        margin_study(docs=docs)
    else:
        main(args.families or list(FAMILIES), sizes=args.mps or range(2, 9), solver=args.solver, docs=docs)
