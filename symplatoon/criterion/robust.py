"""Worst case over a box of HDV parameters: the robust critical penetration rate.

The box is ``nominal * (1 +- percent / 100)`` on the chosen parameters of the HDV model.
**Every HDV takes the same parameters** (the usual robust analysis: one worst driver
everywhere, a common-mode uncertainty); the CAVs and the platoon gains stay nominal (the gains
designed once on the nominal model, as in :mod:`symplatoon.criterion.expectation`). For each parameter
point the flow is the homogeneous one of those drivers; the box is robustly string stable at
``p`` iff every point is, i.e. iff the per-frequency envelope (largest aggregate magnitude over
the points) stays at or below 0 dB and every point's low-frequency coefficient is ``<= 0``.
With delays on the setup, every point's flow is the delayed one (its internal stability from
the quasi-polynomials, see :mod:`symplatoon.traffic.delays`).

The points are the ``2^d`` vertices, then a bounded local search (Powell) from the worst vertex
maximizing the critical rate over the box; the robust critical rate is the largest critical
rate found.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._progress import progress_bar
from .._validation import real
from ..models.drivers import Fixed
from ..errors import ParameterError
from ..setup import TrafficSetup
from .stability import StringStabilityAnalysis, StringStabilityResult
from ..traffic.topology import Topology

__all__ = ["RobustCritical", "RobustAnalysis", "robust_critical_penetration"]


@dataclass(frozen=True)
class RobustCritical:
    """The robust critical penetration rate over a parameter box.

    Attributes
    ----------
    critical : float or None
        The largest critical rate over the points tried (None: some point is never stable).
    worst_parameters : dict
        Parameters of the point that gives it.
    vertex_critical : float or None
        The largest over the vertices alone.
    nominal_critical : float or None
        The homogeneous critical rate at the nominal parameters.
    points : tuple of dict
        Every point tried (vertices first), with its ``critical`` rate.

    Examples
    --------
    >>> result = robust_critical_penetration(Topology.msl(4), percent=10, parameters=["alpha"], search=False)
    >>> result.nominal_critical, result.critical, result.worst_parameters
    (0.225390625, 0.281328125, {'alpha': 0.54})
    """

    topology: Topology
    percent: float
    critical: float | None
    worst_parameters: dict[str, float]
    vertex_critical: float | None
    nominal_critical: float | None
    points: tuple[dict[str, Any], ...] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {**self.topology.to_dict(), "robust_percent": self.percent,
                "robust_critical_penetration": self.critical, "robust_worst_parameters": self.worst_parameters,
                "robust_vertex_critical_penetration": self.vertex_critical, "robust_points": len(self.points)}


def _rate(value: float | None) -> float:
    """A critical rate for comparisons: never stable counts as above every rate."""
    return 2.0 if value is None else value


class RobustAnalysis:
    """String stability of a topology over a ``+-percent`` box on some HDV parameters.

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        The nominal setup (no drivers of its own).
    percent : float
        Half-width of the box in percent of each nominal value.
    parameters : sequence of str, optional
        The uncertain parameters (default: every parameter of the HDV model).

    Examples
    --------
    >>> robust = RobustAnalysis(Topology.msl(4), percent=10, parameters=["alpha", "beta"])
    >>> len(robust.vertices), robust.vertices[0]
    (4, {'alpha': 0.54, 'beta': 0.81})
    >>> envelope = robust.at(0.3)  # the largest magnitude over the vertices, per frequency
    >>> envelope.string_stable, bool(envelope.peak_db <= 1e-6)
    (False, False)
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None, *, percent: float = 10.0,
                 parameters: Sequence[str] | None = None) -> None:
        setup = TrafficSetup() if setup is None else setup
        if setup.drivers is not None:
            raise ParameterError("setup must have no drivers of its own for the robust analysis; "
                                 f"got {dict(setup.drivers.distributions)}")
        if not isinstance(topology, Topology):
            raise ParameterError(f"topology must be a Topology; got {topology!r}")
        self.topology = topology
        self.percent = real("percent", percent, low=0.0, low_open=True, high=100.0, high_open=True)
        nominal = setup.hdv.values
        names = list(nominal) if parameters is None else list(dict.fromkeys(parameters))
        unknown = sorted(set(names) - set(nominal))
        if unknown or not names:
            raise ParameterError(f"parameters must be some of {list(nominal)}; got {names}")
        self.names = tuple(names)
        self.nominal = {n: nominal[n] for n in names}
        self.setup = setup.precomputed([topology]) if topology.platoons else setup
        self.bounds = [tuple(sorted((v * (1 - self.percent / 100), v * (1 + self.percent / 100))))
                       for v in self.nominal.values()]
        self.vertices = [dict(zip(self.names, corner)) for corner in itertools.product(*self.bounds)]

    def analysis(self, parameters: dict[str, float]) -> StringStabilityAnalysis:
        """The homogeneous flow whose every HDV has ``parameters`` (CAVs and gains nominal)."""
        setup = self.setup.with_drivers({n: Fixed((float(v),)) for n, v in parameters.items()})
        return StringStabilityAnalysis(self.topology, setup)

    def at(self, p: float, points: Sequence[dict[str, float]] | None = None) -> StringStabilityResult:
        """The per-frequency envelope over ``points`` (default: the vertices) at rate ``p``.

        Its magnitude is the largest over the points at every frequency, its coefficient the
        largest, its verdict stable iff every point's is.
        """
        results = [self.analysis(point).at(p, refine=False) for point in (points or self.vertices)]
        magnitude = np.max([r.magnitude_db for r in results], axis=0)
        worst = int(np.nanargmax([r.peak_db for r in results]))
        return dataclasses.replace(results[worst], magnitude_db=magnitude,
                                   low_frequency_coefficient=max(r.low_frequency_coefficient for r in results),
                                   string_stable=all(r.string_stable for r in results),
                                   unstable_subsystems={k: a for r in results
                                                        for k, a in r.unstable_subsystems.items()})

    def critical_penetration(self, *, search: bool = True, resolution: float = 1e-4,
                             max_evaluations: int = 40, progress: bool = False) -> RobustCritical:
        """The robust critical rate: vertices, then a Powell search from the worst vertex.

        ``progress``: a bar on stderr of the critical-rate searches (rate and time left), out of
        at most the vertices, ``max_evaluations`` search points and the nominal point (the search
        may stop earlier).
        """
        from scipy.optimize import minimize

        points: list[dict[str, Any]] = []
        total = len(self.vertices) + (max_evaluations if search else 0) + 1
        with progress_bar(total, "robust points", enabled=progress, unit="point") as tick:

            def critical(parameters: dict[str, float]) -> float | None:
                value = self.analysis(parameters).critical_penetration(resolution=resolution).critical
                points.append({**parameters, "critical": value})
                tick(1)
                return value

            for vertex in self.vertices:
                critical(vertex)
            worst = max(points, key=lambda point: _rate(point["critical"]))
            vertex_critical = worst["critical"]
            if search and vertex_critical is not None:
                low = np.array([b[0] for b in self.bounds])
                span = np.array([b[1] - b[0] for b in self.bounds])

                def objective(x: NDArray[np.float64]) -> float:
                    return -_rate(critical(dict(zip(self.names, (low + span * np.clip(x, 0, 1)).tolist()))))

                start = np.array([(worst[n] - lo) / s for n, lo, s in zip(self.names, low, span)])
                minimize(objective, start, method="Powell", bounds=[(0.0, 1.0)] * len(self.names),
                         options={"maxfev": max_evaluations, "xtol": 1e-2, "ftol": resolution})
                worst = max(points, key=lambda point: _rate(point["critical"]))
            nominal = StringStabilityAnalysis(self.topology, self.setup).critical_penetration(resolution=resolution)
            tick(1)
        return RobustCritical(self.topology, self.percent, worst["critical"],
                              {n: round(float(worst[n]), 12) for n in self.names}, vertex_critical,
                              nominal.critical, tuple(points))


def robust_critical_penetration(topology: Topology, setup: TrafficSetup | None = None, *, percent: float = 10.0,
                                parameters: Sequence[str] | None = None, search: bool = True) -> RobustCritical:
    """One-shot :meth:`RobustAnalysis.critical_penetration`.

    Examples
    --------
    >>> robust_critical_penetration(Topology.mpf(4), percent=5, parameters=["beta"], search=False).critical
    0.366171875
    """
    return RobustAnalysis(topology, setup, percent=percent, parameters=parameters).critical_penetration(search=search)
