"""``symplatoon optimize``: criterion-optimal platoon gains (:mod:`symplatoon.optimal`)."""

from __future__ import annotations

import argparse

from ._flow import add_topology_arguments, setup_from_args, topology_from_args
from ._models import add_hdv_arguments
from ._output import add_progress_argument, output_directory, print_json

#: Files written by ``--out DIR``.
GAINS_FILE = "gains.json"
FIGURE_FILE = "bode.png"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "optimize", help="platoon gains that minimize the critical penetration rate (CasADi; IPOPT or SLSQP)",
        description="Choose the gain of every platoon shape of the topology to make the mixed flow string stable "
                    "at the lowest penetration rate (closed-loop spectral abscissa <= -EPS for every platoon, "
                    "--margin, checked by the eigenvalues of A - BK); the reported rate is verified by the ordinary "
                    "criterion, the best of --starts deterministic searches (their spread is reported). The result "
                    "does not depend on the BLAS thread count (the solve runs on one thread). --out DIR writes "
                    "gains.json (load it with critical/stability --gains) and bode.png.")
    add_topology_arguments(parser)
    parser.add_argument("--structure", type=int, metavar="K",
                        help="the CAV feeds back only its own states and those of its K nearest vehicles (the "
                             "pattern of the structured H-infinity design; default: full rows)")
    parser.add_argument("--from", dest="start", choices=("lqr", "hinf"), default="lqr",
                        help="starting gains: LQR (Q = I, R = 1) or the H-infinity design (structured with "
                             "--structure) (default: lqr)")
    parser.add_argument("--margin", type=float, metavar="EPS",
                        help="stability margin, 1/s: every platoon's closed loop keeps spectral abscissa <= -EPS; "
                             "a smaller margin gives a lower critical rate but slower platoons that let larger "
                             "spacing deviations build up (default: OptimizationOptions().margin = 0.1)")
    parser.add_argument("--solver", choices=("ipopt", "slsqp"), default=None,
                        help="NLP solver, both with CasADi's exact derivatives: scipy's SLSQP or IPOPT "
                             "(default: OptimizationOptions().solver = slsqp; the README compares them)")
    parser.add_argument("--starts", type=int, metavar="N",
                        help="deterministic searches, each with its own first step; the lowest verified rate is "
                             "reported (1..6; default: OptimizationOptions().starts = 3)")
    parser.add_argument("--out", metavar="DIR", help="write gains.json and bode.png into DIR (created if missing)")
    add_hdv_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_progress_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._validation import integer, real
    from ..errors import ParameterError
    from ..optimal.options import OptimizationOptions
    from ..optimal.search import optimize_gains

    topology = topology_from_args(args)
    if not topology.platoons:
        raise ParameterError("--topology: CACC forms no platoon, so there is no gain to optimize; got CACC")
    structure = None if args.structure is None else integer("--structure", args.structure, low=0)
    chosen: dict[str, object] = {} if args.solver is None else {"solver": args.solver}
    if args.margin is not None:
        chosen["margin"] = real("--margin", args.margin, low=0.0, low_open=True)
    if args.starts is not None:
        chosen["starts"] = integer("--starts", args.starts, low=1, high=6)
    options = OptimizationOptions(**chosen)  # type: ignore[arg-type]
    out = output_directory(args.out, "--out") if args.out is not None else None
    setup = setup_from_args(args)
    result = optimize_gains(topology, setup, start=args.start, structure=structure, options=options,
                            progress=not args.no_progress)
    if out is not None:
        _write(result, out)
    if args.json:
        print_json(result.to_dict())
        return 0
    critical = "none" if result.critical_penetration is None else f"{result.critical_penetration:.4f}"
    print(f"{topology.label}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s, from {args.start.upper()}"
          f"{'' if structure is None else f', structure {structure}'}:")
    print(f"  critical penetration rate = {critical} (start {result.start_critical_penetration}, "
          f"LQR {result.lqr_critical_penetration})")
    for m, row in result.gain_map().items():
        print(f"  K_{m} = [{', '.join(f'{k:.4f}' for k in row)}]")
    print(f"  spectral abscissae: {', '.join(f'{a:.3f}' for a in result.spectral_abscissa)} "
          f"(margin {result.options.margin:g})")
    searches = ", ".join("none" if r is None else f"{r:.4f}" for r in result.searches)
    print(f"  {len(result.searches)} searches: {searches} (spread {result.spread if result.spread is None else round(result.spread, 4)})")
    print(f"  {result.options.solver.upper()}: {result.solver_status}, {len(result.trials)} solves, "
          f"{result.seconds:.1f} s")
    return 0


def _write(result, out) -> None:  # type: ignore[no-untyped-def]
    """``gains.json`` and ``bode.png``: staged in memory, each written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    from .._files import save_figure
    from ..optimal.plots import plot_aggregate

    out.mkdir(exist_ok=True)
    figure = plot_aggregate(result)
    result.save(out / GAINS_FILE)
    save_figure(figure, out / FIGURE_FILE)
