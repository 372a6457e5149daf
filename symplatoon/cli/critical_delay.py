"""``symplatoon critical-delay``: the largest reaction or communication delay that keeps a flow string stable."""

from __future__ import annotations

import argparse

from ._flow import (
    add_flow_arguments,
    add_topology_arguments,
    setup_from_args,
    topology_from_args,
)
from ._models import add_driver_arguments
from ._output import add_progress_argument, print_json

#: Scan step of the command, s.
STEP = 0.1


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "critical-delay", help="largest HDV reaction time (or CAV communication delay) with a string-stable flow",
        description="Scans the delay chosen by --which upwards from 0 (steps of 0.1 s, or --max-delay alone when "
                    "smaller) until the flow at (topology, p) stops being string stable (internal stability of "
                    "every sub-system included), then bisects until the bracket is at most --resolution wide. "
                    "The answer is that bracket: the largest delay verified string stable and the smallest "
                    "verified not to be (a --resolution coarser than the scan step leaves the scan's bracket, "
                    "one step wide). The other delay is the one given (--hdv-delay / --cav-delay).")
    add_topology_arguments(parser)
    parser.add_argument("--penetration", type=float, required=True, metavar="P", help="CAV penetration rate in [0, 1]")
    parser.add_argument("--which", choices=("hdv", "cav"), default="hdv",
                        help="hdv: the human reaction time tau; cav: the V2V delay sigma (default: hdv)")
    parser.add_argument("--max-delay", type=float, default=3.0, metavar="S", help="search bound, s (default: 3)")
    parser.add_argument("--resolution", type=float, default=1e-3, metavar="S",
                        help="widest bracket the bisection may leave, s (default: 1e-3; coarser than the 0.1 s "
                             "scan step: the scan's bracket)")
    add_flow_arguments(parser)
    add_driver_arguments(parser)
    add_progress_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._validation import penetration, real
    from ..criterion.critical_delay import critical_delay
    from ..errors import ParameterError

    topology = topology_from_args(args)
    p = penetration(args.penetration, "--penetration")
    max_delay = real("--max-delay", args.max_delay, low=0.0, low_open=True)
    resolution = real("--resolution", args.resolution, low=0.0, low_open=True)
    searched = "--hdv-delay" if args.which == "hdv" else "--cav-delay"
    if getattr(args, f"{args.which}_delay"):
        raise ParameterError(f"{searched}: it is the delay --which {args.which} searches; give the other one only")
    setup = setup_from_args(args, n_vehicles=args.n_vehicles)
    result = critical_delay(topology, p, setup, which=args.which, max_delay=max_delay, step=STEP,
                            resolution=resolution, progress=not args.no_progress)
    if args.json:
        print_json({**result.to_dict(), "hdv": setup.hdv.name, "v_eq": setup.v_eq, "n_vehicles": setup.n_vehicles,
                    "delays": setup.delays.to_dict()})
        return 0
    name = "HDV reaction time tau" if args.which == "hdv" else "CAV communication delay sigma"
    if result.critical is None:
        print(f"{topology.label}, p = {p:.4g}: {result.reason}")
        return 0
    print(f"{topology.label}, p = {p:.4g}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s:")
    if result.unstable_delay is None:
        print(f"  critical {name} >= {result.critical:.6g} s ({result.reason})")
        return 0
    print(f"  critical {name} = {result.critical:.6g} s, between {result.critical:.6g} and "
          f"{result.unstable_delay:.6g} s (string stable at the first, not at the second; {result.reason})")
    return 0
