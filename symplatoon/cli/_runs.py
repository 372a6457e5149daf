"""The nonlinear runs of a command line (``simulate``, ``sweep``): run options and the columns they add to a row.

Only the standard library is imported here at module level.
"""

from __future__ import annotations

import argparse

from ._flow import add_delay_arguments, delays_from_args
from ._models import add_hdv_arguments, add_spread_arguments, drivers_from_args


def add_run_arguments(parser: argparse.ArgumentParser, *, several_delays: bool = False) -> None:
    """``--n-vehicles``, ``--duration``, ``--dt``, ``--integrator``, the HDV options, the per-driver HDV parameters
    and the delays (shared with ``sweep``; ``several_delays``: see :func:`add_delay_arguments`)."""
    parser.add_argument("--n-vehicles", type=int, default=100, metavar="N", help="vehicles behind the head (default: 100)")
    parser.add_argument("--duration", type=float, default=150.0, metavar="T", help="simulated time, s (default: 150)")
    parser.add_argument("--dt", type=float, default=0.1, metavar="DT", help="time step, s (default: 0.1)")
    parser.add_argument("--integrator", default="euler", help="euler (semi-implicit, default) or rk4")
    add_hdv_arguments(parser)
    add_spread_arguments(parser)
    add_delay_arguments(parser, several=several_delays)
    parser.add_argument("--delay-sampling", default="interpolate", metavar="MODE",
                        help="interpolate (default: a delay that is a multiple of --dt reads a stored sample, any "
                             "other is interpolated linearly between samples) or exact (refuses a delay --dt does "
                             "not divide, and rk4 with delays)")


def delay_columns(args: argparse.Namespace) -> dict[str, float]:
    """``{"hdv_delay": tau, "cav_delay": sigma, ...}``: the checked delays of the options, as output keys."""
    return {f"{name}_delay": value for name, value in delays_from_args(args).items()}


def driver_columns(args: argparse.Namespace) -> dict[str, dict[str, list[float]]]:
    """``{"hdv_spread": {name: [low, high]}, "hdv_values": {name: [v1, ...]}}``: the checked options, as output keys."""
    from ..models.drivers import Fixed

    table = drivers_from_args(args)
    return {"hdv_spread": {n: [d.low, d.high] for n, d in table.items() if not isinstance(d, Fixed)},
            "hdv_values": {n: list(d.values) for n, d in table.items() if isinstance(d, Fixed)}}
