"""Argument helpers shared by the sub-commands: NAME=VALUE parsing, model lookup, output paths, progress.

Only the standard library is imported here at module level: the models and the analysis
(sympy, numpy, scipy) are imported by the helpers that build them, so that registering the
sub-commands, and ``symplatoon --help``, stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from ..traffic.topology import CAV_LAWS, TOPOLOGY_NAMES, Topology

if TYPE_CHECKING:
    from ..design.lqr import Design
    from ..models import CarFollowingModel
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays

#: Above this maximum platoon size the analysis takes seconds (it grows about as M^4), so the
#: commands report their stages on stderr; at or below it they stay silent.
QUIET_MPS = 20


class StoreOnce(argparse._StoreAction):
    """A single-valued option (or one list of values) that refuses to be given twice.

    argparse keeps the last of a repeated ``--hdv-delay 0.3 --hdv-delay 0.5`` and drops the
    first without a word; this action refuses the second occurrence instead (the command-line
    parser registers it as the default ``store`` action, so every option without an explicit
    ``action`` is covered). Options meant to repeat (``--gain``, ``--hdv-param``) use
    ``action="append"``; flags (``--json``) are harmless to repeat and stay as they are. The
    options of one parse are remembered on the parser being run, reset by
    :meth:`StoreOnce.reset` at the start of each parse.

    Examples
    --------
    >>> parser = argparse.ArgumentParser(exit_on_error=False)
    >>> _ = parser.add_argument("--v-eq", type=float, action=StoreOnce)
    >>> StoreOnce.reset(parser)
    >>> parser.parse_args(["--v-eq", "15"]).v_eq
    15.0
    >>> StoreOnce.reset(parser)
    >>> parser.parse_args(["--v-eq", "15", "--v-eq", "20"])
    Traceback (most recent call last):
    ...
    argparse.ArgumentError: argument --v-eq: given twice (15 and then 20); give it once
    """

    _SEEN = "_symplatoon_store_once_seen"

    @classmethod
    def reset(cls, parser: argparse.ArgumentParser) -> None:
        """Forget the options ``parser`` has seen (call before each parse)."""
        setattr(parser, cls._SEEN, set())

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        seen: set[str] | None = getattr(parser, self._SEEN, None)
        if seen is None:
            seen = set()
            setattr(parser, self._SEEN, seen)
        if self.dest in seen:
            several = isinstance(values, list)
            before = getattr(namespace, self.dest)
            raise argparse.ArgumentError(self, f"given twice ({_shown(before)} and then {_shown(values)}); give it "
                                               + ("once, with all its values" if several else "once"))
        seen.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


def _shown(value: Any) -> str:
    """A parsed option value as the user typed it (``0.3``, ``0.3 0.5``)."""
    if isinstance(value, (list, tuple)):
        return " ".join(_shown(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def parse_assignments(items: Iterable[str] | None, option: str) -> dict[str, float]:
    """``["alpha=0.5", ...]`` -> ``{"alpha": 0.5}``; malformed or repeated names raise :class:`ParameterError`.

    Examples
    --------
    >>> parse_assignments(["alpha=0.5", "v_max=25"], "--hdv-param")
    {'alpha': 0.5, 'v_max': 25.0}
    >>> parse_assignments(["alpha=0.5", "alpha=0.6"], "--hdv-param")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --hdv-param alpha is given twice (0.5 and 0.6); give each parameter once
    """
    values: dict[str, float] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"{option} expects NAME=VALUE; got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"{option} {name}: expected a number; got {text!r}") from None
        if not math.isfinite(value):
            raise ParameterError(f"{option} {name}: expected a finite number; got {text!r}")
        if name in values:
            raise ParameterError(f"{option} {name} is given twice ({values[name]:g} and {value:g}); "
                                 "give each parameter once")
        values[name] = value
    return values


def build_model(name: str, assignments: Iterable[str] | None, option: str) -> CarFollowingModel:
    """A built-in model with ``NAME=VALUE`` overrides."""
    from ..models import model_from_name

    return model_from_name(name, parse_assignments(assignments, option))


def add_hdv_arguments(parser: argparse.ArgumentParser) -> None:
    """``--hdv``, ``--hdv-param`` and ``--v-eq``."""
    parser.add_argument("--hdv", default="ovm", help="HDV car-following model: ovm, idm or range (Orosz's range "
                        "policy: alpha, beta, kappa, h_st, v_max) (default: ovm)")
    parser.add_argument("--hdv-param", action="append", metavar="NAME=VALUE",
                        help="override an HDV model parameter (repeatable, once per name)")
    parser.add_argument("--cav-param", action="append", metavar="NAME=VALUE",
                        help="override a parameter of the independent CAVs' CACC law: kp, kd, t_h, s0, dt "
                             "(repeatable, once per name)")
    parser.add_argument("--v-eq", type=float, default=15.0, metavar="V", help="equilibrium velocity v*, m/s (default: 15)")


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


def add_spread_arguments(parser: argparse.ArgumentParser, *, per_realisation: bool = False) -> None:
    """``--hdv-spread`` and ``--hdv-values``: per-driver HDV parameters (analyses, ``simulate`` and ``sweep``);
    ``per_realisation``: the command also takes ``--per-realisation-gains`` (:func:`add_gain_arguments`)."""
    unless = " unless --per-realisation-gains" if per_realisation else ""
    parser.add_argument("--hdv-spread", action="append", metavar="NAME=LOW:HIGH",
                        help="HDV parameter drawn per driver from U[LOW, HIGH] (repeatable; the platoon gains "
                             f"stay designed on the nominal --hdv model{unless})")
    parser.add_argument("--hdv-values", action="append", metavar="NAME=V1,V2,...",
                        help="HDV parameter per vehicle, cycled over the string (repeatable; lists of equal length)")


def add_driver_arguments(parser: argparse.ArgumentParser, *, per_realisation: bool = False) -> None:
    """``--hdv-spread``, ``--hdv-values``, ``--samples``, ``--seed``: heterogeneous HDV drivers.

    ``--samples`` and ``--seed`` default to None, so that :func:`setup_from_args` can refuse them
    without drivers (the population's own defaults, 256 and 0, apply when they are not given).
    """
    add_spread_arguments(parser, per_realisation=per_realisation)
    parser.add_argument("--samples", type=int, metavar="S",
                        help="with --hdv-spread/--hdv-values: Monte Carlo samples per sub-system when quadrature "
                             "is too large (default: 256)")
    parser.add_argument("--seed", type=int, metavar="SEED",
                        help="with --hdv-spread/--hdv-values: seed of the Monte Carlo samples (default: 0)")


def add_gain_arguments(parser: argparse.ArgumentParser) -> None:
    """``--per-realisation-gains``: with heterogeneous drivers, a design per realisation of every platoon."""
    parser.add_argument("--per-realisation-gains", action="store_true",
                        help="with --hdv-spread/--hdv-values: design every quadrature node or Monte Carlo sample "
                             "of a platoon on the plant of its own drivers (the CAV knows its followers; one "
                             "design each) instead of once on the nominal --hdv model")


def _numbers(text: str, option: str, name: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise ParameterError(f"{option} {name}: expected numbers; got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{option} {name}: expected finite numbers; got {text!r}")
    return values


def drivers_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The distributions of ``--hdv-spread NAME=LOW:HIGH`` and ``--hdv-values NAME=V1,V2,...``.

    Examples
    --------
    >>> ns = argparse.Namespace(hdv_spread=["alpha=0.5:0.7"], hdv_values=["beta=0.8,1.0"])
    >>> drivers_from_args(ns)
    {'alpha': Uniform(low=0.5, high=0.7), 'beta': Fixed(values=(0.8, 1.0))}
    >>> drivers_from_args(argparse.Namespace(hdv_spread=["alpha=0.7:0.5"], hdv_values=None))
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --hdv-spread alpha: LOW must be <= HIGH; got 0.7:0.5
    """
    from ..models.drivers import Fixed, Uniform

    table: dict[str, Any] = {}
    for option, items in (("--hdv-spread", getattr(args, "hdv_spread", None)),
                          ("--hdv-values", getattr(args, "hdv_values", None))):
        for item in items or ():
            name, sep, text = item.partition("=")
            name = name.strip()
            if not sep or not name:
                raise ParameterError(f"{option} expects {'NAME=LOW:HIGH' if option == '--hdv-spread' else 'NAME=V1,V2,...'}; "
                                     f"got {item!r}")
            if name in table:
                raise ParameterError(f"{option} {name}: the parameter is given twice; give it once")
            if option == "--hdv-values":
                table[name] = Fixed(tuple(_numbers(text, option, name)))
                continue
            low, colon, high = text.partition(":")
            bounds = _numbers(low, option, name) + _numbers(high, option, name) if colon else []
            if len(bounds) != 2:
                raise ParameterError(f"{option} {name}: expected LOW:HIGH; got {text!r}")
            if bounds[0] > bounds[1]:
                raise ParameterError(f"{option} {name}: LOW must be <= HIGH; got {text}")
            table[name] = Uniform(*bounds)
    return table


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


def population_from_args(args: argparse.Namespace, model: CarFollowingModel, **options: Any) -> Any:
    """The :class:`~symplatoon.models.drivers.DriverPopulation` of ``--hdv-spread``/``--hdv-values`` around ``model``
    (None without them); ``options`` go to the population.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> population_from_args(argparse.Namespace(hdv_spread=["alpha=0.5:0.7"], hdv_values=None), ovm()).names
    ('alpha',)
    >>> population_from_args(argparse.Namespace(hdv_spread=["gamma=0.5:0.7"], hdv_values=None), ovm())
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --hdv-spread/--hdv-values: the OVM model has no parameter gamma; expected one of ['alpha', 'beta', 's_max', 's_min', 'v_max']
    """
    from ..models.drivers import DriverPopulation

    distributions = drivers_from_args(args)
    if not distributions:
        return None
    unknown = sorted(set(distributions) - set(model.values))
    if unknown:
        raise ParameterError(f"--hdv-spread/--hdv-values: the {model.name} model has no parameter "
                             f"{', '.join(unknown)}; expected one of {sorted(model.values)}")
    return DriverPopulation(model, distributions, **options)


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


def hdv_from_args(args: argparse.Namespace) -> CarFollowingModel:
    """The HDV model the arguments describe (only OVM, IDM and the range policy are HDV models)."""
    if args.hdv.lower() not in ("ovm", "idm", "range"):
        raise ParameterError(f"--hdv must be ovm, idm or range; got {args.hdv!r}")
    return build_model(args.hdv, args.hdv_param, "--hdv-param")


def setup_from_args(args: argparse.Namespace, *, with_drivers: bool = True, **options: Any) -> TrafficSetup:
    """The :class:`TrafficSetup` of ``--hdv``, ``--hdv-param``, ``--cav-param``, ``--v-eq`` and the delays (plus ``options``).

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
    per_realisation = getattr(args, "per_realisation_gains", False)
    sampling = {name: getattr(args, name) for name in ("samples", "seed") if getattr(args, name, None) is not None}
    population = population_from_args(args, setup.hdv, gains="per-realisation" if per_realisation else "nominal",
                                      **sampling) if with_drivers else None
    if per_realisation and population is None:
        raise ParameterError("--per-realisation-gains: needs heterogeneous drivers (--hdv-spread/--hdv-values); "
                             "got none")
    if with_drivers and sampling and population is None:
        given = " and ".join(f"--{name} {value}" for name, value in sampling.items())
        raise ParameterError(f"{given}: the Monte Carlo samples of heterogeneous drivers need "
                             "--hdv-spread/--hdv-values; got neither (the homogeneous flow is not sampled)")
    if population is not None:
        setup = dataclasses.replace(setup, drivers=population)
        setup.drivers.linearize(setup.v_eq, setup.drivers.driver_nodes()[0])  # a driver without equilibrium fails now
    return setup


def print_json(payload: Any) -> None:
    """One JSON object on stdout (NaN is not JSON: callers pass None instead)."""
    print(json.dumps(payload, indent=2, allow_nan=False))


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: silence the progress bar of a long study (it goes to stderr; stdout stays clean)."""
    parser.add_argument("--no-progress", action="store_true",
                        help="do not draw the progress bar on stderr (rate and time left of the long work)")


def progress(message: str) -> None:
    """Report a stage of long work: one line ``symplatoon: message`` on stderr (stdout keeps the results).

    Examples
    --------
    >>> import contextlib, io
    >>> err = io.StringIO()
    >>> with contextlib.redirect_stderr(err):
    ...     progress("analysing platoons 2..40")
    >>> err.getvalue()
    'symplatoon: analysing platoons 2..40\\n'
    """
    print(f"symplatoon: {message}", file=sys.stderr, flush=True)


def _raw(path: str | os.PathLike[str], option: str, kind: str) -> str:
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{option} must name a {kind}; got {text!r}")
    return text


def _probe(folder: Path, option: str, path: str) -> None:
    """Fail unless an entry can be created in the existing folder ``folder`` (leaves nothing behind).

    ``os.access`` alone is not enough: it says yes to root everywhere, even in /proc.
    """
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {path}: cannot create files in {folder} (permission denied)")
    try:
        probe = tempfile.mkdtemp(prefix=".symplatoon-probe-", dir=folder)
    except OSError as exc:
        raise ParameterError(f"{option} {path}: cannot create files in {folder} ({exc.strerror})") from None
    os.rmdir(probe)


def _existing_parent(target: Path, option: str, path: str) -> Path:
    if target.is_symlink():  # and it does not exist: a dangling link
        raise ParameterError(f"{option} {path}: is a link to the missing {os.readlink(target)}")
    parent = target.parent
    if not parent.exists():
        raise ParameterError(f"{option} {path}: the parent folder {parent} does not exist")
    if not parent.is_dir():
        raise ParameterError(f"{option} {path}: {parent} is not a folder")
    return parent


def output_directory(path: str | os.PathLike[str], option: str) -> Path:
    """Check an output folder before any work starts and return it; creates nothing.

    ``path`` is accepted if it is an existing folder we can write into, or if it does not exist
    and its parent is an existing folder we can write into (the command creates the folder
    itself, but never its missing parents: a mistyped parent is an error, not a new tree).
    Anything else raises :class:`ParameterError` naming ``option``: the empty string, an
    existing file, a missing parent, a parent that is a file, an unwritable location.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> output_directory(base / "results", "--out") == base / "results"
    True
    >>> (base / "results").exists()
    False
    >>> output_directory("", "--out")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --out must name a folder; got ''
    """
    text = _raw(path, option, "folder")
    target = Path(text)
    if target.exists():
        if not target.is_dir():
            raise ParameterError(f"{option} must be a folder; got the file {target}")
        _probe(target, option, text)
        return target
    _probe(_existing_parent(target, option, text), option, text)
    return target


def output_file(path: str | os.PathLike[str], option: str) -> Path:
    """Check an output file before any work starts and return it; creates nothing.

    ``path`` is accepted if its parent is an existing folder we can write into and ``path``
    itself is either absent or an existing regular file we may overwrite (or append to).
    Anything else raises :class:`ParameterError` naming ``option``: the empty string, a name
    ending in a path separator, an existing folder, a missing parent, a parent that is a file,
    an unwritable location. Pass the option's raw string: ``argparse``'s ``type=Path`` turns
    ``""`` into ``"."``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> base = pathlib.Path(tempfile.mkdtemp())
    >>> output_file(base / "sweep.csv", "--out").name
    'sweep.csv'
    >>> output_file(base, "--out")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --out must be a file; got the folder ...
    """
    text = _raw(path, option, "file")
    if text.endswith(("/", os.sep)):
        raise ParameterError(f"{option} must name a file; got the folder name {text!r}")
    target = Path(text)
    if target.is_dir():
        raise ParameterError(f"{option} must be a file; got the folder {target}")
    if target.exists():
        if not target.is_file():
            raise ParameterError(f"{option} must be a regular file; got {target}")
        if not os.access(target, os.W_OK):
            raise ParameterError(f"{option} {text}: cannot write to {target} (permission denied)")
    _probe(_existing_parent(target, option, text), option, text)
    return target
