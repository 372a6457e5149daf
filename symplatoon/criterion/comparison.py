"""Controller comparison on the string-stability criterion: LQR, H2, H-infinity, structured and delay-aware designs.

For every design and topology: the full-size platoon's norm ``||G_M||_inf`` and its peak
frequency, the H2 norm from the disturbance ``v_p`` to the control ``u = -K x`` (control
effort), the strict critical penetration rate of the mixed flow, and the seconds the design
took for every platoon shape of the topology. The command ``symplatoon compare-controllers``
and the comparison script print these rows.

With delays in the setup every design is evaluated with them (the delay-aware design is also
designed with them): the critical rate is the delayed criterion's, ``||G_M||_inf`` and its
frequency are the peak of the exact delayed response on the criterion's grid (refined; None
when the delayed platoon is not internally stable), and the H2 effort, which the delay-free
Lyapunov equation does not give for a delay system, is None.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._validation import integer
from ..errors import ParameterError
from ..traffic.topology import Topology

if TYPE_CHECKING:
    from ..design.lqr import Design
    from ..setup import TrafficSetup
    from ..traffic.delays import Delays
    from .stability import StringStabilityAnalysis

__all__ = ["DESIGNS", "DesignRow", "compare_designs", "default_designs", "design_names", "format_table"]

#: The registry of compared designs: name (``{k}`` stands for the structured design's neighbors),
#: ``module.Class`` of a module of :mod:`symplatoon.design`, keyword arguments; a class
#: with a ``delays`` field is given the setup's delays. Names are listed without importing the designs.
DESIGNS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("LQR", "lqr.LQRDesign", {}),
    ("H2", "lmi.H2Design", {}),
    ("Hinf", "lmi.HinfDesign", {}),
    ("Hinf-k{k}-convex", "lmi.StructuredHinfDesign", {"method": "block-lyapunov"}),
    ("Hinf-k{k}-nonsmooth", "lmi.StructuredHinfDesign", {"method": "nonsmooth"}),
    ("delay-LQR", "delay_aware.DelayAwareLQRDesign", {}),
)


def design_names(neighbors: int | str = 1) -> list[str]:
    """The registry's design names for ``neighbors`` (a string such as ``"K"`` gives the templates).

    Examples
    --------
    >>> design_names(2)
    ['LQR', 'H2', 'Hinf', 'Hinf-k2-convex', 'Hinf-k2-nonsmooth', 'delay-LQR']
    """
    return [name.format(k=neighbors) for name, _, _ in DESIGNS]


def default_designs(neighbors: int = 1, delays: Delays | None = None) -> dict[str, Design]:
    """The compared designs, all on the LQR weights ``Q = I``, ``R = 1``, by name.

    ``delays`` (none by default) go to the designs that are designed knowing them.

    Examples
    --------
    >>> from symplatoon.traffic.delays import Delays
    >>> designs = default_designs(delays=Delays(hdv=0.6))
    >>> list(designs)
    ['LQR', 'H2', 'Hinf', 'Hinf-k1-convex', 'Hinf-k1-nonsmooth', 'delay-LQR']
    >>> designs["delay-LQR"].delays.hdv
    0.6
    """
    import importlib

    from ..traffic.delays import as_delays

    k = integer("neighbors", neighbors, low=0)
    delays = as_delays(delays, none_is_zero=True)
    designs = {}
    for name, path, options in DESIGNS:
        module, _, class_name = path.rpartition(".")
        factory: Callable[..., Design] = getattr(importlib.import_module(f"symplatoon.design.{module}"), class_name)
        extra = {"neighbors": k} if "{k}" in name else {}
        if "delays" in {f.name for f in dataclasses.fields(factory)}:  # type: ignore[arg-type]
            extra["delays"] = delays
        designs[name.format(k=k)] = factory(**options, **extra)
    return designs


@dataclass(frozen=True)
class DesignRow:
    """One design on one topology (see the module documentation for the columns).

    Examples
    --------
    >>> row = DesignRow("LQR", Topology.msl(4), 1.0, 0.0, 0.5, 0.2254, 0.01)
    >>> row.to_dict()["topology"], row.to_dict()["mps"], row.to_dict()["delays"]
    ('MSL', 4, {'hdv': 0.0, 'cav': 0.0, 'actuation': 0.0})
    """

    design: str
    topology: Topology
    hinf_norm: float | None
    peak_frequency: float | None
    effort_h2: float | None
    critical_penetration: float | None
    seconds: float
    delays: Delays | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the design, the topology keys, then the figures and the delays (s)."""
        from ..traffic.delays import Delays

        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        values.pop("topology")
        values["delays"] = (Delays() if self.delays is None else self.delays).to_dict()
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
    >>> from symplatoon.design.lqr import LQRDesign
    >>> [(row.design, row.topology.name, round(row.critical_penetration, 4))
    ...  for row, _ in compare_designs({"LQR": LQRDesign()}, [Topology.mpf(4), Topology.msl(4)])]
    [('LQR', 'MPF', 0.3427), ('LQR', 'MSL', 0.2254)]
    """
    import math

    import synthesis

    from ..linear.frequency import from_db
    from ..setup import TrafficSetup
    from ..traffic.responses import closed_loop
    from .stability import StringStabilityAnalysis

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
        critical = analysis.critical_penetration().critical
        if setup.delays.any:  # the exact delayed response's peak on the criterion's grid
            spectra = analysis.spectra
            ev = spectra.evaluate(spectra.weight_matrix([{topology.platoons[-1]: 1.0}]))
            peak, frequency = float(ev.peak_db[0]), float(ev.peak_frequency[0])
            norm = None if math.isnan(peak) else float(from_db(peak))
            peak_frequency, effort = (None if math.isnan(frequency) else frequency), None
        else:
            loop = closed_loop(plant, gain)
            hinf = synthesis.hinf_norm(loop.A, loop.H, loop.C)
            norm, peak_frequency = hinf.norm, hinf.peak_frequency
            effort = synthesis.h2_norm(loop.A, loop.H, -gain)
        out.append((DesignRow(design=name, topology=topology, hinf_norm=norm, peak_frequency=peak_frequency,
                              effort_h2=effort, critical_penetration=critical, seconds=designed.design.seconds,
                              delays=setup.delays), analysis))
    return out


def format_table(rows: Sequence[DesignRow]) -> list[str]:
    """Fixed-width text table of design rows, one line per row (``compare-controllers`` prints it).

    Examples
    --------
    >>> from symplatoon.design.lqr import LQRDesign
    >>> from symplatoon.traffic.topology import Topology
    >>> rows = [row for row, _ in compare_designs({"LQR": LQRDesign()}, [Topology.msl(2)])]
    >>> table = format_table(rows)
    >>> table[0].split()[:3], table[1].split()[:4]
    (['design', 'topology', '||G_M||inf'], ['LQR', 'MSL', '(M', '='])
    """
    lines = [f"{'design':<20} {'topology':<30} {'||G_M||inf':>11} {'peak w':>9} {'effort H2':>10} "
             f"{'critical p':>10} {'seconds':>8}"]
    for row in rows:
        critical = _cell(row.critical_penetration, ".4f", "none")
        lines.append(f"{row.design:<20} {row.topology.label:<30} {_cell(row.hinf_norm, '.6f'):>11} "
                     f"{_cell(row.peak_frequency, '.4f'):>9} {_cell(row.effort_h2, '.4f'):>10} {critical:>10} "
                     f"{row.seconds:>8.2f}")
    return lines


def _cell(value: float | None, spec: str, missing: str = "n/a") -> str:
    return missing if value is None else format(value, spec)
