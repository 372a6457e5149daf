"""What a simulation returns: the status codes and :class:`SimulationResult` (metrics, stops, trajectories).

:class:`SimulationResult` holds the metrics of ``B`` realizations (and their trajectories when
recorded); :class:`Status` the codes of how each ended. Both backends of
:class:`~symplatoon.simulation.engine.Simulator` fill the same result arrays while they step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import integer, json_number
from ..errors import ParameterError
from ..traffic.composition import Decomposition
from ..traffic.topology import Topology
from .config import SimulationConfig
from .metrics import METRIC_NAMES

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import pandas

    from ._numpy import Block
    from .engine import Simulator

__all__ = ["SimulationResult", "Status"]


class Status:
    """Codes of :attr:`SimulationResult.status`.

    Examples
    --------
    >>> Status.OK, Status.COLLISION, Status.NON_FINITE
    (0, 1, 2)

    Five HDVs behind a head that brakes at 6 m/s^2 (they can brake at 2 m/s^2 only): the
    first follower hits the head, which stops the run:

    >>> from symplatoon.simulation import EmergencyBraking, simulate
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


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Metrics of ``B`` realizations (and trajectories when recorded).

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
    >>> from symplatoon.simulation import simulate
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
        """Realizations stopped by a collision."""
        return self.status == Status.COLLISION

    @property
    def failed(self) -> NDArray[np.bool_]:
        """Realizations stopped early (collision or non-finite state)."""
        return self.status != Status.OK

    def summary(self, index: int = 0) -> dict[str, Any]:
        """JSON-ready scalars of one realization (NaN and inf become None)."""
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
        """One row per realization."""
        import pandas

        return pandas.DataFrame([self.summary(i) for i in range(self.n_runs)])

    def plot(self, index: int = 0, ax: matplotlib.axes.Axes | None = None, **kwargs: Any) -> matplotlib.axes.Axes:
        """Velocity over time and vehicle index (needs ``record=True``)."""
        from .plots import plot_velocity_field

        return plot_velocity_field(self, index=index, ax=ax, **kwargs)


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

    def record(self, block: Block, k: int) -> None:
        if self.x is not None and self.v is not None and k % self.cfg.record_every == 0:
            j = k // self.cfg.record_every
            self.x[j, block.rows] = block.positions()
            self.v[j, block.rows] = block.v

    def finish(self, block: Block, values: dict[str, NDArray[np.float64]]) -> None:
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
