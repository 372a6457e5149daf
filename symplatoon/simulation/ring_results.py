"""What a ring simulation returns: :class:`RingSimulationResult` (metrics over time, stops, trajectories)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, json_number
from ..errors import ParameterError
from ..ring.plant import RingRoad
from ..traffic.delays import Delays
from .config import SimulationConfig
from .ring_controllers import RingController, activation_step
from .ring_metrics import settling_time

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

__all__ = ["RingSimulationResult"]

#: Default threshold of :meth:`RingSimulationResult.settling_time`, m/s.
SETTLING_THRESHOLD = 0.1


@dataclass(frozen=True, eq=False)
class RingSimulationResult:
    """The metrics of ``B`` runs on one ring (and their trajectories when recorded).

    Attributes
    ----------
    road : RingRoad
    controller : RingGainController, FollowerStopper, PISaturation or None
    config : SimulationConfig
    delays : Delays
    backend : {"numpy", "numba"}
        The kernel that ran.
    sd, mean_velocity : ndarray (B, K + 1)
        Velocity standard deviation across the vehicles and their mean at every sample, m/s
        (:mod:`~symplatoon.simulation.ring_metrics`; NaN after a stop).
    min_gap : ndarray (B,)
        Smallest gap over the run, m.
    energy_per_km : ndarray (B,)
        Positive vehicle-specific-power energy per distance driven, J/(kg km).
    status, stop_vehicle, stop_time : ndarray (B,)
        :class:`~symplatoon.simulation.results.Status` code, the vehicle whose gap or state failed
        (-1: none) and when (NaN: none).
    final_positions, final_velocities : ndarray (B, N)
        Unwrapped positions and velocities at the last sample (or at the stop).
    t : ndarray (samples,) or None
    x, s, v : ndarray (samples, B, N) or None
        Recorded positions on the circle (``[0, L)``, m), gaps and velocities (NaN after a stop).

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> from symplatoon.ring.plant import RingRoad
    >>> from symplatoon.simulation.ring import simulate_ring
    >>> road = RingRoad(22, hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> result = simulate_ring(road, initial_perturbation=1.0, config=SimulationConfig(duration=60.0))
    >>> result.sd.shape, result.status.tolist(), round(float(result.sd[0, 0]), 4)   # 1 m/s on one of 22
    ((1, 601), [0], 0.2083)
    >>> row = result.summary()
    >>> row["status"], row["n_vehicles"], row["cav_controller"]
    ('ok', 22, None)
    """

    road: RingRoad
    controller: RingController | None
    config: SimulationConfig
    delays: Delays
    backend: str
    sd: NDArray[np.float64] = field(repr=False)
    mean_velocity: NDArray[np.float64] = field(repr=False)
    min_gap: NDArray[np.float64] = field(repr=False)
    energy_per_km: NDArray[np.float64] = field(repr=False)
    status: NDArray[np.int8] = field(repr=False)
    stop_vehicle: NDArray[np.int64] = field(repr=False)
    stop_time: NDArray[np.float64] = field(repr=False)
    final_positions: NDArray[np.float64] = field(repr=False)
    final_velocities: NDArray[np.float64] = field(repr=False)
    t: NDArray[np.float64] | None = field(default=None, repr=False)
    x: NDArray[np.float64] | None = field(default=None, repr=False)
    s: NDArray[np.float64] | None = field(default=None, repr=False)
    v: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def n_runs(self) -> int:
        """B."""
        return int(self.min_gap.size)

    @property
    def times(self) -> NDArray[np.float64]:
        """The sample times of :attr:`sd` and :attr:`mean_velocity`, s."""
        return self.config.times

    @property
    def collision(self) -> NDArray[np.bool_]:
        """Runs stopped by a collision."""
        return self.status == 1

    @property
    def failed(self) -> NDArray[np.bool_]:
        """Runs stopped early (collision or non-finite state)."""
        return self.status != 0

    def settling_time(self, threshold: float = SETTLING_THRESHOLD) -> NDArray[np.float64]:
        """Per run, the first time after which the velocity SD stays below ``threshold`` m/s (NaN: never).

        Examples
        --------
        A stable ring (the OVM of mixed-traffic at s* = 20 m) sheds a 1 m/s kick:

        >>> from symplatoon.models import ovm
        >>> from symplatoon.ring.plant import RingRoad
        >>> from symplatoon.simulation.ring import simulate_ring
        >>> result = simulate_ring(RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0), initial_perturbation=1.0,
        ...                        config=SimulationConfig(duration=60.0))
        >>> float(result.settling_time(0.1)[0]) < 30.0
        True
        """
        return settling_time(self.times, self.sd, threshold)

    def deviations(self, index: int = 0) -> NDArray[np.float64]:
        """The recorded deviation states ``[s~_0, v~_0, s~_1, ...]`` of run ``index``, ``(samples, 2N)``.

        The state of :class:`~symplatoon.ring.plant.RingPlant`: compare with its linear prediction.

        Examples
        --------
        >>> from symplatoon.ring.plant import RingRoad
        >>> from symplatoon.simulation.ring import simulate_ring
        >>> r = simulate_ring(RingRoad(4, s_eq=17.0), initial_perturbation=0.01,
        ...                   config=SimulationConfig(duration=1.0, record=True))
        >>> d = r.deviations()
        >>> d.shape, round(float(d[0, 1]), 12)
        ((11, 8), 0.01)
        """
        index = self._index(index)
        if self.s is None or self.v is None:
            raise ParameterError("the result has no trajectories; simulate with SimulationConfig(record=True)")
        eq = self.road.equilibrium
        out = np.empty((self.s.shape[0], 2 * self.road.n_vehicles))
        out[:, 0::2] = self.s[:, index] - np.asarray(eq.spacings)
        out[:, 1::2] = self.v[:, index] - eq.v_eq
        return out

    def _index(self, index: int) -> int:
        index = integer("index", index, low=0)
        if index >= self.n_runs:
            raise ParameterError(f"index must be < {self.n_runs} (the number of runs); got {index}")
        return index

    def summary(self, index: int = 0, threshold: float = SETTLING_THRESHOLD) -> dict[str, Any]:
        """JSON-ready scalars of run ``index`` (NaN and inf become None).

        Keys: the ring (``n_vehicles``, ``length``, ``vehicle_length``, ``cav_positions``,
        ``cav_law``, ``v_eq``, ``s_eq``), the controller (``cav_controller``, ``t_on``), the run
        (``status``, ``collision``, ``stop_vehicle``, ``stop_time``, ``backend``) and the metrics:
        ``sd_initial``, ``sd_max``, ``sd_final`` (m/s, at the first sample, over the run, at the
        last sample), ``sd_at_t_on`` (at the controller's activation), ``settling_time`` with
        ``settling_threshold``, ``min_gap``, ``mean_velocity_final``, ``energy_per_km``.

        Examples
        --------
        >>> from symplatoon.ring.plant import RingRoad
        >>> from symplatoon.simulation.ring import simulate_ring
        >>> row = simulate_ring(RingRoad(5, s_eq=17.0), config=SimulationConfig(duration=5.0)).summary()
        >>> row["status"], round(row["sd_max"], 12), row["cav_controller"], round(row["energy_per_km"], 6)
        ('ok', 0.0, None, 199.95)
        """
        index = self._index(index)
        road, eq, c = self.road, self.road.equilibrium, self.controller
        sd = self.sd[index]
        finite = sd[np.isfinite(sd)]
        last = int(np.flatnonzero(np.isfinite(sd))[-1]) if finite.size else 0
        t_on = None if c is None else float(c.t_on)
        on = None if t_on is None else min(activation_step(t_on, self.config.dt), sd.size - 1)
        return {
            "n_vehicles": road.n_vehicles, "length": float(eq.length), "vehicle_length": float(road.vehicle_length),
            "cav_positions": list(road.cav_positions), "cav_law": road.cav_law, "hdv": road.hdv.name,
            "v_eq": float(eq.v_eq), "s_eq": float(eq.s_eq),
            "cav_controller": None if c is None else c.name, "t_on": t_on,
            "status": ("ok", "collision", "non-finite")[int(self.status[index])],
            "collision": bool(self.collision[index]),
            "stop_vehicle": None if self.stop_vehicle[index] < 0 else int(self.stop_vehicle[index]),
            "stop_time": json_number(self.stop_time[index]), "backend": self.backend,
            "sd_initial": json_number(sd[0]), "sd_max": json_number(finite.max() if finite.size else np.nan),
            "sd_final": json_number(sd[last]), "sd_at_t_on": None if on is None else json_number(sd[on]),
            "settling_time": json_number(self.settling_time(threshold)[index]), "settling_threshold": float(threshold),
            "min_gap": json_number(self.min_gap[index]),
            "mean_velocity_final": json_number(self.mean_velocity[index, last]),
            "energy_per_km": json_number(self.energy_per_km[index]),
        }

    def plot(self, index: int = 0, ax: matplotlib.axes.Axes | None = None, **kwargs: Any) -> matplotlib.axes.Axes:
        """Space-time picture of run ``index`` (needs ``record=True``): :func:`~symplatoon.simulation.ring_plots.plot_ring_spacetime`.

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> from symplatoon.ring.plant import RingRoad
        >>> from symplatoon.simulation.ring import simulate_ring
        >>> r = simulate_ring(RingRoad(6, s_eq=17.0), initial_perturbation=1.0,
        ...                   config=SimulationConfig(duration=20.0, record=True))
        >>> r.plot().get_ylabel()
        'position on the ring (m)'
        """
        from .ring_plots import plot_ring_spacetime

        return plot_ring_spacetime(self, index=self._index(index), ax=ax, **kwargs)
