"""``symplatoon compare-controllers``: the rows of :mod:`symplatoon.criterion.comparison` as a table or JSON."""

from __future__ import annotations

import argparse

from .._validation import MAX_MPS
from ..criterion.comparison import default_designs, design_names, format_table
from ..errors import ParameterError
from ._flow import add_delay_arguments, setup_from_args, topologies_from_args
from ._models import add_hdv_arguments
from ._output import print_json, progress

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare-controllers", help="compare LQR, H2, H-infinity, structured and delay-aware designs",
        description="For each design and topology: ||G_M||inf and its peak frequency, the H2 norm "
                    "from v_p to u, the strict critical penetration rate and the design time. With delays, "
                    "every design is evaluated with them (delay-LQR is also designed with them); ||G_M||inf "
                    "is then the exact delayed response's peak on the criterion's grid and the H2 effort n/a.")
    parser.add_argument("--mps", type=int, required=True, metavar="M",
                        help=f"maximum platoon size of MPF and MSL, 2 <= M <= {MAX_MPS} (LCC: ahead + behind + 1)")
    parser.add_argument("--topology", nargs="+", default=["MPF", "MSL"], metavar="NAME",
                        help="MPF, MSL and/or LCC, each once (default: MPF MSL)")
    parser.add_argument("--ahead", type=int, metavar="A", help="LCC: HDVs the CAV monitors ahead of it")
    parser.add_argument("--behind", type=int, metavar="B", help="LCC: HDVs the CAV monitors behind it")
    parser.add_argument("--cav-law", choices=("replace", "add"), metavar="LAW",
                        help="LCC: replace (dv/dt = u) or add (dv/dt = HDV law + u) (default: replace)")
    parser.add_argument("--design", action="append", metavar="NAME",
                        help=f"compare only these designs (repeatable; default: all): {', '.join(design_names('K'))}, "
                             "where K is --neighbors")
    parser.add_argument("--neighbors", type=int, default=1, metavar="K",
                        help="vehicles the structured CAV may use besides itself (default: 1)")
    add_hdv_arguments(parser)
    add_delay_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..criterion.comparison import compare_designs

    topologies = topologies_from_args(args, [args.mps])
    setup = setup_from_args(args)
    designs = default_designs(args.neighbors, setup.delays)
    if args.design:
        unknown = sorted(set(args.design) - set(designs))
        if unknown:
            raise ParameterError(f"--design: unknown {unknown}; expected some of {list(designs)}")
        designs = {name: designs[name] for name in args.design}
    rows = [row for row, _ in compare_designs(designs, topologies, setup, progress=progress)]
    if args.json:
        print_json({"mps": args.mps, "hdv": setup.hdv.name, "v_eq": setup.v_eq, "delays": setup.delays.to_dict(),
                    "results": [row.to_dict() for row in rows]})
        return 0
    delays = setup.delays
    with_delays = (f", delays tau = {delays.hdv:g} s, sigma = {delays.cav:g} s, actuation = {delays.actuation:g} s"
                   if delays.any else "")
    print(f"Controller comparison, M = {args.mps}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s{with_delays} "
          f"(weights Q = I, R = 1; ||G_M||inf >= 1 always, since G_M(0) = 1):")
    for line in format_table(rows):
        print("  " + line)
    return 0
