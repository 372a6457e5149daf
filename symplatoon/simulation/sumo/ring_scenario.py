"""One ring-road run as SUMO sees it: the closed loop of edges, vehicles, types and their exact initial state.

:class:`SumoRingScenario` is what both the ring's export (:mod:`~symplatoon.simulation.sumo.ring_export`)
and its run (:mod:`~symplatoon.simulation.sumo.ring_engine`) read.

**The loop.** ``RING_EDGES`` straight one-lane edges ``ring0 -> ring1 -> ring2 -> ring0`` between
nodes on a circle, each of the exact length ``L / 3`` (the edges' ``length`` attribute, written by
``netconvert --precision 17``, so that the lanes add up to ``L`` to the last bit), with no internal
junction lanes (``--no-internal-links``): a vehicle leaving a lane enters the next one at
``pos - length``, and the ring is exactly ``L`` long. Every vehicle's route is the loop from the
edge it starts on, repeated (the route attribute ``repeat``; SUMO's maintainers recommend it for
looped routes over rerouters, eclipse/sumo#7127) for more laps than the run can drive.

**The start.** :meth:`RingSimulator.initial_conditions <symplatoon.simulation.ring.RingSimulator.initial_conditions>`
gives the unwrapped positions (vehicle 0 at 0, vehicle ``i`` a gap and a length behind ``i - 1``) and
velocities of the equilibrium plus the deviation and the kick; vehicle ``i`` departs at the ring
position ``y_i mod L`` (edge ``floor(p / (L / 3))``, the rest as its lane position), at its velocity,
every number written as ``repr`` (SUMO reads it back exactly).

**Types.** The HDVs are SUMO's IDM with their driver's parameters
(``mapping.hdv_type``; one vType per vehicle when the road has
per-vehicle drivers); a CAV's vType is its driver's IDM too, so ``sumo -c`` alone drives the
ring's "human first" phase (the CAVs as humans, before the controller's ``t_on``) and a human ring
exactly; over TraCI the toolkit's controllers drive the CAVs (:mod:`~symplatoon.simulation.sumo.ring_engine`).

**Refused** (``ParameterError``, one line each): what the straight road refuses (a driver other
than the IDM, a delay, RK4, an acceleration bound below the IDM's ``a``, a ``dt`` that is not a
whole number of milliseconds), several runs at once, and an initial velocity above a vehicle's
``v0`` (SUMO refuses a departure speed above its vType's ``maxSpeed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import ParameterError
from ...ring.plant import RingRoad
from ...traffic.delays import Delays
from ..config import SimulationConfig
from ..ring import RingSimulator
from ..ring_controllers import RingController
from .mapping import VehicleType, check_model, hdv_type

__all__ = ["SumoRingScenario"]

#: Edges of the loop (the fewest straight edges that close a polygon without a turnaround).
RING_EDGES = 3
#: Laps beyond the farthest a run can drive, in every route.
_SPARE_LAPS = 3


@dataclass(frozen=True, eq=False)
class SumoRingScenario:
    """One run on a :class:`~symplatoon.ring.plant.RingRoad`, checked for SUMO (see :meth:`build`).

    Attributes
    ----------
    road : RingRoad
    controller : RingGainController, FollowerStopper, PISaturation or None
        What drives the CAVs over TraCI (recorded in the folder's ``symplatoon.json``).
    config : SimulationConfig
    y0, v0 : ndarray (N,)
        Unwrapped initial positions (vehicle 0 at 0) and velocities, the ring simulator's.

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> road = RingRoad(4, (2,), hdv=idm(), length=100.0)
    >>> sc = SumoRingScenario.build(road, config=SimulationConfig(duration=10.0), initial_perturbation=0.5)
    >>> sc.ids, sc.type_of, sc.edge_length
    (['veh0', 'veh1', 'veh2', 'veh3'], ['hdv', 'hdv', 'cav', 'hdv'], 33.333333333333336)
    >>> [(edge, round(pos, 9)) for edge, pos in sc.departures]   # 20 m gaps + 5 m cars
    [(0, 0.0), (2, 8.333333333), (1, 16.666666667), (0, 25.0)]
    """

    road: RingRoad
    controller: RingController | None
    config: SimulationConfig
    y0: NDArray[np.float64]
    v0: NDArray[np.float64]

    @classmethod
    def build(cls, road: RingRoad, controller: RingController | None = None, config: SimulationConfig | None = None,
              *, initial_perturbation: float = 0.0, initial_state: ArrayLike | None = None,
              delays: Delays | None = None) -> SumoRingScenario:
        """Check and assemble one run (the arguments of :class:`~symplatoon.simulation.ring.RingSimulator` and its ``run``).

        Raises
        ------
        ParameterError
            What the ring simulator refuses, and what SUMO cannot run exactly (module docs).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> SumoRingScenario.build(RingRoad(4, s_eq=17.0))  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: hdv: SUMO has no car-following model equal to OVM ...
        """
        config = SimulationConfig(vehicle_length=road.vehicle_length) if config is None else config
        delays = Delays() if delays is None else delays
        check_model(road.hdv, delays, config)
        simulator = RingSimulator(road, controller, config, delays=delays)  # the simulator's own checks
        if np.ndim(initial_perturbation) != 0 or (initial_state is not None and np.ndim(initial_state) != 1):
            raise ParameterError(f"initial_perturbation must be one number and initial_state one state (2N,) for one "
                                 f"SUMO run; got shapes {np.shape(initial_perturbation)} and {np.shape(initial_state)}")
        y, v = simulator.initial_conditions(initial_perturbation, initial_state)
        scenario = cls(road, controller, config, y[0], v[0])
        v0 = scenario.desired_speeds
        if np.any(scenario.v0 > v0):
            i = int(np.argmax(scenario.v0 > v0))
            raise ParameterError(f"initial velocity of vehicle {i} must be <= its IDM's v0 = {v0[i]:g} m/s for SUMO (it "
                                 f"refuses a departure speed above a vType's maxSpeed); got {scenario.v0[i]:.12g} m/s")
        scenario.types  # noqa: B018 - hdv_type's per-driver check (a <= the upper acceleration bound)
        return scenario

    # -- vehicles -------------------------------------------------------------------------------
    @property
    def n_vehicles(self) -> int:
        """N."""
        return self.road.n_vehicles

    @property
    def ids(self) -> list[str]:
        """SUMO vehicle ids ``veh0``, ``veh1``, ... in ring order (vehicle ``i`` follows ``i - 1``)."""
        return [f"veh{i}" for i in range(self.n_vehicles)]

    @property
    def cav_mask(self) -> NDArray[np.bool_]:
        """Which vehicles are CAVs (TraCI drives them)."""
        mask = np.zeros(self.n_vehicles, dtype=bool)
        mask[list(self.road.cav_positions)] = True
        return mask

    def driver(self, vehicle: int) -> dict[str, float]:
        """Vehicle ``vehicle``'s own driver parameters (empty when the road's drivers are identical)."""
        return {name: float(values[vehicle]) for name, values in self.road.hdv_parameters.items()}

    @property
    def desired_speeds(self) -> NDArray[np.float64]:
        """Every vehicle's IDM ``v0``, m/s (its vType's ``maxSpeed``)."""
        nominal = float(self.road.hdv.values["v0"])
        return np.array([self.driver(i).get("v0", nominal) for i in range(self.n_vehicles)])

    @property
    def type_of(self) -> list[str]:
        """The vType id of every vehicle (``hdv``/``cav``, or ``hdv{i}``/``cav{i}`` with per-vehicle drivers)."""
        own = bool(self.road.hdv_parameters)
        return [("cav" if cav else "hdv") + (str(i) if own else "") for i, cav in enumerate(self.cav_mask)]

    @property
    def types(self) -> list[VehicleType]:
        """The vTypes, one per distinct id of :attr:`type_of` (every one its driver's IDM; CAVs drawn blue)."""
        types: dict[str, VehicleType] = {}
        for i, type_id in enumerate(self.type_of):
            if type_id not in types:
                vtype = hdv_type(type_id, self.road.hdv, self.config, self.driver(i))
                if self.cav_mask[i]:
                    vtype = VehicleType(type_id, {**vtype.attributes, "color": "0.1,0.4,0.9"})
                types[type_id] = vtype
        return list(types.values())

    # -- geometry -------------------------------------------------------------------------------
    @property
    def length(self) -> float:
        """L, m."""
        return float(self.road.equilibrium.length)

    @property
    def edge_length(self) -> float:
        """``L / 3``, m: every edge's lane length."""
        return self.length / RING_EDGES

    @property
    def edge_offsets(self) -> NDArray[np.float64]:
        """The ring position where each edge starts, m (edge ``k`` at ``k L / 3``)."""
        return self.edge_length * np.arange(RING_EDGES)

    @property
    def nodes(self) -> list[tuple[float, float]]:
        """The junctions' coordinates: a circle of circumference ``L`` (only the drawing; lengths are set)."""
        radius = self.length / (2.0 * math.pi)
        return [(radius * math.cos(2.0 * math.pi * k / RING_EDGES), radius * math.sin(2.0 * math.pi * k / RING_EDGES))
                for k in range(RING_EDGES)]

    @property
    def departures(self) -> list[tuple[int, float]]:
        """``(edge, lane position)`` of every vehicle's front bumper at the start."""
        out = []
        for p in np.mod(self.y0, self.length):
            edge = min(int(p // self.edge_length), RING_EDGES - 1)
            out.append((edge, float(min(max(p - self.edge_offsets[edge], 0.0), self.edge_length))))
        return out

    @property
    def laps(self) -> int:
        """How often every route repeats the loop: more laps than the fastest vehicle can drive in the run.

        No IDM driver exceeds ``max(v0, its initial velocity)``, and a CAV cannot pass its leader
        without a collision (which stops the run); the bound doubles that speed for margin.
        """
        top = max(float(np.max(self.desired_speeds)), float(np.max(self.v0)), 1.0)
        return int(math.ceil(2.0 * top * self.config.duration / self.length)) + _SPARE_LAPS

    @property
    def lane_speed(self) -> float:
        """The edges' speed limit, m/s: far above every desired speed (never binding)."""
        return 2.0 * max(float(np.max(self.desired_speeds)), float(np.max(self.v0)), 1.0)
