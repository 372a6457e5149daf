"""The scenario run in SUMO, its CAVs driven by the toolkit's controllers: :class:`SumoSimulator`.

Each realization is exported (:mod:`~symplatoon.simulation.sumo.export`) to a folder and run by
SUMO, in this process through ``libsumo`` (default) or in a child ``sumo`` process over a TraCI
socket (``connection="traci"``, the package's binary started on the folder's ``.sumocfg``). Every
step:

1. the states are read out of SUMO (lane positions and speeds of all vehicles, one subscription);
2. the gaps ``s_i = x_{i-1} - x_i - L``, ``ds`` and ``v`` fill the state of the simulator's own
   numpy kernel (:class:`~symplatoon.simulation._numpy.NumpyKernel`), whose laws give every CAV's
   acceleration: the platoon feedback ``u = -K x`` of the topology on the members its shape
   reads (``"replace"`` or ``"add"``), the CACC law of the independent CAVs, the clip;
3. each CAV is commanded ``setSpeed(max(0, v + dt a))`` with ``speedMode 0``: exactly our Euler
   step (SUMO's position update ``x += dt v_{k+1}`` is ours); the head gets the profile's next
   sample the same way;
4. SUMO steps; its IDM moves the HDVs (:mod:`~symplatoon.simulation.sumo.mapping`).

The result is the same :class:`~symplatoon.simulation.results.SimulationResult` as
:class:`~symplatoon.simulation.engine.Simulator`'s: the metrics from the trajectories read out
of SUMO (:func:`~symplatoon.simulation.metrics.trajectory_metrics`), a collision (a gap ``<= 0``)
or a non-finite state stops the realization at that sample, and ``x`` / ``v`` when
``config.record``. On the scenarios the mapping represents, the velocities agree with the
symplatoon engine to about 1e-12 m/s (the rounding of SUMO's gaps, computed from lane positions).

SUMO is imported when a run starts, never when this module is.
"""

from __future__ import annotations

import contextlib
import io
import socket
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import ParameterError
from ...setup import TrafficSetup
from ...traffic.composition import Decomposition, random_placement
from ...traffic.topology import Topology
from .._numpy import NumpyKernel
from ..config import SimulationConfig
from ..drivers import hdv_drivers
from ..engine import Simulator
from ..metrics import METRIC_NAMES, trajectory_metrics
from ..results import SimulationResult, Status
from ..scenarios import HeadProfile, PaperPerturbation
from .export import export_scenario
from .install import import_libsumo, import_traci, sumo_binary, sumo_environment
from .scenario import SumoScenario

__all__ = ["SumoSimulator", "simulate_sumo"]

#: TraCI variable codes of a vehicle's speed and lane position (``traci.constants``).
_SPEED, _POSITION = 0x40, 0x56
_CONNECTIONS = ("libsumo", "traci")


