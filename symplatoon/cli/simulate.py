"""``symplatoon simulate``: one nonlinear run of the paper's Sec. IV scenario."""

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
from ._runs import add_run_arguments, delay_columns, driver_columns

if TYPE_CHECKING:
    from ..simulation import SimulationResult


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate", help="simulate one random placement (nonlinear, head vehicle of eq. 30)",
        description="Simulate N vehicles behind a head vehicle that follows eq. 30, with round(p N) CAVs at "
                    "random positions, and print SD, MAD (eq. 31-32), the head-to-tail amplification (peak over time) "
                    "and the safety figures.")
    add_topology_arguments(parser)
    parser.add_argument("--penetration", type=float, required=True, metavar="P", help="CAV penetration rate in [0, 1]")
    parser.add_argument("--seed", type=int, default=0, metavar="S",
                        help="seed of the placement and of the --hdv-spread drivers (default: 0)")
    add_run_arguments(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="write trajectories.npz and velocity.png into DIR (created if missing; its parent must exist)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..simulation import SimulationConfig, Simulator, draw_hdv_parameters
    from ..traffic.composition import random_placement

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
    simulator = Simulator(topology, setup, config)
    placement = random_placement(setup.n_vehicles, p, seed=args.seed)
    if topology.mps > QUIET_MPS:
        progress(f"simulating {setup.n_vehicles} vehicles for {config.duration:g} s")
    result = simulator.run(placement, hdv_parameters=hdv_parameters)
    summary = result.summary()
    summary.update(penetration=args.penetration, seed=args.seed, n_vehicles=setup.n_vehicles, hdv=setup.hdv.name,
                   v_eq=setup.v_eq, dt=config.dt, duration=config.duration, integrator=config.integrator,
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
          f"{setup.n_vehicles}), {setup.hdv.name} HDVs{drivers}{delays}, seed {args.seed}:")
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
