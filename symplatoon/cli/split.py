"""``symplatoon split``: the critical penetration rate of every look-ahead / look-behind split of one M."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .._validation import MAX_MPS, max_platoon_size
from ._flow import QUIET_MPS, add_flow_arguments, setup_from_args
from ._models import add_driver_arguments
from ._output import add_progress_argument, output_file, print_json
from ._output import progress as report

if TYPE_CHECKING:
    from ..criterion.splits import SplitStudy
    from ..setup import TrafficSetup

#: The maximum platoon sizes of the ``--figure``.
FIGURE_MPS = tuple(range(2, 11))


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "split", help="critical penetration rate of every split a + b = M - 1 under both CAV laws",
        description="The CAV monitors a HDVs ahead and b = M - 1 - a behind; its input replaces its law "
                    "(dv/dt = u) or adds to the HDV law (dv/dt = f + u). Prints the strict and 10% grid "
                    "critical rates of all 2M topologies (a = M - 1 with replace is MPF, a = 0 with add is "
                    "MSL) and marks the best one (every one tied with it; none, and why, when no split is string "
                    "stable below p = 1).")
    parser.add_argument("--mps", type=int, required=True, metavar="M", help=f"maximum platoon size, 2 <= M <= {MAX_MPS}")
    add_flow_arguments(parser)
    add_driver_arguments(parser)
    parser.add_argument("--figure", metavar="FILE",
                        help="also draw the critical rate against the split for M = 2..10 into FILE, in the format "
                             "its extension names (.png, .pdf, .svg, ...; about 30 s)")
    add_progress_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..criterion.splits import split_study

    mps = max_platoon_size(args.mps, "--mps")
    figure, style = None, None
    if args.figure is not None:
        from ..criterion.plots import figure_format

        figure = output_file(args.figure, "--figure")
        style = figure_format(args.figure, "--figure")
    setup = setup_from_args(args, n_vehicles=args.n_vehicles)
    shown = not args.no_progress
    if mps > QUIET_MPS:
        report(f"designing and evaluating the platoons of the {2 * mps} splits (cost grows about as M^4)")
    study = split_study(mps, setup, progress=shown)
    if figure is not None:
        _write_figure(figure, style, setup, study, progress=shown)  # type: ignore[arg-type]
    rows = study.to_dict()
    if args.json:
        print_json({"mps": mps, "hdv": setup.hdv.name, "v_eq": setup.v_eq, "n_vehicles": setup.n_vehicles,
                    "delays": setup.delays.to_dict(), "rows": rows, "reason": study.reason,
                    **({"figure": str(figure)} if figure is not None else {})})
        return 0
    print(f"Splits of M = {mps}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s: critical penetration rate, "
          "strict / first stable on the 10% grid")
    print(f"  {'ahead':>5} {'behind':>6}  {'law':<8} {'strict':>8} {'grid':>6}  topology")
    ties = sum(row["best"] for row in rows)
    for row, result in zip(rows, study.rows):
        strict = "none" if row["critical_penetration"] is None else f"{row['critical_penetration']:.4f}"
        grid = "none" if row["grid_critical_penetration"] is None else f"{row['grid_critical_penetration']:.0%}"
        mark = ("  <- best (tie)" if ties > 1 else "  <- best") if row["best"] else ""
        print(f"  {row['ahead']:>5} {row['behind']:>6}  {row['cav_law']:<8} {strict:>8} {grid:>6}  "
              f"{result.topology.label}{mark}")
    if study.reason:
        print(f"  no best split: {study.reason}")
    if figure is not None:
        print(f"wrote {figure}")
    return 0


def _write_figure(path: Path, style: str, setup: TrafficSetup, study: SplitStudy, *, progress: bool) -> None:
    """Fig.: the strict critical rate against the split for every M of :data:`FIGURE_MPS`, in the format ``style``
    (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")

    from .._files import save_figure
    from ..criterion.splits import plot_splits, split_study

    studies = []
    for mps in FIGURE_MPS:
        report(f"splits of M = {mps} for the figure")
        studies.append(study if mps == study.mps else split_study(mps, setup, progress=progress))
    save_figure(plot_splits(studies), path, dpi=130, format=style)
