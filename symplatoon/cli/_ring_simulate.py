"""``symplatoon simulate --road ring``: the ring's options, their checks, the run and its outputs.

The straight road's topology options do not apply to the ring (its CAVs are placed by
``--cav-positions`` or ``--penetration``, their law is ``--cav-controller``), and the ring's
options do not apply to the straight road: either kind given to the other road is refused in one
line, never ignored. Only the standard library is imported here at module level.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError
from ._ring import road_from_args

if TYPE_CHECKING:
    from ..ring.plant import RingRoad
    from ..simulation.ring_results import RingSimulationResult

#: The controllers of ``--cav-controller`` (ring_controllers.CAV_CONTROLLERS, not imported at start-up).
CONTROLLER_CHOICES = ("gain", "follower-stopper", "pi-saturation")
#: Ring options (dest -> option) refused with ``--road straight``; all default to None.
RING_ONLY = {"length": "--length", "vehicle_length": "--vehicle-length", "cav_positions": "--cav-positions",
             "cav_controller": "--cav-controller", "initial_perturbation": "--initial-perturbation",
             "cav_on": "--cav-on", "desired_velocity": "--desired-velocity",
             "settling_threshold": "--settling-threshold"}
#: Straight-road options (dest -> option) refused with ``--road ring``.
STRAIGHT_ONLY = {"topology": "--topology", "mps": "--mps", "ahead": "--ahead", "behind": "--behind",
                 "cav_param": "--cav-param"}
#: The roads of ``--road``.
ROADS = ("straight", "ring")
#: Defaults of the straight road's options that the ring reads otherwise (None on the parser).
STRAIGHT_DEFAULTS = {"n_vehicles": 100, "v_eq": 15.0}
#: Defaults of the ring options.
DEFAULT_PERTURBATION = 1.0
DEFAULT_SETTLING = 0.1


def add_ring_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``--road ring`` (each defaults to None, so that the straight road can refuse them)."""
    group = parser.add_argument_group("ring road (--road ring)")
    group.add_argument("--length", type=float, metavar="L",
                       help="ring length, m, for the --n-vehicles N vehicles on the ring; the equilibrium follows "
                            "from it (or give --v-eq instead)")
    group.add_argument("--vehicle-length", type=float, metavar="ELL", help="vehicle length, m (default: 5)")
    group.add_argument("--cav-positions", type=int, nargs="+", metavar="I",
                       help="CAV positions in 0..N-1, each once (vehicle i follows i-1, vehicle 0 follows N-1); "
                            "or --penetration P with --seed S for round(P N) random positions")
    group.add_argument("--cav-controller", choices=CONTROLLER_CHOICES, metavar="NAME",
                       help="gain (the H2 ring design by the reduced Riccati equation, default RingWeights; u = -K x, "
                            "--cav-law replace or add), follower-stopper or pi-saturation (Stern et al. 2018, "
                            "their published parameters) (default with CAVs: gain)")
    group.add_argument("--cav-on", type=float, metavar="T",
                       help="time the CAV controller switches on, s; before it the CAVs drive as humans (default: 0)")
    group.add_argument("--desired-velocity", type=float, metavar="U",
                       help="follower-stopper: desired velocity U, m/s (default: the ring's equilibrium velocity)")
    group.add_argument("--initial-perturbation", type=float, metavar="DV",
                       help=f"m/s added to vehicle 0's initial velocity (default: {DEFAULT_PERTURBATION:g})")
    group.add_argument("--settling-threshold", type=float, metavar="H",
                       help="settling time: the first time after which the velocity SD stays below H m/s "
                            f"(default: {DEFAULT_SETTLING:g})")


def _given(args: argparse.Namespace, table: dict[str, str]) -> list[str]:
    return [option for dest, option in table.items() if getattr(args, dest, None) is not None]


def refuse_ring_options(args: argparse.Namespace) -> None:
    """With ``--road straight``: the ring's options are an error (one line naming them)."""
    given = _given(args, RING_ONLY)
    if given:
        raise ParameterError(f"{', '.join(given)}: {'applies' if len(given) == 1 else 'apply'} to --road ring; got "
                             f"--road {args.road}")


def straight_options(args: argparse.Namespace) -> None:
    """With ``--road straight``: its required options present, the ring's refused, its defaults filled in."""
    missing = [option for option, dest in (("--topology", "topology"), ("--penetration", "penetration"))
               if getattr(args, dest) is None]
    if missing:
        raise ParameterError(f"the following arguments are required with --road straight (the default): "
                             f"{', '.join(missing)}")
    refuse_ring_options(args)
    for dest, value in STRAIGHT_DEFAULTS.items():
        if getattr(args, dest) is None:
            setattr(args, dest, value)


def refuse_straight_options(args: argparse.Namespace) -> None:
    """With ``--road ring``: the straight road's topology options and the CAV delays are an error (one line)."""
    given = _given(args, STRAIGHT_ONLY)
    delays = [option for option, dest in (("--cav-delay", "cav_delay"), ("--actuation-delay", "actuation_delay"))
              if getattr(args, dest, 0.0)]
    if given:
        raise ParameterError(f"{', '.join(given)}: {'applies' if len(given) == 1 else 'apply'} to the straight road's "
                             "topologies; --road ring places its CAVs by --cav-positions or --penetration and drives "
                             "them by --cav-controller")
    if delays:
        raise ParameterError(f"{', '.join(delays)}: the ring models the human reaction time only (--hdv-delay); its "
                             "CAV controllers act on current states")


