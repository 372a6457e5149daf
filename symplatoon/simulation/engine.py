"""The batched nonlinear mixed-traffic simulator.

Vehicles ``0..N`` drive on one lane; vehicle 0 follows a prescribed velocity profile
(:mod:`~symplatoon.simulation.scenarios`). Every follower's law comes from the decomposition of
its realization (:func:`symplatoon.traffic.composition.decompose`, the topology's rule):

- HDVs: the HDV ``CarFollowingModel``, evaluated by ``model.acceleration_function()`` (the
  vectorized callable generated from the model's sympy expression);
- independent CAVs: the CAV model (CACC, eq. 22) the same way;
- platoon CAVs: ``u = -K x`` on the deviations ``x = [s - s*, v - v*]`` of their platoon's
  members, with ``K`` from the setup's design; acceleration ``= u`` under the ``"replace"`` law
  (MPF), HDV law ``+ u`` under ``"add"`` (MSL).

Accelerations are clipped to ``acceleration_bounds`` and velocities kept ``>= 0``.

**Integrators.** ``"euler"`` (default) is the semi-implicit Euler scheme of SUMO,
``v_{k+1} = v_k + dt a_k`` then ``x_{k+1} = x_k + dt v_{k+1}`` (the head too, with
``v_0`` sampled from its profile); ``"rk4"`` is the classical Runge-Kutta scheme on
``(x, v)`` with the head's velocity sampled at the stage times.

**Delays.** The setup's :class:`~symplatoon.traffic.delays.Delays` act as in the linear analysis
(:mod:`symplatoon.traffic.delays`): an HDV's law reads its own gap and velocity and its predecessor's
velocity ``tau`` seconds old (the nonlinear law at the delayed ``(s, ds, v)``); an
independent CAV's CACC law the same with ``sigma``; a platoon CAV's ``u = -K x`` reads the other
members' states ``sigma`` old and its own two states ``actuation`` old, and under ``"add"`` its
HDV part is delayed by ``tau``. Kinematics are undelayed. Each block keeps a ring buffer of its
gaps and velocities (:mod:`~symplatoon.simulation._history`); a delay that is a multiple of
``dt`` reads a stored sample exactly, any other is interpolated linearly between the two
samples around it (``delay_sampling="exact"`` refuses such a delay). RK4's stages at
``t_k + dt/2`` and ``t_k + dt`` read interpolated values too (between samples, or between the
last sample and the stage state when the delay is shorter than the stage offset), so RK4 with
delays is a second-order scheme. Before t = 0 the history is sample 0, the equilibrium. With
all delays zero the delay-free code runs, bit for bit.

**Refused settings.** Building a :class:`Simulator` refuses (``ParameterError``) a ``dt``
beyond the integrator's stable step for the linearized dynamics at v* (about 0.73 s for
semi-implicit Euler with the paper's models and LQR gains, 2.5 s for RK4; see
:mod:`~symplatoon.simulation._step`): a collision there would be an artifact of the step. It
also refuses a delay at least as long as the run (``duration``): the laws it delays would
read the equilibrium history throughout, so those vehicles would never react.

**Batches.** ``B`` realizations advance together as ``(B, N)`` arrays, in blocks of about
``block_elements`` vehicles (cache-sized) that may run on several threads; the metrics are
accumulated while stepping, full trajectories are kept only when ``record=True``.

**Safety.** A gap ``<= 0`` (collision) or a non-finite gap or velocity stops that
realization; its status, vehicle and time are reported and its metrics cover the samples
up to the stop.

**Backends.** The numpy kernel (:mod:`symplatoon.simulation._numpy`) is the reference.
``SimulationConfig(backend=...)`` ``"numba"`` runs the semi-implicit Euler scheme (without
recorded trajectories) through one fused, jitted loop (:mod:`symplatoon.simulation._numba`) whose laws are compiled from the
models' sympy expressions (the HDV law over whole rows, vectorized, with its own ``cos`` /
``sin`` kernels: :mod:`symplatoon.simulation._row_law`); it agrees with numpy to rounding
(metrics to ~1e-12 relative, the same stops), not bit for bit. ``"auto"`` (default) takes numba when
it is installed, the scheme is Euler, nothing is recorded and both models compile; else numpy.

The settings and their checks are :mod:`~symplatoon.simulation.config`, the result types
:mod:`~symplatoon.simulation.results`; this module builds the laws, checks the inputs and runs
the batches through a backend.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, ParameterError
from ..models.vectorized import VectorLinearizer
from ..setup import TrafficSetup
from ..traffic.composition import Decomposition, decompose, random_placement
from ..traffic.topology import Topology
from ._history import delay_taps
from ._layout import BatchLayout, build_layout, row_tables
from ._numpy import NumpyKernel
from .config import SimulationConfig, check_delays, check_step
from .drivers import HdvDrivers, hdv_drivers
from .results import SimulationResult, _Outputs
from .scenarios import HeadProfile, PaperPerturbation

__all__ = ["Simulator", "simulate"]


def _numba_importable() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


class Simulator:
    """Simulate one topology over any batch of placements.

    Parameters
    ----------
    topology : Topology
    setup : TrafficSetup, optional
        HDV and CAV models, v*, and the platoon design (default: the paper's).
    config : SimulationConfig, optional

    Examples
    --------
    >>> sim = Simulator(Topology.msl(6), config=SimulationConfig(duration=30.0))
    >>> result = sim.run(random_placement(20, 0.2, seed=0, n_runs=3))
    >>> result.sd.shape, bool(result.failed.any())
    ((3,), False)
    """

    def __init__(self, topology: Topology, setup: TrafficSetup | None = None,
                 config: SimulationConfig | None = None) -> None:
        if not isinstance(topology, Topology):
            raise ParameterError(f"topology must be a Topology (e.g. Topology.msl(4)); got {topology!r}")
        self.topology = topology
        self.setup = TrafficSetup() if setup is None else setup
        self.config = SimulationConfig() if config is None else config
        if not isinstance(self.setup, TrafficSetup):
            raise ParameterError(f"setup must be a TrafficSetup; got {type(self.setup).__name__}")
        if not isinstance(self.config, SimulationConfig):
            raise ParameterError(f"config must be a SimulationConfig; got {type(self.config).__name__}")
        check_delays(self.setup.delays, self.config.duration)
        #: Per RK4 stage (one stage for Euler): the taps of the "hdv", "cav" and "actuation" delays; None without delays.
        self._taps = delay_taps(self.setup.delays, self.config.dt, self.config.integrator, self.config.delay_sampling)
        self._depth = 0 if self._taps is None else 2 + max(t.back for taps in self._taps for t in taps.values())
        self.v_eq = self.setup.v_eq
        self._hdv = self.setup.hdv.acceleration_function()
        self._cav = self.setup.cav.acceleration_function()
        self._s_hdv = self.setup.hdv_linearization.s_eq
        self._s_cav = self.setup.cav_linearization.s_eq
        self._gains = np.zeros((topology.ahead + 1, topology.behind + 1, 2 * topology.mps))
        for shape in topology.platoons:
            self._gains[shape.ahead, shape.behind, :2 * shape.size] = self.setup.gain(self.setup.plant(shape)).ravel()
        check_step(self.topology, self.setup, self.config, self._gains)
        self._compiled = self._compile_laws()
        #: The HDV law and equilibria with parameters as arguments (lambdified on first use).
        self._linearizer = VectorLinearizer(self.setup.hdv)
        #: The backend that runs: "numba" or "numpy" (``config.backend`` resolved).
        self.backend: Literal["numpy", "numba"] = "numpy" if self._compiled is None else "numba"

    def _compile_laws(self) -> tuple[Any, Any] | None:
        """The models' numba callbacks when the numba backend is chosen, else None."""
        cfg = self.config
        if cfg.backend == "numpy" or cfg.integrator != "euler" or cfg.record:
            return None
        if cfg.backend == "auto" and not _numba_importable():
            return None
        try:
            cav_law = self.setup.cav.compiled_acceleration()  # a ModelError if numba is missing
            from . import _numba
            from ._row_law import row_law

            return row_law(self.setup.hdv), _numba.callback(cav_law)
        except ModelError:
            if cfg.backend == "numba":
                raise
            return None

    # -- inputs -------------------------------------------------------------------------------
    def _decompositions(self, placements: ArrayLike | Decomposition | Sequence[Decomposition]) -> list[Decomposition]:
        if isinstance(placements, Decomposition):
            items = [placements]
        elif isinstance(placements, Sequence) and placements and all(isinstance(d, Decomposition) for d in placements):
            items = list(placements)
        else:
            array = np.asarray(placements)
            if array.ndim == 1:
                array = array[None, :]
            if array.ndim != 2 or array.shape[0] < 1:
                raise ParameterError(f"placements must have shape (B, N) or (N,); got {array.shape}")
            items = [decompose(row, self.topology) for row in array]
        for d in items:
            if d.topology != self.topology or d.n_vehicles != items[0].n_vehicles:
                raise ParameterError(
                    f"every decomposition must be of {self.topology.label} with N = {items[0].n_vehicles}; "
                    f"got {d.topology.label}, N = {d.n_vehicles}")
        return items

    def _head(self, profile: HeadProfile, times: NDArray[np.float64], *, starts: bool = True) -> NDArray[np.float64]:
        if not isinstance(profile, HeadProfile):
            raise ParameterError(f"profile must have v_eq and velocity(t); got {type(profile).__name__}")
        head = np.asarray(profile.velocity(times), dtype=float)
        if head.shape != times.shape or not np.all(np.isfinite(head)):
            raise ParameterError("profile velocity(t) must return finite values of the shape of t")
        if starts and abs(head[0] - self.v_eq) > 1e-9 * max(1.0, self.v_eq):
            raise ParameterError(f"profile must start at the equilibrium v* = {self.v_eq:g} m/s; "
                                 f"got {head[0]:g} m/s at t = 0")
        low, high = self.setup.hdv.velocity_interval
        if head.min() < 0.0 or head.max() > high:
            raise ParameterError(f"profile leaves the {self.setup.hdv.name} model's velocity domain "
                                 f"[0, {high:g}] m/s: it ranges over [{head.min():g}, {head.max():g}] m/s")
        return head

    # -- driver -------------------------------------------------------------------------------
    def run(self, placements: ArrayLike | Decomposition | Sequence[Decomposition],
            profile: HeadProfile | None = None, *,
            hdv_parameters: Mapping[str, ArrayLike] | None = None) -> SimulationResult:
        """Simulate every placement (a ``(B, N)`` boolean array, one ``(N,)`` row, or decompositions).

        ``profile`` defaults to the paper's eq. 30 at the setup's v*. ``hdv_parameters``: per-vehicle
        parameters of the HDV model, name -> array ``(N,)`` or ``(B, N)`` (vehicles 1..N; CAV entries
        ignored; see :mod:`~symplatoon.simulation.drivers`): every HDV then drives with its own
        parameters from its own equilibrium gap, the CAVs and gains stay nominal. None, or the
        nominal values at every HDV, is the homogeneous simulation, bit for bit.

        Examples
        --------
        The DeeP-LCC drivers (``s_go`` is the OVM's ``s_max``) behind the paper's perturbation:

        >>> deep = {"alpha": [0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80],
        ...         "beta": [0.60, 0.95, 0.90, 0.95, 0.75, 0.90, 0.80, 1.00],
        ...         "s_max": [38, 31, 35, 33, 37, 35, 39, 34]}
        >>> sim = Simulator(Topology.msl(3), config=SimulationConfig(duration=30.0))
        >>> cav = [0, 0, 1, 0, 0, 0, 0, 0]
        >>> mixed, nominal = sim.run(cav, hdv_parameters=deep), sim.run(cav)
        >>> round(float(mixed.sd[0]), 3), round(float(nominal.sd[0]), 3)
        (7.698, 7.646)
        """
        decompositions = self._decompositions(placements)
        if hdv_parameters is None and self.setup.drivers is not None and not self.setup.drivers.nominal:
            raise ParameterError("hdv_parameters: the setup has heterogeneous drivers, which the simulator does not "
                                 "draw by itself; pass hdv_parameters (e.g. draw_hdv_parameters(setup.drivers, N, "
                                 "seed, n_runs))")
        drivers = hdv_drivers(self.setup, hdv_parameters, decompositions, self._linearizer)
        profile = PaperPerturbation(v_eq=self.v_eq) if profile is None else profile
        cfg = self.config
        times = cfg.times
        head = self._head(profile, times)
        half = self._head(profile, times[:-1] + 0.5 * cfg.dt, starts=False) if cfg.integrator == "rk4" else head
        n = decompositions[0].n_vehicles
        total = len(decompositions)
        out = _Outputs(total, n, cfg)
        laws = self._compiled if drivers is None else self._compiled_with(drivers)
        if laws is not None:
            self._run_numba(laws, decompositions, head, out, drivers)
            return out.result(self, decompositions)
        per_block = max(1, cfg.block_elements // n)
        chunks = [np.arange(start, min(start + per_block, total)) for start in range(0, total, per_block)]
        kernel = NumpyKernel(cfg, self._taps, self._depth, self._hdv, self._cav, self._layout, self.v_eq)

        def work(rows: NDArray[np.intp]) -> None:
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # non-finite states are reported
                kernel.run_block(rows, [decompositions[i] for i in rows], head, half, out, drivers)

        if cfg.threads > 1 and len(chunks) > 1:
            with ThreadPoolExecutor(max_workers=min(cfg.threads, len(chunks))) as pool:
                list(pool.map(work, chunks))
        else:
            for rows in chunks:
                work(rows)
        return out.result(self, decompositions)

    def _compiled_with(self, drivers: HdvDrivers) -> tuple[Any, Any] | None:
        """The numba laws with the drivers' parameters as row arrays (None: run numpy)."""
        if self._compiled is None:
            return None
        from ._row_law import row_law

        try:
            return row_law(self.setup.hdv, drivers.names), self._compiled[1]
        except ModelError:
            if self.config.backend == "numba":
                raise
            return None

    def _run_numba(self, laws: tuple[Any, Any], decompositions: list[Decomposition], head: NDArray[np.float64],
                   out: _Outputs, drivers: HdvDrivers | None) -> None:
        from . import _numba

        cfg = self.config
        rows = np.arange(len(decompositions))
        layout = self._layout(decompositions, rows, drivers)
        n = layout.n_vehicles
        theta = None if drivers is None else drivers.values.reshape(rows.size, len(drivers.names) * n)
        delays = None
        if self._taps is not None:
            taps = [self._taps[0][name] for name in ("hdv", "cav", "actuation")]
            delays = ([t.back for t in taps], [t.fraction for t in taps], self._depth)
        acc, status, vehicle, step = _numba.run_euler(*laws, row_tables(layout), layout.additive, head, cfg.dt,
                                                      cfg.acceleration_bounds, self.v_eq, cfg.threads, delays, theta)
        stopped = step >= 0
        out.status[:] = status
        out.stop_vehicle[stopped] = vehicle[stopped]
        out.stop_time[stopped] = step[stopped] * cfg.dt
        for name, value in acc.finalize().items():
            out.metrics[name][:] = value

    def _layout(self, decompositions: list[Decomposition], rows: NDArray[np.intp],
                drivers: HdvDrivers | None) -> BatchLayout:
        s_hdv = self._s_hdv if drivers is None else drivers.s_eq[rows]
        return build_layout(decompositions, self._gains, s_hdv, self._s_cav, self.v_eq)


def simulate(topology: Topology, p: float, *, seed: int | np.random.Generator, n_runs: int = 1,
             n_vehicles: int = 100, setup: TrafficSetup | None = None, config: SimulationConfig | None = None,
             profile: HeadProfile | None = None, method: Literal["count", "bernoulli"] = "count",
             hdv_parameters: Mapping[str, ArrayLike] | None = None) -> SimulationResult:
    """Random placements at penetration ``p`` (see :func:`~symplatoon.traffic.composition.random_placement`), simulated.

    ``hdv_parameters``: per-vehicle HDV parameters (see :meth:`Simulator.run`), e.g.
    :func:`~symplatoon.simulation.drivers.draw_hdv_parameters` of a population with the same seed.

    Examples
    --------
    >>> result = simulate(Topology.mpf(4), 0.3, seed=0, n_vehicles=30, config=SimulationConfig(duration=40.0))
    >>> result.summary()["collision"], result.n_runs
    (False, 1)
    """
    placements = random_placement(n_vehicles, p, seed=seed, n_runs=n_runs, method=method)
    return Simulator(topology, setup, config).run(placements, profile, hdv_parameters=hdv_parameters)
