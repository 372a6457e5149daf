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
                    "--margin, checked by the eigenvalues of A - BK; every vehicle's gap deviation per m/s of the "
                    "lead's velocity at most --max-time-gap H s, checked by its exact peak; the acceleration of the "
                    "CAV and the vehicles behind it per m/s of the lead's velocity at most --max-acceleration-gain "
                    "A 1/s; 'none' lifts either bound); with --robust-delay "
                    "and --robust the rate must hold for every HDV reaction delay in [0, TAU] and over the HDV "
                    "parameter box, and the reported worst case is verified by the ordinary analyses. The rate is "
                    "the best of --starts deterministic searches (their spread is reported). The result does not "
                    "depend on the BLAS thread count (the solve runs on one thread). --out DIR writes gains.json "
                    "(load it with critical/stability --gains) and bode.png.")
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
    parser.add_argument("--max-time-gap", metavar="H", default="2",
                        help="spacing policy, s: every vehicle's largest gap deviation per m/s of the velocity "
                             "deviation of the platoon's lead, over all frequencies, stays <= H in every platoon "
                             "(nominal, delay-free; with --robust-delay/--robust also in every scenario, for the "
                             "CAV and the vehicles behind it); 'none' for no bound, the design without a spacing policy "
                             "(default: 2, a common ACC time-gap setting)")
    parser.add_argument("--max-acceleration-gain", metavar="A", default="2",
                        help="control effort, 1/s: the largest acceleration of every platoon's CAV and of the "
                             "vehicles behind it per m/s of the velocity deviation of the platoon's lead, over all "
                             "frequencies, stays <= A (nominal and, with --robust-delay/--robust, in every "
                             "scenario); a real vehicle's acceleration is bounded, so a design that asks for much "
                             "more leaves its linear model; 'none' for no bound (default: 2, the acceleration "
                             "limit of ACC for a 1 m/s oscillation; LQR asks for at most 0.92 delay-free, 1.75 "
                             "with 0.3 s HDV delays)")
    parser.add_argument("--robust-delay", type=float, default=0.0, metavar="TAU",
                        help="the rate must hold for every HDV reaction delay in [0, TAU] s (verified on a grid of "
                             "steps <= 0.05 s by the exact delayed analysis; default: 0)")
    parser.add_argument("--robust", type=float, metavar="PERCENT",
                        help="the rate must hold over the +-PERCENT box of every HDV parameter (the box of "
                             "`critical --robust`: every HDV the same point; verified by its vertices and local "
                             "search)")
    parser.add_argument("--cav-delay", type=float, default=0.0, metavar="SIGMA",
                        help="V2V communication delay sigma, s, of the independent CAVs and of a platoon CAV's "
                             "feedback on the other vehicles' states, in every scenario (default: 0)")
    parser.add_argument("--actuation-delay", type=float, default=0.0, metavar="S",
                        help="actuation delay, s, of a platoon CAV's feedback on its own states (default: 0)")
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


def optional_bound(text: str, option: str = "--max-time-gap", unit: str = "seconds") -> float | None:
    """The value of a bound option such as ``--max-time-gap``: a number > 0 (in ``unit``), or None for ``none``.

    Examples
    --------
    >>> optional_bound("1.5"), optional_bound("None")
    (1.5, None)
    >>> optional_bound("0")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --max-time-gap must be > 0; got 0
    >>> optional_bound("wide")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --max-time-gap must be seconds or 'none'; got 'wide'
    >>> optional_bound("x", "--max-acceleration-gain", "a gain in 1/s")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --max-acceleration-gain must be a gain in 1/s or 'none'; got 'x'
    """
    from .._validation import real
    from ..errors import ParameterError

    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{option} must be {unit} or 'none'; got {text!r}") from None
    return real(option, value, low=0.0, low_open=True)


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
    chosen["max_time_gap"] = optional_bound(args.max_time_gap)
    chosen["max_acceleration_gain"] = optional_bound(args.max_acceleration_gain, "--max-acceleration-gain",
                                                     "a gain in 1/s")
    chosen["robust_delay"] = real("--robust-delay", args.robust_delay, low=0.0)
    if args.robust is not None:
        chosen["robust_percent"] = real("--robust", args.robust, low=0.0, low_open=True, high=100.0, high_open=True)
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
    _print(result, args.start, structure)
    return 0


def _rate(value: float | None) -> str:
    return "none" if value is None else f"{value:.4f}"


def _print(result, start: str, structure: int | None) -> None:  # type: ignore[no-untyped-def]
    setup, options = result.setup, result.options
    delays = setup.delays
    cav = "" if not delays.any else f", CAV delay {delays.cav:g} s, actuation {delays.actuation:g} s"
    print(f"{result.topology.label}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s{cav}, from {start.upper()}"
          f"{'' if structure is None else f', structure {structure}'}:")
    print(f"  critical penetration rate = {_rate(result.critical_penetration)} (start "
          f"{result.start_critical_penetration}, LQR {result.lqr_critical_penetration})")
    if options.uncertain:
        sets = [f"HDV delays 0..{options.robust_delay:g} s"] if options.robust_delay else []
        sets += [f"+-{options.robust_percent:g}% HDV parameters"] if options.robust_percent is not None else []
        print(f"  worst case over {' and '.join(sets)} = {_rate(result.worst_case_critical_penetration)} (start "
              f"{_rate(result.start_worst_case_critical_penetration)}, LQR "
              f"{_rate(result.lqr_worst_case_critical_penetration)})")
    for m, row in result.gain_map().items():
        print(f"  K_{m} = [{', '.join(f'{k:.4f}' for k in row)}]")
    print(f"  spectral abscissae: {', '.join(f'{a:.3f}' for a in result.spectral_abscissa)} "
          f"(margin {options.margin:g})")
    bound = "no bound" if options.max_time_gap is None else f"at most {options.max_time_gap:g} s"
    print(f"  time gaps (largest gap deviation per m/s): {', '.join(f'{g:.3f}' for g in result.time_gaps)} s "
          f"({bound})")
    if options.uncertain:
        print(f"  worst-case time gaps over the set (the CAV and the vehicles behind it): "
              f"{', '.join(f'{g:.3f}' for g in result.worst_case_time_gaps)} s")
    effort = "no bound" if options.max_acceleration_gain is None else f"at most {options.max_acceleration_gain:g} 1/s"
    over_set = f", over the set {', '.join(f'{a:.3f}' for a in result.worst_case_acceleration_gains)}" \
        if options.uncertain else ""
    print(f"  acceleration gains (the CAV and the vehicles behind it, per m/s): "
          f"{', '.join(f'{a:.3f}' for a in result.acceleration_gains)}{over_set} 1/s ({effort})")
    searches = ", ".join(_rate(r) for r in result.searches)
    spread = None if result.spread is None else round(result.spread, 4)
    print(f"  {len(result.searches)} searches: {searches} (spread {spread})")
    print(f"  {options.solver.upper()}: {result.solver_status}, {len(result.trials)} solves, {result.seconds:.1f} s")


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
