"""Argument helpers shared by the sub-commands (one place for NAME=VALUE parsing and model lookup)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterable
from typing import Any

from ..errors import ParameterError
from ..models import CarFollowingModel, model_from_name
from ..stability import TrafficSetup


def parse_assignments(items: Iterable[str] | None, option: str) -> dict[str, float]:
    """``["alpha=0.5", ...]`` -> ``{"alpha": 0.5}``; malformed items raise :class:`ParameterError`."""
    values: dict[str, float] = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"{option} expects NAME=VALUE; got {item!r}")
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"{option} {name}: expected a number; got {text!r}") from None
        if not math.isfinite(value):
            raise ParameterError(f"{option} {name}: expected a finite number; got {text!r}")
        values[name] = value
    return values


def build_model(name: str, assignments: Iterable[str] | None, option: str) -> CarFollowingModel:
    """A built-in model with ``NAME=VALUE`` overrides."""
    return model_from_name(name, parse_assignments(assignments, option))


def add_hdv_arguments(parser: argparse.ArgumentParser) -> None:
    """``--hdv``, ``--hdv-param`` and ``--v-eq``."""
    parser.add_argument("--hdv", default="ovm", help="HDV car-following model: ovm or idm (default: ovm)")
    parser.add_argument("--hdv-param", action="append", metavar="NAME=VALUE",
                        help="override an HDV model parameter (repeatable)")
    parser.add_argument("--cav-param", action="append", metavar="NAME=VALUE",
                        help="override a parameter of the independent CAVs' CACC law: kp, kd, t_h, s0, dt (repeatable)")
    parser.add_argument("--v-eq", type=float, default=15.0, metavar="V", help="equilibrium velocity v*, m/s (default: 15)")


def hdv_from_args(args: argparse.Namespace) -> CarFollowingModel:
    """The HDV model the arguments describe (only OVM and IDM are HDV models)."""
    if args.hdv.lower() not in ("ovm", "idm"):
        raise ParameterError(f"--hdv must be ovm or idm; got {args.hdv!r}")
    return build_model(args.hdv, args.hdv_param, "--hdv-param")


def setup_from_args(args: argparse.Namespace, **options: Any) -> TrafficSetup:
    """The :class:`TrafficSetup` of ``--hdv``, ``--hdv-param``, ``--cav-param`` and ``--v-eq`` (plus ``options``)."""
    cav = build_model("cacc", getattr(args, "cav_param", None), "--cav-param")
    return TrafficSetup(hdv=hdv_from_args(args), cav=cav, v_eq=args.v_eq, **options)


def print_json(payload: Any) -> None:
    """One JSON object on stdout (NaN is not JSON: callers pass None instead)."""
    print(json.dumps(payload, indent=2, allow_nan=False))
