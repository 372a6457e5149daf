"""The ring road of a command line: ``--n-vehicles``, ``--cav-positions``, the equilibrium, the drivers.

Shared by ``symplatoon ring`` and ``symplatoon simulate --road ring``: :func:`add_ring_arguments` adds what a
command does not have yet, :func:`road_from_args` builds the :class:`~symplatoon.ring.plant.RingRoad`.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from ..errors import ParameterError
from ._models import hdv_from_args, population_from_args

if TYPE_CHECKING:
    from ..ring.plant import RingRoad


def add_ring_arguments(parser: argparse.ArgumentParser, *, equilibrium: bool = True) -> None:
    """``--cav-positions``, ``--vehicle-length``, ``--cav-law`` and (``equilibrium``) the exclusive
    ``--length | --s-eq | --v-eq``; the caller adds ``--n-vehicles`` and the HDV options."""
    parser.add_argument("--cav-positions", type=int, nargs="+", metavar="I", default=None,
                        help="0-based positions of the CAVs on the ring (vehicle i follows i-1, vehicle 0 follows N-1)")
    parser.add_argument("--vehicle-length", type=float, default=5.0, metavar="ELL",
                        help="vehicle length, m, with --length (default: 5)")
    parser.add_argument("--cav-law", choices=("replace", "add"), default="replace",
                        help="the CAVs' law: replace (dv/dt = u, default, as in soc-ucsd/mixed-traffic) or add "
                             "(dv/dt = HDV law + u)")
    if equilibrium:
        group = parser.add_mutually_exclusive_group(required=True)
        group.add_argument("--length", type=float, metavar="L", help="ring length, m (s* = L / N - ELL)")
        group.add_argument("--s-eq", type=float, metavar="S", help="equilibrium gap of the nominal driver, m")
        group.add_argument("--v-eq", type=float, metavar="V", help="equilibrium velocity, m/s")


def cav_positions_from_args(args: argparse.Namespace, n: int) -> tuple[int, ...]:
    """``--cav-positions`` checked against the ring's N (names the option), or ``round(P N)`` random positions of
    ``--penetration P --seed S`` when the command has them."""
    positions_given, p = args.cav_positions, getattr(args, "penetration", None)
    if positions_given is not None and p is not None:
        raise ParameterError(f"--cav-positions and --penetration {p:g}: give one of them")
    if p is None:
        positions = list(positions_given or ())
        outside = [i for i in positions if not 0 <= i < n]
        if outside:
            raise ParameterError(f"--cav-positions must lie in 0..{n - 1} (the positions of the --n-vehicles {n} "
                                 f"vehicles); got {outside[0]}")
        repeated = sorted({i for i in positions if positions.count(i) > 1})
        if repeated:
            raise ParameterError(f"--cav-positions must be distinct; got {' '.join(map(str, positions))} (repeated: "
                                 f"{' '.join(map(str, repeated))})")
        return tuple(positions)
    import numpy as np

    from .._validation import penetration
    from ..traffic.composition import random_placement

    rate = penetration(p, "--penetration")
    return tuple(int(i) for i in np.flatnonzero(random_placement(n, rate, seed=args.seed)))


def road_from_args(args: argparse.Namespace) -> RingRoad:
    """The ring of the arguments, its equilibrium solved (an EquilibriumError here, before any work).

    ``--n-vehicles``; the CAVs (:func:`cav_positions_from_args`); the equilibrium: one of ``--length`` (with
    ``--vehicle-length``, default 5 m), ``--s-eq`` (where the command has it), ``--v-eq``; ``--hdv``/``--hdv-param``;
    ``--cav-law`` (default replace); per-vehicle drivers of ``--hdv-values`` / ``--hdv-spread``, drawn with ``--seed``
    as the straight road draws them (:func:`~symplatoon.simulation.drivers.draw_hdv_parameters`).

    Examples
    --------
    >>> ns = argparse.Namespace(n_vehicles=8, cav_positions=[3, 7], length=None, s_eq=20.0, v_eq=None,
    ...                         vehicle_length=5.0, cav_law="replace", hdv="ovm", seed=0,
    ...                         hdv_param=["s_min=5", "s_max=35"], hdv_spread=None, hdv_values=None)
    >>> road = road_from_args(ns)
    >>> road.cav_positions, road.equilibrium.length
    ((3, 7), 200.0)
    """
    from .._validation import integer
    from ..ring.plant import RingRoad
    from ..simulation.drivers import draw_hdv_parameters

    if args.n_vehicles is None:
        raise ParameterError("the ring needs --n-vehicles N (the vehicles on the ring, N >= 2)")
    n = integer("--n-vehicles", args.n_vehicles, low=2)
    equilibrium = {name: getattr(args, name, None) for name in ("length", "s_eq", "v_eq")}
    given = [name for name, value in equilibrium.items() if value is not None]
    if len(given) != 1:
        options = [f"--{name.replace('_', '-')}" for name in equilibrium if hasattr(args, name)]
        raise ParameterError(f"the ring needs one of {', '.join(options)}; got "
                             + (" and ".join(f"--{name.replace('_', '-')}" for name in given) if given else "none"))
    hdv = hdv_from_args(args)
    population = population_from_args(args, hdv)
    parameters = {} if population is None else draw_hdv_parameters(population, n, args.seed)
    road = RingRoad(n, cav_positions_from_args(args, n), hdv=hdv,
                    vehicle_length=5.0 if args.vehicle_length is None else args.vehicle_length,
                    cav_law=args.cav_law or "replace", hdv_parameters=parameters, **{given[0]: equilibrium[given[0]]})
    road.equilibrium  # noqa: B018 - solved now, so a missing equilibrium fails before any work
    return road
