"""Criterion-optimal rates a practitioner could deploy, M = 2..8: MPF, MSL and the best LCC split, under a spacing
policy (every vehicle's gap deviation per m/s at most H = 1.0, 1.5, 2.0 s) and an uncertainty set (none, HDV reaction
delays in [0, 0.3] s, a +-10 % box of the HDV parameters), beside LQR and H-infinity evaluated under the same delays
and boxes.

Each row is one :func:`symplatoon.optimal.search.optimize_gains` from LQR (default options: SLSQP, margin 0.1, three
deterministic searches, the default effort bound ``max_acceleration_gain = 2`` 1/s) with ``max_time_gap=H`` and the
row's ``robust_delay`` / ``robust_percent``; its rate is the
verified worst case (:mod:`symplatoon.optimal.uncertainty`), its nominal rate beside it. The LQR and H-infinity
columns are the same verified worst case of their gains (:class:`~symplatoon.optimal.uncertainty.WorstCase`), with
their own time gaps and acceleration gains (they are not constrained: a time gap above H says the design breaks the
policy). The rows made before the effort bound existed are kept in ``docs/optimal_rates/practical_unbounded.csv``
(their MPF/MSL M = 4 gains in ``docs/gains/practical_unbounded/``). The best LCC
split under LQR is LCC (0 ahead, M-1 behind, replace) at every M = 2..10 (``symplatoon split``; README, Splits).

Rows go to ``docs/optimal_rates/practical.csv`` as they finish; a run resumes (rows already there are skipped), so
it can be stopped and restarted; each row's gains go to ``docs/gains/practical/`` (the MPF/MSL rows of M = 4 and every
row made since: the others were made before rows saved their gains). ``--nonlinear [--mps M ...]`` simulates the rows
(of every M, or of ``--mps``) whose gains are there (the paper's 3 m/s head dip,
N = 100, 20 placements, at the row's reported rate) against LQR at the same rate, delay-free and, for the delay
rows, with every HDV at the largest delay, into ``docs/optimal_rates/practical_nonlinear.csv``. Every run uses the
simulator's default scheme (semi-implicit Euler, ``dt = 0.1`` s); the delay rows are also run at ``dt = 0.01`` s,
where the integration has converged: an optimized design can sit at the criterion's edge in a band near 1.5 rad/s
under the delay, where the coarse scheme raises a platoon's response by up to 40 % (docs/optimal.md, the nonlinear
check). SD and MAD are the paper's sums over samples, so they compare designs at one ``dt`` only. Run from the
repository root: ``python examples/practical_rates.py [--mps 4 ...] [--family MPF ...] [--gap 1.5 ...] [--set
nominal ...]``, ``python examples/practical_rates.py --nonlinear``, ``--markdown`` (the README table and how much
of it is done); ``--out DIR`` writes into ``DIR`` instead of
``docs/``; ``--smoke`` (tests/test_examples.py) runs MPF(2) at H = 2 s, nominal, one search, into the current folder.
"""

from __future__ import annotations

import argparse
import collections
import csv
import dataclasses
import itertools
import sys
import time
from pathlib import Path

import numpy as np

import symplatoon as sp
from symplatoon import AnalysisError, HinfDesign, OptimizationOptions, optimize_gains
from symplatoon.optimal.spacing import time_gaps
from symplatoon.optimal.uncertainty import WorstCase

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FAMILIES = {"MPF": sp.Topology.mpf, "MSL": sp.Topology.msl, "LCC": lambda m: sp.Topology.lcc(0, m - 1, "replace")}
#: The spacing policies, s, and the uncertainty sets of the table.
GAPS = (2.0, 1.5, 1.0)
SETS = {"nominal": {}, "delay 0.3": {"robust_delay": 0.3}, "robust 10": {"robust_percent": 10.0}}
#: M in the order the rows are computed (M = 4 first: the rows the README quotes).
SIZES = (4, 2, 3, 5, 6, 7, 8)
COLUMNS = ("topology", "ahead", "behind", "cav_law", "mps", "max_time_gap", "set", "robust_delay", "robust_percent",
           "worst_case", "nominal", "searches", "spread", "time_gap", "worst_case_time_gap", "spectral_abscissa",
           "lqr_worst_case", "lqr_nominal", "lqr_time_gap", "lqr_worst_case_time_gap", "hinf_worst_case",
           "hinf_nominal", "hinf_time_gap", "hinf_worst_case_time_gap", "acceleration_gain",
           "worst_case_acceleration_gain", "lqr_worst_case_acceleration_gain", "hinf_worst_case_acceleration_gain",
           "solves", "seconds", "status")
