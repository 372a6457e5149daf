"""The mixed flow of a command line: topologies, delays, the platoon design or gains file, and their setup.

The analysis (numpy, scipy, sympy) is imported by the helpers that build it, so that ``symplatoon --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from ..traffic.topology import CAV_LAWS, TOPOLOGY_NAMES, Topology
from ._models import add_hdv_arguments, build_model, hdv_from_args, population_from_args

if TYPE_CHECKING:
    from ..design.lqr import Design
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays


#: Above this maximum platoon size the analysis takes seconds (it grows about as M^4), so the
#: commands report their stages on stderr; at or below it they stay silent.
QUIET_MPS = 20


def add_delay_arguments(parser: argparse.ArgumentParser, *, several: bool = False) -> None:
    """``--hdv-delay``, ``--cav-delay``, ``--actuation-delay`` (the analyses, ``simulate`` and ``sweep``);
    ``several``: ``--hdv-delay`` and ``--cav-delay`` take one or more values (a list, default ``[0.0]``)."""
    many = {"nargs": "+", "default": [0.0]} if several else {"default": 0.0}
    each = "; one or more, each once" if several else ""
    parser.add_argument("--hdv-delay", type=float, metavar="TAU", **many,  # type: ignore[arg-type]
                        help="human reaction time tau, s: HDVs act on their own and their predecessor's states "
                             f"tau seconds old{each} (default: 0)")
    parser.add_argument("--cav-delay", type=float, metavar="SIGMA", **many,  # type: ignore[arg-type]
                        help="V2V communication delay sigma, s: of the independent CAVs (CACC) and of a platoon "
                             f"CAV's feedback on the other vehicles' states{each} (default: 0)")
    parser.add_argument("--actuation-delay", type=float, default=0.0, metavar="S",
                        help="actuation delay, s: of a platoon CAV's feedback on its own states (default: 0)")


def delays_from_args(args: argparse.Namespace) -> dict[str, float]:
    """``{"hdv": tau, "cav": sigma, "actuation": ...}`` of the delay options, checked (0 where not registered).

    Examples
    --------
    >>> delays_from_args(argparse.Namespace(hdv_delay=0.6, cav_delay=0.0))
    {'hdv': 0.6, 'cav': 0.0, 'actuation': 0.0}
    >>> delays_from_args(argparse.Namespace(hdv_delay=-1.0, cav_delay=0.0))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --hdv-delay must be >= 0; got -1
    """
    from .._validation import real

    return {"hdv": real("--hdv-delay", getattr(args, "hdv_delay", 0.0), low=0.0),
            "cav": real("--cav-delay", getattr(args, "cav_delay", 0.0), low=0.0),
            "actuation": real("--actuation-delay", getattr(args, "actuation_delay", 0.0), low=0.0)}


def add_flow_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of every mean-field analysis: HDV and CAV models, delays, ``--design`` and ``--n-vehicles``."""
    add_hdv_arguments(parser)
    add_delay_arguments(parser)
    add_design_argument(parser)
    parser.add_argument("--n-vehicles", type=int, default=1000, metavar="N", help="vehicles in the flow (default: 1000)")
    add_gains_argument(parser)


def add_gains_argument(parser: argparse.ArgumentParser) -> None:
    """``--gains FILE``: the platoon gains of a gains file (``symplatoon optimize --out``) instead of LQR."""
    parser.add_argument("--gains", metavar="FILE",
                        help="platoon gains from FILE (written by `symplatoon optimize --out`) instead of LQR; "
                             "made for other models or another v*, they are refused")


def gains_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """``{"design": the loaded gains}`` when ``--gains`` is given, else ``{}``."""
    path = getattr(args, "gains", None)
    if path is None:
        return {}
    from ..design.precomputed import PrecomputedDesign

    try:
        return {"design": PrecomputedDesign.load(path)}
    except ParameterError as exc:
        raise ParameterError(f"--gains: {exc}") from None


