"""The SUMO options of the command line: ``--engine`` of ``simulate`` and the simulators it selects on either road.

Only the standard library is imported here at module level; SUMO itself is imported by the
simulation layer when a run or an export starts.
"""

from __future__ import annotations

import argparse
from typing import Any

#: The engines of ``simulate --engine``.
ENGINES = ("symplatoon", "sumo")


def add_engine_argument(parser: argparse.ArgumentParser) -> None:
    """``--engine {symplatoon,sumo}`` (default symplatoon)."""
    parser.add_argument("--engine", choices=ENGINES, default="symplatoon", metavar="ENGINE",
                        help="symplatoon (default: the toolkit's simulator) or sumo (Eclipse SUMO through libsumo, on "
                             "either road: its IDM drives the HDVs, the toolkit's controllers the CAVs over TraCI; needs "
                             "--hdv idm, no delays, --integrator euler; pip install \"symplatoon[sumo]\")")


def straight_simulator(args: argparse.Namespace, topology: Any, setup: Any, config: Any) -> Any:
    """The simulator of ``--engine``: :class:`~symplatoon.simulation.Simulator` or the SUMO one."""
    from ..simulation import Simulator

    if args.engine == "sumo":
        from ..simulation.sumo import SumoSimulator

        return SumoSimulator(topology, setup, config)
    return Simulator(topology, setup, config)


def ring_simulator(args: argparse.Namespace, road: Any, controller: Any, config: Any, delays: Any) -> Any:
    """The ring simulator of ``--engine``: :class:`~symplatoon.simulation.ring.RingSimulator` or the SUMO one."""
    if getattr(args, "engine", "symplatoon") == "sumo":
        from ..simulation.sumo import SumoRingSimulator

        return SumoRingSimulator(road, controller, config, delays=delays)
    from ..simulation.ring import RingSimulator

    return RingSimulator(road, controller, config, delays=delays)
