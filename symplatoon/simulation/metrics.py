"""Traffic metrics: SD and MAD of eq. 31-32, peaks, amplification, gaps and time headways.

Definitions (``v`` has the head vehicle in column 0, vehicles ``1..N`` follow; ``vbar(t)`` is the
mean velocity of vehicles ``1..N`` at sample ``t``; the sums over ``t`` run over every sample
``t_k = k dt``, ``k = 0..K``, both ends included):

- ``SD  = sqrt( 1/(N-1) sum_t sum_i (v_i(t) - vbar(t))^2 )``   (eq. 31, as printed)
- ``MAD = 1/N sum_t sum_i |v_i(t) - vbar(t)|``                  (eq. 32, as printed)
- time-normalized variants: the same with ``sum_t`` replaced by the mean over the samples, so
  they do not grow with the number of samples (``SD_norm = SD / sqrt(K + 1)``,
  ``MAD_norm = MAD / (K + 1)``) and compare across ``dt`` and ``T``;
- per-vehicle peak ``max_t |v_i(t) - v*|`` (head included) and the head-to-tail
  amplification ``peak_N / peak_0``;
- minimum gap ``min_{t,i} s_i(t)`` and minimum time headway ``min_{t,i} s_i(t) / v_i(t)``
  (``inf`` while a vehicle stands still).

:class:`MetricAccumulator` updates these in place while the engine steps, so a batch never
needs its full history; :func:`trajectory_metrics` computes the same from a recorded history.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import real
from ..errors import ParameterError

__all__ = ["MetricAccumulator", "trajectory_metrics", "harmonic_amplitude", "METRIC_NAMES"]

#: Per-realization scalar metrics, in table order.
METRIC_NAMES = ("sd", "mad", "sd_normalized", "mad_normalized", "amplification", "min_gap", "min_time_headway")


class MetricAccumulator:
    """Running sums and extrema of one block of ``B`` realizations of ``N`` vehicles.

    Examples
    --------
    >>> acc = MetricAccumulator(1, 3, v_eq=15.0)
    >>> _ = acc.add_velocities(np.array([[15.0, 15.0, 16.0, 14.0]]))
    >>> round(float(acc.finalize()["sd"][0]), 12)  # sqrt(2 / 2)
    1.0
    """

    def __init__(self, rows: int, n_vehicles: int, v_eq: float) -> None:
        self.n = n_vehicles
        self.v_eq = v_eq
        self.sumsq = np.zeros(rows)
        self.sumabs = np.zeros(rows)
        self.samples = np.zeros(rows, dtype=np.int64)
        self.vmax = np.full((rows, n_vehicles + 1), v_eq)
        self.vmin = np.full((rows, n_vehicles + 1), v_eq)
        self.min_gap = np.full(rows, np.inf)
        self.min_headway = np.full(rows, np.inf)
        self._dev = np.empty((rows, n_vehicles))
        self._headway = np.empty((rows, n_vehicles))

    def add_velocities(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Add one sample of velocities ``(B, N + 1)``; returns the per-row ``sum_i (v_i - v*)^2`` (for finiteness checks)."""
        d = np.subtract(v[:, 1:], self.v_eq, out=self._dev)
        total = d.sum(axis=1)  # numpy's pairwise sums, which the numba backend reproduces bit for bit
        squares = np.multiply(d, d, out=self._headway).sum(axis=1)
        self.sumsq += np.maximum(squares - total * total / self.n, 0.0)
        np.subtract(d, (total / self.n)[:, None], out=d)
        self.sumabs += np.abs(d, out=d).sum(axis=1)
        np.maximum(self.vmax, v, out=self.vmax)
        np.minimum(self.vmin, v, out=self.vmin)
        self.samples += 1
        return squares

    def add_gaps(self, s: NDArray[np.float64], v_followers: NDArray[np.float64]) -> NDArray[np.float64]:
        """Add one sample of gaps ``(B, N)`` and follower velocities; returns the per-row minimum gap (NaN if any gap is)."""
        gap = s.min(axis=1)
        np.fmin(self.min_gap, gap, out=self.min_gap)
        with np.errstate(divide="ignore", invalid="ignore"):
            headway = np.divide(s, v_followers, out=self._headway)
        np.fmin(self.min_headway, headway.min(axis=1), out=self.min_headway)
        return gap

    def subset(self, keep: NDArray[np.bool_]) -> None:
        """Keep only the rows where ``keep`` is true."""
        for name in ("sumsq", "sumabs", "samples", "vmax", "vmin", "min_gap", "min_headway", "_dev", "_headway"):
            setattr(self, name, getattr(self, name)[keep])

    def finalize(self, rows: NDArray[np.bool_] | None = None) -> dict[str, NDArray[np.float64]]:
        """The metrics of the selected rows (all by default)."""
        select = slice(None) if rows is None else rows
        peak = np.maximum(self.vmax[select] - self.v_eq, self.v_eq - self.vmin[select])
        samples = self.samples[select].astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            sd = np.sqrt(self.sumsq[select] / (self.n - 1)) if self.n > 1 else np.full(samples.shape, np.nan)
            mad = self.sumabs[select] / self.n
            amplification = peak[:, -1] / peak[:, 0]
        return {"sd": sd, "mad": mad, "sd_normalized": sd / np.sqrt(samples), "mad_normalized": mad / samples,
                "amplification": np.where(peak[:, 0] > 0.0, amplification, np.nan),
                "min_gap": self.min_gap[select].copy(), "min_time_headway": self.min_headway[select].copy(),
                "peak_deviation": peak}


