"""``symplatoon reproduce``: the paper's Fig. 2 and critical penetration rates from first principles."""

from __future__ import annotations

import argparse
import csv
import io
import json
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ._output import output_directory, progress

if TYPE_CHECKING:
    from ..criterion.stability import CriticalPenetration, StringStabilityAnalysis
    from ..setup import TrafficSetup

#: A progress reporter: called with one line per stage.
Progress = Callable[[str], None]

#: What the paper reads off Fig. 2 on its 10 % grid (Sec. III-C), shown next to our numbers.
PAPER_FIG2_READING: dict[tuple[int, str], float] = {
    (4, "MSL"): 0.3, (4, "MPF"): 0.4, (4, "CACC"): 0.5, (6, "MSL"): 0.2, (8, "MSL"): 0.2,
}
FIG2_MPS = (4, 6, 8)
TABLE_MPS = tuple(range(2, 11))
#: The table's columns: the paper's three topologies (MPF and MSL at every M of the table).
COLUMNS = ("CACC", "MPF", "MSL")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "reproduce", help="reproduce the paper's Fig. 2 and critical penetration rates",
        description="Paper setup (Table I, v* = 15 m/s): the linear analysis (N = 1000) writes fig2_M4/6/8.png, "
                    "critical_penetration.csv and .json; the nonlinear simulations (N = 100, 20 placements per "
                    "point) write fig3.png/.csv and fig4.png/.csv/_runs.csv/.txt. All go to DIR; tables are printed.")
    parser.add_argument("--out", default="results", metavar="DIR",
                        help="output folder, created if missing; its parent must exist (default: results/)")
    parser.set_defaults(func=run)


def critical_table(setup: TrafficSetup) -> tuple[list[StringStabilityAnalysis],
                                                 dict[tuple[int, str], CriticalPenetration]]:
    """One analysis per column (the largest M of the table) and the critical rate of every (M, column)."""
    from ..criterion.stability import StringStabilityAnalysis
    from ..traffic.topology import Topology

    analyses = [StringStabilityAnalysis(Topology.parse(name, max(TABLE_MPS)), setup) for name in COLUMNS]
    rows = {(mps, name): analysis.critical_penetration(mps)
            for mps in TABLE_MPS for name, analysis in zip(COLUMNS, analyses)}
    return analyses, rows


def _percent(value: float | None, digits: int = 2) -> str:
    return "none" if value is None else f"{100 * value:.{digits}f}%"


def format_table(by_key: dict[tuple[int, str], CriticalPenetration]) -> str:
    """Human-readable table: strict critical rate and first stable rate on the 10 % grid."""
    lines = ["critical CAV penetration rate: strict (bisection, 1e-4) / first stable on the 10% grid",
             f"{'M':>3} " + "".join(f"{name:>20}" for name in COLUMNS)]
    for mps in sorted({mps for mps, _ in by_key}):
        cells = [f"{_percent(by_key[mps, n].critical)} / {_percent(by_key[mps, n].grid_critical, 0)}" for n in COLUMNS]
        lines.append(f"{mps:>3} " + "".join(f"{cell:>20}" for cell in cells))
    checks = []
    for (mps, name), expected in PAPER_FIG2_READING.items():
        ours = by_key[mps, name].grid_critical
        checks.append(f"M={mps} {name} {expected:.0%}: {'ok' if ours is not None and abs(ours - expected) < 1e-9 else 'DIFFERS'}")
    lines.append("paper's Fig. 2 reading (10% grid): " + ", ".join(checks))
    return "\n".join(lines)


def _csv(rows: dict[tuple[int, str], CriticalPenetration]) -> str:
    from ..traffic.topology import TOPOLOGY_COLUMNS

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["M", *TOPOLOGY_COLUMNS, "critical_penetration", "grid_critical_penetration",
                     "peak_db_at_critical", "monotone", "reason"])
    for (mps, _), r in rows.items():
        writer.writerow([mps, *r.topology.to_dict().values(), "" if r.critical is None else f"{r.critical:.6f}",
                         "" if r.grid_critical is None else f"{r.grid_critical:.2f}",
                         "" if r.peak_db_at_critical is None else f"{r.peak_db_at_critical:.3e}", r.monotone, r.reason])
    return buffer.getvalue()


def write_linear_outputs(folder: Path, setup: TrafficSetup, report: Progress | None = None) -> tuple[list[Path], str]:
    """Fig. 2 panels, CSV and JSON of the critical rates, into ``folder``; returns paths and the table."""
    import matplotlib

    matplotlib.use("Agg")
    from .._files import save_figure
    from ..criterion.plots import fig2_panel

    if report is not None:
        report(f"linear analysis: designing {', '.join(COLUMNS)} platoons 2..{max(TABLE_MPS)}, critical rates")
    analyses, rows = critical_table(setup)
    if report is not None:
        report("drawing Fig. 2")
    written = [save_figure(fig2_panel(analyses, mps), folder / f"fig2_M{mps}.png", dpi=130) for mps in FIG2_MPS]
    (folder / "critical_penetration.csv").write_text(_csv(rows), encoding="utf-8")
    payload = {"setup": {"hdv": setup.hdv.name, "hdv_parameters": setup.hdv.values, "cav": setup.cav.name,
                         "cav_parameters": setup.cav.values, "v_eq": setup.v_eq, "n_vehicles": setup.n_vehicles,
                         "tolerance_db": analyses[0].frequency_grid.tolerance_db,
                         "alphas": setup.hdv_linearization.to_dict()},
               "rows": [{"M": mps, **r.to_dict()} for (mps, _), r in rows.items()]}
    (folder / "critical_penetration.json").write_text(json.dumps(payload, indent=2, allow_nan=False), encoding="utf-8")
    written += [folder / "critical_penetration.csv", folder / "critical_penetration.json"]
    return written, format_table(rows)


def write_simulation_outputs(folder: Path, setup: TrafficSetup,
                             report: Progress | None = None) -> tuple[list[Path], str]:
    """Fig. 3 and Fig. 4 of the nonlinear simulations (paper Sec. IV, 20 placements per point)."""
    from ..simulation import reproduce_figures

    written = reproduce_figures(folder, placements=20, seed=0, progress=report)
    table = folder / "fig4.txt"
    return written, table.read_text(encoding="utf-8").rstrip() if table.exists() else ""


#: Stages of ``reproduce``: each writes into a staging folder, reports its steps to the optional
#: progress callable and returns (paths, text to print).
STAGES: tuple[Callable[[Path, TrafficSetup, Progress | None], tuple[list[Path], str]], ...] = (
    write_linear_outputs, write_simulation_outputs)


def run(args: argparse.Namespace) -> int:
    from ..setup import TrafficSetup

    out = output_directory(args.out, "--out")  # before any work: a bad --out fails in a second, not in a minute
    start = time.perf_counter()
    setup = TrafficSetup()
    # Stage next to the result (inside it if it exists), so the final moves are renames on one file system.
    staging = Path(tempfile.mkdtemp(prefix=".symplatoon-", dir=out if out.is_dir() else out.parent))
    try:
        outputs: list[Path] = []
        texts = []
        for stage in STAGES:
            paths, text = stage(staging, setup, progress)
            outputs += paths
            texts.append(text)
        out.mkdir(exist_ok=True)
        final = []
        for path in outputs:
            target = out / path.relative_to(staging)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(path), str(target))
            final.append(target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    print("\n\n".join(texts))
    print(f"\nwrote {len(final)} files to {out}/ in {time.perf_counter() - start:.1f} s:")
    for path in final:
        print(f"  {path}")
    return 0
