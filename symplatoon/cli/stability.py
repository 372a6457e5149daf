"""``symplatoon stability``: aggregate magnitude peak and verdict at one penetration rate."""

from __future__ import annotations

import argparse

from .._validation import penetration
from ._flow import (
    QUIET_MPS,
    add_flow_arguments,
    add_topology_arguments,
    setup_from_args,
    topology_from_args,
)
from ._models import add_driver_arguments, add_gain_arguments
from ._output import print_json, progress


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "stability", help="string-stability verdict of a mixed flow at one penetration rate",
        description="Peak of N * sum_k p_k 20 log10 |G_k(jw)| over frequency (eq. 15-16) and the verdict.")
    add_topology_arguments(parser)
    parser.add_argument("--penetration", type=float, required=True, metavar="P", help="CAV penetration rate in [0, 1]")
    add_flow_arguments(parser)
    add_driver_arguments(parser, per_realization=True)
    add_gain_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..criterion.stability import StringStabilityAnalysis

    topology = topology_from_args(args)
    p = penetration(args.penetration, "--penetration")
    setup = setup_from_args(args, n_vehicles=args.n_vehicles)
    if topology.mps > QUIET_MPS:
        progress(f"designing and evaluating the {len(topology.platoons)} platoons of {topology.label} "
                 "(cost grows about as M^4)")
    result = StringStabilityAnalysis(topology, setup).at(p)
    if args.json:
        print_json({**result.to_dict(), "delays": setup.delays.to_dict()})
        return 0
    verdict = "string stable" if result.string_stable else "string unstable"
    if result.unstable_subsystems:
        print(f"{topology.label}, p = {result.p:.4g}: unstable")
        print(f"  {result.reason}, so the flow is unstable whatever its frequency response")
        return 0
    where = "the w -> 0 limit" if result.peak_frequency == 0.0 else f"w = {result.peak_frequency:.4g} rad/s"
    print(f"{topology.label}, p = {result.p:.4g}: {verdict}")
    print(f"  peak {result.peak_db:.6g} dB at {where}; low-frequency coefficient "
          f"{result.low_frequency_coefficient:.4g} (tolerance {result.tolerance_db:g} dB)")
    return 0