#: The nonlinear check: placements, vehicles, and the rows it runs for.
RUNS, VEHICLES = 20, 100
NONLINEAR_COLUMNS = ("topology", "mps", "max_time_gap", "set", "rate", "hdv_delay", "dt", "design", "sd", "mad",
                     "min_gap", "collisions", "runs")
#: The simulator's default step and the converged one the delay rows are also run at, s.
DEFAULT_STEP, FINE_STEP = 0.1, 0.01


def table_path(docs: Path, unbounded: bool = False) -> Path:
    """The table's CSV (``unbounded``: the rows made before the effort bound existed)."""
    return docs / "optimal_rates" / ("practical_unbounded.csv" if unbounded else "practical.csv")


def _done(path: Path, key_columns: tuple[str, ...]) -> dict[tuple[str, ...], dict[str, str]]:
    if not path.exists():
        return {}
    with path.open(newline="", encoding="utf-8") as handle:
        return {tuple(row[c] for c in key_columns): row for row in csv.DictReader(handle)}


def _append(path: Path, columns: tuple[str, ...], row: dict) -> None:
    """One CSV row, flushed at once (a header first if the file is new)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not path.exists()
    with path.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        if new:
            writer.writeheader()
        writer.writerow({c: _cell(row.get(c)) for c in columns})


def _cell(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return " ".join("" if v is None else repr(v) for v in value)
    return value


def _key(topology: sp.Topology, gap: float, name: str) -> tuple[str, ...]:
    return (topology.name, str(topology.mps), repr(gap), name)


_BASELINES: dict[tuple[str, int, str], dict] = {}


def baselines(topology: sp.Topology, name: str) -> dict:
    """LQR and H-infinity under the set ``name``: worst case, nominal rate, largest time gap nominal and over the set
    (once per process)."""
    key = (topology.name, topology.mps, name)
    if key not in _BASELINES:
        options = OptimizationOptions(**SETS[name])
        out = {}
        for label, design in (("lqr", sp.LQRDesign()), ("hinf", HinfDesign())):
            setup = sp.TrafficSetup(design=design)
            plants = [setup.plant(shape) for shape in topology.platoons]
            gains = [setup.gain(plant) for plant in plants]
            worst = WorstCase(topology, sp.TrafficSetup(), options, plants)
            result = worst.critical(gains)
            out.update({f"{label}_worst_case": result.critical,
                        f"{label}_nominal": result.by_delay[0]["critical_penetration"],
                        f"{label}_time_gap": max(time_gaps(plants, gains)),
                        f"{label}_worst_case_time_gap": max(gap for gap, _, _ in worst.time_gaps(gains)),
                        f"{label}_worst_case_acceleration_gain": max(a for a, _, _ in worst.acceleration_gains(gains))})
        _BASELINES[key] = out
    return _BASELINES[key]


def gains_path(docs: Path, topology: sp.Topology, gap: float, name: str) -> Path:
    """``docs/gains/practical/mpf4_h1.5_delay0.3.json``: the gains of a row (the nonlinear check's)."""
    return docs / "gains" / "practical" / f"{topology.name.lower()}{topology.mps}_h{gap:g}_{name.replace(' ', '')}.json"


def row(topology: sp.Topology, gap: float, name: str, starts: int | None = None, docs: Path | None = None) -> dict:
    """One row of the table (see the module text); with ``docs``, its gains are saved (:func:`gains_path`, with the
    constraints they were made under)."""
    options = OptimizationOptions(max_time_gap=gap, **SETS[name])
    if starts is not None:
        options = dataclasses.replace(options, starts=starts)
    out = {**topology.to_dict(), "max_time_gap": gap, "set": name, "robust_delay": options.robust_delay,
           "robust_percent": options.robust_percent, **baselines(topology, name)}
    clock = time.perf_counter()
    try:
        result = optimize_gains(topology, options=options)
    except AnalysisError as exc:
        return {**out, "seconds": round(time.perf_counter() - clock, 1), "status": str(exc)}
    if docs is not None:
        gains_path(docs, topology, gap, name).parent.mkdir(parents=True, exist_ok=True)
        result.save(gains_path(docs, topology, gap, name))
    return {**out, "worst_case": result.worst_case_critical_penetration, "nominal": result.critical_penetration,
            "searches": list(result.searches), "spread": result.spread, "time_gap": max(result.time_gaps),
            "worst_case_time_gap": max(result.worst_case_time_gaps),
            "acceleration_gain": max(result.acceleration_gains),
            "worst_case_acceleration_gain": max(result.worst_case_acceleration_gains),
            "spectral_abscissa": max(result.spectral_abscissa), "solves": len(result.trials),
            "seconds": round(result.seconds, 1), "status": result.solver_status}


def main(families: list[str], sizes: tuple[int, ...], gaps: tuple[float, ...], sets: list[str], docs: Path = DOCS,
         starts: int | None = None) -> None:
    path = table_path(docs)
    done = _done(path, ("topology", "mps", "max_time_gap", "set"))
    for m in sizes:
        for family in families:
            topology = FAMILIES[family](m)
            for name in sets:
                for gap in gaps:
                    if _key(topology, gap, name) in done:
                        continue
                    result = row(topology, gap, name, starts, docs)
                    _append(path, COLUMNS, result)
                    print(f"{topology.label}, H = {gap:g} s, {name}: worst case {result.get('worst_case')} "
                          f"(nominal {result.get('nominal')}; LQR {result['lqr_worst_case']}, H-inf "
                          f"{result['hinf_worst_case']}), {result['seconds']} s", file=sys.stderr, flush=True)


def nonlinear(docs: Path = DOCS, sizes: tuple[int, ...] = SIZES) -> None:
    """The simulator at each row's reported rate, optimized gains against LQR (module text); a row whose gains were
    not saved (the MPF/MSL rows of M != 4 and the LCC rows made before every row saved its gains) is skipped."""
    from symplatoon import simulate

    table = _done(table_path(docs), ("topology", "mps", "max_time_gap", "set"))
    path = docs / "optimal_rates" / "practical_nonlinear.csv"
    done = _done(path, ("topology", "mps", "max_time_gap", "set", "hdv_delay", "dt", "design"))
    for (name, mps, gap, uncertainty), entry in table.items():
        saved = gains_path(docs, FAMILIES[name](int(mps)), float(gap), uncertainty)
        if int(mps) not in sizes or not entry["worst_case"] or not saved.is_file():
            continue
        topology = FAMILIES[name](int(mps))
        p = min(1.0, float(entry["worst_case"]))
        options = OptimizationOptions(max_time_gap=float(gap), **SETS[uncertainty])
        gains = sp.PrecomputedDesign.load(saved)
        cases = [(0.0, DEFAULT_STEP)]
        if options.robust_delay:
            cases += [(float(options.robust_delay), DEFAULT_STEP), (float(options.robust_delay), FINE_STEP)]
        for (delay, step), design in itertools.product(cases, ("optimized", "LQR")):
            if (name, mps, gap, uncertainty, repr(delay), repr(step), design) in done:
                continue
            chosen = sp.LQRDesign() if design == "LQR" else gains
            setup = sp.TrafficSetup(design=chosen, delays=sp.Delays(hdv=delay))
            run = simulate(topology, p, seed=0, n_runs=RUNS, n_vehicles=VEHICLES, setup=setup,
                           config=sp.SimulationConfig(dt=step))
            record = {"topology": name, "mps": mps, "max_time_gap": gap, "set": uncertainty, "rate": p,
                      "hdv_delay": delay, "dt": step, "design": design, "sd": float(np.mean(run.sd)),
                      "mad": float(np.mean(run.mad)), "min_gap": float(np.min(run.min_gap)),
                      "collisions": int(np.sum(run.collision)), "runs": RUNS}
            _append(path, NONLINEAR_COLUMNS, record)
            print(record, file=sys.stderr, flush=True)


def markdown(docs: Path = DOCS, unbounded: bool = False) -> str:
    """The table as README markdown: per topology and M, the optimized worst case (nominal) at each H, LQR and
    H-infinity with their largest time gaps over the set, per uncertainty set; a missing row is ``-``
    (``unbounded``: the table of the rows made before the effort bound)."""
    table = _done(table_path(docs, unbounded), ("topology", "mps", "max_time_gap", "set"))

    def rate(value: str) -> str:
        return f"{float(value):.4f}" if value else "none"

    lines = ["| topology | M | set | H = 2 s | H = 1.5 s | H = 1 s | LQR (time gap) | H-inf (time gap) |",
             "|---|---|---|---|---|---|---|---|"]
    for family in FAMILIES:
        for m in sorted(SIZES):
            for name in SETS:
                cells = [table.get((family, str(m), repr(gap), name)) for gap in GAPS]
                known = [c for c in cells if c is not None]
                if not known:
                    continue
                optimized = ["-" if c is None else f"{rate(c['worst_case'])} ({rate(c['nominal'])})" for c in cells]
                first = known[0]
                lines.append(f"| {family} | {m} | {name} | " + " | ".join(optimized)
                             + f" | {rate(first['lqr_worst_case'])} ({float(first['lqr_worst_case_time_gap']):.2f} s) | "
                             f"{rate(first['hinf_worst_case'])} ({float(first['hinf_worst_case_time_gap']):.2f} s) |")
    return "\n".join(lines) + ("" if unbounded else "\n\n" + progress(table))


def progress(table: dict) -> str:
    """How much of the table is done: rows per M, the seconds of their searches, the rows without gains."""
    per_size = collections.Counter(int(key[1]) for key in table)
    full = len(FAMILIES) * len(GAPS) * len(SETS)
    complete = [str(m) for m in sorted(SIZES) if per_size[m] == full]
    partial = [f"M = {m}: {per_size[m]} of {full}" for m in sorted(SIZES) if per_size[m] != full]
    seconds = sum(float(row["seconds"]) for row in table.values())
    empty = sum(1 for row in table.values() if not row["worst_case"])
    done = f"every family, H and set for M = {', '.join(complete)}" if complete else "no M complete"
    return (f"Rows finished: {len(table)} of {full * len(SIZES)} under the effort bound ({'; '.join([done, *partial])}; "
            f"{seconds:.0f} s of searches on the shared 2-core machine, two or three rows at a time). "
            + ("The missing rows run with the same command (it resumes). " if len(table) < full * len(SIZES) else "")
            + f"A `none` is a row where the searches found no gains ({empty} here).")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="criterion-optimal rates under a spacing policy and uncertainty")
    parser.add_argument("--family", nargs="+", choices=list(FAMILIES), default=list(FAMILIES))
    parser.add_argument("--mps", type=int, nargs="+", metavar="M", help=f"M (default: {' '.join(map(str, SIZES))})")
    parser.add_argument("--gap", type=float, nargs="+", metavar="H", help=f"time gaps, s (default: {GAPS})")
    parser.add_argument("--set", nargs="+", choices=list(SETS), default=list(SETS), help="uncertainty sets")
    parser.add_argument("--nonlinear", action="store_true",
                        help="simulate the rows (of --mps, default every M) whose gains are saved")
    parser.add_argument("--markdown", action="store_true", help="print the table as README markdown")
    parser.add_argument("--unbounded", action="store_true",
                        help="with --markdown: the rows made before the effort bound (practical_unbounded.csv)")
    parser.add_argument("--out", type=Path, metavar="DIR", help="the folder of the tables (default: docs/)")
    parser.add_argument("--smoke", action="store_true", help="MPF(2), H = 2 s, nominal, one search, in .")
    args = parser.parse_args()
    docs = args.out or (Path.cwd() if args.smoke else DOCS)
    if args.smoke:
        main(["MPF"], (2,), (2.0,), ["nominal"], docs, starts=1)
        print(table_path(docs).read_text(encoding="utf-8"), end="")
    elif args.markdown:
        print(markdown(docs, args.unbounded))
    elif args.nonlinear:
        nonlinear(docs, tuple(args.mps or SIZES))
    else:
        main(args.family, tuple(args.mps or SIZES), tuple(args.gap or GAPS), args.set, docs)
