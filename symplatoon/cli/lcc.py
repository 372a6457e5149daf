"""``symplatoon lcc``: peak, magnitude bound, plant and string stability of one leading-cruise-control gain setting."""

from __future__ import annotations

import argparse
import math

from ._flow import add_delay_arguments
from ._lcc import (
    add_model_arguments,
    add_platoon_arguments,
    delay_note,
    delays_of,
    parse_gains,
    platoon_shape,
    setup_of,
)
from ._output import print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "lcc", help="leading cruise control with static gains: head-to-tail peak, magnitude bound, plant and string "
                    "stability",
        description="The sub-system of I HDVs, a CAV and J HDVs; the CAV keeps the HDV law and adds "
                    "u = sum over monitored vehicles of (mu s~ + k v~). Prints the peak of the head-to-tail "
                    "|G(jw)| (velocity of the vehicle ahead to velocity of the last HDV), where it sits, and whether "
                    "the sub-system is magnitude bounded (peak <= 1, w -> 0 side decided analytically), plant "
                    "stable (closed loop Hurwitz; with delays, every root of its characteristic quasi-polynomial "
                    "in the open left half plane) and string stable (both). Delays are exact (no Pade).")
    add_platoon_arguments(parser)
    add_model_arguments(parser)
    add_delay_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..design.static import StaticGainDesign
    from ..lcc.analysis import analyze_lcc
    from ..traffic.topology import Platoon

    ahead, behind = platoon_shape(args)
    gains = parse_gains(args.gain, ahead, behind)
    delays = delays_of(args)
    setup = setup_of(args, delays)
    lin = setup.hdv_linearization
    result = analyze_lcc(Platoon(ahead, behind, "add"), setup, design=StaticGainDesign(gains))
    if args.json:
        payload = result.to_dict()
        payload.update(hdv=args.hdv, v_eq=lin.v_eq, alphas={"alpha1": lin.alpha1, "alpha2": lin.alpha2,
                                                             "alpha3": lin.alpha3})
        if not math.isfinite(payload["low_frequency_coefficient"]):
            payload["low_frequency_coefficient"] = None
        print_json(payload)
        return 0
    monitored = ", ".join(f"{v}: mu = {mu:g}, k = {k:g}" for v, mu, k in result.gains) or "none"
    print(f"LCC {ahead} ahead, {behind} behind, {lin.model or args.hdv} HDVs at v* = {lin.v_eq:g} m/s; "
          f"gains {monitored}{delay_note(delays)}")
    where = "the w -> 0 limit" if result.peak_frequency == 0 else f"{result.peak_frequency:.4f} rad/s"
    print(f"  peak |G(jw)|      = {result.peak_magnitude:.6f} at {where}")
    print(f"  magnitude bounded = {result.magnitude_bounded}")
    print(f"  plant stable      = {result.plant_stable} (spectral abscissa {result.spectral_abscissa:+.4g})")
    print(f"  string stable     = {result.string_stable} (magnitude bounded and plant stable)")
    return 0


