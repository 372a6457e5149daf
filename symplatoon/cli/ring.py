"""``symplatoon ring``: the linear ring road: equilibrium, spectrum, controllability, an optimal design."""

from __future__ import annotations

import argparse
from typing import Any

from ._models import add_spread_arguments
from ._output import print_json
from ._ring import add_ring_arguments, road_from_args

#: ``--design`` -> the route of :func:`~symplatoon.ring.h2.ring_h2` (both minimise the same quadratic cost).
DESIGN_METHODS = {"lqr": "riccati", "h2": "sdp"}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "ring", help="linear ring road: spectrum, controllability, H2-optimal CAV gains",
        description="N vehicles on a ring (vehicle i follows i-1, vehicle 0 follows N-1): the equilibrium, the "
                    "spectrum without the conserved total-spacing mode, PBH controllability at lambda = 0 and "
                    "stabilizability, and the H2-optimal CAV gains (soc-ucsd/mixed-traffic's cost: gamma_s, gamma_v "
                    "per vehicle, gamma_u per CAV; w = a velocity disturbance on every vehicle).")
    parser.add_argument("--n-vehicles", type=int, required=True, metavar="N", help="vehicles on the ring (>= 2)")
    add_ring_arguments(parser)
    parser.add_argument("--hdv", default="ovm", help="HDV car-following model: ovm, idm or range (default: ovm)")
    parser.add_argument("--hdv-param", action="append", metavar="NAME=VALUE",
                        help="override an HDV model parameter (repeatable, once per name)")
    add_spread_arguments(parser)
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the --hdv-spread drivers (default: 0)")
    parser.add_argument("--design", choices=("none", "lqr", "h2"), default="none",
                        help="CAV gains: none (default), lqr (Riccati on the ring reduced by the conserved quantity) "
                             "or h2 (the SDP of soc-ucsd/mixed-traffic; same optimum)")
    parser.add_argument("--weights", type=float, nargs=3, metavar=("GS", "GV", "GU"), default=(0.01, 0.05, 0.1),
                        help="gamma_s, gamma_v, gamma_u of the design (default: 0.01 0.05 0.1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import ParameterError
    from ..ring.controllability import ring_controllability
    from ..ring.h2 import RingWeights, ring_h2
    from ..ring.spectrum import ring_spectrum

    road = road_from_args(args)
    weights = RingWeights(*args.weights)
    plant = road.plant
    if args.design != "none" and not road.cav_positions:
        raise ParameterError(f"--design {args.design} needs CAVs; give --cav-positions")
    open_ring = ring_spectrum(plant)
    control = ring_controllability(plant) if road.cav_positions else None
    design = None if args.design == "none" else ring_h2(plant, weights, method=DESIGN_METHODS[args.design])
    payload = _payload(road, open_ring, control, design)
    if args.json:
        print_json(payload)
        return 0
    _print(payload, control)
    return 0


def _payload(road: Any, open_ring: Any, control: Any, design: Any) -> dict[str, Any]:
    eq = road.equilibrium
    nominal = road.hdv.linearize(eq.v_eq)
    payload: dict[str, Any] = {
        "n_vehicles": road.n_vehicles, "cav_positions": list(road.cav_positions), "cav_law": road.cav_law,
        "hdv": road.hdv.name, "length": eq.length, "s_eq": eq.s_eq, "v_eq": eq.v_eq,
        "alphas": list(nominal.alphas),
        "spectral_abscissa": design.closed_loop_spectral_abscissa if design is not None else open_ring.spectral_abscissa,
        "open_loop_spectral_abscissa": open_ring.spectral_abscissa,
        "controllability_rank": None if control is None else control.rank_at_zero,
        "stabilizable": None if control is None else control.stabilizable,
        "design": None if design is None else design.method,
        "h2_objective": None if design is None else design.objective,
        "sdp_objective": None if design is None else design.sdp_objective,
        "closed_loop_spectral_abscissa": None if design is None else design.closed_loop_spectral_abscissa,
        "gains": None if design is None else {str(p): list(row) for p, row in design.gains().items()},
    }
    if road.hdv_parameters:
        payload["spacings"] = list(eq.spacings)
        payload["vehicle_alphas"] = [list(lin.alphas) for lin in road.linearizations]
    return payload


def _print(payload: dict[str, Any], control: Any) -> None:
    n, cavs = payload["n_vehicles"], payload["cav_positions"]
    print(f"ring of {n} vehicles ({payload['hdv']} HDVs), CAVs at {cavs or 'none'} ({payload['cav_law']} law)")
    print(f"  equilibrium   L = {payload['length']:.6g} m, s* = {payload['s_eq']:.6g} m, v* = {payload['v_eq']:.6g} m/s")
    a1, a2, a3 = payload["alphas"]
    print(f"  alphas        {a1:.6g}, {a2:.6g}, {a3:.6g}")
    verdict = "stable" if payload["open_loop_spectral_abscissa"] < 0 else "not asymptotically stable"
    print(f"  open ring     spectral abscissa {payload['open_loop_spectral_abscissa']:+.6g} 1/s ({verdict}; the "
          "conserved total-spacing mode left out)")
    if control is not None:
        print(f"  controllability  rank [A, B] = {payload['controllability_rank']} of {2 * n}; "
              f"{'stabilizable' if payload['stabilizable'] else 'NOT stabilizable'}")
    if payload["design"] is not None:
        print(f"  {payload['design']} design  H2 objective {payload['h2_objective']:.6g}, closed-loop spectral abscissa "
              f"{payload['closed_loop_spectral_abscissa']:+.6g} 1/s")
        for position, row in payload["gains"].items():
            print(f"    CAV {position}: K = [{', '.join(f'{k:.4g}' for k in row)}]")