#: ``--design`` of the mean-field analyses: the delay-free LQR, or the LQR designed knowing the delays.
FLOW_DESIGNS = ("lqr", "delay-lqr")


def add_design_argument(parser: argparse.ArgumentParser) -> None:
    """``--design {lqr,delay-lqr}`` (stored as ``args.controller``)."""
    parser.add_argument("--design", dest="controller", choices=FLOW_DESIGNS, default="lqr", metavar="NAME",
                        help="the platoon CAV's gain: lqr (designed on the delay-free model, the paper's) or "
                             "delay-lqr (static LQR gain designed on the Pade-approximated delays given; "
                             "under critical-delay the searched delay is not among them) "
                             "(default: lqr)")


def design_from_args(args: argparse.Namespace, delays: Delays) -> Design | None:
    """The design of ``--design`` (None: the setup's default LQR).

    Examples
    --------
    >>> from symplatoon.traffic.delays import Delays
    >>> design_from_args(argparse.Namespace(controller="delay-lqr"), Delays(hdv=0.6)).delays.hdv
    0.6
    >>> design_from_args(argparse.Namespace(), Delays()) is None
    True
    """
    if getattr(args, "controller", "lqr") == "lqr":
        return None
    from ..design.delay_aware import DelayAwareLQRDesign

    return DelayAwareLQRDesign(delays)


def add_topology_arguments(parser: argparse.ArgumentParser, *, several: bool = False) -> None:
    """``--topology`` (one, or ``several``), ``--mps``, ``--ahead``, ``--behind`` and ``--cav-law``."""
    from .._validation import MAX_MPS

    names = ", ".join(TOPOLOGY_NAMES)
    if several:
        parser.add_argument("--topology", nargs="+", default=["CACC", "MPF", "MSL"], metavar="NAME",
                            help=f"topologies among {names}, each once (default: CACC MPF MSL)")
        parser.add_argument("--mps", nargs="+", type=int, default=[4, 6, 8], metavar="M",
                            help=f"maximum platoon sizes of MPF and MSL, each once, 2 <= M <= {MAX_MPS} "
                                 "(default: 4 6 8)")
    else:
        parser.add_argument("--topology", required=True, metavar="NAME",
                            help=f"{names}: LCC takes --ahead and --behind, MPF and MSL take --mps")
        parser.add_argument("--mps", type=int, metavar="M",
                            help=f"maximum platoon size, 2 <= M <= {MAX_MPS} (MPF, MSL; with LCC it must equal "
                                 "ahead + behind + 1; CACC forms no platoon)")
    parser.add_argument("--ahead", type=int, metavar="A", help="LCC: HDVs the CAV monitors ahead of it")
    parser.add_argument("--behind", type=int, metavar="B", help="LCC: HDVs the CAV monitors behind it")
    parser.add_argument("--cav-law", choices=CAV_LAWS, metavar="LAW",
                        help="LCC: replace (dv/dt = u) or add (dv/dt = HDV law + u) (default: replace)")


def topology_from_args(args: argparse.Namespace, name: str | None = None, mps: int | None = None) -> Topology:
    """The :class:`Topology` of ``--topology`` (or ``name``) with ``--mps`` (or ``mps``) and the LCC options.

    Examples
    --------
    >>> args = argparse.Namespace(topology="LCC", mps=None, ahead=1, behind=2, cav_law="add")
    >>> topology_from_args(args).label
    'LCC (1 ahead, 2 behind, add)'
    >>> topology_from_args(argparse.Namespace(topology="msl", mps=4, ahead=None, behind=None, cav_law=None))
    Topology(ahead=0, behind=3, cav_law='add')
    """
    from .._validation import max_platoon_size

    mps = args.mps if mps is None else mps
    if mps is not None:
        mps = max_platoon_size(mps, "--mps")
    return Topology.parse(args.topology if name is None else name, mps, ahead=args.ahead, behind=args.behind,
                          cav_law=args.cav_law)


