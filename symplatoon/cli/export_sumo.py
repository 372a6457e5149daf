"""``symplatoon export-sumo``: the straight-road scenario of ``simulate`` as a folder that ``sumo -c`` runs."""

from __future__ import annotations

import argparse

from .._validation import penetration
from ._flow import add_topology_arguments, setup_from_args, topology_from_args
from ._models import population_from_args
from ._output import output_directory, print_json
from ._runs import add_run_arguments


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export-sumo", help="write the simulate scenario as an Eclipse SUMO folder (network, routes, .sumocfg)",
        description="Write the scenario of `symplatoon simulate` (the straight road: N vehicles behind a head that "
                    "follows eq. 30, round(p N) CAVs at random positions) as a SUMO folder: the network, one vType "
                    "per model (SUMO's IDM with the same parameters, stepping = dt), the vehicles at their "
                    "equilibrium, the head's profile as a variable speed sign, and scenario.sumocfg, which "
                    "`sumo -c` runs as is. Without TraCI the CAVs drive as IDM vehicles; `simulate --engine sumo` "
                    "runs the same folder with the toolkit's controllers driving them.")
    add_topology_arguments(parser)
    parser.add_argument("--penetration", type=float, required=True, metavar="P",
                        help="CAV penetration rate in [0, 1]")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the placement and of the --hdv-spread drivers (default: 0)")
    add_run_arguments(parser)
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="the folder to write (created if missing; its parent must exist)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..simulation import SimulationConfig, draw_hdv_parameters
    from ..simulation.sumo import SumoScenario, export_scenario
    from ..traffic.composition import random_placement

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
    summary = {**topology.to_dict(), "penetration": args.penetration, "seed": args.seed,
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
