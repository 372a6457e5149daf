"""One straight-road scenario as SUMO sees it: vehicles, roles, types, initial positions and head samples.

:class:`SumoScenario` is what both the export (:mod:`~symplatoon.simulation.sumo.export`) and the
run (:mod:`~symplatoon.simulation.sumo.engine`) read, so the folder written and the run driven are
one description. Positions are SUMO lane positions (front bumpers); vehicle 0 (the head) starts
at :attr:`SumoScenario.head_start`, every follower at its own equilibrium gap behind its leader.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import ParameterError
from ...setup import TrafficSetup
from ...traffic.composition import Decomposition, Role, decompose
from ...traffic.topology import Topology
from ..config import SimulationConfig
from ..drivers import hdv_drivers
from ..scenarios import HeadProfile, PaperPerturbation
from .mapping import VehicleType, cav_type, check_representable, hdv_type, head_type

__all__ = ["SumoScenario"]

#: Free road ahead of the head's end position and behind the last vehicle, m.
_MARGIN = 50.0


@dataclass(frozen=True, eq=False)
class SumoScenario:
    """A placement of one topology on the straight road, checked for SUMO (see :func:`SumoScenario.build`).

    Attributes
    ----------
    topology, setup, config : Topology, TrafficSetup, SimulationConfig
    decomposition : Decomposition
        The placement's sub-systems (vehicles 1..N).
    profile : HeadProfile
        The head's velocity profile; :attr:`head` its samples at ``k dt``.
    hdv_values : dict of str to ndarray (N,)
        Per-driver HDV parameters that differ from the nominal model (empty when homogeneous).
    s_eq : ndarray (N,)
        Every follower's initial gap, as in :class:`~symplatoon.simulation.engine.Simulator`: the CACC
        equilibrium for an independent CAV, else the HDV's (its own with its own parameters).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> sc = SumoScenario.build(Topology.msl(4), [0, 1, 0, 0, 0], TrafficSetup(hdv=idm()),
    ...                         SimulationConfig(duration=20.0))
    >>> sc.ids[:3], [t.id for t in sc.types], sc.type_of[:3]
    (['veh0', 'veh1', 'veh2'], ['head', 'hdv', 'cav'], ['head', 'hdv', 'cav'])
    >>> round(float(sc.positions[0] - sc.positions[1] - sc.s_eq[0]), 9)  # the vehicle length behind the gap
    5.0
    """

    topology: Topology
    setup: TrafficSetup
    config: SimulationConfig
    decomposition: Decomposition
    profile: HeadProfile
    hdv_values: Mapping[str, NDArray[np.float64]] = field(default_factory=dict)
    s_eq: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def build(cls, topology: Topology, placement: ArrayLike | Decomposition, setup: TrafficSetup | None = None,
              config: SimulationConfig | None = None, profile: HeadProfile | None = None, *,
              hdv_parameters: Mapping[str, ArrayLike] | None = None) -> SumoScenario:
        """Check and assemble a scenario (``placement``: an ``(N,)`` CAV mask or its decomposition).

        Raises
        ------
        ParameterError
            What SUMO cannot represent (:func:`~symplatoon.simulation.sumo.mapping.check_representable`),
            a ``dt`` that is not a whole number of milliseconds (SUMO's clock), or per-driver
            parameters of shape other than ``(N,)``.

        Examples
        --------
        >>> SumoScenario.build(Topology.msl(4), [0, 1, 0], TrafficSetup())  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: hdv: SUMO has no car-following model equal to OVM ...
        """
        setup = TrafficSetup() if setup is None else setup
        config = SimulationConfig() if config is None else config
        check_representable(setup, config)
        d = placement if isinstance(placement, Decomposition) else decompose(placement, topology)
        if d.topology != topology:
            raise ParameterError(f"placement must be a decomposition of {topology.label}; got {d.topology.label}")
        profile = PaperPerturbation(v_eq=setup.v_eq) if profile is None else profile
        n = d.n_vehicles
        s_eq = np.where(d.roles == Role.CAV, setup.cav_linearization.s_eq, setup.hdv_linearization.s_eq)
        values: dict[str, NDArray[np.float64]] = {}
        if hdv_parameters is not None:
            for name, array in hdv_parameters.items():
                if np.shape(array) != (n,):
                    raise ParameterError(f"hdv_parameters[{name!r}] must have shape ({n},) for one SUMO run; "
                                         f"got {np.shape(array)}")
            drivers = hdv_drivers(setup, hdv_parameters, [d])
            if drivers is not None:
                s_eq = drivers.s_eq[0].copy()
                values = {name: drivers.values[0, p].copy() for p, name in enumerate(drivers.names)}
        s_eq = np.where(d.roles == Role.CAV, setup.cav_linearization.s_eq, s_eq)  # as the simulator's layout
        return cls(topology, setup, config, d, profile, values, np.asarray(s_eq, dtype=float))

    # -- vehicles -------------------------------------------------------------------------------
    @property
    def n_vehicles(self) -> int:
        """N, the followers."""
        return self.decomposition.n_vehicles

    @property
    def ids(self) -> list[str]:
        """SUMO vehicle ids, head first (``veh0``, ``veh1``, ...)."""
        return [f"veh{i}" for i in range(self.n_vehicles + 1)]

    @property
    def cav_mask(self) -> NDArray[np.bool_]:
        """Which vehicles 0..N TraCI drives as CAVs (the head is not one)."""
        return np.concatenate([[False], self.decomposition.cav])

    @property
    def types(self) -> list[VehicleType]:
        """The vTypes: the head's, the nominal HDV's (or one per driver with own parameters) and the CAVs'."""
        types = [head_type("head", self.config, float(np.max(self.head)))]
        if self.hdv_values:
            types += [hdv_type(f"hdv{i}", self.setup.hdv, self.config, self._driver(i))
                      for i in range(1, self.n_vehicles + 1) if not self.cav_mask[i]]
        else:
            types.append(hdv_type("hdv", self.setup.hdv, self.config))
        if self.cav_mask.any():
            types.append(cav_type("cav", self.setup, self.config))
        return types

    def _driver(self, vehicle: int) -> dict[str, float]:
        return {name: float(values[vehicle - 1]) for name, values in self.hdv_values.items()}

    @property
    def type_of(self) -> list[str]:
        """The vType id of every vehicle, head first."""
        kinds = ["head"]
        for i in range(1, self.n_vehicles + 1):
            kinds.append("cav" if self.cav_mask[i] else (f"hdv{i}" if self.hdv_values else "hdv"))
        return kinds

    # -- geometry and time ----------------------------------------------------------------------
    @property
    def head(self) -> NDArray[np.float64]:
        """The head's velocity at the samples ``k dt``, ``k = 0..K``."""
        times = self.config.times
        head = np.asarray(self.profile.velocity(times), dtype=float)
        if head.shape != times.shape or not np.all(np.isfinite(head)) or head.min() < 0.0:
            raise ParameterError("profile velocity(t) must return finite values >= 0 of the shape of t")
        return head

    @property
    def head_start(self) -> float:
        """The head's initial lane position, m (the string and a margin fit behind it)."""
        return float(_MARGIN + np.sum(self.s_eq) + self.n_vehicles * self.config.vehicle_length)

    @property
    def positions(self) -> NDArray[np.float64]:
        """Initial lane positions (front bumpers), head first."""
        steps = np.concatenate([[0.0], self.s_eq + self.config.vehicle_length])
        return self.head_start - np.cumsum(steps)

    @property
    def road_length(self) -> float:
        """The edge's length: the head's start, the distance it can drive in the run, a margin."""
        reach = float(np.max(self.head)) * (self.config.duration + 2.0 * self.config.dt)
        return float(np.ceil(self.head_start + reach + _MARGIN))
