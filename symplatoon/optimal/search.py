"""The search on the penetration rate (:func:`optimize_gains`): step searches of NLP solves from a starting
design, every candidate through the eigenvalue gate, the spacing gate and the verification over the uncertainty set,
the lowest verified worst-case rate reported with its gains (:class:`OptimizedGains`).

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
from .spacing import acceleration_gains, acceleration_peak, fixed_time_gap, spacing_peak, time_gaps
from .uncertainty import Scenario, WorstCase, WorstCaseCritical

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
        The nominal rate (the setup's models and delays, no HDV delay), verified by
        :meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration`.
    worst_case_critical_penetration : float or None
        The verified worst case over the uncertainty set of ``options``
        (:meth:`~symplatoon.optimal.uncertainty.WorstCase.critical`); without one, :attr:`critical_penetration`.
        The searches minimize it.
    start_critical_penetration, lqr_critical_penetration : float or None
        Nominal rates of the starting design and of LQR (same check).
    start_worst_case_critical_penetration, lqr_worst_case_critical_penetration : float or None
        Their verified worst cases.
    worst_case : tuple of dict
        Per HDV delay of the verification grid: the nominal critical rate there and, with a parameter box, the
        robust one (:attr:`~symplatoon.optimal.uncertainty.WorstCaseCritical.by_delay`).
    spectral_abscissa : tuple of float
        Per shape, ``max Re eig(A - B K)``; every one is ``<= -options.margin`` (the gate).
    time_gaps : tuple of float
        Per shape, the exact spacing peak (:func:`~symplatoon.optimal.spacing.time_gaps`), s, nominal and
        delay-free; every one is ``<= options.max_time_gap`` when it is set.
    worst_case_time_gaps : tuple of float
        Per shape, the largest spacing peak over the uncertainty set
        (:meth:`WorstCase.time_gaps <symplatoon.optimal.uncertainty.WorstCase.time_gaps>`: the CAV and the
        vehicles behind it in every scenario, every vehicle nominally); ``<= options.max_time_gap`` too. Without an
        uncertainty set, :attr:`time_gaps`.
    acceleration_gains : tuple of float
        Per shape, the exact acceleration peak of its CAV and the vehicles behind it
        (:func:`~symplatoon.optimal.spacing.acceleration_gains`), 1/s, nominal and delay-free; reported always,
        ``<= options.max_acceleration_gain`` when it is set.
    worst_case_acceleration_gains : tuple of float
        The same over the uncertainty set (:meth:`WorstCase.acceleration_gains
        <symplatoon.optimal.uncertainty.WorstCase.acceleration_gains>`); without one, :attr:`acceleration_gains`.
    start : str
    structure : int or None
    solver_status : str
        The solver's status of the solve that produced :attr:`gains` (IPOPT's return status;
        SLSQP's message and exit mode; ``"start"`` if none improved it).
    trials : tuple of (float, str, bool)
        Every NLP solve of the searches, in order: trial rate, solver status (with the reason of
        a rejection by a gate or the verification), whether the gains were accepted there (admissible,
        within the time gap, with the margin and verified string stable in every scenario).
    searches : tuple of (float or None)
        The verified worst-case critical rate each search ended with (``options.starts`` of them;
        None: no admissible gains); :attr:`worst_case_critical_penetration` is the lowest.
    seconds : float
    setup : TrafficSetup
    options : OptimizationOptions
        The settings of the search (``options.margin``: the stability margin every gain keeps;
        ``options.max_time_gap``, ``robust_delay``, ``robust_percent``: the constraints it was made under).

    Examples
    --------
    >>> result = optimize_gains(Topology.msl(2), options=OptimizationOptions(resolution=0.02))
    >>> result.critical_penetration < result.lqr_critical_penetration
    True
    >>> sorted(result.to_dict()["gains"]), result.solver_status
    (['2'], 'Optimization terminated successfully (exit mode 0)')
    >>> len(result.searches), result.spread >= 0.0, max(result.time_gaps) <= 2.0
    (3, True, True)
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
    worst_case_critical_penetration: float | None = None
    start_worst_case_critical_penetration: float | None = None
    lqr_worst_case_critical_penetration: float | None = None
    worst_case: tuple[dict[str, Any], ...] = field(default=(), repr=False)
    time_gaps: tuple[float, ...] = ()
    worst_case_time_gaps: tuple[float, ...] = ()
    acceleration_gains: tuple[float, ...] = ()
    worst_case_acceleration_gains: tuple[float, ...] = ()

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
        """JSON-ready: the topology keys, the rates (nominal and worst case), ``gains`` (m -> row),
        ``spectral_abscissa``, ``time_gap``, ``worst_case_time_gap``, ``acceleration_gain`` and
        ``worst_case_acceleration_gain`` (m -> value), the constraints (``max_time_gap``, ``max_acceleration_gain``,
        ``robust_delay``, ``robust_percent``, ``delays`` of the CAV, ``margin``), ``worst_case`` (per HDV delay), ``searches`` (each
        search's worst-case rate), ``spread``, ``solver``; ``seconds`` is the only timing."""
        keys = list(self.gain_map())
        return {**self.topology.to_dict(), "critical_penetration": self.critical_penetration,
                "worst_case_critical_penetration": self.worst_case_critical_penetration,
                "start": self.start, "start_critical_penetration": self.start_critical_penetration,
                "start_worst_case_critical_penetration": self.start_worst_case_critical_penetration,
                "lqr_critical_penetration": self.lqr_critical_penetration,
                "lqr_worst_case_critical_penetration": self.lqr_worst_case_critical_penetration,
                "structure": self.structure,
                "gains": self.gain_map(), "spectral_abscissa": dict(zip(keys, self.spectral_abscissa)),
                "time_gap": dict(zip(keys, self.time_gaps)),
                "worst_case_time_gap": dict(zip(keys, self.worst_case_time_gaps)),
                "max_time_gap": self.options.max_time_gap,
                "acceleration_gain": dict(zip(keys, self.acceleration_gains)),
                "worst_case_acceleration_gain": dict(zip(keys, self.worst_case_acceleration_gains)),
                "max_acceleration_gain": self.options.max_acceleration_gain,
                "robust_delay": self.options.robust_delay, "robust_percent": self.options.robust_percent,
                "delays": {"cav": self.setup.delays.cav, "actuation": self.setup.delays.actuation},
                "worst_case": [dict(row) for row in self.worst_case],
                "searches": list(self.searches), "spread": self.spread,
                "solver_status": self.solver_status, "solves": len(self.trials), "seconds": self.seconds,
                "margin": self.options.margin, "solver": self.options.solver, "hdv": self.setup.hdv.name,
                "v_eq": self.setup.v_eq}

    def save(self, path: str | Path) -> Path:
        """Write the gains file (:meth:`PrecomputedDesign.save`, with :meth:`to_dict` as metadata: the rates and the
        constraints the gains were made under).

        The eigenvalues of every ``A - B K`` are checked first, and the exact spacing and acceleration peaks (with
        the worst cases of :attr:`worst_case_time_gaps` and :attr:`worst_case_acceleration_gains`): gains with a
        spectral abscissa above ``-options.margin``, a time gap above ``options.max_time_gap`` or an acceleration
        gain above ``options.max_acceleration_gain`` are refused (:class:`AnalysisError`, nothing written).
        """
        with single_threaded():
            plants = self.design().plants
            abscissae = [spectral_abscissa(p.closed_loop_matrix(K)) for p, K in zip(plants, self.gains)]
            bad = [(s.label, a) for s, a in zip(self.shapes, abscissae) if a > -self.options.margin]
            if bad:
                raise AnalysisError(f"gains: expected spectral abscissa <= -{self.options.margin:g} for every platoon; "
                                    "got " + ", ".join(f"{label} {a:.6g}" for label, a in bad)
                                    + f" (nothing written to {path})")
            for what, unit, limit, exact, worst in (
                    ("time gaps", "s", self.options.max_time_gap, time_gaps, self.worst_case_time_gaps),
                    ("acceleration gains", "1/s", self.options.max_acceleration_gain, acceleration_gains,
                     self.worst_case_acceleration_gains)):
                if limit is None:
                    continue
                wide = [(s.label, g) for s, g in zip(self.shapes, exact(plants, self.gains)) if g > limit]
                wide += [(f"{s.label} (worst case)", g) for s, g in zip(self.shapes, worst) if g > limit]
                if wide:
                    raise AnalysisError(f"gains: expected {what} <= {limit:g} {unit} for every platoon; got "
                                        + ", ".join(f"{label} {g:.6g} {unit}" for label, g in wide)
                                        + f" (nothing written to {path})")
        return self.design().save(path, metadata=self.to_dict())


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
    """Platoon gains of ``topology`` that minimize its verified (worst-case) critical penetration rate.

    Runs ``options.starts`` deterministic searches (:mod:`symplatoon.optimal`) with the BLAS and
    OpenMP thread pools pinned to one thread (:func:`~symplatoon.optimal.options.single_threaded`):
    the same input gives the same gains on any thread count. Every accepted candidate, and the
    result, passes the eigenvalue gate (spectral abscissa ``<= -options.margin`` for every
    platoon shape), the spacing gate (exact time gap ``<= options.max_time_gap``) and the
    verification over the uncertainty set (:mod:`symplatoon.optimal.uncertainty`).

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        Models, v* and the CAV's delays (its design is ignored: the LQR gain is the reference ``K0``).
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
        string stable at some p <= 1 with the margin and the time gap.

    Examples
    --------
    >>> result = optimize_gains(Topology.mpf(2), options=OptimizationOptions(resolution=0.02))
    >>> round(result.lqr_critical_penetration, 4), result.critical_penetration < 0.3
    (0.366, True)
    >>> max(result.spectral_abscissa) <= -result.options.margin, max(result.time_gaps) <= 2.0
    (True, True)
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


@dataclass(frozen=True)
class _Excess:
    """A response bound a candidate breaks: ``quantity`` ("time gap" or "acceleration gain") of value ``value`` at
    ``frequency`` (rad/s) in ``shape``, in ``scenario`` (None: nominal and delay-free)."""

    quantity: str
    value: float
    frequency: float
    shape: str
    scenario: Scenario | None

    def limit(self, options: OptimizationOptions) -> tuple[float, str]:
        """The bound and its unit."""
        if self.quantity == "time gap":
            return float(options.max_time_gap), "s"  # type: ignore[arg-type]
        return float(options.max_acceleration_gain), "1/s"  # type: ignore[arg-type]


class _Search:
    """One step search on p: its trials, its (growing) NLP grids and scenarios, the accepted gains."""

    def __init__(self, problem: CriterionProblem, worst: WorstCase, tick: Callable[[int], None]) -> None:
        self.problem, self.worst, self.tick = problem, worst, tick
        self.trials: list[tuple[float, str, bool]] = []
        self.solved = 0  # solves the solver reported as successful

    def record(self, p: float, status: str, accepted: bool) -> None:
        self.trials.append((p, status, accepted))
        self.tick(1)

    def _grow(self, **changes: Any) -> None:
        """The same problem with a grid frequency, a spacing frequency or a scenario more."""
        problem = self.problem
        settings = {"omega": problem.omega, "scenarios": problem.scenarios, "spacing_omega": problem.spacing_omega,
                    **changes}
        self.problem = CriterionProblem(problem.topology, problem.setup, options=problem.options,
                                        structure=problem.structure, previous=problem, **settings)

    def _wide_gap(self, gains: Sequence[NDArray[np.float64]]) -> _Excess | None:
        """The widest exact time gap above ``options.max_time_gap``, else the largest acceleration gain above
        ``options.max_acceleration_gain``, nominal and delay-free (no scenario), or None."""
        options = self.problem.options
        for quantity, limit, peak_of in (("time gap", options.max_time_gap, spacing_peak),
                                         ("acceleration gain", options.max_acceleration_gain, acceleration_peak)):
            if limit is None:
                continue
            peaks = [peak_of(plant, K) + (str(plant.platoon),) for plant, K in zip(self.problem.plants, gains)]
            widest = max(peaks, key=lambda peak: peak[0])
            if widest[0] > limit:
                return _Excess(quantity, widest[0], widest[1], widest[3], None)
        return None

    def _wide_gap_over_set(self, gains: Sequence[NDArray[np.float64]]) -> _Excess | None:
        """The widest time gap above ``options.max_time_gap`` over the uncertainty set (:meth:`WorstCase.time_gaps
        <symplatoon.optimal.uncertainty.WorstCase.time_gaps>`), else the largest acceleration gain above
        ``options.max_acceleration_gain`` there (:meth:`WorstCase.acceleration_gains
        <symplatoon.optimal.uncertainty.WorstCase.acceleration_gains>`), or None."""
        options = self.problem.options
        if not options.uncertain:
            return None
        for quantity, limit, worst_of in (("time gap", options.max_time_gap, self.worst.time_gaps),
                                          ("acceleration gain", options.max_acceleration_gain,
                                           self.worst.acceleration_gains)):
            if limit is None:
                continue
            peaks = worst_of(gains)
            index = int(np.argmax([peak for peak, _, _ in peaks]))
            value, scenario, frequency = peaks[index]
            if value > limit:
                return _Excess(quantity, value, frequency, str(self.problem.shapes[index]), scenario)
        return None

    def _exchange_gap(self, p: float, status: str, wide: _Excess, t: float, last: bool) -> bool:
        """Record a time gap or an acceleration gain above its bound (in ``wide.scenario``, or nominal when None);
        grow the NLP by that scenario, else by the peak's frequency on the spacing grid (the grid of both bounds).
        False when nothing can join (the trial then fails)."""
        where = "" if wide.scenario is None else f" at {wide.scenario.label}"
        limit, unit = wide.limit(self.problem.options)
        self.record(p, f"{status}; rejected: {wide.quantity} {wide.value:.6g} {unit} of {wide.shape} at "
                       f"w = {wide.frequency:.4g}{where} > {limit:g} {unit}", False)
        if t > 0.0 or last:
            return False
        if wide.scenario is not None and wide.scenario not in self.problem.scenarios:
            self._grow(scenarios=(*self.problem.scenarios, wide.scenario))
        elif np.isfinite(wide.frequency) and not np.any(self.problem.spacing_omega == wide.frequency):
            self._grow(spacing_omega=np.append(self.problem.spacing_omega, wide.frequency))
        else:
            return False
        return True

    def attempt(self, p: float, x0: NDArray[np.float64], rounds: int | None = None) -> NDArray[np.float64] | None:
        """Gains accepted at ``p`` (admissible, within the time gap, with the margin and verified string stable in every
        scenario: :meth:`WorstCase.check <symplatoon.optimal.uncertainty.WorstCase.check>`, within the time gap in
        every scenario: :meth:`WorstCase.time_gaps <symplatoon.optimal.uncertainty.WorstCase.time_gaps>`), or None (a
        solver failure counts as not reached). A missed spacing peak, a failing scenario the NLP does not hold, or a
        criterion peak between grid points joins the NLP (up to ``rounds`` times, default ``options.exchange_rounds``;
        the solve budget ``options.max_solves`` bounds it too)."""
        options = self.problem.options
        for _ in range((options.exchange_rounds if rounds is None else rounds) + 1):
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
            gains = self.problem.gains(x)
            last = len(self.trials) + 1 >= options.max_solves
            # the exact spacing gate, nominal first, over the set once verified: a missed peak or scenario joins
            wide = self._wide_gap(gains)
            verdict = self.worst.check(gains, p) if wide is None else None
            if verdict is not None and verdict.stable:
                wide = self._wide_gap_over_set(gains)
                if wide is None:
                    self.record(p, status, True)
                    return x
            if wide is not None:
                if not self._exchange_gap(p, status, wide, t, last):
                    return None
                x0 = x
                continue
            self.record(p, self._failure(status, verdict), False)
            if verdict.scenario is None or t > 0.0 or last:
                return None
            if verdict.scenario not in self.problem.scenarios:  # a scenario the NLP does not hold yet: add it
                self._grow(scenarios=(*self.problem.scenarios, verdict.scenario))
            elif not verdict.margin_broken and verdict.frequency > 0.0:  # a peak between grid points: add it
                self._grow(omega=np.append(self.problem.omega, verdict.frequency))
            else:
                return None
            x0 = x
        return None

    def _failure(self, status: str, verdict: Any) -> str:
        if not self.problem.options.uncertain:
            return status
        where = "nominal delay-free platoons not internally stable" if verdict.scenario is None \
            else f"{'a platoon breaks the margin' if verdict.margin_broken else 'not string stable'} at " \
                 f"{verdict.scenario.label}"
        return f"{status}; rejected: {where}"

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
    if options.max_time_gap is not None:
        fixed, plant = max(((fixed_time_gap(plant), plant) for plant in plants), key=lambda pair: pair[0])
        if fixed > options.max_time_gap:
            raise ParameterError(f"max_time_gap: expected at least {fixed:.4g} s, the time gap of an HDV ahead of the "
                                 f"CAV of platoon {plant.platoon}, which no gain moves; got {options.max_time_gap:g} s")
    worst = WorstCase(topology, setup, options, plants)
    lqr_gains = base.reference_gains()  # the setup's design here is LQR
    lqr = worst.critical(lqr_gains)
    start_gains = [np.asarray(K, dtype=float).reshape(1, -1)
                   for K in _start_gains(start, base.structure, setup, plants, lqr_gains)]
    try:
        start_result = lqr if start == "lqr" and base.structure is None else worst.critical(start_gains)
    except AnalysisError:  # a masked LQR gain that does not stabilize some platoon
        start_result = WorstCaseCritical(None, ({"critical_penetration": None},))
    x_start = base.vector(start_gains)
    start_usable = start_result.critical is not None and base.admissible(x_start) \
        and _Search(base, worst, lambda n: None)._wide_gap(start_gains) is None \
        and (not options.uncertain or worst.margin_holds(start_gains)) \
        and _Search(base, worst, lambda n: None)._wide_gap_over_set(start_gains) is None  # only through the gates
    name = options.solver.upper()
    trials: list[tuple[float, str, bool]] = []
    solved = 0
    candidates: list[tuple[WorstCaseCritical, list[NDArray[np.float64]], str]] = []  # per search
    with progress_bar(options.starts * options.max_solves + (0 if start_usable else 1),
                      f"{topology.label}: NLP solves", enabled=progress, unit="solve") as tick:
        if start_usable:
            anchor: tuple[float, NDArray[np.float64], str] | None = (float(start_result.critical), x_start, "start")
            problem = base
        else:  # not string stable at any p <= 1, or not within the margin or the time gap: first gains at p = 1
            first = _Search(base, worst, tick)
            x = first.attempt(1.0, x_start)
            attempts = [first]
            if x is None and options.uncertain:  # again from the nominal flow alone; failing scenarios join it
                nominal = CriterionProblem(topology, setup, options=options, structure=base.structure,
                                           scenarios=[Scenario(0.0)])
                first = _Search(nominal, worst, tick)
                x = first.attempt(1.0, x_start)
                attempts.append(first)
            if x is None:  # the last resort (only where no gains were found): exchange until the solve budget ends
                first = _Search(first.problem, worst, tick)
                x = first.attempt(1.0, x_start, rounds=options.max_solves)
                attempts.append(first)
            for attempt in attempts:
                trials += attempt.trials
                solved += attempt.solved
            anchor = None if x is None else (1.0, x, first.trials[-1][1])
            problem = first.problem
        if anchor is not None:
            for fraction in options.first_steps():
                search = _Search(problem, worst, tick)
                x, status = search.run(*anchor, fraction)
                trials += search.trials
                solved += search.solved
                gains = problem.gains(x)
                result = start_result if status == "start" else worst.critical(gains)
                if status != "start" and start_usable and _rate(result.critical) > _rate(start_result.critical):
                    gains, status, result = start_gains, "start", start_result  # the start was better
                candidates.append((result, gains, status))
    if not solved:
        raise AnalysisError(f"{name} did not succeed in any of {len(trials)} solves for {topology.label}: "
                            f"{_statuses(trials)}")
    if not candidates:
        gap = "" if options.max_time_gap is None else f" and time gaps <= {options.max_time_gap:g} s"
        raise AnalysisError(f"no gains found that make {topology.label} string stable even at p = 1 with spectral "
                            f"abscissa <= -{options.margin:g}{gap} ({name}: {_statuses(trials)})")
    result, gains, status = min(candidates, key=lambda c: _rate(c[0].critical))  # ties: the earlier search
    abscissae = base.spectral_abscissae(base.vector(gains))
    if any(a > -options.margin for a in abscissae):  # cannot happen: every candidate passed the gate
        raise AnalysisError(f"gains of {topology.label}: expected spectral abscissae <= -{options.margin:g}; got "
                            f"{[round(a, 6) for a in abscissae]}")
    return OptimizedGains(topology=topology, shapes=base.shapes, gains=tuple(gains),
                          critical_penetration=result.by_delay[0]["critical_penetration"],
                          start_critical_penetration=start_result.by_delay[0]["critical_penetration"],
                          lqr_critical_penetration=lqr.by_delay[0]["critical_penetration"],
                          spectral_abscissa=abscissae, start=start, structure=base.structure,
                          solver_status=status, trials=tuple(trials), searches=tuple(c[0].critical for c in candidates),
                          seconds=time.perf_counter() - clock, setup=setup, options=options,
                          worst_case_critical_penetration=result.critical,
                          start_worst_case_critical_penetration=start_result.critical,
                          lqr_worst_case_critical_penetration=lqr.critical, worst_case=result.by_delay,
                          time_gaps=time_gaps(plants, gains),
                          worst_case_time_gaps=tuple(gap for gap, _, _ in worst.time_gaps(gains)),
                          acceleration_gains=acceleration_gains(plants, gains),
                          worst_case_acceleration_gains=tuple(a for a, _, _ in worst.acceleration_gains(gains)))


def _statuses(trials: Sequence[tuple[float, str, bool]]) -> str:
    """``"Solve_Succeeded x3, Maximum_Iterations_Exceeded x1"``."""
    return ", ".join(f"{status} x{n}" for status, n in Counter(status for _, status, _ in trials).items())