def topologies_from_args(args: argparse.Namespace, sizes: Iterable[int]) -> list[Topology]:
    """Every topology of ``--topology NAME ...``: MPF and MSL at each size, CACC once, LCC from its options.

    A repeated topology is an error (it would run, or print, the same case twice).

    Examples
    --------
    >>> args = argparse.Namespace(topology=["CACC", "MSL"], ahead=None, behind=None, cav_law=None)
    >>> [t.label for t in topologies_from_args(args, [4, 6])]
    ['CACC', 'MSL (M = 4)', 'MSL (M = 6)']
    """
    found: list[Topology] = []
    for name in args.topology:
        for topology in Topology.named(name, [_size(size) for size in sizes], ahead=args.ahead, behind=args.behind,
                                       cav_law=args.cav_law):
            if topology in found:
                raise ParameterError(f"--topology: {topology.label} is given twice; give each topology once")
            found.append(topology)
    slots = {"--ahead": args.ahead, "--behind": args.behind, "--cav-law": args.cav_law}
    given = [option for option, value in slots.items() if value is not None]
    if given and Topology.parse("LCC", ahead=args.ahead if args.ahead is not None else 0,
                                behind=args.behind if args.behind is not None else 0,
                                cav_law=args.cav_law) not in found:
        raise ParameterError(f"{', '.join(given)}: given, but --topology {' '.join(args.topology)} has no LCC "
                             "to apply them to")
    return found


def _size(value: int) -> int:
    from .._validation import max_platoon_size

    return max_platoon_size(value, "--mps")


def setup_from_args(args: argparse.Namespace, *, with_drivers: bool = True, **options: Any) -> TrafficSetup:
    """The :class:`~symplatoon.setup.TrafficSetup` of ``--hdv``, ``--hdv-param``, ``--cav-param``, ``--v-eq`` and the delays (plus ``options``).

    Both linearizations are computed here, so a model without equilibrium fails before any
    progress line is printed. ``with_drivers=False`` leaves ``--hdv-spread``/``--hdv-values``
    out of the setup (the simulator takes drawn per-vehicle parameters instead).
    """
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays

    delays = Delays(**delays_from_args(args))
    if getattr(args, "gains", None) is not None and getattr(args, "controller", "lqr") != "lqr":
        raise ParameterError(f"--gains and --design {args.controller}: give one of them (the gains file is a design)")
    design = design_from_args(args, delays)
    gains = gains_from_args(args)
    if design is not None:
        options.setdefault("design", design)
    cav = build_model("cacc", getattr(args, "cav_param", None), "--cav-param")
    setup = TrafficSetup(hdv=hdv_from_args(args), cav=cav, v_eq=args.v_eq,
                         **{"delays": delays, **gains, **options})
    for linearization in ("hdv_linearization", "cav_linearization"):
        getattr(setup, linearization)  # cached: a model without equilibrium fails now, not mid-way
    per_realization = getattr(args, "per_realization_gains", False)
    sampling = {name: getattr(args, name) for name in ("samples", "seed") if getattr(args, name, None) is not None}
    population = population_from_args(args, setup.hdv, gains="per-realization" if per_realization else "nominal",
                                      **sampling) if with_drivers else None
    if per_realization and population is None:
        raise ParameterError("--per-realization-gains: needs heterogeneous drivers (--hdv-spread/--hdv-values); "
                             "got none")
    if with_drivers and sampling and population is None:
        given = " and ".join(f"--{name} {value}" for name, value in sampling.items())
        raise ParameterError(f"{given}: the Monte Carlo samples of heterogeneous drivers need "
                             "--hdv-spread/--hdv-values; got neither (the homogeneous flow is not sampled)")
    if population is not None:
        setup = dataclasses.replace(setup, drivers=population)
        setup.drivers.linearize(setup.v_eq, setup.drivers.driver_nodes()[0])  # a driver without equilibrium fails now
    return setup
