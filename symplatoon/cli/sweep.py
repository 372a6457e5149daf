"""``symplatoon sweep``: simulate topologies x penetration rates x delays x seeds into a resumable CSV."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable
from typing import TYPE_CHECKING

from .._progress import progress_bar
from .._validation import PENETRATIONS
from ..errors import ParameterError
from ._flow import add_topology_arguments, topologies_from_args
from ._models import build_model, hdv_from_args, population_from_args
from ._output import add_progress_argument, output_file, print_json
from ._parsing import parse_assignments
from ._runs import add_run_arguments, driver_columns

if TYPE_CHECKING:  # pragma: no cover
    from ..simulation.sweep import SweepSpec

_RATES = list(PENETRATIONS)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep", help="simulate a grid of topologies, penetration rates, delays and seeds into a CSV",
        description="One CSV row per run (topology, penetration, seed, settings, SD, MAD, amplification, "
                    "collision, seconds), appended as runs finish; every --hdv-delay and --cav-delay value is a grid "
                    "axis too. With --hdv-spread/--hdv-values every run draws its "
                    "HDV drivers with its own seed (a driver without equilibrium is refused before the file is "
                    "made). The topologies are MPF and MSL at each --mps, "
                    "CACC once, and LCC from --ahead, --behind and --cav-law. Re-running the same command resumes: "
                    "runs whose row is already in the file are skipped; a file made with other settings is refused.")
    parser.add_argument("--out", required=True, metavar="CSV",
                        help="the sweep table (created or resumed; its folder must exist)")
    add_topology_arguments(parser, several=True)
    parser.add_argument("--penetration", nargs="+", type=float, default=_RATES, metavar="P",
                        help="penetration rates, each once (default: 0.1 0.2 ... 0.9)")
    parser.add_argument("--seeds", type=int, default=20, metavar="K", help="seeds per grid point (default: 20)")
    parser.add_argument("--first-seed", type=int, default=0, metavar="S", help="first seed (default: 0)")
    add_run_arguments(parser, several_delays=True)
    parser.add_argument("--workers", type=int, metavar="W", help="local worker processes (default: CPU count)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a dask.distributed scheduler at ADDRESS (default: the local process pool)")
    parser.add_argument("--chunk", type=int, default=4, metavar="C", help="seeds per task (default: 4)")
    add_progress_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the run counts as JSON")
    parser.set_defaults(func=run)


class _Bar:
    """The ``progress(done, total)`` of :func:`~symplatoon.simulation.sweep.run_sweep` as a tqdm bar on stderr (runs, rate and
    time left); the bar opens at the first call, when the number of runs still to do is known."""

    def __init__(self, stack: contextlib.ExitStack) -> None:
        self._stack = stack
        self._tick: Callable[[int], None] | None = None
        self._done = 0

    def __call__(self, done: int, total: int) -> None:
        if self._tick is None:
            self._tick = self._stack.enter_context(progress_bar(total, "sweep", enabled=True, unit="run"))
        self._tick(done - self._done)
        self._done = done


def run(args: argparse.Namespace) -> int:
    args.out = output_file(args.out, "--out")
    from .._validation import real
    from ..simulation.sweep import SweepSpec, _distinct, run_sweep

    _distinct("--mps", args.mps)  # Topology.named would merge a repeated size silently
    topologies = topologies_from_args(args, args.mps)
    _distinct("--penetration", args.penetration)
    hdv_delays, cav_delays = ([real(option, d, low=0.0) for d in values] for option, values in
                              (("--hdv-delay", args.hdv_delay), ("--cav-delay", args.cav_delay)))
    _distinct("--hdv-delay", hdv_delays)
    _distinct("--cav-delay", cav_delays)
    if args.seeds < 1 or args.first_seed < 0:
        raise ParameterError(f"--seeds must be >= 1 and --first-seed >= 0; got {args.seeds}, {args.first_seed}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1; got {args.workers}")
    if args.chunk < 1:
        raise ParameterError(f"--chunk must be >= 1 (seeds per task); got {args.chunk}")
    hdv_params = parse_assignments(args.hdv_param, "--hdv-param")
    cav_params = parse_assignments(args.cav_param, "--cav-param")
    hdv = hdv_from_args(args)  # an unknown model or parameter fails here, before the file is made
    build_model("cacc", args.cav_param, "--cav-param")
    population_from_args(args, hdv)
    spec = SweepSpec(topologies=tuple(topologies), penetrations=tuple(args.penetration),
                     seeds=tuple(range(args.first_seed, args.first_seed + args.seeds)), n_vehicles=args.n_vehicles,
                     duration=args.duration, dt=args.dt, integrator=args.integrator, hdv=args.hdv.lower(),
                     hdv_params=hdv_params, cav_params=cav_params, v_eq=args.v_eq, hdv_delays=tuple(hdv_delays),
                     cav_delays=tuple(cav_delays),
                     actuation_delay=real("--actuation-delay", args.actuation_delay, low=0.0),
                     delay_sampling=args.delay_sampling, **driver_columns(args))
    with contextlib.ExitStack() as stack:
        progress = None if args.no_progress else _Bar(stack)
        if args.scheduler:
            counts = _on_cluster(spec, args, progress)
        else:
            counts = run_sweep(spec, args.out, chunk=args.chunk, workers=args.workers, progress=progress)
    if args.json:
        print_json({**counts, "out": str(args.out)})
    else:
        print(f"{counts['ran']} runs done, {counts['skipped']} already in {args.out}, {counts['total']} in the sweep")
    return 0


def _on_cluster(spec: SweepSpec, args: argparse.Namespace, progress) -> dict[str, int]:  # type: ignore[no-untyped-def]
    from concurrent.futures import Executor

    from ..simulation.sweep import run_sweep

    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler needs dask.distributed: pip install 'symplatoon[cluster]'") from None
    try:
        client = Client(args.scheduler, timeout=10)
    except OSError as exc:
        raise ParameterError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
    try:
        executor: Executor = client.get_executor()
        return run_sweep(spec, args.out, executor=executor, chunk=args.chunk, progress=progress)
    finally:
        client.close()
