"""``symplatoon region``: where one monitored vehicle's gains are magnitude bounded, plant stable, string stable."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ParameterError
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
from ._output import add_progress_argument, output_directory, print_json

if TYPE_CHECKING:
    from ..lcc.regions import RegionMap


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "region", help="LCC gain-region map: where (mu, k) of one monitored vehicle is magnitude bounded / plant "
                       "stable / both (string stable)",
        description="Grid the gains (mu, k) of vehicle --vary (both ends of each range included), the other "
                    "--gain values fixed, and decide the magnitude bound and plant stability at every point exactly "
                    "(string stable: both; with "
                    "delays, plant stability by D-subdivision: the curves where a root crosses the imaginary axis, "
                    "one rightmost-root search per region they cut the grid into).")
    add_platoon_arguments(parser)
    parser.add_argument("--vary", type=int, required=True, metavar="ID", help="the vehicle whose gains are gridded")
    parser.add_argument("--mu-range", type=float, nargs=2, required=True, metavar=("LO", "HI"), help="range of mu")
    parser.add_argument("--k-range", type=float, nargs=2, required=True, metavar=("LO", "HI"), help="range of k")
    parser.add_argument("--step", type=float, required=True, metavar="S", help="grid step of both ranges")
    add_model_arguments(parser)
    add_delay_arguments(parser)
    parser.add_argument("--out", metavar="DIR", help="write region.npz and region.png into DIR (created if missing; "
                                                     "its parent must exist)")
    parser.add_argument("--force", action="store_true", help="allow a grid of more than 1e8 points")
    add_progress_argument(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..design.static import StaticGainDesign
    from ..lcc.regions import MAX_POINTS, axis_size, grid_axis, region_map
    from ..traffic.topology import Platoon

    ahead, behind = platoon_shape(args)
    gains = parse_gains(args.gain, ahead, behind)
    if not -ahead <= args.vary <= behind:
        raise ParameterError(f"--vary {args.vary}: outside the platoon ({ahead} ahead, {behind} behind): expected "
                             f"an id in {-ahead}..{behind}")
    if args.vary in gains:
        raise ParameterError(f"--gain {args.vary}: is the varied vehicle (--vary {args.vary}); its gains run over "
                             "the grid")
    sizes = [axis_size(*args.mu_range, args.step, name="--mu-range"),
             axis_size(*args.k_range, args.step, name="--k-range")]
    if sizes[0] * sizes[1] > MAX_POINTS and not args.force:
        raise ParameterError(f"--step {args.step:g}: the grid has {sizes[0]} x {sizes[1]} = {sizes[0] * sizes[1]:.3g} "
                             f"points, more than {MAX_POINTS:.0e}; pass --force to run it anyway")
    delays = delays_of(args)
    out = None if args.out is None else output_directory(args.out, "--out")
    setup = setup_of(args, delays)
    region = region_map(Platoon(ahead, behind, "add"), args.vary,
                        grid_axis(*args.mu_range, args.step, name="--mu-range"),
                        grid_axis(*args.k_range, args.step, name="--k-range"), setup, design=StaticGainDesign(gains),
                        progress=not args.no_progress)
    payload = region.to_dict()
    if out is not None:
        payload["files"] = [str(path) for path in _write(region, out)]
    if args.json:
        payload.update(hdv=args.hdv, v_eq=setup.hdv_linearization.v_eq)
        print_json(payload)
        return 0
    print(f"LCC {ahead} ahead, {behind} behind: vehicle {args.vary}'s (mu, k) over "
          f"{region.mu.size} x {region.k.size} = {region.points} points in {region.seconds:.2f} s{delay_note(delays)}")
    print(f"  magnitude bounded     {region.magnitude_bounded_fraction:.4f}")
    print(f"  plant stable          {region.plant_stable_fraction:.4f}")
    print(f"  string stable (both)  {region.string_stable_fraction:.4f}")
    for path in payload.get("files", []):
        print(f"  wrote {path}")
    return 0


def _write(region: RegionMap, out: Path) -> list[Path]:
    import matplotlib

    from .._files import save_figure

    matplotlib.use("Agg")

    out.mkdir(exist_ok=True)  # its parent was checked by output_directory before the run
    npz = out / "region.npz"
    region.save(npz)
    return [npz, save_figure(region.plot().figure, out / "region.png")]
