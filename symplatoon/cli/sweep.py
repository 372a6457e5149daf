"""``symplatoon sweep``: simulate penetration x M x topology x seeds into a resumable CSV."""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from ..errors import ParameterError
from ._common import output_file, parse_assignments, print_json
from .simulate import add_run_arguments

if TYPE_CHECKING:  # pragma: no cover
    from ..sweep import SweepSpec

_TOPOLOGIES = ["CACC", "MPF", "MSL"]
_MPS = [4, 6, 8]
_RATES = [round(0.1 * k, 10) for k in range(1, 10)]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sweep", help="simulate a grid of penetration rates, M, topologies and seeds into a CSV",
        description="One CSV row per run (inputs, seed, SD, MAD, peak amplification, collision, seconds), "
                    "appended as runs finish. Re-running the same command resumes: runs whose row is "
                    "already in the file are skipped; a file made with other settings is refused.")
    parser.add_argument("--out", required=True, metavar="CSV",
                        help="the sweep table (created or resumed; its folder must exist)")
    parser.add_argument("--topology", nargs="+", default=_TOPOLOGIES, metavar="NAME",
                        help=f"topologies, each once (default: {' '.join(_TOPOLOGIES)})")
    parser.add_argument("--mps", nargs="+", type=int, default=_MPS, metavar="M",
                        help=f"maximum platoon sizes, each once (default: {' '.join(map(str, _MPS))})")
    parser.add_argument("--penetration", nargs="+", type=float, default=_RATES, metavar="P",
                        help="penetration rates, each once (default: 0.1 0.2 ... 0.9)")
    parser.add_argument("--seeds", type=int, default=20, metavar="K", help="seeds per grid point (default: 20)")
    parser.add_argument("--first-seed", type=int, default=0, metavar="S", help="first seed (default: 0)")
    add_run_arguments(parser)
    parser.add_argument("--workers", type=int, metavar="W", help="local worker processes (default: CPU count)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on a dask.distributed scheduler at ADDRESS (default: the local process pool)")
    parser.add_argument("--chunk", type=int, default=4, metavar="C", help="seeds per task (default: 4)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--json", action="store_true", help="print the run counts as JSON")
    parser.set_defaults(func=run)


def _progress(done: int, total: int) -> None:
    width = 30
    filled = width if total == 0 else width * done // total
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs")
    if done >= total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    args.out = output_file(args.out, "--out")
    from ..stability import Strategy
    from ..sweep import SweepSpec, _distinct, run_sweep

    _distinct("--topology", [Strategy.parse(name).value for name in args.topology])
    _distinct("--mps", args.mps)
    _distinct("--penetration", args.penetration)
    if args.seeds < 1 or args.first_seed < 0:
        raise ParameterError(f"--seeds must be >= 1 and --first-seed >= 0; got {args.seeds}, {args.first_seed}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1; got {args.workers}")
    if args.hdv.lower() not in ("ovm", "idm"):
        raise ParameterError(f"--hdv must be ovm or idm; got {args.hdv!r}")
    spec = SweepSpec(strategies=tuple(args.topology), mps=tuple(args.mps), penetrations=tuple(args.penetration),
                     seeds=tuple(range(args.first_seed, args.first_seed + args.seeds)), n_vehicles=args.n_vehicles,
                     duration=args.duration, dt=args.dt, integrator=args.integrator, hdv=args.hdv.lower(),
                     hdv_params=parse_assignments(args.hdv_param, "--hdv-param"), v_eq=args.v_eq)
    progress = None if args.no_progress else _progress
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

    from ..sweep import run_sweep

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
