"""The uncertainty set of the criterion-optimal design: HDV reaction delays in ``[0, TAU]`` and a box of HDV parameters
(:class:`Scenario`, one point of it), sampled by the NLP and verified by the ordinary analyses (:class:`WorstCase`).

**Sampled in the NLP.** The NLP bounds the normalized aggregate of every scenario it holds (the closed-form delayed
responses of :mod:`symplatoon.optimal.closed_form`): it starts with ``options.delay_samples`` HDV delays of the
verification grid at the nominal parameters, and a scenario where a candidate fails the verification joins it
(an exchange, like a frequency the dense criterion finds between grid points).

**Verified by the ordinary analyses.** A candidate is accepted at ``p`` only if the flow is string stable at ``p``
(:meth:`StringStabilityAnalysis.at <symplatoon.criterion.stability.StringStabilityAnalysis.at>`: exact delayed
responses, internal stability from the rightmost roots of the quasi-polynomials) for every HDV delay of
:meth:`OptimizationOptions.verification_delays <symplatoon.optimal.options.OptimizationOptions.verification_delays>`
(0 to TAU in steps of at most 0.05 s), at the nominal HDV parameters and at every vertex of the box
(:class:`~symplatoon.criterion.robust.RobustAnalysis`, every HDV the same point, CAVs and gains nominal). The
reported worst case (:meth:`WorstCase.critical`) is, over those delays, the largest of the critical rate at the
nominal parameters and the robust critical rate of the box (vertices, then its Powell search inside the box):
a rate the NLP's model never decides.

**The spacing policy over the set.** With ``options.max_time_gap``, the gains must keep every gap they move within
the policy in every scenario too (:meth:`WorstCase.time_gaps`): the exact spacing peak
(:func:`~symplatoon.optimal.spacing.spacing_peak`, with the scenario's delays and HDVs) of the CAV and the vehicles
behind it. The HDVs ahead of the CAV keep their own gaps, whatever the gain (nominal and delay-free they count: a bound
below them is refused). Without this, a design that is string stable over the set may resonate inside it: MSL(4) at
H = 1.5 s with HDV delays up to 0.3 s reached a 5.9 s gap peak at 2 rad/s with the delay (1.5 s without), and collided
in the simulator where LQR did not.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..criterion.robust import RobustAnalysis
from ..criterion.spectra import SubsystemSpectra
from ..criterion.stability import StringStabilityAnalysis
from ..criterion.subsystems import delayed_subsystem_model
from ..design.precomputed import PrecomputedDesign
from ..errors import AnalysisError, ParameterError
from ..linear.delayed import DelayedStateSpace
from ..linear.state_space import spectral_abscissa
from ..models.base import CarFollowingModel, Linearization
from ..models.vectorized import VectorLinearizer
from ..setup import TrafficSetup
from ..traffic.delays import Delays
from ..traffic.plant import PlatoonPlant, assemble
from ..traffic.responses import delayed_closed_loop
from ..traffic.topology import Topology
from .options import OptimizationOptions
from .spacing import acceleration_peak, spacing_peak

__all__ = ["Scenario", "Verdict", "WorstCase", "WorstCaseCritical"]


@dataclass(frozen=True)
class Scenario:
    """One point of the uncertainty set: an HDV reaction delay and a point of the HDV parameter box.

    Attributes
    ----------
    hdv_delay : float
        ``tau``, s (the CAV's delays are the setup's).
    parameters : tuple of (str, float)
        The HDV parameters of the point (every HDV the same), empty for the nominal model.

    Examples
    --------
    >>> Scenario(0.3, (("alpha", 0.54),)).label, Scenario().label, Scenario().nominal
    ('HDV delay 0.3 s, alpha = 0.54', 'nominal', True)
    >>> Scenario(0.3).delays(Delays(cav=0.1))
    Delays(hdv=0.3, cav=0.1, actuation=0.0)
    """

    hdv_delay: float = 0.0
    parameters: tuple[tuple[str, float], ...] = ()

    @property
    def nominal(self) -> bool:
        """No HDV delay and the nominal parameters."""
        return not self.hdv_delay and not self.parameters

    @property
    def label(self) -> str:
        """How the scenario is named in statuses."""
        parts = ([f"HDV delay {self.hdv_delay:g} s"] if self.hdv_delay else []) + \
            [f"{name} = {value:g}" for name, value in self.parameters]
        return ", ".join(parts) or "nominal"

    def delays(self, base: Delays) -> Delays:
        """The setup's delays ``base`` with this HDV delay."""
        return dataclasses.replace(base, hdv=self.hdv_delay)

    def linearization(self, setup: TrafficSetup) -> Linearization:
        """The HDV linearization of this point at the setup's v* (by the vectorized linearizer, as the drivers of
        :class:`~symplatoon.criterion.robust.RobustAnalysis`)."""
        if not self.parameters:
            return setup.hdv_linearization
        values = {name: [value] for name, value in self.parameters}
        return _linearizer(setup.hdv).linearize(setup.v_eq, **values).at(0)


