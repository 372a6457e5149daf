"""``symplatoon compare-controllers``: LQR, H2, H-infinity and structured designs on the string-stability criterion.

For every design and topology: the platoon norm ``||G_M||_inf`` and its peak frequency, the
H2 norm from the disturbance ``v_p`` to the control ``u = -K x`` (control effort), the strict
critical penetration rate of the mixed flow with maximum platoon size ``M``, and the seconds
the design took for the platoons ``m = 2..M``.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._validation import MAX_MPS, integer, max_platoon_size
from ..errors import ParameterError
from ._common import add_hdv_arguments, print_json, progress, setup_from_args

if TYPE_CHECKING:
    from ..design import Design
    from ..platoon import Topology
    from ..stability import StringStabilityAnalysis, TrafficSetup

__all__ = ["DESIGNS", "DesignRow", "compare_designs", "default_designs", "design_names", "register", "run"]

#: The registry of compared designs: name (``{k}`` stands for ``--neighbours``), class in
#: :mod:`symplatoon.design`, keyword arguments. Names are listed without importing the designs.
DESIGNS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("LQR", "LQRDesign", {}),
    ("H2", "H2Design", {}),
    ("Hinf", "HinfDesign", {}),
    ("Hinf-k{k}-convex", "StructuredHinfDesign", {"method": "block-lyapunov"}),
    ("Hinf-k{k}-nonsmooth", "StructuredHinfDesign", {"method": "nonsmooth"}),
)


def design_names(neighbours: int | str = 1) -> list[str]:
    """The registry's design names for ``neighbours`` (a string such as ``"K"`` gives the templates).

    Examples
    --------
    >>> design_names(2)
    ['LQR', 'H2', 'Hinf', 'Hinf-k2-convex', 'Hinf-k2-nonsmooth']
    """
    return [name.format(k=neighbours) for name, _, _ in DESIGNS]


def default_designs(neighbours: int = 1) -> dict[str, Design]:
    """The compared designs, all on the LQR weights ``Q = I``, ``R = 1``, by name.

    Examples
    --------
    >>> list(default_designs())
    ['LQR', 'H2', 'Hinf', 'Hinf-k1-convex', 'Hinf-k1-nonsmooth']
    """
    from .. import design

    k = integer("neighbours", neighbours, low=0)
    designs = {}
    for name, class_name, options in DESIGNS:
        factory: Callable[..., Design] = getattr(design, class_name)
        designs[name.format(k=k)] = factory(**options, neighbours=k) if "{k}" in name else factory(**options)
    return designs


@dataclass(frozen=True)
class DesignRow:
    """One design on one topology (see the module documentation for the columns)."""

    design: str
    topology: str
    mps: int
    hinf_norm: float
    peak_frequency: float
    effort_h2: float
    critical_penetration: float | None
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return dataclasses.asdict(self)


def compare_designs(designs: Mapping[str, Design], topologies: Iterable[Topology | str], mps: int,
                    setup: TrafficSetup | None = None, *, progress: Callable[[str], None] | None = None,
                    ) -> list[tuple[DesignRow, StringStabilityAnalysis]]:
    """Design every platoon ``m = 2..mps`` with each design and evaluate it.

    Returns the rows and, for each, the analysis (whose ``.at(p, mps)`` gives the aggregate
    Bode magnitude without redesigning). ``progress``, if given, is called with one line
    before each (design, topology).
    """
    import synthesis

    from ..platoon import Topology
    from ..stability import StringStabilityAnalysis, TrafficSetup
    from ..transfer import closed_loop

    mps = max_platoon_size(mps, "--mps")
    setup = setup if setup is not None else TrafficSetup()
    parsed = [Topology.parse(t) for t in topologies]
    jobs = [(topology, name, design) for topology in parsed for name, design in designs.items()]
    out = []
    for index, (topology, name, design) in enumerate(jobs, start=1):
        if progress is not None:
            progress(f"designing {name} for the {topology.value} platoons 2..{mps} ({index}/{len(jobs)})")
        designed = dataclasses.replace(setup, design=design).precomputed([topology], mps)
        analysis = StringStabilityAnalysis(topology.value, mps, designed)
        plant = setup.plant(topology, mps)
        gain = designed.gain(plant)
        loop = closed_loop(plant, gain)
        norm = synthesis.hinf_norm(loop.A, loop.H, loop.C)
        effort = synthesis.h2_norm(loop.A, loop.H, -gain)
        critical = analysis.critical_penetration(mps).critical
        out.append((DesignRow(design=name, topology=topology.value, mps=mps, hinf_norm=norm.norm,
                              peak_frequency=norm.peak_frequency, effort_h2=effort,
                              critical_penetration=critical, seconds=designed.design.seconds), analysis))
    return out


def format_table(rows: Sequence[DesignRow]) -> list[str]:
    """Fixed-width text table, one line per row."""
    lines = [f"{'design':<20} {'topology':<8} {'||G_M||inf':>11} {'peak w':>9} {'effort H2':>10} "
             f"{'critical p':>10} {'seconds':>8}"]
    for row in rows:
        critical = "none" if row.critical_penetration is None else f"{row.critical_penetration:.4f}"
        lines.append(f"{row.design:<20} {row.topology:<8} {row.hinf_norm:>11.6f} {row.peak_frequency:>9.4f} "
                     f"{row.effort_h2:>10.4f} {critical:>10} {row.seconds:>8.2f}")
    return lines


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compare-controllers", help="compare LQR, H2, H-infinity and structured designs",
        description="For each design and topology: ||G_M||inf and its peak frequency, the H2 norm "
                    "from v_p to u, the strict critical penetration rate and the design time.")
    parser.add_argument("--mps", type=int, required=True, metavar="M", help=f"maximum platoon size, 2 <= M <= {MAX_MPS}")
    parser.add_argument("--topology", nargs="+", default=["MPF", "MSL"], metavar="T",
                        help="MPF and/or MSL (default: both)")
    parser.add_argument("--design", action="append", metavar="NAME",
                        help=f"compare only these designs (repeatable; default: all): {', '.join(design_names('K'))}, "
                             "where K is --neighbours")
    parser.add_argument("--neighbours", type=int, default=1, metavar="K",
                        help="vehicles the structured CAV may use besides itself (default: 1)")
    add_hdv_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..platoon import Topology

    mps = max_platoon_size(args.mps, "--mps")
    topologies = [Topology.parse(t) for t in args.topology]
    designs = default_designs(args.neighbours)
    if args.design:
        unknown = sorted(set(args.design) - set(designs))
        if unknown:
            raise ParameterError(f"--design: unknown {unknown}; expected some of {list(designs)}")
        designs = {name: designs[name] for name in args.design}
    setup = setup_from_args(args)
    rows = [row for row, _ in compare_designs(designs, topologies, mps, setup, progress=progress)]
    if args.json:
        print_json({"mps": mps, "hdv": setup.hdv.name, "v_eq": setup.v_eq,
                    "results": [row.to_dict() for row in rows]})
        return 0
    print(f"Controller comparison, M = {mps}, {setup.hdv.name} HDVs at v* = {setup.v_eq:g} m/s "
          f"(weights Q = I, R = 1; ||G_M||inf >= 1 always, since G_M(0) = 1):")
    for line in format_table(rows):
        print("  " + line)
    return 0
