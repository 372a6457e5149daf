"""The search on the penetration rate (:func:`optimize_gains`): step searches of NLP solves from a starting
design, every candidate through the eigenvalue gate and verified by the ordinary criterion, the lowest verified rate
reported with its gains (:class:`OptimizedGains`).

The searches are described in :mod:`symplatoon.optimal`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._progress import progress_bar
from ..design.lmi import HinfDesign, StructuredHinfDesign
from ..design.lqr import LQRDesign
from ..design.precomputed import PrecomputedDesign
from ..errors import AnalysisError, ParameterError
from ..linear.state_space import spectral_abscissa
from ..setup import TrafficSetup
from ..traffic.plant import PlatoonPlant
from ..traffic.topology import Platoon, Topology
from .nlp import CriterionProblem
from .options import OptimizationOptions, single_threaded

__all__ = ["STARTS", "OptimizedGains", "optimize_gains"]

#: Starting designs of :func:`optimize_gains`.
STARTS: tuple[str, ...] = ("lqr", "hinf")


@dataclass(frozen=True)
class OptimizedGains:
    """The result of :func:`optimize_gains`: gains, verified critical rates, solver facts.

    Attributes
    ----------
    topology : Topology
    shapes : tuple of Platoon
    gains : tuple of ndarray
        ``(1, 2m)`` per shape, ``u = -K x``.
    critical_penetration : float or None
        Verified by :meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration`.
    start_critical_penetration, lqr_critical_penetration : float or None
        Of the starting design and of LQR (same check).
    spectral_abscissa : tuple of float
        Per shape, ``max Re eig(A - B K)``; every one is ``<= -options.margin`` (the gate).
    start : str
    structure : int or None
    solver_status : str
        The solver's status of the solve that produced :attr:`gains` (IPOPT's return status;
        SLSQP's message and exit mode; ``"start"`` if none improved it).
    trials : tuple of (float, str, bool)
        Every NLP solve of the searches, in order: trial rate, solver status (with the reason of
        a rejection by the eigenvalue gate), whether the gains were accepted there (admissible
        and verified string stable).
    searches : tuple of (float or None)
        The verified critical rate each search ended with (``options.starts`` of them; None: no
        admissible gains); :attr:`critical_penetration` is the lowest.
    seconds : float
    setup : TrafficSetup
    options : OptimizationOptions
        The settings of the search (``options.margin``: the stability margin every gain keeps).

    Examples
    --------
    >>> result = optimize_gains(Topology.msl(2), options=OptimizationOptions(resolution=0.02))
    >>> result.critical_penetration < result.lqr_critical_penetration
    True
    >>> sorted(result.to_dict()["gains"]), result.solver_status
    (['2'], 'Optimization terminated successfully (exit mode 0)')
    >>> len(result.searches), result.spread >= 0.0
    (3, True)
    """

    topology: Topology
    shapes: tuple[Platoon, ...]
    gains: tuple[NDArray[np.float64], ...] = field(repr=False)
    critical_penetration: float | None
    start_critical_penetration: float | None
    lqr_critical_penetration: float | None
    spectral_abscissa: tuple[float, ...]
    start: str
    structure: int | None
    solver_status: str
    trials: tuple[tuple[float, str, bool], ...]
    searches: tuple[float | None, ...]
    seconds: float
    setup: TrafficSetup = field(repr=False)
    options: OptimizationOptions = field(default_factory=OptimizationOptions, repr=False)

    @property
    def spread(self) -> float | None:
        """Highest minus lowest verified rate of the searches that found gains (None: none did)."""
        rates = [r for r in self.searches if r is not None]
        return max(rates) - min(rates) if rates else None

    def design(self) -> PrecomputedDesign:
        """The gains as a design for :class:`TrafficSetup` (``TrafficSetup(design=result.design())``)."""
        return PrecomputedDesign(tuple(self.setup.plant(s) for s in self.shapes), self.gains, self.seconds)

    def gain_map(self) -> dict[str, list[float]]:
        """``{m: gain row}`` (keys are the shapes' labels when sizes repeat, as in two-sided topologies)."""
        sizes = [s.size for s in self.shapes]
        unique = len(set(sizes)) == len(sizes)
        return {str(s.size) if unique else s.label: K.reshape(-1).tolist() for s, K in zip(self.shapes, self.gains)}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the topology keys, the rates, ``gains`` (m -> row), ``spectral_abscissa`` (m -> value),
        ``searches`` (each search's rate), ``spread``, ``margin``, ``solver``; ``seconds`` is the only timing."""
        keys = list(self.gain_map())
        return {**self.topology.to_dict(), "critical_penetration": self.critical_penetration,
                "start": self.start, "start_critical_penetration": self.start_critical_penetration,
                "lqr_critical_penetration": self.lqr_critical_penetration, "structure": self.structure,
                "gains": self.gain_map(), "spectral_abscissa": dict(zip(keys, self.spectral_abscissa)),
                "searches": list(self.searches), "spread": self.spread,
                "solver_status": self.solver_status, "solves": len(self.trials), "seconds": self.seconds,
                "margin": self.options.margin, "solver": self.options.solver, "hdv": self.setup.hdv.name,
                "v_eq": self.setup.v_eq}

    def save(self, path: str | Path) -> Path:
        """Write the gains file (:meth:`PrecomputedDesign.save`, with :meth:`to_dict` as metadata).

        The eigenvalues of every ``A - B K`` are checked first: gains with a spectral abscissa
        above ``-options.margin`` are refused (:class:`AnalysisError`, nothing written).
        """
        with single_threaded():
            abscissae = [spectral_abscissa(p.closed_loop_matrix(K)) for p, K in zip(self.design().plants, self.gains)]
        bad = [(s.label, a) for s, a in zip(self.shapes, abscissae) if a > -self.options.margin]
        if bad:
            raise AnalysisError(f"gains: expected spectral abscissa <= -{self.options.margin:g} for every platoon; got "
                                + ", ".join(f"{label} {a:.6g}" for label, a in bad) + f" (nothing written to {path})")
        return self.design().save(path, metadata=self.to_dict())


def _verified_critical(topology: Topology, setup: TrafficSetup, design: Any) -> float | None:
    from ..criterion.stability import StringStabilityAnalysis

    return StringStabilityAnalysis(topology, dataclasses.replace(setup, design=design)).critical_penetration().critical


def _start_gains(start: str, structure: int | None, setup: TrafficSetup, plants: Sequence[PlatoonPlant],
                 lqr: Sequence[NDArray[np.float64]]) -> list[NDArray[np.float64]]:
    """The starting gains: ``lqr`` (the problem's reference gains, masked to ``structure``) or the H-inf design's."""
    if start == "lqr":
        if structure is None:
            return list(lqr)
        masks = [StructuredHinfDesign(neighbors=structure).pattern(p) for p in plants]
        return [np.where(mask, K, 0.0) for K, mask in zip(lqr, masks)]
    design = HinfDesign() if structure is None else StructuredHinfDesign(neighbors=structure)
    designed = dataclasses.replace(setup, design=design)
    return [designed.gain(p) for p in plants]


def optimize_gains(topology: Topology, setup: TrafficSetup | None = None, *, start: str = "lqr",
                   structure: int | None = None, options: OptimizationOptions | None = None,
                   progress: bool = False) -> OptimizedGains:
    """Platoon gains of ``topology`` that minimize its verified critical penetration rate.

    Runs ``options.starts`` deterministic searches (:mod:`symplatoon.optimal`) with the BLAS and
    OpenMP thread pools pinned to one thread (:func:`~symplatoon.optimal.options.single_threaded`):
    the same input gives the same gains on any thread count. Every accepted candidate, and the
    result, passes the eigenvalue gate (spectral abscissa ``<= -options.margin`` for every
    platoon shape).

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        Models and v* (its design is ignored: the LQR gain is the reference ``K0``).
    start : {"lqr", "hinf"}
        Starting gains: LQR (``Q = I``, ``R = 1``) or the H-infinity design (structured if
        ``structure`` is given).
    structure : int, optional
        Neighbors the CAV may use (the pattern of :class:`~symplatoon.design.lmi.StructuredHinfDesign`).
    options : OptimizationOptions, optional
    progress : bool
        Draw a progress bar of the NLP solves on stderr (``options.starts * options.max_solves``
        at most; a search that ends early skips its remaining ones).

    Raises
    ------
    AnalysisError
        If no solve succeeded, or neither the starting gains nor any search give gains that are
        string stable at some p <= 1 with the margin.

    Examples
    --------
    >>> result = optimize_gains(Topology.mpf(2), options=OptimizationOptions(resolution=0.02))
    >>> round(result.lqr_critical_penetration, 4), result.critical_penetration < 0.3
    (0.366, True)
    >>> max(result.spectral_abscissa) <= -result.options.margin
    True
    >>> result.critical_penetration == min(r for r in result.searches if r is not None)
    True
    """
    clock = time.perf_counter()
    if start not in STARTS:
        raise ParameterError(f"start must be one of {list(STARTS)}; got {start!r}")
    if not isinstance(progress, bool):
        raise ParameterError(f"progress must be True or False; got {progress!r}")
    with single_threaded():
        return _optimize(topology, setup, start, structure, options, progress, clock)


class _Search:
    """One step search on p: its trials, its (growing) NLP grid, the accepted gains."""

    def __init__(self, problem: CriterionProblem, verify: _Verifier, tick: Callable[[int], None]) -> None:
        self.problem, self.verify, self.tick = problem, verify, tick
        self.trials: list[tuple[float, str, bool]] = []
        self.solved = 0  # solves the solver reported as successful

    def record(self, p: float, status: str, accepted: bool) -> None:
        self.trials.append((p, status, accepted))
        self.tick(1)

    def attempt(self, p: float, x0: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Gains accepted at ``p`` (admissible and verified string stable), or None (a solver failure counts as
        not reached)."""
        options = self.problem.options
        for _ in range(options.exchange_rounds + 1):
            try:
                x, t, status = self.problem.solve(p, x0)
            except AnalysisError as exc:
                self.record(p, str(exc).partition(": status ")[2], False)
                return None
            self.solved += 1
            worst = max(self.problem.spectral_abscissae(x))
            if worst > -options.margin:  # the hard gate (:meth:`CriterionProblem.admissible`), whatever Routh said
                self.record(p, f"{status}; rejected: spectral abscissa {worst:.6g} > -{options.margin:g}", False)
                return None
            verdict = self.verify(self.problem.gains(x), p)
            reached = verdict is not None and verdict[0]
            if reached or verdict is None or t > 0.0 or verdict[1] <= 0.0 or len(self.trials) + 1 >= options.max_solves:
                self.record(p, status, reached)
                return x if reached else None
            self.record(p, status, False)  # the dense criterion found a peak between grid points: add it
            self.problem = CriterionProblem(self.problem.topology, self.problem.setup, options=options,
                                            structure=self.problem.structure,
                                            omega=np.append(self.problem.omega, verdict[1]))
            x0 = x
        return None

    def run(self, best: float, best_x: NDArray[np.float64], best_status: str,
            fraction: float) -> tuple[NDArray[np.float64], str]:
        """Step down from the gains ``best_x`` accepted at ``best``; the first step is ``fraction * best``."""
        options = self.problem.options
        step = best * fraction
        while step >= options.resolution and len(self.trials) < options.max_solves:
            p = best - step
            x = self.attempt(p, best_x)
            if x is None:
                step /= 2.0
            else:
                best, best_x, best_status = p, x, self.trials[-1][1]
                step = min(step * 1.5, best / 2.0)  # trial rates stay positive
        self.tick(options.max_solves - len(self.trials))  # the solves this search did not need
        return best_x, best_status


def _rate(value: float | None) -> float:
    return math.inf if value is None else value


def _optimize(topology: Topology, setup: TrafficSetup | None, start: str, structure: int | None,
              options: OptimizationOptions | None, progress: bool, clock: float) -> OptimizedGains:
    """:func:`optimize_gains` inside the thread limits."""
    setup = dataclasses.replace(TrafficSetup() if setup is None else setup, design=LQRDesign())
    base = CriterionProblem(topology, setup, options=options, structure=structure)
    options = base.options
    plants = base.plants
    lqr_gains = base.reference_gains()  # the setup's design here is LQR
    lqr = _verified_critical(topology, setup, PrecomputedDesign(plants, tuple(lqr_gains)))
    start_gains = [np.asarray(K, dtype=float).reshape(1, -1)
                   for K in _start_gains(start, base.structure, setup, plants, lqr_gains)]
    try:
        start_critical = _verified_critical(topology, setup, PrecomputedDesign(plants, tuple(start_gains)))
    except AnalysisError:  # a masked LQR gain that does not stabilize some platoon
        start_critical = None
    x_start = base.vector(start_gains)
    start_usable = start_critical is not None and base.admissible(x_start)  # a result only through the gate
    verify = _Verifier(topology, setup, plants)
    name = options.solver.upper()
    trials: list[tuple[float, str, bool]] = []
    solved = 0
    candidates: list[tuple[float | None, list[NDArray[np.float64]], str]] = []  # per search: rate, gains, status
    with progress_bar(options.starts * options.max_solves + (0 if start_usable else 1),
                      f"{topology.label}: NLP solves", enabled=progress, unit="solve") as tick:
        if start_usable:
            anchor: tuple[float, NDArray[np.float64], str] | None = (float(start_critical), x_start, "start")
            problem = base
        else:  # not string stable at any p <= 1, or not within the margin: first gains at p = 1, shared by all searches
            first = _Search(base, verify, tick)
            x = first.attempt(1.0, x_start)
            trials += first.trials
            solved += first.solved
            anchor = None if x is None else (1.0, x, first.trials[-1][1])
            problem = first.problem
        if anchor is not None:
            for fraction in options.first_steps():
                search = _Search(problem, verify, tick)
                x, status = search.run(*anchor, fraction)
                trials += search.trials
                solved += search.solved
                gains = problem.gains(x)
                critical = start_critical if status == "start" else _verified_critical(
                    topology, setup, PrecomputedDesign(plants, tuple(gains)))
                if status != "start" and start_usable and _rate(critical) > _rate(start_critical):
                    gains, status, critical = start_gains, "start", start_critical  # the start was better
                candidates.append((critical, gains, status))
    if not solved:
        raise AnalysisError(f"{name} did not succeed in any of {len(trials)} solves for {topology.label}: "
                            f"{_statuses(trials)}")
    if not candidates:
        raise AnalysisError(f"no gains found that make {topology.label} string stable even at p = 1 with spectral "
                            f"abscissa <= -{options.margin:g} ({name}: {_statuses(trials)})")
    critical, gains, status = min(candidates, key=lambda c: _rate(c[0]))  # ties: the earlier search
    abscissae = base.spectral_abscissae(base.vector(gains))
    if any(a > -options.margin for a in abscissae):  # cannot happen: every candidate passed the gate
        raise AnalysisError(f"gains of {topology.label}: expected spectral abscissae <= -{options.margin:g}; got "
                            f"{[round(a, 6) for a in abscissae]}")
    return OptimizedGains(topology=topology, shapes=base.shapes, gains=tuple(gains), critical_penetration=critical,
                          start_critical_penetration=start_critical, lqr_critical_penetration=lqr,
                          spectral_abscissa=abscissae, start=start, structure=base.structure,
                          solver_status=status, trials=tuple(trials), searches=tuple(c[0] for c in candidates),
                          seconds=time.perf_counter() - clock, setup=setup, options=options)


def _statuses(trials: Sequence[tuple[float, str, bool]]) -> str:
    """``"Solve_Succeeded x3, Maximum_Iterations_Exceeded x1"``."""
    return ", ".join(f"{status} x{n}" for status, n in Counter(status for _, status, _ in trials).items())


class _Verifier:
    """The ordinary criterion at one rate for candidate gains: ``(stable, peak frequency)`` or None if unstable."""

    def __init__(self, topology: Topology, setup: TrafficSetup, plants: Sequence[PlatoonPlant]) -> None:
        self.topology, self.setup, self.plants = topology, setup, tuple(plants)

    def __call__(self, gains: Sequence[NDArray[np.float64]], p: float) -> tuple[bool, float] | None:
        from ..criterion.stability import StringStabilityAnalysis

        if any(spectral_abscissa(plant.closed_loop_matrix(K)) >= 0.0 for plant, K in zip(self.plants, gains)):
            return None
        design = PrecomputedDesign(self.plants, tuple(gains))
        result = StringStabilityAnalysis(self.topology, dataclasses.replace(self.setup, design=design)).at(p)
        return result.string_stable, result.peak_frequency
