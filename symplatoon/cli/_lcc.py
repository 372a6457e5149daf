"""The LCC sub-system of a command line (``lcc``, ``region``): its shape, the monitored vehicles' gains, the setup.

The analysis is imported by the helpers that build it, so that ``symplatoon --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Iterable
from typing import TYPE_CHECKING

from ..errors import ParameterError
from ._flow import delays_from_args
from ._models import hdv_from_args

if TYPE_CHECKING:
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays


GAIN_HELP = ("monitor vehicle ID with u += MU s~_ID + K v~_ID (repeatable, once per ID); ids -I..-1 are the HDVs "
             "ahead (-1 right ahead of the CAV), 0 the CAV, 1..J the HDVs behind")


def add_platoon_arguments(parser: argparse.ArgumentParser) -> None:
    """``--ahead``, ``--behind`` and ``--gain`` (shared with ``region``).

    ``--gain -2:1:-1`` starts with a minus sign; argparse takes such a word for an option
    unless it looks like a negative number, so the parser is told that ``-ID:...`` does too.
    """
    parser._negative_number_matcher = re.compile(r"^-\d+$|^-\d*\.\d+$|^-\d+:")
    parser.add_argument("--ahead", type=int, required=True, metavar="I", help="HDVs ahead of the CAV")
    parser.add_argument("--behind", type=int, required=True, metavar="J", help="HDVs behind the CAV")
    parser.add_argument("--gain", action="append", metavar="ID:MU:K", help=GAIN_HELP)


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    """``--hdv``, ``--hdv-param`` and ``--v-eq``."""
    parser.add_argument("--hdv", default="ovm", help="HDV car-following model: ovm, idm or range (Orosz's range "
                        "policy: alpha, beta, kappa, h_st, v_max) (default: ovm)")
    parser.add_argument("--hdv-param", action="append", metavar="NAME=VALUE",
                        help="override an HDV model parameter (repeatable, once per name)")
    parser.add_argument("--v-eq", type=float, default=15.0, metavar="V", help="equilibrium velocity v*, m/s (default: 15)")


def platoon_shape(args: argparse.Namespace) -> tuple[int, int]:
    """``(ahead, behind)`` of the arguments, checked (at least one HDV)."""
    from .._validation import max_platoon_size

    for option, value in (("--ahead", args.ahead), ("--behind", args.behind)):
        if value < 0:
            raise ParameterError(f"{option} must be >= 0; got {value}")
    if args.ahead + args.behind < 1:
        raise ParameterError(f"--ahead + --behind must be >= 1 (an LCC sub-system holds at least one HDV); "
                             f"got {args.ahead} + {args.behind}")
    max_platoon_size(args.ahead + args.behind + 1, "--ahead + --behind + 1")
    return args.ahead, args.behind


def parse_gains(items: Iterable[str] | None, ahead: int, behind: int) -> dict[int, tuple[float, float]]:
    """``["-2:1:-1", ...]`` -> ``{-2: (1.0, -1.0)}``; every malformed, unknown or repeated id raises.

    Examples
    --------
    >>> parse_gains(["-2:1:-1", "1:0.5:0"], 2, 2)
    {-2: (1.0, -1.0), 1: (0.5, 0.0)}
    >>> parse_gains(["3:1:0"], 2, 2)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --gain 3:1:0: vehicle id 3 is outside the platoon (2 ahead, 2 behind): expected an id in -2..2
    """
    gains: dict[int, tuple[float, float]] = {}
    for item in items or ():
        parts = item.split(":")
        if len(parts) != 3:
            raise ParameterError(f"--gain expects ID:MU:K (e.g. -2:1:-1); got {item!r}")
        try:
            vehicle = int(parts[0])
        except ValueError:
            raise ParameterError(f"--gain {item}: the vehicle id must be an integer in {-ahead}..{behind}; "
                                 f"got {parts[0]!r}") from None
        values = []
        for name, text in zip(("MU", "K"), parts[1:]):
            try:
                value = float(text)
            except ValueError:
                raise ParameterError(f"--gain {item}: {name} must be a number; got {text!r}") from None
            if not math.isfinite(value):
                raise ParameterError(f"--gain {item}: {name} must be finite; got {text!r}")
            values.append(value)
        if not -ahead <= vehicle <= behind:
            raise ParameterError(f"--gain {item}: vehicle id {vehicle} is outside the platoon ({ahead} ahead, "
                                 f"{behind} behind): expected an id in {-ahead}..{behind}")
        if vehicle in gains:
            raise ParameterError(f"--gain: vehicle {vehicle} is given twice; give each vehicle once")
        gains[vehicle] = (values[0], values[1])
    return gains


def setup_of(args: argparse.Namespace, delays: Delays) -> TrafficSetup:
    """The :class:`~symplatoon.setup.TrafficSetup` of ``--hdv``, ``--hdv-param``, ``--v-eq`` and ``delays`` (shared
    with ``region``).

    The HDV model is linearized first, so a velocity without equilibrium fails with the model's message.
    """
    from ..setup import TrafficSetup

    hdv = hdv_from_args(args)
    hdv.linearize(args.v_eq)
    return TrafficSetup(hdv=hdv, v_eq=args.v_eq, delays=delays)


def delays_of(args: argparse.Namespace) -> Delays:
    """The :class:`~symplatoon.traffic.delays.Delays` of the delay options (shared with ``region``)."""
    from ..traffic.delays import Delays

    return Delays(**delays_from_args(args))


def delay_note(delays: Delays) -> str:
    """``; delays tau = .. s, ...`` for the text output, empty without delays."""
    if not delays.any:
        return ""
    return "; delays " + ", ".join(f"{name} = {value:g} s" for name, value in
                                   zip(("tau", "sigma", "actuation"), (delays.hdv, delays.cav, delays.actuation))
                                   if value)
