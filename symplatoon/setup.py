"""The physical traffic setup shared by the linear analysis and the nonlinear simulator.

:class:`TrafficSetup` holds what both branches need and nothing of either: the HDV and
independent-CAV models, the equilibrium velocity, the number of vehicles, the delays
(:class:`Delays`), the platoon CAV's design, and from those the linearizations, the platoon plants and their gains. The
frequency grid and tolerance of the criterion and of the LCC analyses are not traffic: they are a
:class:`symplatoon.linear.frequency.FrequencyGrid`, given to those analyses.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ._validation import integer, real
from .design.lqr import Design, LQRDesign
from .design.precomputed import PrecomputedDesign
from .errors import AnalysisError, ParameterError
from .models.base import CarFollowingModel, Linearization
from .models.cacc import cacc
from .models.drivers import Distribution, DriverPopulation
from .models.ovm import ovm
from .traffic.delays import Delays, as_delays
from .traffic.plant import PlatoonPlant, assemble
from .traffic.topology import Platoon, Topology

if TYPE_CHECKING:  # pragma: no cover
    from .linear.state_space import StateSpaceResponse

__all__ = ['TrafficSetup']


def _default_hdv() -> CarFollowingModel:
    return ovm()


def _default_cav() -> CarFollowingModel:
    return cacc()


@dataclass(frozen=True, eq=False)
class TrafficSetup:
    """Models, equilibrium, flow size and design (defaults: the paper's Table I, v* = 15 m/s).

    Parameters
    ----------
    hdv : CarFollowingModel
        Model of every HDV (independent or inside a platoon); also the base law of a CAV
        under the ``"add"`` law.
    cav : CarFollowingModel
        Model of the independent CAVs (CACC).
    v_eq : float
        Equilibrium velocity v*, m/s.
    n_vehicles : int
        N, the number of vehicles behind the head vehicle.
    design : Design
        Callable giving the platoon CAV's gain; :class:`~symplatoon.design.lqr.LQRDesign` by default.
        It is computed on the delay-free model and evaluated with :attr:`delays`.
    delays : Delays
        Reaction, communication and actuation delays (all zero by default, which is today's
        delay-free analysis, bit for bit).
    drivers : DriverPopulation, optional
        Heterogeneous HDV drivers around the nominal model :attr:`hdv` (see
        :meth:`with_drivers`): the criterion then weighs each sub-system's expected
        log-magnitude (:mod:`symplatoon.criterion.expectation`), each driver's model delayed by
        :attr:`delays`; the platoon gains stay designed on :attr:`hdv` unless the population
        asks for per-realization gains, the CAVs stay nominal. A population whose every driver
        is :attr:`hdv` itself (zero width at its values) changes nothing.

    Examples
    --------
    >>> setup = TrafficSetup()
    >>> round(setup.hdv_linearization.alpha2, 12), setup.n_vehicles
    (1.5, 1000)
    >>> setup.gain(setup.plant(Topology.msl(3).platoons[-1])).shape
    (1, 6)
    >>> TrafficSetup(delays=Delays(hdv=0.6)).delays.hdv
    0.6
    """

    hdv: CarFollowingModel = field(default_factory=_default_hdv)
    cav: CarFollowingModel = field(default_factory=_default_cav)
    v_eq: float = 15.0
    n_vehicles: int = 1000
    design: Design = field(default_factory=LQRDesign)
    delays: Delays = field(default_factory=Delays)
    drivers: DriverPopulation | None = None

    def __post_init__(self) -> None:
        for name in ("hdv", "cav"):
            if not isinstance(getattr(self, name), CarFollowingModel):
                raise ParameterError(f"{name} must be a CarFollowingModel; got {type(getattr(self, name)).__name__}")
        as_delays(self.delays)
        if not callable(self.design):
            raise ParameterError(f"design must be callable plant -> K; got {self.design!r}")
        object.__setattr__(self, "v_eq", real("v_eq", self.v_eq, low=0.0, low_open=True))
        object.__setattr__(self, "n_vehicles", integer("n_vehicles", self.n_vehicles, low=1))
        if self.drivers is not None:
            if not isinstance(self.drivers, DriverPopulation):
                raise ParameterError(f"drivers must be a DriverPopulation; got {type(self.drivers).__name__}")
            model = self.drivers.model
            if model is not self.hdv and (model.acceleration != self.hdv.acceleration or model.values != self.hdv.values):
                raise ParameterError(f"drivers must be a population of the setup's HDV model {self.hdv.name} "
                                     f"{self.hdv.values}; got one of {model.name} {model.values}")

    def with_drivers(self, distributions: Mapping[str, Distribution], **options: int | str) -> TrafficSetup:
        """This setup with HDV drivers drawn from ``distributions`` around :attr:`hdv`.

        ``options`` go to :class:`~symplatoon.models.drivers.DriverPopulation` (``seed``, ``samples``,
        ``nodes``, ``max_nodes``, ``gains``).

        Examples
        --------
        >>> from symplatoon.models.drivers import Uniform
        >>> TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)}, samples=64).drivers.samples
        64
        """
        return dataclasses.replace(self, drivers=DriverPopulation(self.hdv, distributions, **options))

    @cached_property
    def hdv_linearization(self) -> Linearization:
        """alpha1..alpha3 of the HDV model at v*."""
        return self.hdv.linearize(self.v_eq)

    @cached_property
    def cav_linearization(self) -> Linearization:
        """alpha1..alpha3 of the independent-CAV model at v*."""
        return self.cav.linearize(self.v_eq)

    @cached_property
    def _cache(self) -> dict[str, dict[Platoon, object]]:
        """This setup's plants and verified designs per platoon shape (``"plants"``, ``"designs"``), and its
        single-vehicle models (``"vehicles"``, :meth:`vehicle`)."""
        return {"plants": {}, "designs": {}}

    def plant(self, platoon: Platoon | Topology) -> PlatoonPlant:
        """The open-loop plant of a platoon shape (or of a topology's full-size platoon), built once per shape."""
        key = Platoon(platoon.ahead, platoon.behind, platoon.cav_law) if (
            isinstance(platoon, Topology) and platoon.platoons) else platoon
        plants = self._cache["plants"]
        cached = plants.get(key) if isinstance(key, Platoon) else None
        if cached is None:
            cached = assemble(platoon, self.hdv_linearization)
            plants[cached.platoon] = cached
        return cached  # type: ignore[return-value]

    def vehicle(self, kind: str) -> StateSpaceResponse:
        """The single-vehicle model ``"hdv"`` (eq. 20) or ``"cav"`` (eq. 23) at v*, built once per setup.

        Examples
        --------
        >>> setup = TrafficSetup()
        >>> setup.vehicle("hdv") is setup.vehicle("hdv"), setup.vehicle("cav").A.shape
        (True, (2, 2))
        """
        from .traffic.responses import car_following_state_space

        if kind not in ("hdv", "cav"):
            raise ParameterError(f"kind must be 'hdv' or 'cav'; got {kind!r}")
        models = self._cache.setdefault("vehicles", {})
        if kind not in models:
            models[kind] = car_following_state_space(self.hdv_linearization if kind == "hdv"
                                                     else self.cav_linearization)
        return models[kind]  # type: ignore[return-value]

    def _own(self, plant: PlatoonPlant) -> bool:
        """Whether ``plant`` is this setup's plant of its shape (then its design is cached)."""
        own = self._cache["plants"].get(plant.platoon)
        return own is plant or (isinstance(own, PlatoonPlant) and np.array_equal(own.A, plant.A)
                                and np.array_equal(own.B, plant.B) and np.array_equal(own.H, plant.H))

    def gain(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        """The design's gain for ``plant``, checked for shape and closed-loop stability.

        Raises
        ------
        AnalysisError
            One line naming the platoon, when the design fails (e.g. a platoon whose CAV
            replaces its law cannot reach the modes of the HDVs ahead of it, so with HDVs that
            are not internally stable it is not stabilizable) or returns a gain that leaves
            ``A - B K`` unstable.

        Examples
        --------
        >>> from symplatoon.models import S, V, CarFollowingModel
        >>> setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
        >>> setup.gain(setup.plant(Topology.mpf(2)))
        Traceback (most recent call last):
        ...
        symplatoon.errors.AnalysisError: LQRDesign failed for the platoon 1C0 (size 2): (A, B) is not stabilizable: unstable modes [(1.450833+0j)] are unreachable from B (the repelled HDVs are not internally stable at v* = 15 m/s: spectral abscissa +1.45)
        """
        from synthesis.errors import SynthesisError

        own = self._own(plant)
        if own and plant.platoon in self._cache["designs"]:
            return self._cache["designs"][plant.platoon][0].copy()  # type: ignore[index]
        where = f"the platoon {plant.platoon} (size {plant.m})"
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # an overflowing plant fails below, with a message
                K = np.asarray(self.design(plant), dtype=float)
        except (SynthesisError, np.linalg.LinAlgError) as exc:
            raise AnalysisError(self._design_failure(plant, f"{_design_name(self.design)} failed for {where}",
                                                     str(exc))) from exc
        return self._verified(plant, K, own)[0].copy()

    def _verified(self, plant: PlatoonPlant, K: NDArray[np.float64],
                  own: bool) -> tuple[NDArray[np.float64], StateSpaceResponse]:
        """``(K, closed loop)`` once ``K`` is checked for shape and closed-loop stability; cached when ``own``."""
        from .traffic.responses import closed_loop

        where = f"the platoon {plant.platoon} (size {plant.m})"
        K = np.asarray(K, dtype=float)
        if K.size != plant.n_states or not np.all(np.isfinite(K)):
            raise AnalysisError(f"design returned an invalid gain of shape {K.shape} for {where}")
        K = K.reshape(1, -1)
        try:
            loop = closed_loop(plant, K)
        except AnalysisError as exc:
            raise AnalysisError(self._design_failure(plant, f"{_design_name(self.design)} does not stabilize {where}",
                                                     str(exc).partition(": ")[2])) from None
        if own:
            self._cache["designs"][plant.platoon] = (K, loop)
        return K, loop

    def gains(self, platoons: Iterable[Platoon | Topology]) -> list[NDArray[np.float64]]:
        """:meth:`gain` of the plant of every shape, the design run once per shape and cached on this setup.

        A design with a ``family`` method (:meth:`~symplatoon.design.lqr.LQRDesign.family`) designs
        the missing shapes together, each warm-started from its smaller neighbors; if it fails,
        every shape is designed alone, so a failure is reported as :meth:`gain` reports it.

        Examples
        --------
        >>> setup = TrafficSetup()
        >>> gains = setup.gains(Topology.msl(4).platoons)
        >>> [K.shape for K in gains]
        [(1, 4), (1, 6), (1, 8)]
        >>> bool(np.abs(gains[-1] - LQRDesign()(setup.plant(Topology.msl(4)))).max() < 1e-12)
        True
        """
        from synthesis.errors import SynthesisError

        plants = [self.plant(platoon) for platoon in platoons]
        designs = self._cache["designs"]
        missing = list({p.platoon: p for p in plants if p.platoon not in designs}.values())
        family = getattr(self.design, "family", None)
        if callable(family) and len(missing) > 1:
            try:
                with np.errstate(over="ignore", invalid="ignore"):
                    found = family(missing)
            except (SynthesisError, np.linalg.LinAlgError):
                found = None
            if found is not None:
                for plant, K in zip(missing, found):
                    try:
                        self._verified(plant, K, True)
                    except AnalysisError:
                        pass  # designed alone below, reported by gain
        return [self.gain(plant) for plant in plants]

    def _design_failure(self, plant: PlatoonPlant, head: str, reason: str) -> str:
        """The message of a failed design: ``head: reason``, explained in traffic terms when the HDVs are the cause.

        HDVs that are not internally stable (spectral abscissa clearly above 0) get the note
        `` (the X HDVs are not internally stable ...)``. HDVs whose slowest mode lies within
        the stabilizability test's own tolerance of the imaginary axis (real part ``>= -tol *
        scale``, with the ``tol`` of :func:`synthesis.lqr.uncontrollable_unstable_modes` and
        its ``scale = max(1, |A|_F, |B|_F)`` of this plant) are numerically marginal: the test
        counts that mode as unstable, and a CAV that cannot reach it cannot stabilize the
        platoon. For a slow real mode (``alpha1 <= alpha2^2 / 4``, about ``-alpha1 / alpha2``)
        the cause is that the HDV law barely depends on the gap compared with its speed
        (``alpha1 / alpha2^2`` tiny: ``alpha=1e-12``, or ``alpha=1e30``, where the tolerance grows
        with the plant), which the message then says first; for a lightly damped pair, that it
        barely damps its speed.
        """
        from .traffic.responses import car_following_state_space

        lin = self.hdv_linearization
        abscissa = car_following_state_space(lin).spectral_abscissa
        with np.errstate(over="ignore"):  # a plant of 1e200 entries: an infinite scale, said as inf
            tolerance = _stabilizability_tolerance() * max(1.0, float(np.linalg.norm(plant.A)),
                                                            float(np.linalg.norm(plant.B)))
        if abscissa < -tolerance:
            return f"{head}: {reason}"
        at = f"at v* = {self.v_eq:g} m/s"
        if abscissa > tolerance:
            return (f"{head}: {reason} (the {self.hdv.name} HDVs are not internally stable {at}: "
                    f"spectral abscissa {abscissa:+.3g})")
        slow_real = lin.alpha2 > 0.0 and lin.alpha1 / lin.alpha2 <= lin.alpha2 / 4.0  # (alpha2^2 / 4 may overflow)
        if slow_real:
            why = (f"the {self.hdv.name} HDVs barely react to their gap {at}: alpha1 = df/ds = {lin.alpha1:.3g} 1/s^2 "
                   f"against alpha2 = {lin.alpha2:.3g} 1/s, so a disturbed gap recovers at a rate of "
                   f"about alpha1 / alpha2 = {lin.alpha1 / lin.alpha2:.3g} 1/s, which the stabilizability test "
                   f"(tolerance {tolerance:.3g} 1/s, growing with the plant's scale) cannot tell from 0; the platoon "
                   "is not stabilizable")
        else:
            why = (f"the {self.hdv.name} HDVs barely damp their speed {at}: alpha2 = {lin.alpha2:.3g} 1/s against "
                   f"alpha1 = {lin.alpha1:.3g} 1/s^2, so their oscillation decays at a rate of {-abscissa:.3g} 1/s, "
                   f"which the stabilizability test (tolerance {tolerance:.3g} 1/s) cannot tell from 0; the platoon "
                   "is not stabilizable")
        return f"{head}: {why} ({reason})"

    def precomputed(self, topologies: Iterable[Topology]) -> TrafficSetup:
        """This setup with its design run once for every platoon shape of ``topologies``.

        Returns a copy whose design is a :class:`~symplatoon.design.precomputed.PrecomputedDesign`: the
        analysis and the simulator then look the gains up instead of solving again (worth it
        for the LMI and non-smooth designs, which take 0.1-10 s per platoon).

        Examples
        --------
        >>> from symplatoon.design.lmi import HinfDesign
        >>> setup = TrafficSetup(design=HinfDesign()).precomputed([Topology.mpf(4), Topology.msl(4)])
        >>> len(setup.design.plants), setup.design.seconds > 0
        (6, True)
        >>> bool((setup.gain(setup.plant(Topology.msl(4))) == setup.design.gains[-1]).all())
        True
        """
        shapes = dict.fromkeys(shape for topology in topologies for shape in _topology(topology).platoons)
        plants = [self.plant(shape) for shape in shapes]
        return dataclasses.replace(self, design=PrecomputedDesign.of(self.gain, plants))

    def closed_loop(self, platoon: Platoon | Topology) -> StateSpaceResponse:
        """The platoon's closed loop ``(A - BK, H, C)`` under the setup's design.

        Examples
        --------
        >>> round(float(TrafficSetup().closed_loop(Topology.mpf(2)).dc_gain), 12)
        1.0
        """
        plant = self.plant(platoon)
        self.gain(plant)
        return self._cache["designs"][plant.platoon][1]  # type: ignore[index,return-value]


def _stabilizability_tolerance() -> float:
    """The relative ``tol`` of :func:`synthesis.lqr.uncontrollable_unstable_modes`, the test every design runs."""
    import inspect

    from synthesis.lqr import uncontrollable_unstable_modes

    return float(inspect.signature(uncontrollable_unstable_modes).parameters["tol"].default)


def _design_name(design: Design) -> str:
    """The class name of a design object, ``design f`` for a function ``f``, ``the design`` for a lambda."""
    name = getattr(design, "__name__", None)
    if isinstance(name, str):
        return f"design {name}" if name.isidentifier() else "the design"
    return type(design).__name__


def _topology(value: object) -> Topology:
    if not isinstance(value, Topology):
        raise ParameterError(f"topologies must hold Topology objects; got {type(value).__name__}")
    return value