def start_sumo(config_file: Path, connection: str) -> tuple[Any, Any]:
    """``(api, close)``: SUMO started on ``config_file`` (``"libsumo"`` in this process, ``"traci"`` the package's
    binary over a socket), its module-like API and how to stop it."""
    command = [str(sumo_binary()), "-c", str(config_file)]
    if connection == "libsumo":
        libsumo = import_libsumo()
        libsumo.start(command)
        return libsumo, libsumo.close
    traci = import_traci()
    with socket.socket() as probe:  # a free port for the child's TraCI server
        probe.bind(("localhost", 0))
        port = probe.getsockname()[1]
    process = subprocess.Popen([*command, "--remote-port", str(port)], env=sumo_environment(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    label = f"symplatoon-{port}"
    with contextlib.redirect_stdout(io.StringIO()):  # traci prints every retry while the child starts
        traci.connect(port, numRetries=400, proc=process, waitBetweenRetries=0.025, label=label)
    api = traci.getConnection(label)
    return api, api.close


class SumoSimulator:
    """Simulate one topology in SUMO, the CAVs driven by the toolkit's controllers (module docs).

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        Must have an IDM HDV model and no delays (:func:`~symplatoon.simulation.sumo.mapping.check_representable`).
    config : SimulationConfig, optional
        ``integrator="euler"``; ``backend`` is ignored (SUMO steps).
    connection : {"libsumo", "traci"}
        SUMO in this process, or the package's ``sumo`` binary over a TraCI socket.

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> setup, config = TrafficSetup(hdv=idm()), SimulationConfig(duration=30.0, record=True)
    >>> placement = [0, 0, 1, 0, 0, 1, 0, 0]
    >>> sumo = SumoSimulator(Topology.msl(3), setup, config).run(placement)
    >>> ours = Simulator(Topology.msl(3), setup, config).run(placement)
    >>> bool(np.abs(sumo.v - ours.v).max() < 1e-9), sumo.summary()["status"]
    (True, 'ok')
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None,
                 config: SimulationConfig | None = None, *,
                 connection: Literal["libsumo", "traci"] = "libsumo") -> None:
        if connection not in _CONNECTIONS:
            raise ParameterError(f"connection must be 'libsumo' or 'traci'; got {connection!r}")
        config = SimulationConfig() if config is None else config
        #: The symplatoon simulator whose laws, gains and checks drive the CAVs (numpy kernel).
        self.reference = Simulator(topology, setup, replace(config, backend="numpy"))
        self.topology, self.setup, self.config = topology, self.reference.setup, config
        self.connection = connection
        SumoScenario.build(topology, np.zeros(1, bool), self.setup, config)  # refuses what SUMO cannot run

    def scenario(self, placement: ArrayLike | Decomposition, profile: HeadProfile | None = None, *,
                 hdv_parameters: Mapping[str, ArrayLike] | None = None) -> SumoScenario:
        """The :class:`SumoScenario` of one placement (what :meth:`run` exports and drives).

        Examples
        --------
        >>> from symplatoon.models import idm
        >>> SumoSimulator(Topology.mpf(3), TrafficSetup(hdv=idm())).scenario([0, 1, 0]).type_of
        ['head', 'hdv', 'cav', 'hdv']
        """
        return SumoScenario.build(self.topology, placement, self.setup, self.config, profile,
                                  hdv_parameters=hdv_parameters)

    def run(self, placements: ArrayLike | Decomposition | Sequence[Decomposition],
            profile: HeadProfile | None = None, *, hdv_parameters: Mapping[str, ArrayLike] | None = None,
            folder: str | Path | None = None) -> SimulationResult:
        """Run every placement in SUMO, one after the other (as :meth:`Simulator.run`).

        ``hdv_parameters``: per-driver HDV parameters, arrays ``(N,)`` (the same for every
        placement). ``folder``: where the SUMO files are written (of the last placement; default a
        temporary folder, removed after the run).

        Examples
        --------
        >>> from symplatoon.models import idm
        >>> result = SumoSimulator(Topology.mpf(3), TrafficSetup(hdv=idm()),
        ...                        SimulationConfig(duration=20.0)).run([[0, 1, 0, 0], [1, 0, 0, 0]])
        >>> result.n_runs, result.failed.tolist()
        (2, [False, False])
        """
        decompositions = self.reference._decompositions(placements)
        cfg = self.config
        profile = PaperPerturbation(v_eq=self.setup.v_eq) if profile is None else profile
        self.reference._head(profile, cfg.times)  # the simulator's checks of the profile
        total, n = len(decompositions), decompositions[0].n_vehicles
        metrics = {name: np.full(total, np.nan) for name in METRIC_NAMES}
        peak = np.full((total, n + 1), np.nan)
        status = np.zeros(total, dtype=np.int8)
        stop_vehicle = np.full(total, -1, dtype=np.int64)
        stop_time = np.full(total, np.nan)
        samples = cfg.times[::cfg.record_every]
        xs = np.full((samples.size, total, n + 1), np.nan) if cfg.record else None
        vs = np.full_like(xs, np.nan) if xs is not None else None
        for row, d in enumerate(decompositions):
            scenario = self.scenario(d, profile, hdv_parameters=hdv_parameters)
            with tempfile.TemporaryDirectory(prefix="symplatoon-sumo-") as temporary:
                target = Path(temporary) / "scenario" if folder is None else Path(folder)
                x, v, stop = self._run_one(scenario, export_scenario(scenario, target))
            last = cfg.n_steps if stop is None else stop[2]
            values = trajectory_metrics(x[:last + 1], v[:last + 1], self.setup.v_eq, cfg.vehicle_length)
            for name in METRIC_NAMES:
                metrics[name][row] = values[name][0]
            peak[row] = values["peak_deviation"][0]
            if stop is not None:
                status[row], stop_vehicle[row], stop_time[row] = stop[0], stop[1], stop[2] * cfg.dt
            if xs is not None and vs is not None:
                xs[:, row], vs[:, row] = x[::cfg.record_every], v[::cfg.record_every]
        return SimulationResult(
            topology=self.topology, v_eq=self.setup.v_eq, config=cfg, decompositions=tuple(decompositions),
            sd=metrics["sd"], mad=metrics["mad"], sd_normalized=metrics["sd_normalized"],
            mad_normalized=metrics["mad_normalized"], amplification=metrics["amplification"],
            min_gap=metrics["min_gap"], min_time_headway=metrics["min_time_headway"], peak_deviation=peak,
            status=status, stop_vehicle=stop_vehicle, stop_time=stop_time,
            t=samples if cfg.record else None, x=xs, v=vs)

    # -- one SUMO run ---------------------------------------------------------------------------
    def _controller(self, scenario: SumoScenario) -> tuple[NumpyKernel, Any]:
        sim = self.reference
        drivers = hdv_drivers(self.setup, scenario.hdv_values or None, [scenario.decomposition], sim._linearizer)
        kernel = NumpyKernel(sim.config, None, 0, sim._hdv, sim._cav, sim._layout, sim.v_eq)
        return kernel, kernel._block(np.array([0]), [scenario.decomposition], drivers)

    def _run_one(self, scenario: SumoScenario, config_file: Path) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                           tuple[int, int, int] | None]:
        """Trajectories ``x``, ``v`` (samples, N + 1), positions relative to the head's start, and the stop
        ``(status, vehicle, sample)`` or None."""
        cfg = self.config
        dt, length, steps = cfg.dt, cfg.vehicle_length, cfg.n_steps
        ids, cavs = scenario.ids, np.flatnonzero(scenario.cav_mask)
        head = scenario.head
        kernel, block = self._controller(scenario)
        accel = np.empty_like(block.ds)
        x = np.full((steps + 1, len(ids)), np.nan)
        v = np.full_like(x, np.nan)
        api, close = start_sumo(config_file, self.connection)
        try:
            api.simulationStep()  # inserts the vehicles: sample 0
            for vid in ids:
                api.vehicle.subscribe(vid, [_SPEED, _POSITION])
            for i in [0, *cavs]:
                api.vehicle.setSpeedMode(ids[i], 0)
            for k in range(steps + 1):
                state = api.vehicle.getAllSubscriptionResults()
                if len(state) != len(ids):
                    raise ParameterError(f"SUMO lost vehicles at t = {k * dt:g} s: {sorted(set(ids) - set(state))}")
                for i, vid in enumerate(ids):
                    v[k, i], x[k, i] = state[vid][_SPEED], state[vid][_POSITION]
                gaps = x[k, :-1] - x[k, 1:] - length
                if not (np.all(np.isfinite(v[k])) and np.all(np.isfinite(gaps))):
                    return x - scenario.head_start, v, (Status.NON_FINITE, int(np.argmax(~np.isfinite(gaps))) + 1, k)
                if not np.all(gaps > 0.0):
                    return x - scenario.head_start, v, (Status.COLLISION, int(np.argmax(~(gaps > 0.0))) + 1, k)
                if k == steps:
                    break
                api.vehicle.setSpeed(ids[0], float(head[k + 1]))
                if cavs.size:
                    block.s[0] = gaps
                    block.v[0] = v[k]
                    np.subtract(block.v[0, :-1], block.v[0, 1:], out=block.ds[0])
                    kernel._acceleration(block, block.s, block.ds, block.v, accel)
                    for i in cavs:
                        api.vehicle.setSpeed(ids[i], max(float(v[k, i] + accel[0, i - 1] * dt), 0.0))
                api.simulationStep()
        finally:
            close()
        return x - scenario.head_start, v, None


def simulate_sumo(topology: Topology, p: float, *, seed: int | np.random.Generator, n_runs: int = 1,
                  n_vehicles: int = 100, setup: TrafficSetup | None = None, config: SimulationConfig | None = None,
                  profile: HeadProfile | None = None, method: Literal["count", "bernoulli"] = "count",
                  hdv_parameters: Mapping[str, ArrayLike] | None = None,
                  connection: Literal["libsumo", "traci"] = "libsumo") -> SimulationResult:
    """Random placements at penetration ``p`` run in SUMO (as :func:`~symplatoon.simulation.engine.simulate`).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> result = simulate_sumo(Topology.mpf(4), 0.3, seed=0, n_vehicles=10, setup=TrafficSetup(hdv=idm()),
    ...                        config=SimulationConfig(duration=20.0))
    >>> result.summary()["status"], result.summary()["cavs"]
    ('ok', 3)
    """
    placements = random_placement(n_vehicles, p, seed=seed, n_runs=n_runs, method=method)
    return SumoSimulator(topology, setup, config, connection=connection).run(placements, profile,
                                                                             hdv_parameters=hdv_parameters)