def controller_from_args(args: argparse.Namespace, road: RingRoad) -> Any:
    """The controller of ``--cav-controller`` (gain by default when the ring has CAVs; None without CAVs)."""
    from ..simulation.ring_controllers import (
        FollowerStopper,
        PISaturation,
        ring_h2_controller,
    )

    name = args.cav_controller
    if not road.cav_positions:
        if name is not None or args.cav_on is not None:
            given = " and ".join(o for o, v in (("--cav-controller", name), ("--cav-on", args.cav_on)) if v is not None)
            raise ParameterError(f"{given}: the ring has no CAV (give --cav-positions or --penetration)")
        return None
    name = "gain" if name is None else name
    if args.desired_velocity is not None and name != "follower-stopper":
        raise ParameterError(f"--desired-velocity: applies to --cav-controller follower-stopper; got {name}")
    t_on = 0.0 if args.cav_on is None else args.cav_on
    if name == "gain":
        return ring_h2_controller(road, t_on=t_on)
    if name == "follower-stopper":
        return FollowerStopper(desired_velocity=args.desired_velocity, t_on=t_on)
    return PISaturation(t_on=t_on)


def run_ring(args: argparse.Namespace) -> int:
    """Check the options, build, run, print (and write) one ring simulation; returns the exit status."""
    from .._validation import real
    from ..simulation import SimulationConfig
    from ..traffic.delays import Delays
    from ._output import output_directory, print_json
    from ._runs import driver_columns
    from ._sumo import ring_simulator

    refuse_straight_options(args)
    threshold = real("--settling-threshold", DEFAULT_SETTLING if args.settling_threshold is None else
                     args.settling_threshold, low=0.0, low_open=True)
    dv = real("--initial-perturbation", DEFAULT_PERTURBATION if args.initial_perturbation is None else
              args.initial_perturbation)
    road = road_from_args(args)
    out = None if args.out is None else output_directory(args.out, "--out")
    controller = controller_from_args(args, road)
    config = SimulationConfig(duration=args.duration, dt=args.dt, integrator=args.integrator,
                              vehicle_length=road.vehicle_length, record=out is not None,
                              delay_sampling=args.delay_sampling)
    delays = Delays(hdv=real("--hdv-delay", args.hdv_delay, low=0.0))
    engine = getattr(args, "engine", "symplatoon")
    result = ring_simulator(args, road, controller, config, delays).run(dv)
    summary = {"road": "ring", "engine": engine, **result.summary(threshold=threshold)}
    summary.update(initial_perturbation=dv, dt=config.dt, duration=config.duration, integrator=config.integrator,
                   hdv_delay=delays.hdv, delay_sampling=config.delay_sampling, seed=args.seed,
                   penetration=args.penetration, **driver_columns(args))
    if controller is not None and controller.name == "follower-stopper":
        U = controller.desired_velocity
        summary["desired_velocity"] = summary["v_eq"] if U is None else U
    if out is not None:
        summary["files"] = [str(path) for path in write_ring_outputs(result, out)]
    if args.json:
        print_json(summary)
        return 0
    _print(summary)
    return 0


def _print(summary: dict[str, Any]) -> None:
    cavs = summary["cav_positions"]
    control = "no CAV" if not cavs else \
        f"CAVs at {', '.join(map(str, cavs))} ({summary['cav_controller']}, {summary['cav_law']}" + \
        (f", on at t = {summary['t_on']:g} s)" if summary["t_on"] else ")")
    print(f"ring of {summary['n_vehicles']} {summary['hdv']} vehicles on {summary['length']:g} m "
          f"(v* = {summary['v_eq']:.6g} m/s, s* = {summary['s_eq']:.6g} m), {control}, kick "
          f"{summary['initial_perturbation']:g} m/s on vehicle 0{' (SUMO)' if summary.get('engine') == 'sumo' else ''}:")
    for name in ("sd_initial", "sd_max", "sd_at_t_on", "sd_final", "settling_time", "min_gap", "mean_velocity_final",
                 "energy_per_km"):
        if name == "sd_at_t_on" and summary["t_on"] is None:
            continue
        value = summary[name]
        print(f"  {name:<20}= {'n/a' if value is None else f'{value:.6g}'}")
    state = summary["status"] if summary["stop_vehicle"] is None else \
        f"{summary['status']} at vehicle {summary['stop_vehicle']}, t = {summary['stop_time']:g} s"
    print(f"  {'status':<20}= {state}")
    for path in summary.get("files", []):
        print(f"  wrote {path}")


def write_ring_outputs(result: RingSimulationResult, out: Path) -> list[Path]:
    """``trajectories.npz`` (``t``, ``x`` on the circle, ``v``; ``(samples, N)``) and ``spacetime.png`` in ``out``.

    The picture is drawn before anything touches the disk, and both files are written through
    temporaries renamed at the end, so a failure leaves neither half-written.
    """
    import matplotlib
    import numpy as np

    from .._files import atomic_path, save_figure

    matplotlib.use("Agg")
    assert result.x is not None and result.v is not None  # recorded: config.record is set with --out
    figure = result.plot().figure
    out.mkdir(exist_ok=True)  # its parent was checked by output_directory before the run
    npz, png = out / "trajectories.npz", out / "spacetime.png"
    with atomic_path(npz) as temporary:
        np.savez(temporary, t=result.t, x=result.x[:, 0, :], v=result.v[:, 0, :])
        save_figure(figure, png)
    return [npz, png]
