"""``symplatoon critical``: the strict critical penetration rate of one topology."""

from __future__ import annotations

import argparse

from .._validation import real
from ..errors import ParameterError
from ._flow import (
    QUIET_MPS,
    add_flow_arguments,
    add_topology_arguments,
    setup_from_args,
    topology_from_args,
)
from ._models import add_driver_arguments, add_gain_arguments
from ._output import add_progress_argument, print_json, progress


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "critical", help="critical CAV penetration rate for string stability",
        description="Smallest penetration rate p in [0, 1] whose mixed flow is string stable "
                    "(bisection to 1e-4), and the first stable rate on the paper's 10% grid.")
    add_topology_arguments(parser)
    add_flow_arguments(parser)
    add_driver_arguments(parser, per_realization=True)
    add_gain_arguments(parser)
    parser.add_argument("--robust", type=float, metavar="PERCENT",
                        help="also the robust critical rate over a +-PERCENT box on the HDV parameters "
                             "(every HDV the same worst parameters; vertices and a local search)")
    parser.add_argument("--robust-param", action="append", metavar="NAME",
                        help="with --robust: parameter of the robust box (repeatable; default: every HDV parameter)")
    add_progress_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..criterion.stability import StringStabilityAnalysis

    topology = topology_from_args(args)
    if args.robust_param and args.robust is None:
        raise ParameterError(f"--robust-param {' '.join(args.robust_param)}: names a parameter of the robust box, "
                             "which needs --robust PERCENT; got no --robust")
    setup = setup_from_args(args, n_vehicles=args.n_vehicles)
    percent = None if args.robust is None else real("--robust", args.robust, low=0.0, low_open=True,
                                                    high=100.0, high_open=True)  # checked before any work
    if percent is not None and setup.drivers is not None:
        raise ParameterError("--robust judges a box around the nominal drivers; it cannot be combined with "
                             "--hdv-spread/--hdv-values")
    if topology.mps > QUIET_MPS:
        progress(f"designing and evaluating the {len(topology.platoons)} platoons of {topology.label} "
                 "(cost grows about as M^4)")
    analysis = StringStabilityAnalysis(topology, setup)
    if topology.mps > QUIET_MPS:
        progress("searching the critical penetration rate")
    result = analysis.critical_penetration()
    low, high = analysis.critical_band() if analysis.spectra.sampled else (result.critical, result.critical)
    robust = None
    if percent is not None:
        from ..criterion.robust import RobustAnalysis

        robust = RobustAnalysis(topology, setup, percent=percent, parameters=args.robust_param).critical_penetration(
            progress=not args.no_progress)
    lin = setup.hdv_linearization
    if args.json:
        payload = result.to_dict()
        payload.update(alphas={"alpha1": lin.alpha1, "alpha2": lin.alpha2, "alpha3": lin.alpha3},
                       s_eq=lin.s_eq, v_eq=lin.v_eq, hdv=setup.hdv.name, n_vehicles=setup.n_vehicles,
                       tolerance_db=analysis.frequency_grid.tolerance_db, delays=setup.delays.to_dict(),
                       critical_penetration_low=low, critical_penetration_high=high)
        if analysis.spectra.unstable_fractions:
            payload["unstable_fractions"] = {str(k): f for k, f in analysis.spectra.unstable_fractions.items()}
        if robust is not None:
            payload.update({k: v for k, v in robust.to_dict().items() if k.startswith("robust")})
        print_json(payload)
        return 0
    if result.critical is None:
        print(f"{topology.label}: no penetration rate p <= 1 is string stable ({result.reason})")
        return 0
    grid = "none" if result.grid_critical is None else f"{result.grid_critical:.0%}"
    print(f"{topology.label}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s:")
    print(f"  critical penetration rate = {result.critical:.4f} (peak {result.peak_db_at_critical:.2e} dB)")
    print(f"  first stable rate on the 10% grid = {grid}")
    if analysis.spectra.sampled:
        print(f"  Monte Carlo band (+-2 standard errors): {_rate(low)} .. {_rate(high)}")
    if robust is not None:
        print(f"  robust critical rate over +-{robust.percent:g}% on {', '.join(robust.worst_parameters)}: "
              f"{_rate(robust.critical)} (worst {robust.worst_parameters})")
    if result.reason:
        print(f"  {'warning' if result.unstable_subsystems else 'note'}: {result.reason}")
    return 0


def _rate(value: float | None) -> str:
    return "none (never stable)" if value is None else f"{value:.4f}"
