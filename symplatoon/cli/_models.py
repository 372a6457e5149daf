"""The car-following models and drivers of a command line: ``--hdv``, ``--hdv-param``, spreads and per-vehicle values.

The models (sympy) are imported by the helpers that build them, so that ``symplatoon --help`` stays fast.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from ._parsing import parse_assignments, parse_numbers

if TYPE_CHECKING:
    from ..models import CarFollowingModel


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


def add_spread_arguments(parser: argparse.ArgumentParser, *, per_realization: bool = False) -> None:
    """``--hdv-spread`` and ``--hdv-values``: per-driver HDV parameters (analyses, ``simulate`` and ``sweep``);
    ``per_realization``: the command also takes ``--per-realization-gains`` (:func:`add_gain_arguments`)."""
    unless = " unless --per-realization-gains" if per_realization else ""
    parser.add_argument("--hdv-spread", action="append", metavar="NAME=LOW:HIGH",
                        help="HDV parameter drawn per driver from U[LOW, HIGH] (repeatable; the platoon gains "
                             f"stay designed on the nominal --hdv model{unless})")
    parser.add_argument("--hdv-values", action="append", metavar="NAME=V1,V2,...",
                        help="HDV parameter per vehicle, cycled over the string (repeatable; lists of equal length)")


def add_driver_arguments(parser: argparse.ArgumentParser, *, per_realization: bool = False) -> None:
    """``--hdv-spread``, ``--hdv-values``, ``--samples``, ``--seed``: heterogeneous HDV drivers.

    ``--samples`` and ``--seed`` default to None, so that :func:`~symplatoon.cli._flow.setup_from_args` can refuse them
    without drivers (the population's own defaults, 256 and 0, apply when they are not given).
    """
    add_spread_arguments(parser, per_realization=per_realization)
    parser.add_argument("--samples", type=int, metavar="S",
                        help="with --hdv-spread/--hdv-values: Monte Carlo samples per sub-system when quadrature "
                             "is too large (default: 256)")
    parser.add_argument("--seed", type=int, metavar="SEED",
                        help="with --hdv-spread/--hdv-values: seed of the Monte Carlo samples (default: 0)")


def add_gain_arguments(parser: argparse.ArgumentParser) -> None:
    """``--per-realization-gains``: with heterogeneous drivers, a design per realization of every platoon."""
    parser.add_argument("--per-realization-gains", action="store_true",
                        help="with --hdv-spread/--hdv-values: design every quadrature node or Monte Carlo sample "
                             "of a platoon on the plant of its own drivers (the CAV knows its followers; one "
                             "design each) instead of once on the nominal --hdv model")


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
                table[name] = Fixed(tuple(parse_numbers(text, option, name)))
                continue
            low, colon, high = text.partition(":")
            bounds = parse_numbers(low, option, name) + parse_numbers(high, option, name) if colon else []
            if len(bounds) != 2:
                raise ParameterError(f"{option} {name}: expected LOW:HIGH; got {text!r}")
            if bounds[0] > bounds[1]:
                raise ParameterError(f"{option} {name}: LOW must be <= HIGH; got {text}")
            table[name] = Uniform(*bounds)
    return table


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


def hdv_from_args(args: argparse.Namespace) -> CarFollowingModel:
    """The HDV model the arguments describe (only OVM, IDM and the range policy are HDV models)."""
    if args.hdv.lower() not in ("ovm", "idm", "range"):
        raise ParameterError(f"--hdv must be ovm, idm or range; got {args.hdv!r}")
    return build_model(args.hdv, args.hdv_param, "--hdv-param")
