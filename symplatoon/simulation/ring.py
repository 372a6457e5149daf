"""The nonlinear ring road: N vehicles on a closed loop of length L, HDVs and CAVs, both backends.

The road is a :class:`~symplatoon.ring.plant.RingRoad` (N, L or the equilibrium, the CAV positions,
every vehicle's driver, the vehicle length, the CAV law); vehicle ``i`` follows vehicle ``i - 1``
and vehicle 0 follows vehicle ``N - 1``. The simulator is the straight road's
(:mod:`~symplatoon.simulation.engine`) on a periodic boundary: the same
:class:`~symplatoon.simulation.config.SimulationConfig` (step, duration, integrator, acceleration
bounds, recording, backend, delay sampling), the same laws (the models' vectorized numpy
functions and the numba row laws of :mod:`~symplatoon.simulation._row_law`, per-vehicle
parameters included), the same delay taps and history (:mod:`~symplatoon.simulation._history`),
the same status codes.

**Geometry.** Positions are kept unwrapped (``y_0 = 0`` at t = 0, vehicle ``i`` at
``y_{i-1} - s_i - ell``), so a gap is a difference, ``s_i = y_{i-1} - y_i - ell``, and vehicle 0's
leader is vehicle ``N - 1`` one lap ahead: ``s_0 = y_{N-1} + L - y_0 - ell``. The gaps sum to
``L - N ell`` at every step. Recorded positions are ``y mod L``, the position on the circle.

**Start.** The equilibrium (every vehicle at v*, vehicle ``i`` at its gap ``s*_i``) plus a general
deviation ``initial_state = [s~_0, v~_0, s~_1, ...]`` (the plant's state; its gap deviations must
sum to 0, the ring's length being fixed) plus ``initial_perturbation`` m/s on vehicle 0's velocity.
Several of them (arrays with a leading batch axis) run as one batch.

**Laws.** Every vehicle drives by its driver's car-following law (the HDVs, and the CAVs before
their controller's activation time ``t_on``: humans first, the experiment of Stern et al. 2018);
an active CAV follows the controller of :mod:`~symplatoon.simulation.ring_controllers`. Every
acceleration is clipped to ``acceleration_bounds`` and velocities are kept ``>= 0``. The HDV
reaction delay ``delays.hdv`` acts as on the straight road: a driver's law reads its gap, its
velocity and its leader's velocity ``tau`` seconds old (under ``"add"`` the CAV's HDV part too);
the controllers read current states (``delays.cav`` and ``delays.actuation`` are not modelled on
the ring and refused).

**Integrators.** Semi-implicit Euler (default; ``v+ = v + dt a``, then ``y+ = y + dt v+``) or RK4
(numpy backend; the velocity-command controllers are sampled at ``t_k`` and held over the step).

**Refused settings** (``ParameterError`` when the simulator is built): a ``dt`` beyond the
integrator's stable step for the linearized ring (the human ring, and the closed loop of a gain
controller, each when its spectrum without the conserved mode is stable; see
:mod:`~symplatoon.simulation._step`), a delay or an activation time not shorter than the run, a
``config.vehicle_length`` other than the road's.

**Safety.** A gap ``<= 0`` (collision) or a non-finite state stops that run; its status, the
vehicle and the time are reported, and its metrics cover the samples up to the stop.

**Backends.** numpy (:mod:`~symplatoon.simulation._ring_numpy`) is the reference; ``"numba"``
(:mod:`~symplatoon.simulation._ring_numba`, Euler without recorded trajectories) runs the same
steps in one jitted loop and agrees with it to rounding; ``"auto"`` takes numba when it can, as
on the straight road.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, ParameterError
from ..ring.plant import RingRoad
from ..traffic.delays import Delays
from ._history import delay_taps
from ._ring_numpy import RingGeometry, RingKernel, RingOutputs
from .config import SimulationConfig, check_delays
from .ring_controllers import (
    GAIN,
    EncodedController,
    FollowerStopper,
    PISaturation,
    RingController,
    RingGainController,
)
from .ring_results import RingSimulationResult

__all__ = ["RingSimulator", "simulate_ring"]

_CONTROLLERS = (RingGainController, FollowerStopper, PISaturation)


def _numba_importable() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def check_ring_step(road: RingRoad, config: SimulationConfig, encoded: EncodedController) -> None:
    """Refuse a ``dt`` beyond the integrator's stable step for the linearized ring (module docs).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.simulation.ring_controllers import EncodedController
    >>> road = RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0)            # stable: alpha 0.6, beta 0.9
    >>> check_ring_step(road, SimulationConfig(dt=0.1), EncodedController.none(8))  # fine
    >>> check_ring_step(road, SimulationConfig(dt=2.0), EncodedController.none(8))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: dt must be <= 0.618 s, the largest step at which the euler integrator is stable ...
    """
    from ..linear.state_space import spectral_abscissa
    from ._step import tightest_step

    human = road if not road.cav_positions or road.cav_law == "add" else _human_ring(road)
    reduced = road.plant.reduced()
    blocks = []
    if encoded.code != GAIN or encoded.on_step > 0:
        blocks.append(("ring with every vehicle driven by its driver", human.plant.A))
    if encoded.code == GAIN:
        blocks.append(("ring under the gain controller", road.plant.closed_loop_matrix(encoded.K)))
    tightest = tightest_step([(what, A, spectral_abscissa(reduced.E @ A @ reduced.T)) for what, A in blocks],
                             config.integrator, config.dt)
    if tightest is not None:
        limit, what = tightest
        raise ParameterError(
            f"dt must be <= {limit:.3g} s, the largest step at which the {config.integrator} integrator is stable for "
            f"the linearized {what} at v* = {road.equilibrium.v_eq:g} m/s; got dt = {config.dt:g} s (a collision or "
            "blow-up there would be an artifact of the step)")


def _human_ring(road: RingRoad) -> RingRoad:
    """The same ring with the CAVs' rows of their drivers (the ``"add"`` plant, before any control)."""
    import dataclasses

    return dataclasses.replace(road, cav_law="add")


