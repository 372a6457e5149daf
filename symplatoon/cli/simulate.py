"""``symplatoon simulate``: one nonlinear run of the paper's Sec. IV scenario, or of the ring road (``--road ring``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from .._validation import penetration
from ._flow import (
    QUIET_MPS,
    add_topology_arguments,
    setup_from_args,
    topology_from_args,
)
from ._models import population_from_args
from ._output import output_directory, print_json, progress
from ._ring_simulate import ROADS, add_ring_arguments, run_ring, straight_options
from ._runs import add_run_arguments, delay_columns, driver_columns
from ._sumo import add_engine_argument, straight_simulator

if TYPE_CHECKING:
    from ..simulation import SimulationResult


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate one random placement (nonlinear, head vehicle of eq. 30)",
        description="Simulate N vehicles behind a head vehicle that follows eq. 30, with round(p N) CAVs at "
                    "random positions, and print SD, MAD (eq. 31-32), the head-to-tail amplification (peak over time) "
                    "and the safety figures. With --road ring: N vehicles on a ring of length L (vehicle i follows "
                    "i-1, vehicle 0 follows N-1), started at the equilibrium with --initial-perturbation on vehicle "
                    "0, CAVs under --cav-controller; prints the velocity SD over time, the settling time, the "
                    "smallest gap and an energy proxy (positive vehicle specific power per km).")
    parser.add_argument("--road", choices=ROADS, default="straight", metavar="ROAD",
                        help="straight (the paper's string behind a head vehicle; needs --topology and "
                             "--penetration) or ring (a closed loop: --n-vehicles and --length or --v-eq) "
                             "(default: straight)")
    add_topology_arguments(parser)
    _not_required(parser, "topology")  # required by --road straight only: checked in run
    parser.add_argument("--penetration", type=float, metavar="P",
                        help="CAV penetration rate in [0, 1] (--road straight: required; ring: round(P N) CAVs at "
                             "random positions, instead of --cav-positions)")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the placement and of the --hdv-spread drivers (default: 0)")
    add_run_arguments(parser)
    parser.set_defaults(n_vehicles=None, v_eq=None)  # the defaults of --road straight (100, 15) are set in run
    add_ring_arguments(parser)
    add_engine_argument(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="write trajectories.npz and velocity.png (ring: spacetime.png) into DIR (created if "
                             "missing; its parent must exist)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)




def _not_required(parser: argparse.ArgumentParser, dest: str) -> None:
    for action in parser._actions:
        if action.dest == dest:
            action.required = False


def run(args: argparse.Namespace) -> int:
    if args.road == "ring":
        return run_ring(args)
    return _run_straight(args)


def _run_straight(args: argparse.Namespace) -> int:
    from ..simulation import SimulationConfig, draw_hdv_parameters
    from ..traffic.composition import random_placement

    straight_options(args)
    topology = topology_from_args(args)
    p = penetration(args.penetration, "--penetration")
    out = None if args.out is None else output_directory(args.out, "--out")
    setup = setup_from_args(args, with_drivers=False, n_vehicles=args.n_vehicles)
    population = population_from_args(args, setup.hdv)
    hdv_parameters = None if population is None else draw_hdv_parameters(population, setup.n_vehicles, args.seed)
    config = SimulationConfig(duration=args.duration, dt=args.dt, integrator=args.integrator,
                              record=out is not None, delay_sampling=args.delay_sampling)
    if topology.mps > QUIET_MPS:
        progress(f"designing the {len(topology.platoons)} platoons of {topology.label}")
    simulator = straight_simulator(args, topology, setup, config)
    placement = random_placement(setup.n_vehicles, p, seed=args.seed)
    if topology.mps > QUIET_MPS:
        progress(f"simulating {setup.n_vehicles} vehicles for {config.duration:g} s")
    result = simulator.run(placement, hdv_parameters=hdv_parameters)
    summary = result.summary()
    summary.update(penetration=args.penetration, seed=args.seed, n_vehicles=setup.n_vehicles, hdv=setup.hdv.name,
                   v_eq=setup.v_eq, engine=args.engine, dt=config.dt, duration=config.duration, integrator=config.integrator,
                   **delay_columns(args), delay_sampling=config.delay_sampling, **driver_columns(args),
                   placement=result.decompositions[0].describe())
    if out is not None:
        summary["files"] = [str(path) for path in _write_outputs(result, out)]
    if args.json:
        print_json(summary)
        return 0
    delays = "" if not setup.delays.any else \
        ", delays " + ", ".join(f"{name} {value:g} s" for name, value in setup.delays.to_dict().items() if value)
    drivers = "" if population is None else " (per-driver " + ", ".join(population.names) + ")"
    print(f"{topology.label}, p = {args.penetration:g} ({summary['cavs']} CAVs of "
          f"{setup.n_vehicles}), {setup.hdv.name} HDVs{drivers}{delays}, seed {args.seed}{' (SUMO)' if args.engine == 'sumo' else ''}:")
    for name in ("sd", "mad", "sd_normalized", "mad_normalized", "amplification", "min_gap", "min_time_headway"):
        value = summary[name]
        print(f"  {name:<19}= {'n/a' if value is None else f'{value:.6g}'}")
    state = summary["status"] if summary["stop_vehicle"] is None else \
        f"{summary['status']} at vehicle {summary['stop_vehicle']}, t = {summary['stop_time']:g} s"
    print(f"  status             = {state}")
    for path in summary.get("files", []):
        print(f"  wrote {path}")
    return 0


def _write_outputs(result: SimulationResult, out: Path) -> list[Path]:
    import matplotlib
    import numpy as np

    from .._files import atomic_path, save_figure

    matplotlib.use("Agg")

    out.mkdir(exist_ok=True)  # its parent was checked by output_directory before the run
    npz = out / "trajectories.npz"
    with atomic_path(npz) as temporary:
        assert result.x is not None and result.v is not None  # recorded: config.record is set with --out
        np.savez(temporary, t=result.t, x=result.x[:, 0, :], v=result.v[:, 0, :])
    return [npz, save_figure(result.plot().figure, out / "velocity.png")]
