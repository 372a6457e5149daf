"""The batched nonlinear mixed-traffic simulator.

Vehicles ``0..N`` drive on one lane; vehicle 0 follows a prescribed velocity profile
(:mod:`~symplatoon.simulation.scenarios`). Every follower's law comes from the decomposition of
its realisation (:func:`symplatoon.traffic.composition.decompose`, the topology's rule):

- HDVs: the HDV ``CarFollowingModel``, evaluated by ``model.acceleration_function()`` (the
  vectorised callable generated from the model's sympy expression);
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
(:mod:`symplatoon.delays`): an HDV's law reads its own gap and velocity and its predecessor's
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
:mod:`~symplatoon.simulation._step`): a collision there would be an artefact of the step. It
also refuses a delay at least as long as the run (``duration``): the laws it delays would
read the equilibrium history throughout, so those vehicles would never react.

**Batches.** ``B`` realisations advance together as ``(B, N)`` arrays, in blocks of about
``block_elements`` vehicles (cache-sized) that may run on several threads; the metrics are
accumulated while stepping, full trajectories are kept only when ``record=True``.

**Safety.** A gap ``<= 0`` (collision) or a non-finite gap or velocity stops that
realisation; its status, vehicle and time are reported and its metrics cover the samples
up to the stop.

**Backends.** The numpy code here is the reference. ``SimulationConfig(backend=...)``
``"numba"`` runs the semi-implicit Euler scheme (without recorded trajectories) through one
fused, jitted loop (:mod:`symplatoon.simulation._numba`) whose laws are compiled from the
models' sympy expressions (the HDV law over whole rows, vectorised, with its own ``cos`` /
``sin`` kernels: :mod:`symplatoon.simulation._row_law`); it agrees with numpy to rounding
(metrics to ~1e-12 relative, the same stops), not bit for bit. ``"auto"`` (default) takes numba when
it is installed, the scheme is Euler, nothing is recorded and both models compile; else numpy.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, json_number, real
from ..errors import ModelError, ParameterError
from ..traffic.composition import Decomposition, decompose, random_placement
from ..setup import TrafficSetup
from ..traffic.delays import Delays
from ..traffic.topology import Topology
from ._history import DelayHistory, Tap, delay_taps
from ._layout import BatchLayout, build_layout, initial_positions, row_tables
from ..models.drivers import VectorLinearizer
from .drivers import HdvDrivers, hdv_drivers
from .metrics import METRIC_NAMES, MetricAccumulator
from .scenarios import HeadProfile, PaperPerturbation

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import pandas

__all__ = ["SimulationConfig", "SimulationResult", "Simulator", "check_delays", "check_step", "simulate", "Status"]


class Status:
    """Codes of :attr:`SimulationResult.status`.

    Examples
    --------
    >>> Status.OK, Status.COLLISION, Status.NON_FINITE
    (0, 1, 2)

    Five HDVs behind a head that brakes at 6 m/s^2 (they can brake at 2 m/s^2 only): the
    first follower hits the head, which stops the run:

    >>> from symplatoon.simulation import EmergencyBraking
    >>> result = simulate(Topology.cacc(), 0.0, seed=0, n_vehicles=5, profile=EmergencyBraking(),
    ...                   config=SimulationConfig(duration=30.0))
    >>> bool(result.status[0] == Status.COLLISION), int(result.stop_vehicle[0]), round(float(result.stop_time[0]), 1)
    (True, 1, 12.8)
    >>> result.summary()["status"]
    'collision'
    """

    OK = 0
    COLLISION = 1  #: a gap <= 0
    NON_FINITE = 2  #: a gap or velocity became NaN or infinite


@dataclass(frozen=True)
class SimulationConfig:
    """Numerical and physical settings (defaults: the paper's Sec. IV-A).

    Parameters
    ----------
    duration : float
        T, s; the number of steps is ``round(T / dt)``.
    dt : float
        Time step, s.
    vehicle_length : float
        m (gaps are bumper to bumper).
    acceleration_bounds : (float, float)
        Clip of every follower's acceleration, m/s^2.
    integrator : {"euler", "rk4"}
        Semi-implicit Euler (default) or classical RK4.
    record : bool
        Keep full trajectories ``x``, ``v`` (samples, B, N + 1).
    record_every : int
        Keep every k-th sample when recording.
    threads : int
        Threads over blocks of realisations (numpy releases the GIL).
    block_elements : int
        Target vehicles per block (realisations per block = ``max(1, block_elements // N)``).
    backend : {"auto", "numpy", "numba"}
        ``"numba"``: the fused jitted loop (needs numba, ``integrator="euler"``,
        ``record=False``; ``threads`` caps its threads); ``"numpy"``: the reference engine;
        ``"auto"``: numba when it is installed, these hold and the models compile, else numpy.
    delay_sampling : {"interpolate", "exact"}
        How the setup's delays read the history: ``"interpolate"`` (default) reads a delay that
        is a multiple of ``dt`` exactly and interpolates any other linearly between samples;
        ``"exact"`` refuses (a ``ParameterError`` when the simulator is built) a delay that
        ``dt`` does not divide, and RK4 with positive delays (its half-step stages fall between
        samples). The default accepts every delay, and is exact whenever exactness is possible.

    Examples
    --------
    >>> SimulationConfig().n_steps
    1500
    """

    duration: float = 150.0
    dt: float = 0.1
    vehicle_length: float = 5.0
    acceleration_bounds: tuple[float, float] = (-2.0, 2.0)
    integrator: Literal["euler", "rk4"] = "euler"
    record: bool = False
    record_every: int = 1
    threads: int = 1
    block_elements: int = 20000
    backend: Literal["auto", "numpy", "numba"] = "auto"
    delay_sampling: Literal["interpolate", "exact"] = "interpolate"

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", real("dt", self.dt, low=0.0, low_open=True))
        object.__setattr__(self, "duration", real("duration", self.duration, low=self.dt))
        object.__setattr__(self, "vehicle_length", real("vehicle_length", self.vehicle_length, low=0.0))
        bounds = tuple(self.acceleration_bounds)
        if len(bounds) != 2:
            raise ParameterError(f"acceleration_bounds must be (low, high); got {self.acceleration_bounds!r}")
        low = real("acceleration_bounds[0]", bounds[0], high=0.0, high_open=True)
        high = real("acceleration_bounds[1]", bounds[1], low=0.0, low_open=True)
        object.__setattr__(self, "acceleration_bounds", (low, high))
        if self.integrator not in ("euler", "rk4"):
            raise ParameterError(f"integrator must be 'euler' or 'rk4'; got {self.integrator!r}")
        if not isinstance(self.record, bool):
            raise ParameterError(f"record must be a bool; got {self.record!r}")
        object.__setattr__(self, "record_every", integer("record_every", self.record_every, low=1))
        object.__setattr__(self, "threads", integer("threads", self.threads, low=1))
        object.__setattr__(self, "block_elements", integer("block_elements", self.block_elements, low=1))
        if self.backend not in ("auto", "numpy", "numba"):
            raise ParameterError(f"backend must be 'auto', 'numpy' or 'numba'; got {self.backend!r}")
        if self.backend == "numba" and (self.integrator != "euler" or self.record):
            raise ParameterError("backend 'numba' runs integrator='euler' with record=False; got "
                                 f"integrator={self.integrator!r}, record={self.record!r} (use 'numpy' or 'auto')")
        if self.delay_sampling not in ("interpolate", "exact"):
            raise ParameterError(f"delay_sampling must be 'interpolate' or 'exact'; got {self.delay_sampling!r}")

    @property
    def n_steps(self) -> int:
        """K, the number of steps (samples are ``0..K``)."""
        return int(round(self.duration / self.dt))

    @property
    def times(self) -> NDArray[np.float64]:
        """Sample times ``k dt``, ``k = 0..K``."""
        return np.arange(self.n_steps + 1) * self.dt


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Metrics of ``B`` realisations (and trajectories when recorded).

    Attributes
    ----------
    sd, mad, sd_normalized, mad_normalized, amplification, min_gap, min_time_headway : ndarray (B,)
        See :mod:`~symplatoon.simulation.metrics`.
    peak_deviation : ndarray (B, N + 1)
        ``max_t |v_i - v*|``, head in column 0.
    status : ndarray of int8 (B,)
        :class:`Status` code.
    stop_vehicle : ndarray of int (B,)
        Vehicle whose gap or state failed (-1 when none).
    stop_time : ndarray (B,)
        Time of the failure, s (NaN when none).
    t : ndarray (samples,) or None
    x, v : ndarray (samples, B, N + 1) or None
        Front-bumper positions (head at 0 m at t = 0) and velocities, NaN after a stop.

    Examples
    --------
    Two placements of 20 vehicles under the paper's perturbation (eq. 30, a 3 m/s dip):

    >>> import numpy as np
    >>> result = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=20, n_runs=2, config=SimulationConfig(duration=30.0))
    >>> result.n_runs, result.sd.shape, result.peak_deviation.shape, result.failed.tolist()
    (2, (2,), (2, 21), [False, False])
    >>> np.round(result.peak_deviation[:, 0], 3).tolist()  # the head's dip
    [3.0, 3.0]
    >>> result.x is None  # only the metrics, unless SimulationConfig(record=True)
    True
    >>> row = result.summary(0)
    >>> row["status"], row["cavs"], round(row["min_gap"], 2)
    ('ok', 4, 14.3)
    """

    topology: Topology
    v_eq: float
    config: SimulationConfig
    decompositions: tuple[Decomposition, ...] = field(repr=False)
    sd: NDArray[np.float64] = field(repr=False)
    mad: NDArray[np.float64] = field(repr=False)
    sd_normalized: NDArray[np.float64] = field(repr=False)
    mad_normalized: NDArray[np.float64] = field(repr=False)
    amplification: NDArray[np.float64] = field(repr=False)
    min_gap: NDArray[np.float64] = field(repr=False)
    min_time_headway: NDArray[np.float64] = field(repr=False)
    peak_deviation: NDArray[np.float64] = field(repr=False)
    status: NDArray[np.int8] = field(repr=False)
    stop_vehicle: NDArray[np.int64] = field(repr=False)
    stop_time: NDArray[np.float64] = field(repr=False)
    t: NDArray[np.float64] | None = field(default=None, repr=False)
    x: NDArray[np.float64] | None = field(default=None, repr=False)
    v: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def n_runs(self) -> int:
        """B."""
        return int(self.sd.size)

    @property
    def collision(self) -> NDArray[np.bool_]:
        """Realisations stopped by a collision."""
        return self.status == Status.COLLISION

    @property
    def failed(self) -> NDArray[np.bool_]:
        """Realisations stopped early (collision or non-finite state)."""
        return self.status != Status.OK

    def summary(self, index: int = 0) -> dict[str, Any]:
        """JSON-ready scalars of one realisation (NaN and inf become None)."""
        index = integer("index", index, low=0)
        if index >= self.n_runs:
            raise ParameterError(f"index must be < {self.n_runs}; got {index}")
        row: dict[str, Any] = {**self.topology.to_dict(), "cavs": int(self.decompositions[index].cav.sum())}
        for name in METRIC_NAMES:
            row[name] = json_number(getattr(self, name)[index])
        row["collision"] = bool(self.collision[index])
        row["status"] = ("ok", "collision", "non-finite")[int(self.status[index])]
        row["stop_vehicle"] = None if self.stop_vehicle[index] < 0 else int(self.stop_vehicle[index])
        row["stop_time"] = json_number(self.stop_time[index])
        return row

    def to_frame(self) -> pandas.DataFrame:
        """One row per realisation."""
        import pandas

        return pandas.DataFrame([self.summary(i) for i in range(self.n_runs)])

    def plot(self, index: int = 0, ax: matplotlib.axes.Axes | None = None, **kwargs: Any) -> matplotlib.axes.Axes:
        """Velocity over time and vehicle index (needs ``record=True``)."""
        from .plots import plot_velocity_field

        return plot_velocity_field(self, index=index, ax=ax, **kwargs)


def _numba_importable() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def _flat_state(s: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gaps ``(B, N)`` and velocities ``(B, N + 1)`` as one vector, laid out as :attr:`_Block.state`."""
    return np.concatenate([s.reshape(-1), v.reshape(-1)])


class _Block:
    """The mutable working state of one block (private to :meth:`Simulator.run`)."""

    def __init__(self, rows: NDArray[np.intp], decompositions: list[Decomposition], layout: BatchLayout,
                 v_eq: float, length: float, hdv_law: Any, drivers: HdvDrivers | None) -> None:
        self.rows = rows
        self.decompositions = decompositions
        self.layout = layout
        self.hdv_law = hdv_law  # f(s, ds, v) of the block's HDVs, with their own parameters
        self.drivers = drivers
        b, n = layout.n_rows, layout.n_vehicles
        self.state = np.empty(b * n + b * (n + 1))
        self.ds = np.empty((b, n))
        self.acc = MetricAccumulator(b, n, v_eq)
        self.length = length
        self.v[:] = v_eq
        self.y = initial_positions(layout)  # y_i = x_i + i L, so y_{i-1} - y_i is the gap
        self.history: DelayHistory | None = None  # created at sample 0 when the setup has delays

    @property
    def s(self) -> NDArray[np.float64]:
        b, n = self.layout.n_rows, self.layout.n_vehicles
        return self.state[:b * n].reshape(b, n)

    @property
    def v(self) -> NDArray[np.float64]:
        b, n = self.layout.n_rows, self.layout.n_vehicles
        return self.state[b * n:].reshape(b, n + 1)

    def positions(self) -> NDArray[np.float64]:
        return self.y - self.length * np.arange(self.layout.n_vehicles + 1)


def check_delays(delays: Delays, duration: float) -> None:
    """Refuse a delay at least as long as the run: the vehicles it delays would never react within it.

    Before t = 0 the history is the equilibrium, so a law delayed by ``tau >= duration``
    reads the equilibrium at every step: its vehicles drive on at v* whatever happens, and
    the metrics (SD ~ 1e-12, status ok) describe a run in which nobody reacted.

    Examples
    --------
    >>> from symplatoon.traffic.delays import Delays
    >>> check_delays(Delays(hdv=30.0), duration=20.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: setup.delays.hdv must be shorter than the run's duration = 20 s; got 30 s: ...
    """
    for name, what in (("hdv", "the HDVs (and the HDV part of an additive platoon CAV)"),
                       ("cav", "the independent CAVs and the platoon CAVs' feedback on the other members"),
                       ("actuation", "the platoon CAVs' feedback on their own states")):
        delay = getattr(delays, name)
        if delay >= duration:
            raise ParameterError(
                f"setup.delays.{name} must be shorter than the run's duration = {duration:g} s; got {delay:g} s: "
                f"{what} would never react within the run")


def check_step(topology: Topology, setup: TrafficSetup, config: SimulationConfig,
               gains: NDArray[np.float64] | None = None) -> None:
    """Refuse a ``dt`` beyond the integrator's stable step for the linearized dynamics (:mod:`._step`).

    The sub-systems checked are the independent HDV and CAV and, for every platoon shape, the
    CAV with the HDVs behind it under its gain (the HDVs ahead of it are independent-HDV
    blocks), each only when its delay-free continuous dynamics are asymptotically stable; the
    nominal models at v* (per-vehicle HDV parameters are not checked). ``gains`` is the
    simulator's table ``[ahead, behind, :2 size]`` of platoon gains (designed here when None).

    Examples
    --------
    >>> check_step(Topology.msl(4), TrafficSetup(), SimulationConfig(dt=5.0))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: dt must be <= 0.7... s, the largest step at which the euler integrator is ...
    """
    from ..linear.state_space import spectral_abscissa
    from ..traffic.responses import car_following_state_space
    from ._step import largest_stable_step

    blocks = [(f"independent {setup.hdv.name} HDV", car_following_state_space(setup.hdv_linearization).A),
              (f"independent {setup.cav.name} CAV", car_following_state_space(setup.cav_linearization).A)]
    for shape in topology.platoons:
        plant = setup.plant(shape)
        gain = setup.gain(plant) if gains is None else gains[shape.ahead, shape.behind, :2 * shape.size]
        A = plant.closed_loop_matrix(gain)
        blocks.append((f"platoon {shape} (its CAV and the HDVs behind it, under its gain)",
                       A[2 * shape.ahead:, 2 * shape.ahead:]))
    limits = []
    for what, A in blocks:
        if spectral_abscissa(A) >= 0.0:
            continue
        limit = largest_stable_step(A, config.integrator, config.dt)
        if limit is not None:
            limits.append((limit, what))
    if limits:
        limit, what = min(limits)
        raise ParameterError(
            f"dt must be <= {limit:.3g} s, the largest step at which the {config.integrator} integrator is stable "
            f"for the linearized dynamics of the {what} at v* = {setup.v_eq:g} m/s; got dt = {config.dt:g} s (a "
            f"collision or blow-up there would be an artefact of the step)")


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
        self._gains = np.zeros((topology.ahead + 1, topology.behind + 1, 2 * topology.size))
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

    # -- dynamics -----------------------------------------------------------------------------
    def _acceleration(self, block: _Block, s: NDArray[np.float64], ds: NDArray[np.float64],
                      v: NDArray[np.float64], out: NDArray[np.float64], stage: int = 0) -> NDArray[np.float64]:
        """Clipped accelerations ``(B, N)`` of the followers at the state ``(s, ds, v)`` (``v`` is ``(B, N + 1)``)
        of RK4 stage ``stage`` (0 for Euler); with delays the laws read the block's history."""
        layout = block.layout
        low, high = self.config.acceleration_bounds
        if block.history is None:
            hdv_in = cav_in = (s, ds, v)
            platoon_values = None
            if layout.n_platoons:  # the gathered states of the feedback (the block's own buffer at the step)
                platoon_values = (block.state if v is block.v else _flat_state(s, v))[layout.platoon_cols]
        else:
            hdv_in, cav_in, platoon_values = self._delayed_inputs(block, s, v, stage)
        hdv = block.hdv_law(hdv_in[0], hdv_in[1], hdv_in[2][:, 1:])
        np.clip(hdv, low, high, out=out)
        flat = out.reshape(-1)
        if layout.cacc_gap.size:
            idx = layout.cacc_gap
            cs, cds, cv = cav_in
            cacc = self._cav(cs.reshape(-1)[idx], cds.reshape(-1)[idx], cv.reshape(-1)[layout.cacc_velocity])
            flat[idx] = np.clip(cacc, low, high)
        if layout.n_platoons:
            u = np.bincount(layout.platoon_rows, weights=platoon_values * layout.platoon_weights,
                            minlength=layout.n_platoons) + layout.platoon_offset
            if layout.additive:
                u += hdv.reshape(-1)[layout.platoon_gap]
            flat[layout.platoon_gap] = np.clip(u, low, high)
        return out

    def _delayed_inputs(self, block: _Block, s: NDArray[np.float64], v: NDArray[np.float64],
                        stage: int) -> tuple[Any, Any, NDArray[np.float64] | None]:
        """``(s, ds, v)`` read by the HDV law (tau) and the CACC law (sigma), and the platoon feedback's
        gathered states (sigma for the other members, actuation for the CAV's own)."""
        assert self._taps is not None and block.history is not None
        taps, layout = self._taps[stage], block.layout
        read: dict[Tap, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

        def delayed(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            key = taps[name]
            if key not in read:
                read[key] = block.history.read(key, s, v)  # type: ignore[union-attr]
            return read[key]

        def with_ds(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
            s_, v_ = delayed(name)
            return s_, v_[:, :-1] - v_[:, 1:], v_

        platoon_values = None
        if layout.n_platoons:
            cols, own = layout.platoon_cols, layout.platoon_own
            platoon_values = _flat_state(*delayed("cav"))[cols]
            if taps["actuation"] != taps["cav"]:
                platoon_values[own] = _flat_state(*delayed("actuation"))[cols[own]]
        return with_ds("hdv"), with_ds("cav") if layout.cacc_gap.size else None, platoon_values

    def _euler_step(self, block: _Block, head_next: float, accel: NDArray[np.float64],
                    scratch: NDArray[np.float64]) -> None:
        dt = self.config.dt
        v = block.v
        self._acceleration(block, block.s, block.ds, v, accel)
        accel *= dt
        followers = v[:, 1:]
        followers += accel
        np.maximum(followers, 0.0, out=followers)
        v[:, 0] = head_next
        block.y += np.multiply(v, dt, out=scratch)

    def _rk4_step(self, block: _Block, head_half: float, head_next: float, accel: NDArray[np.float64]) -> None:
        dt = self.config.dt
        y0, v0 = block.y.copy(), block.v.copy()

        def slope(y: NDArray[np.float64], v: NDArray[np.float64], stage: int) -> NDArray[np.float64]:
            return self._acceleration(block, y[:, :-1] - y[:, 1:], v[:, :-1] - v[:, 1:], v, accel, stage).copy()

        def stage(weight: float, dy: NDArray[np.float64], dv: NDArray[np.float64],
                  v_head: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            v = v0.copy()
            v[:, 1:] += weight * dt * dv
            v[:, 0] = v_head
            return y0 + weight * dt * dy, v

        dv1 = slope(y0, v0, 0)
        y2, v2 = stage(0.5, v0, dv1, head_half)
        dv2 = slope(y2, v2, 1)
        y3, v3 = stage(0.5, v2, dv2, head_half)
        dv3 = slope(y3, v3, 1)
        y4, v4 = stage(1.0, v3, dv3, head_next)
        dv4 = slope(y4, v4, 2)
        block.y[:] = y0 + dt / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
        block.v[:, 1:] = np.maximum(v0[:, 1:] + dt / 6.0 * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4), 0.0)
        block.v[:, 0] = head_next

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

        def work(rows: NDArray[np.intp]) -> None:
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # non-finite states are reported
                self._run_block(rows, [decompositions[i] for i in rows], head, half, out, drivers)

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

    def _block(self, rows: NDArray[np.intp], decompositions: list[Decomposition],
               drivers: HdvDrivers | None) -> _Block:
        """A block of the realisations ``rows`` (indices into the batch), its HDV law reading their parameters."""
        law = self._hdv
        if drivers is not None:
            f, theta = drivers.linearizer.acceleration, drivers.theta(rows)

            def law(s: NDArray[np.float64], ds: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
                return np.broadcast_to(np.asarray(f(s, ds, v, *theta), dtype=float), s.shape)

        return _Block(rows, decompositions, self._layout(decompositions, rows, drivers), self.v_eq,
                      self.config.vehicle_length, law, drivers)

    def _run_block(self, rows: NDArray[np.intp], decompositions: list[Decomposition], head: NDArray[np.float64],
                   half: NDArray[np.float64], out: _Outputs, drivers: HdvDrivers | None) -> None:
        cfg = self.config
        block = self._block(rows, decompositions, drivers)
        accel = np.empty_like(block.ds)
        scratch = np.empty_like(block.y)
        block.acc.add_velocities(block.v)
        out.record(block, 0)
        for k in range(cfg.n_steps):
            block = self._check(block, k, out, gaps=True)
            if block is None:
                return
            if self._taps is not None:
                if block.history is None:
                    block.history = DelayHistory(self._depth, block.s, block.v)
                else:
                    block.history.push(block.s, block.v)
            if accel.shape != block.ds.shape:
                accel, scratch = np.empty_like(block.ds), np.empty_like(block.y)
            if cfg.integrator == "euler":
                self._euler_step(block, head[k + 1], accel, scratch)
            else:
                self._rk4_step(block, half[k], head[k + 1], accel)
            block = self._check(block, k + 1, out, gaps=False)
            if block is None:
                return
            out.record(block, k + 1)
        block = self._check(block, cfg.n_steps, out, gaps=True)
        if block is not None:
            out.finish(block, block.acc.finalize())

    def _check(self, block: _Block, k: int, out: _Outputs, *, gaps: bool) -> _Block | None:
        """Add sample ``k`` (gaps or velocities) to the metrics and stop failed rows; None when none is left."""
        if gaps:
            s, v = block.s, block.v
            np.subtract(block.y[:, :-1], block.y[:, 1:], out=s)
            np.subtract(v[:, :-1], v[:, 1:], out=block.ds)
            bad = ~(block.acc.add_gaps(s, v[:, 1:]) > 0.0)
        else:
            bad = ~np.isfinite(block.acc.add_velocities(block.v))
        if not bad.any():
            return block
        rows = np.flatnonzero(bad)
        if gaps:
            finite = np.isfinite(block.s[rows]).all(axis=1) & np.isfinite(block.v[rows]).all(axis=1)
            status = np.where(finite, Status.COLLISION, Status.NON_FINITE)
            culprit = np.argmax(~(block.s[rows] > 0.0), axis=1) + 1
        else:
            status = np.full(rows.size, Status.NON_FINITE)
            culprit = np.argmax(~np.isfinite(block.v[rows]), axis=1)
        out.stop(block.rows[rows], status, culprit, k * self.config.dt, block.acc.finalize(bad))
        keep = ~bad
        if not keep.any():
            return None
        kept = [d for d, flag in zip(block.decompositions, keep) if flag]
        new = self._block(block.rows[keep], kept, block.drivers)
        new.y[:] = block.y[keep]
        new.state[:] = _flat_state(block.s[keep], block.v[keep])
        new.ds[:] = block.ds[keep]
        new.history = None if block.history is None else block.history.subset(keep)
        block.acc.subset(keep)
        new.acc = block.acc
        return new


class _Outputs:
    """Result arrays shared by the blocks (each block writes its own rows)."""

    def __init__(self, total: int, n: int, cfg: SimulationConfig) -> None:
        self.cfg = cfg
        self.metrics = {name: np.full(total, np.nan) for name in METRIC_NAMES}
        self.metrics["peak_deviation"] = np.full((total, n + 1), np.nan)
        self.status = np.zeros(total, dtype=np.int8)
        self.stop_vehicle = np.full(total, -1, dtype=np.int64)
        self.stop_time = np.full(total, np.nan)
        self.t = cfg.times[::cfg.record_every] if cfg.record else None
        shape = (0 if self.t is None else self.t.size, total, n + 1)
        self.x = np.full(shape, np.nan) if cfg.record else None
        self.v = np.full(shape, np.nan) if cfg.record else None

    def record(self, block: _Block, k: int) -> None:
        if self.x is not None and self.v is not None and k % self.cfg.record_every == 0:
            j = k // self.cfg.record_every
            self.x[j, block.rows] = block.positions()
            self.v[j, block.rows] = block.v

    def finish(self, block: _Block, values: dict[str, NDArray[np.float64]]) -> None:
        for name, value in values.items():
            self.metrics[name][block.rows] = value

    def stop(self, rows: NDArray[np.intp], status: NDArray[Any], vehicle: NDArray[Any], time: float,
             values: dict[str, NDArray[np.float64]]) -> None:
        self.status[rows] = status
        self.stop_vehicle[rows] = vehicle
        self.stop_time[rows] = time
        for name, value in values.items():
            self.metrics[name][rows] = value

    def result(self, simulator: Simulator, decompositions: list[Decomposition]) -> SimulationResult:
        m = self.metrics
        return SimulationResult(
            topology=simulator.topology, v_eq=simulator.v_eq, config=self.cfg,
            decompositions=tuple(decompositions), sd=m["sd"], mad=m["mad"], sd_normalized=m["sd_normalized"],
            mad_normalized=m["mad_normalized"], amplification=m["amplification"], min_gap=m["min_gap"],
            min_time_headway=m["min_time_headway"], peak_deviation=m["peak_deviation"], status=self.status,
            stop_vehicle=self.stop_vehicle, stop_time=self.stop_time, t=self.t, x=self.x, v=self.v)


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
