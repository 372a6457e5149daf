"""The ring road run in SUMO, its CAVs driven by the toolkit's ring controllers: :class:`SumoRingSimulator`.

The run is exported (:mod:`~symplatoon.simulation.sumo.ring_export`) and run by SUMO through
``libsumo`` (default) or over a TraCI socket (``connection="traci"``). Every step:

1. the states are read out of SUMO (every vehicle's edge, lane position and speed, one
   subscription); a vehicle's ring position is its edge's start plus its lane position, and the
   gap to the vehicle ahead around the loop is ``s_i = (p_{i-1} - p_i) mod L - ell`` (vehicle 0
   behind vehicle ``N - 1``), the same gap SUMO's IDM sees;
2. the ring simulator's numpy kernel (:class:`~symplatoon.simulation._ring_numpy.RingKernel`, its
   laws, clip and controller memory: the PI's velocity window) gives every CAV's acceleration from
   these states: its driver's law before the controller's ``t_on``, then the gain ``u = -K x~``
   (``"replace"`` or ``"add"``), FollowerStopper or PI with saturation;
3. each CAV is commanded ``setSpeed(max(0, v + dt a))`` with ``speedMode 0``, the ring
   simulator's Euler step (SUMO's position update ``x += dt v_{k+1}`` is its own);
4. SUMO steps; its IDM moves the HDVs.

The result is the same :class:`~symplatoon.simulation.ring_results.RingSimulationResult` as
:class:`~symplatoon.simulation.ring.RingSimulator`'s (its metrics accumulated by the same
:class:`~symplatoon.simulation.ring_metrics.RingMetricAccumulator`, ``backend="sumo"``), a
collision (a gap ``<= 0``, or a vehicle that passed its leader) or a non-finite state stops the
run at that sample.

**Where agreement ends.** Beyond the straight road's two departures of SUMO's IDM (its desired
gap floored at ``s0``, its emergency braking behind a standing vehicle;
:mod:`~symplatoon.simulation.sumo.mapping`), the loop adds one: SUMO looks for a leader on the
current lane and the next one always, further only within its stopping distance
``dt v + v T + v^2 / (2 b)`` (``MSVehicle::planMoveInternal``). A vehicle whose leader is more than
one edge (``L / 3``) and more than that distance ahead drives as on a free road in SUMO, while our
IDM still feels its leader. Every gap below ``L / 3`` keeps the engines together (any ring of at
least three vehicles near its equilibrium).

SUMO is imported when a run starts, never when this module is.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ...errors import ParameterError
from ...ring.plant import RingRoad
from ...traffic.delays import Delays
from .._ring_numpy import RingKernel, RingOutputs, _Block
from ..config import SimulationConfig
from ..results import Status
from ..ring import RingSimulator
from ..ring_controllers import PI_SATURATION, PIState, RingController
from ..ring_results import RingSimulationResult
from .engine import start_sumo
from .ring_export import edge_id, export_ring_scenario
from .ring_scenario import RING_EDGES, SumoRingScenario

__all__ = ["SumoRingSimulator", "simulate_ring_sumo"]

#: TraCI variable codes of a vehicle's speed, lane position and edge (``traci.constants``).
_SPEED, _POSITION, _ROAD = 0x40, 0x56, 0x50
_CONNECTIONS = ("libsumo", "traci")


class SumoRingSimulator:
    """Simulate one ring road in SUMO, the CAVs driven by one of the toolkit's ring controllers (module docs).

    Parameters
    ----------
    road : RingRoad
        Its drivers must be IDMs (:class:`~symplatoon.simulation.sumo.ring_scenario.SumoRingScenario`).
    controller : RingGainController, FollowerStopper or PISaturation, optional
    config : SimulationConfig, optional
        ``integrator="euler"``; ``backend`` and ``threads`` are ignored (SUMO steps).
    delays : Delays, optional
        Must be zero (SUMO has no reaction time of a car-following law).
    connection : {"libsumo", "traci"}

    Examples
    --------
    A FollowerStopper on Flow's ring (22 IDM drivers, 230 m), against the ring simulator:

    >>> from symplatoon.models import idm
    >>> from symplatoon.simulation.ring_controllers import FollowerStopper
    >>> road = RingRoad(22, (0,), hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> controller, config = FollowerStopper(t_on=20.0), SimulationConfig(duration=40.0, record=True)
    >>> sumo = SumoRingSimulator(road, controller, config).run(1.0)
    >>> ours = RingSimulator(road, controller, config).run(1.0)
    >>> bool(np.abs(sumo.v - ours.v).max() < 1e-9), sumo.backend, sumo.summary()["status"]
    (True, 'sumo', 'ok')
    """

    def __init__(self, road: RingRoad, controller: RingController | None = None,
                 config: SimulationConfig | None = None, *, delays: Delays | None = None,
                 connection: Literal["libsumo", "traci"] = "libsumo") -> None:
        if connection not in _CONNECTIONS:
            raise ParameterError(f"connection must be 'libsumo' or 'traci'; got {connection!r}")
        self.road, self.controller, self.connection = road, controller, connection
        self.config = SimulationConfig(vehicle_length=road.vehicle_length) if config is None else config
        self.delays = Delays() if delays is None else delays
        SumoRingScenario.build(road, controller, self.config, delays=self.delays)  # refuses what SUMO cannot run
        #: The ring simulator whose laws, controller and checks drive the CAVs (numpy kernel).
        self.reference = RingSimulator(road, controller, self.config, delays=self.delays)

    def scenario(self, initial_perturbation: float = 0.0, *,
                 initial_state: ArrayLike | None = None) -> SumoRingScenario:
        """The :class:`SumoRingScenario` of one start (what :meth:`run` exports and drives).

        Examples
        --------
        >>> from symplatoon.models import idm
        >>> road = RingRoad(5, (1,), hdv=idm(), length=120.0)
        >>> (SumoRingSimulator(road).scenario(0.5).v0 - road.equilibrium.v_eq).round(12).tolist()
        [0.5, 0.0, 0.0, 0.0, 0.0]
        """
        return SumoRingScenario.build(self.road, self.controller, self.config, initial_perturbation=initial_perturbation,
                                      initial_state=initial_state, delays=self.delays)

    def run(self, initial_perturbation: ArrayLike = 0.0, *, initial_state: ArrayLike | None = None,
            folder: str | Path | None = None) -> RingSimulationResult:
        """Run every start in SUMO, one after the other (the arguments of :meth:`RingSimulator.run`).

        ``folder``: where the SUMO files are written (of the last run; default a temporary folder,
        removed after the run).

        Examples
        --------
        >>> from symplatoon.models import idm
        >>> result = SumoRingSimulator(RingRoad(6, hdv=idm(), length=150.0),
        ...                            config=SimulationConfig(duration=10.0)).run([0.5, -0.5])
        >>> result.n_runs, result.status.tolist(), result.backend
        (2, [0, 0], 'sumo')
        """
        y0, v0 = self.reference.initial_conditions(initial_perturbation, initial_state)
        states = np.atleast_2d(np.zeros(2 * self.road.n_vehicles) if initial_state is None else
                               np.asarray(initial_state, dtype=float))
        kicks = np.broadcast_to(np.atleast_1d(np.asarray(initial_perturbation, dtype=float)), (y0.shape[0],))
        states = np.broadcast_to(states, (y0.shape[0], states.shape[-1]))
        cfg = self.config
        out = RingOutputs(y0.shape[0], self.road.n_vehicles, cfg)
        for row in range(y0.shape[0]):
            scenario = self.scenario(float(kicks[row]), initial_state=states[row])
            with tempfile.TemporaryDirectory(prefix="symplatoon-sumo-ring-") as temporary:
                target = Path(temporary) / "ring" if folder is None else Path(folder)
                self._run_one(scenario, export_ring_scenario(scenario, target), row, out)
        acc = out.acc
        return RingSimulationResult(
            road=self.road, controller=self.controller, config=cfg, delays=self.delays, backend="sumo",
            sd=acc.sd, mean_velocity=acc.mean_velocity, min_gap=acc.min_gap, energy_per_km=acc.energy_per_km(),
            status=out.status, stop_vehicle=out.stop_vehicle, stop_time=out.stop_time,
            final_positions=out.final_positions, final_velocities=out.final_velocities,
            t=out.t, x=out.x, s=out.s, v=out.v)

    # -- one SUMO run ---------------------------------------------------------------------------
    def _run_one(self, scenario: SumoRingScenario, config_file: Path, row: int, out: RingOutputs) -> None:
        """Drive one run and write its samples, metrics and stop into row ``row`` of ``out``."""
        cfg, sim = self.config, self.reference
        dt, length, ell, n = cfg.dt, scenario.length, self.road.vehicle_length, self.road.n_vehicles
        ids, cavs = scenario.ids, np.flatnonzero(scenario.cav_mask)
        offsets = {edge_id(k): float(scenario.edge_offsets[k]) for k in range(RING_EDGES)}
        kernel = RingKernel(cfg, sim.geometry, sim._encoded, sim._numpy_law(), None, 0)
        rows = np.array([row])
        block = _Block(rows, scenario.y0[None].copy(), scenario.v0[None].copy())
        if sim._encoded.code == PI_SATURATION:
            block.pi = PIState(1, cavs.size, sim._encoded.history)
        widest = length - n * ell  # no gap of an ordered ring exceeds it
        p = np.empty(n)
        v = np.empty(n)
        api, close = start_sumo(config_file, self.connection)
        try:
            api.simulationStep()  # inserts the vehicles: sample 0
            for vid in ids:
                api.vehicle.subscribe(vid, [_SPEED, _POSITION, _ROAD])
            for i in cavs:
                api.vehicle.setSpeedMode(ids[i], 0)
            for k in range(cfg.n_steps + 1):
                state = api.vehicle.getAllSubscriptionResults()
                if len(state) != n:
                    raise ParameterError(f"SUMO lost vehicles at t = {k * dt:g} s: {sorted(set(ids) - set(state))}")
                for i, vid in enumerate(ids):
                    values = state[vid]
                    v[i], p[i] = values[_SPEED], offsets[values[_ROAD]] + values[_POSITION]
                if k:
                    out.acc.add_step(rows, block.v, v[None], dt)
                    block.y = block.y + (np.mod(p - block.y[0] + 0.5 * length, length) - 0.5 * length)
                block.v = v[None].copy()
                s = np.mod(np.roll(p, 1) - p, length) - ell
                s[s > widest + 1e-6 * length] -= length  # a vehicle that passed its leader: a negative gap
                s = s[None]
                gap = out.acc.add_sample(rows, k, s, block.v)
                out.record(rows, k, block.y, s, block.v, length)
                if not (np.all(np.isfinite(s)) and np.all(np.isfinite(block.v))):
                    self._stop(out, row, Status.NON_FINITE, int(np.argmax(~(np.isfinite(s[0]) & np.isfinite(v)))),
                               k, block)
                    return
                if not gap[0] > 0.0:
                    self._stop(out, row, Status.COLLISION, int(np.argmax(~(s[0] > 0.0))), k, block)
                    return
                if k == cfg.n_steps:
                    break
                if cavs.size:
                    held = kernel._sampled(block, k, s, block.v) if sim._encoded.sampled else None
                    a = kernel._accelerations(block, k, s, block.v, 0, held)
                    for i in cavs:
                        api.vehicle.setSpeed(ids[i], max(float(v[i] + dt * a[0, i]), 0.0))
                api.simulationStep()
        finally:
            close()
        out.finish(rows, block.y, block.v)

    def _stop(self, out: RingOutputs, row: int, status: int, vehicle: int, k: int, block: Any) -> None:
        out.status[row], out.stop_vehicle[row], out.stop_time[row] = status, vehicle, k * self.config.dt
        out.finish(np.array([row]), block.y, block.v)


def simulate_ring_sumo(road: RingRoad, controller: RingController | None = None, *,
                       initial_perturbation: ArrayLike = 0.0, initial_state: ArrayLike | None = None,
                       config: SimulationConfig | None = None, delays: Delays | None = None,
                       connection: Literal["libsumo", "traci"] = "libsumo") -> RingSimulationResult:
    """One call: :class:`SumoRingSimulator` ``(road, controller, config, ...).run(...)`` (as
    :func:`~symplatoon.simulation.ring.simulate_ring`).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> r = simulate_ring_sumo(RingRoad(8, hdv=idm(), length=200.0), initial_perturbation=1.0,
    ...                        config=SimulationConfig(duration=20.0))
    >>> r.summary()["status"], bool(np.isclose(r.summary()["sd_initial"], np.sqrt(7) / 8))   # 1 m/s on one of 8
    ('ok', True)
    """
    return SumoRingSimulator(road, controller, config, delays=delays, connection=connection).run(
        initial_perturbation, initial_state=initial_state)

