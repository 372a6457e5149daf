"""Controller comparison on the string-stability criterion: LQR, H2, H-infinity and structured designs.

For every design and topology: the full-size platoon's norm ``||G_M||_inf`` and its peak
frequency, the H2 norm from the disturbance ``v_p`` to the control ``u = -K x`` (control
effort), the strict critical penetration rate of the mixed flow, and the seconds the design
took for every platoon shape of the topology. The command ``symplatoon compare-controllers``
and the comparison script print these rows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ._validation import integer
from .errors import ParameterError
from .topology import Topology

if TYPE_CHECKING:
    from .design import Design
    from .setup import TrafficSetup
    from .stability import StringStabilityAnalysis

__all__ = ["DESIGNS", "DesignRow", "compare_designs", "default_designs", "design_names"]

#: The registry of compared designs: name (``{k}`` stands for the structured design's neighbours),
#: class in :mod:`symplatoon.design`, keyword arguments. Names are listed without importing the designs.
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
    from . import design

    k = integer("neighbours", neighbours, low=0)
    designs = {}
    for name, class_name, options in DESIGNS:
        factory: Callable[..., Design] = getattr(design, class_name)
        designs[name.format(k=k)] = factory(**options, neighbours=k) if "{k}" in name else factory(**options)
    return designs


@dataclass(frozen=True)
class DesignRow:
    """One design on one topology (see the module documentation for the columns).

    Examples
    --------
    >>> row = DesignRow("LQR", Topology.msl(4), 1.0, 0.0, 0.5, 0.2254, 0.01)
    >>> row.to_dict()["topology"], row.to_dict()["mps"]
    ('MSL', 4)
    """

    design: str
    topology: Topology
    hinf_norm: float
    peak_frequency: float
    effort_h2: float
    critical_penetration: float | None
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the design, the topology keys, then the figures."""
        values = dataclasses.asdict(self)
        values.pop("topology")
        return {"design": values.pop("design"), **self.topology.to_dict(), **values}


def compare_designs(designs: Mapping[str, Design], topologies: Iterable[Topology],
                    setup: TrafficSetup | None = None, *, progress: Callable[[str], None] | None = None,
                    ) -> list[tuple[DesignRow, StringStabilityAnalysis]]:
    """Design every platoon shape of each topology with each design, and evaluate it.

    Returns the rows and, for each, the analysis (whose ``.at(p)`` gives the aggregate Bode
    magnitude without redesigning). ``progress``, if given, is called with one line before
    each (design, topology).

    Examples
    --------
    >>> from symplatoon.design import LQRDesign
    >>> [(row.design, row.topology.name, round(row.critical_penetration, 4))
    ...  for row, _ in compare_designs({"LQR": LQRDesign()}, [Topology.mpf(4), Topology.msl(4)])]
    [('LQR', 'MPF', 0.3427), ('LQR', 'MSL', 0.2254)]
    """
    import synthesis

    from .setup import TrafficSetup
    from .stability import StringStabilityAnalysis
    from .transfer import closed_loop

    setup = setup if setup is not None else TrafficSetup()
    parsed = list(topologies)
    for topology in parsed:
        if not isinstance(topology, Topology) or not topology.platoons:
            raise ParameterError(f"topologies: expected topologies that form platoons (MPF, MSL, LCC); got {topology!r}")
    jobs = [(topology, name, design) for topology in parsed for name, design in designs.items()]
    out = []
    for index, (topology, name, design) in enumerate(jobs, start=1):
        if progress is not None:
            progress(f"designing {name} for the platoons of {topology.label} ({index}/{len(jobs)})")
        designed = dataclasses.replace(setup, design=design).precomputed([topology])
        analysis = StringStabilityAnalysis(topology, designed)
        plant = setup.plant(topology)
        gain = designed.gain(plant)
        loop = closed_loop(plant, gain)
        norm = synthesis.hinf_norm(loop.A, loop.H, loop.C)
        effort = synthesis.h2_norm(loop.A, loop.H, -gain)
        critical = analysis.critical_penetration().critical
        out.append((DesignRow(design=name, topology=topology, hinf_norm=norm.norm, peak_frequency=norm.peak_frequency,
                              effort_h2=effort, critical_penetration=critical, seconds=designed.design.seconds),
                    analysis))
    return out