class RingSimulator:
    """Simulate one ring road under one CAV controller, for any batch of initial states.

    Parameters
    ----------
    road : RingRoad
    controller : RingGainController, FollowerStopper or PISaturation, optional
        Drives every CAV from its ``t_on`` on (None: the CAVs drive as their drivers throughout).
    config : SimulationConfig, optional
        Its ``vehicle_length`` must be the road's.
    delays : Delays, optional
        Only ``hdv`` (the human reaction time) applies on the ring.

    Examples
    --------
    Flow's ring: 22 IDM drivers on 230 m, linearly unstable (abscissa +0.0235 1/s); a 1 m/s kick grows
    into stop-and-go waves, which a FollowerStopper switched on at 300 s, aiming below v*, dissipates:

    >>> from symplatoon.models import idm
    >>> road = RingRoad(22, (0,), hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> sim = RingSimulator(road, FollowerStopper(desired_velocity=3.0, t_on=300.0),
    ...                     SimulationConfig(duration=600.0))
    >>> result = sim.run(initial_perturbation=1.0)
    >>> sd = result.sd[0]
    >>> bool(sd[3000] > 2.0), bool(sd[-1] < 1e-6), result.status.tolist()   # SD at 300 s and at 600 s
    (True, True, [0])
    """

    def __init__(self, road: RingRoad, controller: RingController | None = None,
                 config: SimulationConfig | None = None, *, delays: Delays | None = None) -> None:
        if not isinstance(road, RingRoad):
            raise ParameterError(f"road must be a RingRoad; got {type(road).__name__}")
        self.road = road
        self.config = SimulationConfig(vehicle_length=road.vehicle_length) if config is None else config
        if not isinstance(self.config, SimulationConfig):
            raise ParameterError(f"config must be a SimulationConfig; got {type(self.config).__name__}")
        if self.config.vehicle_length != road.vehicle_length:
            raise ParameterError(f"config.vehicle_length = {self.config.vehicle_length:g} m differs from the road's "
                                 f"vehicle_length = {road.vehicle_length:g} m; the ring's geometry is the road's: pass "
                                 f"SimulationConfig(vehicle_length={road.vehicle_length:g}, ...)")
        self.delays = Delays() if delays is None else delays
        if not isinstance(self.delays, Delays):
            raise ParameterError(f"delays must be a Delays; got {type(self.delays).__name__}")
        if self.delays.cav or self.delays.actuation:
            raise ParameterError(f"the ring models the human reaction time only: delays.cav and delays.actuation must "
                                 f"be 0; got cav = {self.delays.cav:g} s, actuation = {self.delays.actuation:g} s (the "
                                 "ring's controllers act on current states)")
        check_delays(self.delays, self.config.duration)
        if controller is not None and not isinstance(controller, _CONTROLLERS):
            raise ParameterError("controller must be a RingGainController, FollowerStopper or PISaturation (or None); "
                                 f"got {type(controller).__name__}")
        self.controller = controller
        eq = road.equilibrium  # an EquilibriumError now, not mid-way
        self._encoded = EncodedController.none(road.n_vehicles) if controller is None else \
            controller.encode(road, self.config.dt)
        if controller is not None and controller.t_on >= self.config.duration:
            raise ParameterError(f"the controller's t_on must be shorter than the run's duration = "
                                 f"{self.config.duration:g} s; got {controller.t_on:g} s: it would never act")
        cavs = np.asarray(road.cav_positions, dtype=np.intp)
        self.geometry = RingGeometry(road.n_vehicles, float(eq.length), float(road.vehicle_length), cavs,
                                     (cavs - 1) % road.n_vehicles)
        check_ring_step(road, self.config, self._encoded)
        cfg = self.config
        self._taps = delay_taps(self.delays, cfg.dt, cfg.integrator, cfg.delay_sampling)
        self._depth = 0 if self._taps is None else 2 + max(t.back for taps in self._taps for t in taps.values())
        self._names = tuple(road.hdv_parameters)
        self._compiled = self._compile_law()
        #: The backend that runs: "numba" or "numpy" (``config.backend`` resolved).
        self.backend: Literal["numpy", "numba"] = "numpy" if self._compiled is None else "numba"

    def _compile_law(self) -> Any:
        """The drivers' numba row law when the numba backend is chosen, else None."""
        cfg = self.config
        if cfg.backend == "numpy" or cfg.integrator != "euler" or cfg.record:
            return None
        if cfg.backend == "auto" and not _numba_importable():
            return None
        try:
            from . import _ring_numba  # noqa: F401  (numba itself: a ModelError below if it is missing)
            from ._row_law import row_law

            return row_law(self.road.hdv, self._names)
        except (ModelError, ImportError) as exc:
            if cfg.backend == "numba":
                raise ModelError(f"the numba backend cannot run this ring: {exc}") from None
            return None

    def _numpy_law(self) -> Callable[[Any, Any, Any], Any]:
        """Every vehicle's driver law over ``(b, N)`` arrays (per-vehicle parameters as row arrays)."""
        road = self.road
        if not self._names:
            return road.hdv.acceleration_function()
        from ..models.vectorized import VectorLinearizer

        linearizer = VectorLinearizer(road.hdv)
        f = linearizer.acceleration
        theta = [np.asarray(road.hdv_parameters[name], dtype=float) if name in self._names else road.hdv.values[name]
                 for name in linearizer.names]
        return lambda s, ds, v: f(s, ds, v, *theta)

    def _theta(self, rows: int) -> NDArray[np.float64]:
        """The row law's per-vehicle parameters ``(B, P N)`` (parameter ``p`` of vehicle ``i`` at ``p N + i``)."""
        if not self._names:
            return np.zeros((rows, 1))
        flat = np.concatenate([np.asarray(self.road.hdv_parameters[name], dtype=float) for name in self._names])
        return np.ascontiguousarray(np.broadcast_to(flat, (rows, flat.size)))

    # -- inputs -------------------------------------------------------------------------------
    def initial_conditions(self, initial_perturbation: ArrayLike = 0.0,
                           initial_state: ArrayLike | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unwrapped positions and velocities ``(B, N)`` of the start (module docs), checked.

        Examples
        --------
        >>> sim = RingSimulator(RingRoad(3, length=45.0))                      # gaps of 10 m
        >>> y, v = sim.initial_conditions([0.0, 2.0])
        >>> y.tolist(), (v - v[0, 1]).tolist()
        ([[0.0, -15.0, -30.0], [0.0, -15.0, -30.0]], [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
        >>> sim.initial_conditions(initial_state=[1.0, 0, 0, 0, 0, 0])
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: initial_state: the gap deviations must sum to 0 (the ring's length is fixed); got a sum of 1 m in run 0
        """
        n = self.road.n_vehicles
        eq = self.road.equilibrium
        try:
            dv = np.asarray(initial_perturbation, dtype=float)
            x0 = np.zeros(2 * n) if initial_state is None else np.asarray(initial_state, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError("initial_perturbation and initial_state must be numbers") from None
        if dv.ndim > 1 or x0.ndim not in (1, 2) or x0.shape[-1] != 2 * n:
            raise ParameterError(f"initial_perturbation must be a number or shape (B,), initial_state shape (2N,) = "
                                 f"({2 * n},) or (B, 2N); got {dv.shape} and {x0.shape}")
        dv, x0 = np.atleast_1d(dv), np.atleast_2d(x0)
        try:
            rows = np.broadcast_shapes(dv.shape, x0.shape[:1])[0]
        except ValueError:
            raise ParameterError(f"initial_perturbation of {dv.size} runs and initial_state of {x0.shape[0]} runs do "
                                 "not broadcast") from None
        dv, x0 = np.broadcast_to(dv, (rows,)), np.broadcast_to(x0, (rows, 2 * n))
        if not (np.all(np.isfinite(dv)) and np.all(np.isfinite(x0))):
            raise ParameterError("initial_perturbation and initial_state must be finite")
        total = x0[:, 0::2].sum(axis=1)
        tolerance = 1e-9 * max(1.0, float(eq.length))
        if np.any(np.abs(total) > tolerance):
            b = int(np.argmax(np.abs(total) > tolerance))
            raise ParameterError(f"initial_state: the gap deviations must sum to 0 (the ring's length is fixed); got "
                                 f"a sum of {total[b]:g} m in run {b}")
        s = np.asarray(eq.spacings) + x0[:, 0::2]
        v = eq.v_eq + x0[:, 1::2]
        v[:, 0] += dv
        if np.any(s <= 0.0):
            b, i = (int(z) for z in np.argwhere(s <= 0.0)[0])
            raise ParameterError(f"initial gap of vehicle {i} in run {b} must be > 0; got {s[b, i]:g} m")
        if np.any(v < 0.0):
            b, i = (int(z) for z in np.argwhere(v < 0.0)[0])
            raise ParameterError(f"initial velocity of vehicle {i} in run {b} must be >= 0; got {v[b, i]:g} m/s")
        y = np.zeros((rows, n))
        y[:, 1:] = -np.cumsum(s[:, 1:] + self.road.vehicle_length, axis=1)
        return y, v

    # -- driver -------------------------------------------------------------------------------
    def run(self, initial_perturbation: ArrayLike = 0.0, *,
            initial_state: ArrayLike | None = None) -> RingSimulationResult:
        """Simulate from the equilibrium plus ``initial_state`` plus ``initial_perturbation`` on vehicle 0 (module docs).

        Examples
        --------
        Two runs at once, kicks of 0.5 and 1 m/s on a stable OVM ring:

        >>> from symplatoon.models import ovm
        >>> sim = RingSimulator(RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0), config=SimulationConfig(duration=30.0))
        >>> result = sim.run([0.5, 1.0])
        >>> result.n_runs, bool(result.sd[1, 0] > result.sd[0, 0]), result.status.tolist()
        (2, True, [0, 0])
        """
        y0, v0 = self.initial_conditions(initial_perturbation, initial_state)
        cfg = self.config
        total, n = y0.shape
        out = RingOutputs(total, n, cfg)
        if self._compiled is not None:
            self._run_numba(y0, v0, out)
        else:
            kernel = RingKernel(cfg, self.geometry, self._encoded, self._numpy_law(), self._taps, self._depth)
            per_block = max(1, cfg.block_elements // n)
            chunks = [np.arange(start, min(start + per_block, total)) for start in range(0, total, per_block)]

            def work(rows: NDArray[np.intp]) -> None:
                with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # non-finite states are reported
                    kernel.run_block(rows, y0[rows], v0[rows], out)

            if cfg.threads > 1 and len(chunks) > 1:
                with ThreadPoolExecutor(max_workers=min(cfg.threads, len(chunks))) as pool:
                    list(pool.map(work, chunks))
            else:
                for rows in chunks:
                    work(rows)
        acc = out.acc
        return RingSimulationResult(
            road=self.road, controller=self.controller, config=cfg, delays=self.delays, backend=self.backend,
            sd=acc.sd, mean_velocity=acc.mean_velocity, min_gap=acc.min_gap, energy_per_km=acc.energy_per_km(),
            status=out.status, stop_vehicle=out.stop_vehicle, stop_time=out.stop_time,
            final_positions=out.final_positions, final_velocities=out.final_velocities,
            t=out.t, x=out.x, s=out.s, v=out.v)

    def _run_numba(self, y0: NDArray[np.float64], v0: NDArray[np.float64], out: RingOutputs) -> None:
        from . import _ring_numba

        cfg = self.config
        delay = None
        if self._taps is not None:
            tap = self._taps[0]["hdv"]
            delay = (tap.back, tap.fraction, self._depth)
        _ring_numba.run_ring(self._compiled, self._theta(y0.shape[0]), self.geometry, self._encoded, y0, v0, cfg,
                             delay, out)


def simulate_ring(road: RingRoad, controller: RingController | None = None, *, initial_perturbation: ArrayLike = 0.0,
                  initial_state: ArrayLike | None = None, config: SimulationConfig | None = None,
                  delays: Delays | None = None) -> RingSimulationResult:
    """One call: :class:`RingSimulator` ``(road, controller, config, delays=delays).run(...)``.

    Examples
    --------
    Sugiyama's experiment on Flow's ring: without control a 1 m/s kick grows into stop-and-go waves:

    >>> from symplatoon.models import idm
    >>> road = RingRoad(22, hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> result = simulate_ring(road, initial_perturbation=1.0, config=SimulationConfig(duration=400.0))
    >>> round(float(result.sd[0, 0]), 3), bool(result.sd[0, -1] > 2.0), bool(result.min_gap[0] > 0)
    (0.208, True, True)
    """
    return RingSimulator(road, controller, config, delays=delays).run(initial_perturbation,
                                                                      initial_state=initial_state)
