"""``symplatoon linearize``: equilibrium gap and alpha1..alpha3 of a car-following model."""

from __future__ import annotations

import argparse

from ._models import build_model
from ._output import print_json


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("linearize", help="equilibrium gap s* and alpha1-alpha3 of a model",
                                   description="Solve f(s*, 0, v*) = 0 and linearize (paper eq. 4-5).")
    parser.add_argument("--model", required=True, help="ovm, idm or cacc")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a parameter (repeatable)")
    parser.add_argument("--v-eq", type=float, required=True, metavar="V", help="equilibrium velocity v*, m/s")
    parser.add_argument("--backend", choices=("sympy", "casadi"), default="sympy",
                        help="derivatives: exact sympy (default) or CasADi automatic differentiation")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    model = build_model(args.model, args.param, "--param")
    lin = model.linearize(args.v_eq, backend=args.backend)
    if args.json:
        payload = lin.to_dict()
        payload.update(parameters=model.values, hdv_stability_margin=lin.hdv_stability_margin,
                       magnitude_bounded=lin.is_magnitude_bounded, internally_stable=lin.is_internally_stable,
                       string_stable=lin.is_string_stable)
        print_json(payload)
        return 0
    verdict = ("string stable" if lin.is_string_stable else "magnitude bounded, not internally stable: string unstable"
               if lin.is_magnitude_bounded else "string unstable")
    print(f"model {model.name} at v* = {lin.v_eq:g} m/s ({lin.equilibrium_method} equilibrium)")
    print(f"  s*     = {lin.s_eq:.12g} m")
    for name, value in zip(("alpha1", "alpha2", "alpha3"), lin.alphas):
        print(f"  {name} = {value:.12g}")
    print(f"  alpha2^2 - alpha3^2 - 2 alpha1 = {lin.hdv_stability_margin:.6g} ({verdict})")
    return 0
