"""``symplatoon export-sumo``: the scenario of ``simulate`` (the straight road or the ring) as a folder that ``sumo -c`` runs."""

from __future__ import annotations

import argparse

from .._validation import penetration
from ..errors import ParameterError
from ._flow import add_topology_arguments, setup_from_args, topology_from_args
from ._models import population_from_args
from ._output import output_directory, print_json
from ._ring import road_from_args
from ._ring_simulate import (
    DEFAULT_PERTURBATION,
    ROADS,
    add_ring_arguments,
    controller_from_args,
    refuse_straight_options,
    straight_options,
)
from ._runs import add_run_arguments


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export-sumo", help="write the simulate scenario as an Eclipse SUMO folder (network, routes, .sumocfg)",
        description="Write the scenario of `symplatoon simulate` as a SUMO folder: the network, one vType per model "
                    "(SUMO's IDM with the same parameters, stepping = dt), the vehicles at their start, and "
                    "scenario.sumocfg, which `sumo -c` runs as is. The straight road (default): N vehicles behind a "
                    "head that follows eq. 30 (its profile as a variable speed sign), round(p N) CAVs at random "
                    "positions. --road ring: a closed loop of three straight edges of L/3 (no junction lanes), the "
                    "vehicles at the ring's equilibrium plus --initial-perturbation on vehicle 0. Without TraCI the "
                    "CAVs drive as IDM vehicles (on the ring: as their drivers); `simulate --engine sumo` runs the "
                    "same folder with the toolkit's controllers driving them.")
    parser.add_argument("--road", choices=ROADS, default="straight", metavar="ROAD",
                        help="straight (default; needs --topology and --penetration) or ring (--n-vehicles and "
                             "--length or --v-eq)")
    add_topology_arguments(parser)
    for action in parser._actions:  # required by --road straight only: checked in run
        if action.dest == "topology":
            action.required = False
    parser.add_argument("--penetration", type=float, metavar="P",
                        help="CAV penetration rate in [0, 1] (straight: required; ring: round(P N) CAVs at random "
                             "positions, instead of --cav-positions)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the placement and of the --hdv-spread drivers (default: 0)")
    add_run_arguments(parser)
    parser.set_defaults(n_vehicles=None, v_eq=None)  # the straight road's defaults are set in run
    add_ring_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="the folder to write (created if missing; its parent must exist)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.road == "ring":
        return _run_ring(args)
    from ..simulation import SimulationConfig, draw_hdv_parameters
    from ..simulation.sumo import SumoScenario, export_scenario
    from ..traffic.composition import random_placement

    straight_options(args)
    topology = topology_from_args(args)
    p = penetration(args.penetration, "--penetration")
    out = output_directory(args.out, "--out")
    setup = setup_from_args(args, with_drivers=False, n_vehicles=args.n_vehicles)
    population = population_from_args(args, setup.hdv)
    hdv_parameters = None if population is None else draw_hdv_parameters(population, setup.n_vehicles, args.seed)
    config = SimulationConfig(duration=args.duration, dt=args.dt, integrator=args.integrator,
                              delay_sampling=args.delay_sampling)
    placement = random_placement(setup.n_vehicles, p, seed=args.seed)
    scenario = SumoScenario.build(topology, placement[0] if placement.ndim == 2 else placement, setup, config,
                                  hdv_parameters=hdv_parameters)
    path = export_scenario(scenario, out)
    summary = {"road": "straight", **topology.to_dict(), "penetration": args.penetration, "seed": args.seed,
               "n_vehicles": setup.n_vehicles, "hdv": setup.hdv.name, "dt": config.dt, "duration": config.duration,
               "placement": scenario.decomposition.describe(), "config": str(path),
               "files": sorted(str(f) for f in path.parent.iterdir() if f.is_file())}
    if args.json:
        print_json(summary)
        return 0
    print(f"{topology.label}, p = {args.penetration:g} ({int(scenario.cav_mask.sum())} CAVs of {setup.n_vehicles}), "
          f"{setup.hdv.name} HDVs, seed {args.seed}: {summary['placement']}")
    print(f"  wrote {path.parent} (run: sumo -c {path})")
    return 0


def _run_ring(args: argparse.Namespace) -> int:
    from .._validation import real
    from ..simulation import SimulationConfig
    from ..simulation.sumo import SumoRingScenario, export_ring_scenario
    from ..traffic.delays import Delays

    refuse_straight_options(args)
    if args.settling_threshold is not None:
        raise ParameterError("--settling-threshold: applies to `simulate --road ring` (an export runs nothing)")
    dv = real("--initial-perturbation", DEFAULT_PERTURBATION if args.initial_perturbation is None else
              args.initial_perturbation)
    road = road_from_args(args)
    out = output_directory(args.out, "--out")
    controller = controller_from_args(args, road)
    config = SimulationConfig(duration=args.duration, dt=args.dt, integrator=args.integrator,
                              vehicle_length=road.vehicle_length, delay_sampling=args.delay_sampling)
    delays = Delays(hdv=real("--hdv-delay", args.hdv_delay, low=0.0))
    scenario = SumoRingScenario.build(road, controller, config, initial_perturbation=dv, delays=delays)
    path = export_ring_scenario(scenario, out)
    eq = road.equilibrium
    summary = {"road": "ring", "n_vehicles": road.n_vehicles, "length": eq.length, "v_eq": eq.v_eq,
               "cav_positions": list(road.cav_positions), "cav_controller": None if controller is None else
               controller.name, "hdv": road.hdv.name, "initial_perturbation": dv, "dt": config.dt,
               "duration": config.duration, "config": str(path),
               "files": sorted(str(f) for f in path.parent.iterdir() if f.is_file())}
    if args.json:
        print_json(summary)
        return 0
    cavs = ", ".join(map(str, road.cav_positions)) or "none"
    print(f"ring of {road.n_vehicles} {road.hdv.name} vehicles on {eq.length:g} m (v* = {eq.v_eq:.6g} m/s), CAVs at "
          f"{cavs} ({summary['cav_controller'] or 'no controller'}), kick {dv:g} m/s on vehicle 0")
    print(f"  wrote {path.parent} (run: sumo -c {path}; the CAVs drive as their drivers without TraCI)")
    return 0