@functools.lru_cache(maxsize=8)
def _linearizer(model: CarFollowingModel) -> VectorLinearizer:
    """One :class:`~symplatoon.models.vectorized.VectorLinearizer` per HDV model (it lambdifies the model once)."""
    return VectorLinearizer(model)


@dataclass(frozen=True)
class Verdict:
    """The verification of candidate gains at one rate.

    Attributes
    ----------
    stable : bool
        String stable at ``p`` in every scenario checked.
    scenario : Scenario or None
        The worst failing scenario (the largest peak; an internally unstable one first).
    frequency : float
        Its peak frequency (rad/s; NaN when it breaks the margin, 0 when the low-frequency side fails).
    margin_broken : bool
        Whether the scenario fails because a platoon's closed loop there has spectral abscissa above ``-margin``
        (internally unstable included), not by its magnitudes.

    Examples
    --------
    >>> Verdict(True), Verdict(False, Scenario(0.3), 0.22).scenario.label
    (Verdict(stable=True, scenario=None, frequency=nan, margin_broken=False), 'HDV delay 0.3 s')
    """

    stable: bool
    scenario: Scenario | None = None
    frequency: float = float("nan")
    margin_broken: bool = False


@dataclass(frozen=True)
class WorstCaseCritical:
    """The verified worst-case critical rate of one gain set over the uncertainty set.

    Attributes
    ----------
    critical : float or None
        The largest critical rate over the delays (None: some scenario is never string stable).
    by_delay : tuple of dict
        Per HDV delay: ``hdv_delay``, the ``critical_penetration`` at the nominal parameters and, with a box,
        ``robust_critical_penetration`` and ``robust_worst_parameters``.

    Examples
    --------
    >>> result = WorstCaseCritical(0.3, ({"hdv_delay": 0.0, "critical_penetration": 0.28},
    ...                                  {"hdv_delay": 0.3, "critical_penetration": 0.3}))
    >>> result.critical, [row["hdv_delay"] for row in result.by_delay]
    (0.3, [0.0, 0.3])
    """

    critical: float | None
    by_delay: tuple[dict[str, Any], ...] = field(default=())


def _rate(value: float | None) -> float:
    return np.inf if value is None else value


