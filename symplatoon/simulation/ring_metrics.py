"""What the ring simulator measures: velocity spread over time, settling, smallest gap, an energy proxy.

Definitions (``v_i(t_k)`` the velocities of the ``N`` vehicles at sample ``t_k = k dt``):

- ``sd(t_k) = sqrt(1/N sum_i (v_i - vbar)^2)``, the standard deviation of the velocities across the
  ring's vehicles (population form, ``vbar`` their mean): 0 at any equilibrium, about half the
  wave's velocity swing in stop-and-go traffic; ``mean_velocity(t_k) = vbar``;
- the **settling time** for a threshold ``h``: the first sample time after which ``sd`` stays
  below ``h`` to the end of the run (:func:`settling_time`; NaN when the last sample is not below
  ``h``, or the run stopped);
- the smallest gap ``min_{k,i} s_i(t_k)`` (bumper to bumper; a gap ``<= 0`` is a collision and
  stops the run);
- the **energy proxy**: positive tractive power per unit mass integrated over the run, divided by
  the distance driven. Power is the vehicle specific power of Jimenez-Palacios (1999, "Understanding
  and quantifying motor vehicle emissions with vehicle specific power and TILDAS remote sensing",
  PhD thesis, MIT; the light-duty form on a flat road used by EPA's MOVES)
  ``VSP = v (1.1 a + 0.132) + 0.000302 v^3`` W/kg (v in m/s, a in m/s^2): the 1.1 accounts for
  the rotating masses, 0.132 for rolling resistance and 0.000302 for drag. Only its positive part
  costs fuel (braking returns nothing), so ``energy_per_km = sum_k dt sum_i max(VSP_i^k, 0) /
  (sum_k dt sum_i v_i^{k+1} / 1000)`` in J/(kg km). Over step ``k`` the scheme's velocity
  ``v^{k+1}`` and acceleration ``a^k = (v^{k+1} - v^k) / dt`` (the one applied, after the clip and
  the floor at 0) enter; at a steady speed it is ``(0.132 v + 0.000302 v^3) / v * 1000``.

:class:`RingMetricAccumulator` adds the samples while the numpy kernel steps (the numba loop does
the same sums in the same order); :func:`ring_trajectory_metrics` computes every metric again from
recorded trajectories.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError

__all__ = ["VSP_COEFFICIENTS", "RingMetricAccumulator", "ring_trajectory_metrics", "settling_time",
           "vehicle_specific_power"]

#: ``(mass factor, rolling term m/s^2, drag term 1/m)`` of ``VSP = v (c0 a + c1) + c2 v^3`` (Jimenez-Palacios 1999).
VSP_COEFFICIENTS = (1.1, 0.132, 0.000302)


def vehicle_specific_power(v: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
    """``VSP = v (1.1 a + 0.132) + 0.000302 v^3``, W/kg, on a flat road (module docs).

    Examples
    --------
    >>> float(vehicle_specific_power(10.0, 0.0)) == 1.32 + 0.302
    True
    """
    c0, c1, c2 = VSP_COEFFICIENTS
    v = np.asarray(v, dtype=float)
    return v * (c0 * np.asarray(a, dtype=float) + c1) + c2 * (v * v * v)


class RingMetricAccumulator:
    """The per-sample spreads and the running extrema and sums of ``B`` ring runs of ``N`` vehicles.

    Parameters
    ----------
    rows, n_vehicles, samples : int
        B, N and the number of samples ``K + 1``.

    Examples
    --------
    >>> acc = RingMetricAccumulator(1, 2, samples=2)
    >>> rows = np.array([0])
    >>> float(acc.add_sample(rows, 0, np.array([[3.0, 4.0]]), np.array([[10.0, 12.0]]))[0])  # smallest gap
    3.0
    >>> acc.add_step(rows, np.array([[10.0, 12.0]]), np.array([[10.0, 13.0]]), dt=1.0)
    >>> float(acc.sd[0, 0]), float(acc.mean_velocity[0, 0])
    (1.0, 11.0)
    >>> bool(np.isclose(acc.energy[0], 1.32 + 0.302 + 13 * (1.1 + 0.132) + 0.000302 * 13**3)), float(acc.distance[0])
    (True, 23.0)
    """

    def __init__(self, rows: int, n_vehicles: int, samples: int) -> None:
        self.n = n_vehicles
        self.sd = np.full((rows, samples), np.nan)
        self.mean_velocity = np.full((rows, samples), np.nan)
        self.min_gap = np.full(rows, np.inf)
        self.energy = np.zeros(rows)
        self.distance = np.zeros(rows)

    def add_sample(self, rows: NDArray[np.intp], k: int, s: NDArray[np.float64],
                   v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Add sample ``k`` of the runs ``rows`` (gaps and velocities ``(b, N)``); returns their smallest gaps."""
        total = v.sum(axis=1)  # numpy's pairwise sums, which the numba loop reproduces
        mean = total / self.n
        d = v - mean[:, None]
        self.sd[rows, k] = np.sqrt((d * d).sum(axis=1) / self.n)
        self.mean_velocity[rows, k] = mean
        gap = s.min(axis=1)
        self.min_gap[rows] = np.fmin(self.min_gap[rows], gap)
        return gap

    def add_step(self, rows: NDArray[np.intp], v_old: NDArray[np.float64], v_new: NDArray[np.float64],
                 dt: float) -> None:
        """Add one step's positive tractive energy and distance (module docs)."""
        c0, c1, c2 = VSP_COEFFICIENTS
        a = (v_new - v_old) / dt
        power = v_new * (c0 * a + c1) + c2 * (v_new * v_new * v_new)
        self.energy[rows] += dt * np.maximum(power, 0.0).sum(axis=1)
        self.distance[rows] += dt * v_new.sum(axis=1)

    def energy_per_km(self) -> NDArray[np.float64]:
        """J/(kg km) of every run (NaN for a run that did not move)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.distance > 0.0, self.energy / (self.distance / 1000.0), np.nan)


def settling_time(t: ArrayLike, sd: ArrayLike, threshold: float) -> NDArray[np.float64]:
    """The first sample time after which ``sd`` stays below ``threshold`` (per run; NaN if it never does).

    ``sd`` is ``(samples,)`` or ``(B, samples)``; NaN samples (after a stop) count as not below.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> settling_time(t, [0.5, 0.05, 0.3, 0.05, 0.01], 0.1).tolist()   # below from t = 3 on
    [3.0]
    >>> settling_time(t, [[0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.2]], 0.1).tolist()
    [0.0, nan]
    """
    t = np.asarray(t, dtype=float)
    values = np.atleast_2d(np.asarray(sd, dtype=float))
    threshold = real("threshold", threshold, low=0.0, low_open=True)
    if values.shape[-1] != t.size:
        raise ParameterError(f"sd must have {t.size} samples along its last axis (one per t); got {values.shape}")
    above = ~(values < threshold)
    last = np.where(above.any(axis=1), t.size - 1 - np.argmax(above[:, ::-1], axis=1), -1)
    out = np.full(values.shape[0], np.nan)
    settled = last < t.size - 1
    out[settled] = t[last[settled] + 1]
    return out


def ring_trajectory_metrics(t: ArrayLike, s: ArrayLike, v: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """Every metric of :class:`RingMetricAccumulator` from recorded gaps and velocities ``(samples, B, N)``.

    ``t`` must hold every step (``record_every = 1``) for the energy, whose steps it differences.

    Examples
    --------
    Two vehicles, the second speeding up from 10 to 13 m/s in one 1 s step:

    >>> m = ring_trajectory_metrics([0.0, 1.0], [[[3.0, 4.0]], [[2.0, 5.0]]], [[[10.0, 10.0]], [[10.0, 13.0]]])
    >>> m["sd"].tolist(), float(m["min_gap"][0]), float(m["distance"][0])
    ([[0.0, 1.5]], 2.0, 23.0)
    """
    t = np.asarray(t, dtype=float)
    s = np.asarray(s, dtype=float)
    v = np.asarray(v, dtype=float)
    if s.ndim == 2:
        s, v = s[:, None, :], v[:, None, :]
    if s.ndim != 3 or s.shape != v.shape or s.shape[0] != t.size or s.shape[0] < 2:
        raise ParameterError(f"s and v must have equal shapes (samples, B, N) with samples = t.size >= 2; got "
                             f"{s.shape}, {v.shape}, t of {t.size}")
    dt = np.diff(t)[:, None, None]
    a = np.diff(v, axis=0) / dt
    power = np.maximum(vehicle_specific_power(v[1:], a), 0.0)
    distance = (dt * v[1:]).sum(axis=(0, 2))
    energy = (dt * power).sum(axis=(0, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        per_km = np.where(distance > 0.0, energy / (distance / 1000.0), np.nan)
    return {"sd": v.std(axis=2).T, "mean_velocity": v.mean(axis=2).T, "min_gap": s.min(axis=(0, 2)),
            "energy": energy, "distance": distance, "energy_per_km": per_km}
