"""``symplatoon response``: the frequency response of one sub-system, delays included."""

from __future__ import annotations

import argparse

from ._flow import add_delay_arguments, setup_from_args, topology_from_args
from ._models import add_hdv_arguments
from ._output import print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..traffic.topology import CAV_LAWS, TOPOLOGY_NAMES

    parser = subparsers.add_parser(
        "response", help="peak of |G(jw)| of one sub-system and its internal stability",
        description="Peak of |G(jw)| (the w -> 0 limit 1 included) of the independent HDV, the independent CAV "
                    "(CACC) or a topology's full-size platoon, where it sits, whether |G| <= 1 at every "
                    "frequency (string stable), and the rightmost characteristic root (plant stability).")
    parser.add_argument("--subsystem", required=True, choices=("hdv", "cacc", "platoon"))
    parser.add_argument("--topology", metavar="NAME", help=f"platoon: {', '.join(TOPOLOGY_NAMES[1:])}")
    parser.add_argument("--mps", type=int, metavar="M", help="platoon: maximum platoon size (MPF, MSL)")
    parser.add_argument("--ahead", type=int, metavar="A", help="platoon, LCC: HDVs monitored ahead")
    parser.add_argument("--behind", type=int, metavar="B", help="platoon, LCC: HDVs monitored behind")
    parser.add_argument("--cav-law", choices=CAV_LAWS, metavar="LAW", help="platoon, LCC: replace or add")
    add_hdv_arguments(parser)
    add_delay_arguments(parser)
    parser.add_argument("--pade", type=int, metavar="N",
                        help="replace every delay by its (N, N) Pade approximant, 1 <= N <= 12 (default: the exact "
                             "delays; a delay-free sub-system is unchanged)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from scipy.optimize import minimize_scalar

    from .._validation import integer
    from ..criterion.spectra import subsystem_model
    from ..errors import ParameterError
    from ..linear.delayed import DelayedStateSpace
    from ..linear.frequency import FrequencyGrid, to_db

    if args.subsystem == "platoon":
        if args.topology is None:
            raise ParameterError("--topology: --subsystem platoon needs a topology; got none")
        topology = topology_from_args(args)
        if not topology.platoons:
            raise ParameterError(f"--topology: {topology.name} forms no platoon")
        key, label = topology.platoons[-1], f"the platoon {topology.platoons[-1]} of {topology.label}"
    else:
        if args.topology is not None:
            raise ParameterError(f"--topology: only for --subsystem platoon; got --subsystem {args.subsystem}")
        key = "hdv" if args.subsystem == "hdv" else "cav"
        label = "the independent HDV" if key == "hdv" else "the independent CAV (CACC)"
    pade = None if args.pade is None else integer("--pade", args.pade, low=1, high=12)
    setup = setup_from_args(args)
    model = subsystem_model(setup, key)
    if pade is not None and isinstance(model, DelayedStateSpace):
        model = model.pade(pade)
    omega = FrequencyGrid().omega
    magnitude = np.abs(model.frequency_response(omega))
    index = int(np.argmax(magnitude))
    peak, frequency = float(magnitude[index]), float(omega[index])
    if 0 < index < omega.size - 1:
        best = minimize_scalar(lambda w: -float(np.abs(model.frequency_response([w]))[0]),
                               bounds=(omega[index - 1], omega[index + 1]), method="bounded",
                               options={"xatol": 1e-12})
        if -best.fun > peak:
            peak, frequency = float(-best.fun), float(best.x)
    if peak <= 1.0:
        peak, frequency = 1.0, 0.0  # the supremum is the w -> 0 limit
    abscissa = float(model.spectral_abscissa)
    magnitude_bounded = bool(peak <= 1.0 + 1e-12 and model.low_frequency_coefficient <= 0.0)
    plant_stable = abscissa < 0.0
    string_stable = magnitude_bounded and plant_stable
    if args.json:
        print_json({"subsystem": args.subsystem, "key": str(key), "peak_magnitude": peak,
                    "peak_db": float(to_db(peak)), "peak_frequency": frequency,
                    "magnitude_bounded": magnitude_bounded, "plant_stable": plant_stable,
                    "string_stable": string_stable,
                    "spectral_abscissa": abscissa, "low_frequency_coefficient": model.low_frequency_coefficient,
                    "hdv": setup.hdv.name, "v_eq": setup.v_eq, "delays": setup.delays.to_dict(),
                    "pade_order": pade})
        return 0
    where = "the w -> 0 limit" if frequency == 0.0 else f"w = {frequency:.6g} rad/s"
    print(f"{label}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s, delays tau = {setup.delays.hdv:g} s, "
          f"sigma = {setup.delays.cav:g} s{'' if pade is None else f' (Pade approximants of order {pade})'}:")
    print(f"  peak |G| = {peak:.6g} at {where}: {'' if magnitude_bounded else 'not '}magnitude bounded")
    print(f"  rightmost characteristic root: real part {abscissa:+.6g} "
          f"({'plant stable' if plant_stable else 'not internally stable'})")
    print(f"  {'string stable' if string_stable else 'string unstable'} (magnitude bounded and plant stable)")
    return 0
