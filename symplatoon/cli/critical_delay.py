"""``symplatoon critical-delay``: the largest reaction or communication delay that keeps a flow string stable."""

from __future__ import annotations

import argparse

from ._common import add_driver_arguments, add_flow_arguments, add_topology_arguments, print_json, setup_from_args, topology_from_args


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "critical-delay", help="largest HDV reaction time (or CAV communication delay) with a string-stable flow",
        description="Scans the delay chosen by --which upwards from 0 (steps of 0.1 s) until the flow at "
                    "(topology, p) stops being string stable (internal stability of every sub-system included), "
                    "then bisects. The other delay is the one given (--hdv-delay / --cav-delay).")
    add_topology_arguments(parser)
    parser.add_argument("--penetration", type=float, required=True, metavar="P", help="CAV penetration rate in [0, 1]")
    parser.add_argument("--which", choices=("hdv", "cav"), default="hdv",
                        help="hdv: the human reaction time tau; cav: the V2V delay sigma (default: hdv)")
    parser.add_argument("--max-delay", type=float, default=3.0, metavar="S", help="search bound, s (default: 3)")
    parser.add_argument("--resolution", type=float, default=1e-3, metavar="S", help="bisection resolution, s (default: 1e-3)")
    add_flow_arguments(parser)
    add_driver_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._validation import penetration
    from ..critical_delay import critical_delay
    from ..errors import ParameterError

    topology = topology_from_args(args)
    p = penetration(args.penetration, "--penetration")
    searched = "--hdv-delay" if args.which == "hdv" else "--cav-delay"
    if getattr(args, f"{args.which}_delay"):
        raise ParameterError(f"{searched}: it is the delay --which {args.which} searches; give the other one only")
    setup = setup_from_args(args, n_vehicles=args.n_vehicles)
    result = critical_delay(topology, p, setup, which=args.which, max_delay=args.max_delay,
                            step=min(0.1, args.max_delay), resolution=min(args.resolution, 0.1, args.max_delay))
    if args.json:
        print_json({**result.to_dict(), "hdv": setup.hdv.name, "v_eq": setup.v_eq, "n_vehicles": setup.n_vehicles,
                    "delays": setup.delays.to_dict()})
        return 0
    name = "HDV reaction time tau" if args.which == "hdv" else "CAV communication delay sigma"
    if result.critical is None:
        print(f"{topology.label}, p = {p:.4g}: {result.reason}")
        return 0
    print(f"{topology.label}, p = {p:.4g}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s:")
    print(f"  critical {name} = {result.critical:.4g} s ({result.reason})")
    return 0