class WorstCase:
    """The uncertainty set of ``options`` for one topology: its scenarios, the verification, the worst case.

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup
        Nominal models, v* and the CAV's delays (its HDV delay must be 0: the set is ``[0, options.robust_delay]``).
    options : OptimizationOptions
    plants : sequence of PlatoonPlant
        The nominal platoon plants the gains belong to (the topology's shapes).

    Examples
    --------
    >>> setup = TrafficSetup()
    >>> topology = Topology.msl(3)
    >>> plants = [setup.plant(s) for s in topology.platoons]
    >>> lqr = [setup.gain(plant) for plant in plants]
    >>> worst = WorstCase(topology, setup, OptimizationOptions(robust_delay=0.3), plants)
    >>> len(worst.scenarios), [s.hdv_delay for s in worst.nlp_scenarios()]
    (7, [0.0, 0.15, 0.3])
    >>> result = worst.critical(lqr)  # MSL(3) under LQR: the rate grows with the HDV delay
    >>> result.critical, [row["critical_penetration"] for row in result.by_delay][::3]
    (0.31625, [0.279921875, 0.297265625, 0.31625])
    >>> from symplatoon.criterion.stability import critical_penetration
    >>> critical_penetration(topology, TrafficSetup(delays=Delays(hdv=0.3))).critical
    0.31625
    >>> verdict = worst.check(lqr, 0.3)  # string stable delay-free, not with the largest delays
    >>> verdict.stable, verdict.scenario.label, worst.check(lqr, 0.32).stable
    (False, 'HDV delay 0.3 s', True)
    """

    def __init__(self, topology: Topology, setup: TrafficSetup, options: OptimizationOptions,
                 plants: Sequence[PlatoonPlant]) -> None:
        if setup.delays.hdv:
            raise ParameterError(f"setup: the HDV delay of the optimal design is the range [0, robust_delay]; got a "
                                 f"fixed HDV delay {setup.delays.hdv:g} s (give robust_delay instead)")
        self.topology, self.setup, self.options, self.plants = topology, setup, options, tuple(plants)
        self.delays = options.verification_delays()
        self.percent = options.robust_percent
        self.vertices: tuple[tuple[tuple[str, float], ...], ...] = ()
        if self.percent is not None:
            box = RobustAnalysis(topology, setup, percent=self.percent)
            self.vertices = tuple(tuple((n, float(v)) for n, v in vertex.items()) for vertex in box.vertices)
        self._linearizations: dict[tuple[tuple[str, float], ...], Linearization] = {}
        if self.vertices:
            names = [name for name, _ in self.vertices[0]]
            drivers = _linearizer(setup.hdv).linearize(
                setup.v_eq, **{name: [dict(vertex)[name] for vertex in self.vertices] for name in names})
            self._linearizations = {vertex: drivers.at(i) for i, vertex in enumerate(self.vertices)}
        self.scenarios = tuple(Scenario(tau) for tau in self.delays) + tuple(
            Scenario(tau, vertex) for tau in self.delays for vertex in self.vertices)
        self._closed_loop_cache: tuple[tuple[bytes, ...], dict[tuple[int, Scenario], DelayedStateSpace]] = ((), {})

    def nlp_scenarios(self) -> list[Scenario]:
        """The scenarios the NLP starts with: ``options.nlp_delays()`` at the nominal parameters."""
        return [Scenario(tau) for tau in self.options.nlp_delays()]

    def _setup(self, gains: Sequence[NDArray[np.float64]], tau: float) -> TrafficSetup:
        design = PrecomputedDesign(self.plants, tuple(gains))
        return dataclasses.replace(self.setup, design=design, delays=Scenario(tau).delays(self.setup.delays))

    def _analysis(self, gains: Sequence[NDArray[np.float64]], scenario: Scenario) -> StringStabilityAnalysis:
        """The ordinary criterion of one scenario's flow: its delayed sub-system models
        (:func:`~symplatoon.criterion.subsystems.delayed_subsystem_model`; at a box point every HDV has the point's
        linearization, the CAVs and the gains stay nominal, as in
        :meth:`RobustAnalysis.analysis <symplatoon.criterion.robust.RobustAnalysis.analysis>`); a delayed platoon is
        the closed loop :meth:`time_gaps` of the same gains uses (one rightmost-root search for both)."""
        setup = self._setup(gains, scenario.hdv_delay)
        delayed = setup.delays.any
        if not scenario.parameters and not delayed:
            return StringStabilityAnalysis(self.topology, setup)
        lin = self._linearizations.get(scenario.parameters)
        members = None if lin is None else [lin]
        models: dict[Any, Any] = {"hdv": delayed_subsystem_model(setup, "hdv", members=members),
                                  "cav": delayed_subsystem_model(setup, "cav")}
        for index, (plant, K) in enumerate(zip(self.plants, gains)):
            models[plant.platoon] = self._delayed_closed_loop(gains, index, scenario) if delayed else \
                delayed_subsystem_model(setup, plant.platoon, members=[lin] * (plant.m - 1), gain=K)
        keys = self.topology.subsystems()
        spectra = SubsystemSpectra(setup, keys, models={key: models[key] for key in keys})
        return StringStabilityAnalysis(self.topology, spectra=spectra)

    def check(self, gains: Sequence[NDArray[np.float64]], p: float) -> Verdict:
        """Whether the gains are accepted at ``p``: in every scenario every platoon keeps the stability margin and the
        flow is string stable; else the worst failing scenario (a broken margin first, then the largest peak).

        The margin (spectral abscissa ``<= -options.margin``, by the rightmost roots with delays) is asked in every
        scenario whose HDVs keep it themselves (the OVM HDV does up to a reaction delay of 0.6 s); elsewhere internal
        stability. Every nominal platoon must first be internally stable delay-free (else the verdict names no
        scenario; its margin is the eigenvalue gate's).
        """
        if any(spectral_abscissa(plant.closed_loop_matrix(K)) >= 0.0 for plant, K in zip(self.plants, gains)):
            return Verdict(False)
        worst: tuple[float, Scenario, float, bool] | None = None
        for scenario in self.scenarios:
            analysis = self._analysis(gains, scenario)
            broken = self._breaks_margin(analysis, scenario)
            result = analysis.at(p)
            if result.string_stable and not broken:
                continue
            margin_broken = broken or bool(result.unstable_subsystems)
            badness = np.inf if margin_broken else float(result.peak_db)
            if worst is None or badness > worst[0]:
                frequency = np.nan if margin_broken else float(result.peak_frequency)
                worst = (badness, scenario, frequency, margin_broken)
            if not self.options.uncertain:
                break
        if worst is None:
            return Verdict(True)
        return Verdict(False, worst[1], worst[2], worst[3])

    def _breaks_margin(self, analysis: StringStabilityAnalysis, scenario: Scenario) -> bool:
        """Whether a platoon of ``analysis`` has spectral abscissa above ``-margin`` where the HDVs keep the margin
        (the delay-free nominal flow is the eigenvalue gate's)."""
        if not scenario.parameters and not scenario.delays(self.setup.delays).any:
            return False
        abscissae = analysis.spectra.abscissae
        if abscissae["hdv"] > -self.options.margin:
            return False
        return max(abscissae[plant.platoon] for plant in self.plants) > -self.options.margin

    def plant(self, plant: PlatoonPlant, scenario: Scenario) -> PlatoonPlant:
        """``plant`` (a nominal platoon) in ``scenario``: its HDVs the box point's, its CAV nominal."""
        if not scenario.parameters:
            return plant
        lin = self._linearizations.get(scenario.parameters) or scenario.linearization(self.setup)
        return assemble(plant.platoon, self.setup.hdv_linearization, [lin] * (plant.m - 1))

    def time_gaps(self, gains: Sequence[NDArray[np.float64]]) -> tuple[tuple[float, Scenario, float], ...]:
        """Per platoon, its largest spacing peak over the uncertainty set (module docs), with the scenario and the
        frequency where it occurs: every vehicle nominal and delay-free, the CAV and the vehicles behind it elsewhere.

        A platoon internally unstable in a scenario has an infinite peak there (frequency NaN).

        Examples
        --------
        >>> setup = TrafficSetup()
        >>> plants = [setup.plant(s) for s in Topology.mpf(3).platoons]
        >>> worst = WorstCase(Topology.mpf(3), setup, OptimizationOptions(robust_delay=0.3), plants)
        >>> [(round(gap, 4), scenario.label) for gap, scenario, _ in worst.time_gaps([setup.gain(p) for p in plants])]  # LQR
        [(1.0847, 'nominal'), (0.809, 'nominal')]
        """
        return self._worst_peaks(gains, spacing_peak, nominal_first=0)

    def acceleration_gains(self, gains: Sequence[NDArray[np.float64]]) -> tuple[tuple[float, Scenario, float], ...]:
        """Per platoon, the largest acceleration of its CAV and the vehicles behind it per m/s of the lead's velocity
        (:func:`~symplatoon.optimal.spacing.acceleration_peak`) over the uncertainty set, with the scenario and the
        frequency, as :meth:`time_gaps`.

        Examples
        --------
        LQR's MSL(2) platoon asks for nearly twice the effort when every HDV reacts after 0.3 s:

        >>> setup = TrafficSetup()
        >>> plants = [setup.plant(s) for s in Topology.msl(2).platoons]
        >>> worst = WorstCase(Topology.msl(2), setup, OptimizationOptions(robust_delay=0.3), plants)
        >>> [(round(a, 4), scenario.label) for a, scenario, _ in worst.acceleration_gains([setup.gain(plants[0])])]
        [(1.7139, 'HDV delay 0.3 s')]
        """
        return self._worst_peaks(gains, acceleration_peak, nominal_first=None)

    def _worst_peaks(self, gains: Sequence[NDArray[np.float64]], peak_of: Any,
                     nominal_first: int | None) -> tuple[tuple[float, Scenario, float], ...]:
        """Per platoon, the largest ``peak_of(plant, K, ...)`` over the set: the nominal delay-free platoon from vehicle
        ``nominal_first`` (None: the function's default), the other scenarios from the CAV back."""
        if len(gains) != len(self.plants):
            raise ParameterError(f"gains: expected one per platoon ({len(self.plants)}); got {len(gains)}")
        first = {} if nominal_first is None else {"first_vehicle": nominal_first}
        out = []
        for index, (plant, K) in enumerate(zip(self.plants, gains)):
            peak, frequency, _ = peak_of(plant, K, **first)
            worst = (peak, Scenario(), frequency)
            for scenario in self.scenarios:
                delays = scenario.delays(self.setup.delays)
                if scenario.nominal and not delays.any:
                    continue
                shared = {"closed_loop": self._delayed_closed_loop(gains, index, scenario)} if delays.any else {}
                try:
                    peak, frequency, _ = peak_of(self.plant(plant, scenario), K, delays=delays,
                                                 first_vehicle=plant.platoon.cav_index, **shared)
                except AnalysisError:  # internally unstable there: no finite peak
                    peak, frequency = np.inf, np.nan
                if peak > worst[0]:
                    worst = (peak, scenario, frequency)
            out.append(worst)
        return tuple(out)

    def _delayed_closed_loop(self, gains: Sequence[NDArray[np.float64]], index: int,
                             scenario: Scenario) -> DelayedStateSpace:
        """Platoon ``index``'s delayed closed loop in ``scenario`` under ``gains[index]``
        (:func:`~symplatoon.traffic.responses.delayed_closed_loop` of :meth:`plant`), built once for the same gains:
        :meth:`check`, :meth:`time_gaps` and :meth:`acceleration_gains` of a candidate share it, so its rightmost
        roots are found once. Only the latest gains' loops are kept."""
        key = tuple(np.asarray(K, dtype=float).tobytes() for K in gains)
        if self._closed_loop_cache[0] != key:
            self._closed_loop_cache = (key, {})
        loops = self._closed_loop_cache[1]
        if (index, scenario) not in loops:
            loops[index, scenario] = delayed_closed_loop(self.plant(self.plants[index], scenario), gains[index],
                                                         scenario.delays(self.setup.delays))
        return loops[index, scenario]

    def margin_holds(self, gains: Sequence[NDArray[np.float64]]) -> bool:
        """Whether every platoon keeps the margin in every scenario (as :meth:`check` asks).

        Examples
        --------
        >>> setup = TrafficSetup()
        >>> plants = [setup.plant(s) for s in Topology.msl(2).platoons]
        >>> worst = WorstCase(Topology.msl(2), setup, OptimizationOptions(robust_delay=0.3), plants)
        >>> worst.margin_holds([setup.gain(plants[0])])  # LQR: -0.95 at a reaction delay of 0.3 s
        True
        """
        return not any(self._breaks_margin(self._analysis(gains, scenario), scenario) for scenario in self.scenarios)

    def critical(self, gains: Sequence[NDArray[np.float64]]) -> WorstCaseCritical:
        """The verified worst-case critical rate (module docs): per delay, the nominal critical rate and, with a box,
        the robust critical rate of :class:`~symplatoon.criterion.robust.RobustAnalysis`; their largest."""
        rows = []
        for tau in self.delays:
            setup = self._setup(gains, tau)
            nominal = StringStabilityAnalysis(self.topology, setup).critical_penetration().critical
            row: dict[str, Any] = {"hdv_delay": tau, "critical_penetration": nominal}
            if self.percent is not None:
                robust = RobustAnalysis(self.topology, setup, percent=self.percent).critical_penetration()
                row.update(robust_critical_penetration=robust.critical, robust_worst_parameters=robust.worst_parameters)
            rows.append(row)
        worst = max((max(_rate(r["critical_penetration"]), _rate(r.get("robust_critical_penetration", 0.0)))
                     for r in rows))
        return WorstCaseCritical(None if np.isinf(worst) else float(worst), tuple(rows))