def trajectory_metrics(x: ArrayLike, v: ArrayLike, v_eq: float, vehicle_length: float = 5.0) -> dict[str, NDArray[np.float64]]:
    """The metrics of :class:`MetricAccumulator` from full histories ``(samples, B, N + 1)`` (or ``(samples, N + 1)``).

    Examples
    --------
    >>> v = np.array([[15.0, 15.0, 15.0], [15.0, 16.0, 14.0]])
    >>> x = np.array([[0.0, -22.0, -44.0], [1.5, -20.5, -42.5]])
    >>> m = trajectory_metrics(x, v, 15.0)
    >>> float(m["sd"][0]), float(m["mad"][0]), float(m["min_gap"][0])
    (1.4142135623730951, 1.0, 17.0)
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    if x.ndim == 2:
        x, v = x[:, None, :], v[:, None, :]
    if x.ndim != 3 or x.shape != v.shape or x.shape[2] < 2:
        raise ParameterError(f"x and v must have equal shapes (samples, B, N + 1) with N >= 1; got {x.shape}, {v.shape}")
    n = x.shape[2] - 1
    followers = v[:, :, 1:]
    dev = followers - followers.mean(axis=2, keepdims=True)
    samples = x.shape[0]
    sd = np.sqrt((dev**2).sum(axis=(0, 2)) / (n - 1)) if n > 1 else np.full(x.shape[1], np.nan)
    mad = np.abs(dev).sum(axis=(0, 2)) / n
    peak = np.abs(v - v_eq).max(axis=0)
    gaps = x[:, :, :-1] - x[:, :, 1:] - vehicle_length
    with np.errstate(divide="ignore", invalid="ignore"):
        headway = (gaps / followers).min(axis=(0, 2))
        amplification = np.where(peak[:, 0] > 0.0, peak[:, -1] / peak[:, 0], np.nan)
    return {"sd": sd, "mad": mad, "sd_normalized": sd / math.sqrt(samples), "mad_normalized": mad / samples,
            "amplification": amplification, "min_gap": gaps.min(axis=(0, 2)), "min_time_headway": headway,
            "peak_deviation": peak}


def harmonic_amplitude(t: ArrayLike, signal: ArrayLike, omega: float, t_start: float = 0.0) -> NDArray[np.float64]:
    """Amplitude of the ``omega`` harmonic of ``signal`` (least squares on ``1, sin, cos`` over ``t >= t_start``).

    ``signal`` has time along its first axis; the result has the remaining shape.

    Examples
    --------
    >>> t = np.arange(0.0, 100.0, 0.1)
    >>> round(float(harmonic_amplitude(t, 3.0 + 0.2 * np.sin(0.5 * t + 1.0), 0.5)), 12)
    0.2
    """
    t = np.asarray(t, dtype=float)
    omega = real("omega", omega, low=0.0, low_open=True)
    y = np.asarray(signal, dtype=float)
    if y.shape[0] != t.size:
        raise ParameterError(f"signal must have {t.size} samples along its first axis; got {y.shape[0]}")
    window = t >= t_start
    if np.count_nonzero(window) < 4:
        raise ParameterError(f"t_start = {t_start:g} s leaves fewer than 4 samples")
    tw = t[window]
    basis = np.column_stack([np.ones(tw.size), np.sin(omega * tw), np.cos(omega * tw)])
    coefficients = np.linalg.lstsq(basis, y[window].reshape(tw.size, -1), rcond=None)[0]
    return np.hypot(coefficients[1], coefficients[2]).reshape(y.shape[1:])
