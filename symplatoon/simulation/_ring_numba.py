"""The fused numba loop of the ring simulator (semi-implicit Euler; the ``"numba"`` backend).

Imported only when that backend runs; ``import symplatoon`` never imports numba.

One jitted function advances every run of a batch through all steps and, per sample and step,
does what the numpy kernel (:class:`~symplatoon.simulation._ring_numpy.RingKernel`) does, in the
same order and with the same rounding (fastmath off, numpy's error model, the sums over vehicles
in numpy's pairwise order by :mod:`symplatoon.simulation._numba`'s ``_sum``): the ring's gaps, the
metrics of :class:`~symplatoon.simulation.ring_metrics.RingMetricAccumulator`, the collision and
non-finite checks, the delay buffer of the HDV reaction time, every driver's law (the row law of
:func:`symplatoon.simulation._row_law.row_law`, whose ``cos``/``sin`` kernels are within an ulp of
libm's but not its bits), the controller's CAV accelerations (gain, FollowerStopper, PI with
saturation), the clip, the velocity floor and the position update. The backends therefore agree
to rounding, not bit for bit; on an unstable ring the rounding grows with the instability like any
perturbation.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numba
import numpy as np
from numba import prange
from numpy.typing import NDArray

from ._numba import _data, _fmin, _max, _min, _sum
from ._ring_numpy import RingGeometry, RingOutputs
from .config import SimulationConfig
from .ring_controllers import FOLLOWER_STOPPER, GAIN, PI_SATURATION, EncodedController

__all__ = ["run_ring"]

_OK, _COLLISION, _NON_FINITE = 0, 1, 2  # results.Status codes
_VSP = (1.1, 0.132, 0.000302)  # ring_metrics.VSP_COEFFICIENTS


@numba.njit(cache=True, error_model="numpy")
def _gaps(b, y, s, length, ell):  # type: ignore[no-untyped-def]
    n = s.shape[1]
    for i in range(1, n):
        s[b, i] = (y[b, i - 1] - y[b, i]) - ell
    s[b, 0] = ((y[b, n - 1] + length) - y[b, 0]) - ell


@numba.njit(cache=True, error_model="numpy")
def _leader_difference(b, v, ds):  # type: ignore[no-untyped-def]
    n = v.shape[1]
    for i in range(1, n):
        ds[b, i] = v[b, i - 1] - v[b, i]
    ds[b, 0] = v[b, n - 1] - v[b, 0]


@numba.njit(cache=True, error_model="numpy")
def _follower_stopper(gap, v, lead, p):  # type: ignore[no-untyped-def]
    U = p[0]
    dv_minus = _min(lead - v, 0.0)
    square = dv_minus * dv_minus
    dx1, dx2, dx3 = p[1] + p[4] * square, p[2] + p[5] * square, p[3] + p[6] * square
    r = _min(_max(lead, 0.0), U)
    if gap <= dx1:
        return 0.0
    if gap <= dx2:
        return r * (gap - dx1) / (dx2 - dx1)
    if gap <= dx3:
        return r + (U - r) * (gap - dx2) / (dx3 - dx2)
    return U


@numba.njit(cache=True, error_model="numpy")
def _pi_saturation(gap, v, lead, p, mean, command):  # type: ignore[no-untyped-def]
    target = mean + p[2] * _min(_max((gap - p[0]) / (p[1] - p[0]), 0.0), 1.0)
    safe = _max(p[5] * (lead - v), p[4])
    alpha = _min(_max((gap - safe) / p[3], 0.0), 1.0)
    beta = 1.0 - 0.5 * alpha
    return beta * (alpha * target + (1.0 - alpha) * lead) + (1.0 - beta) * command


@numba.njit(cache=True, error_model="numpy")
def _run_row(b, hdv, theta, steps, dt, low, high, length, ell, cavs, leaders, code, params, K, x_eq, on_step,  # type: ignore[no-untyped-def]
             additive, window, y, v, s, ds, a, raw, work, product, delayed, back, frac, hist, s_delayed, vd, dsd,
             pi_buffer, pi_total, pi_command, sd, mean_velocity, min_gap, energy, distance, status, stop_vehicle,
             stop_step):
    """All samples and steps of run ``b``, in the order of :meth:`RingKernel.run_block`."""
    n = s.shape[1]
    m = cavs.size
    depth = hist.shape[1]
    c0, c1, c2 = _VSP
    for k in range(steps + 1):
        _gaps(b, y, s, length, ell)
        total = _sum(v[b], 0, n)
        mean = total / n
        gap = np.inf
        finite = True
        for i in range(n):
            d = v[b, i] - mean
            work[b, i] = d * d
            gap = _min(gap, s[b, i])
            finite = finite and np.isfinite(s[b, i]) and np.isfinite(v[b, i])
        sd[b, k] = math.sqrt(_sum(work[b], 0, n) / n)
        mean_velocity[b, k] = mean
        min_gap[b] = _fmin(min_gap[b], gap)
        if not finite or not gap > 0.0:
            status[b] = _COLLISION if finite else _NON_FINITE
            for i in range(n):
                if (not (s[b, i] > 0.0)) if finite else not (np.isfinite(s[b, i]) and np.isfinite(v[b, i])):
                    stop_vehicle[b] = i
                    break
            stop_step[b] = k
            return
        if k == steps:
            return
        if delayed:  # store sample k, read the HDV law's delayed sample
            for slot in range(depth if k == 0 else 1):
                here = slot if k == 0 else k % depth
                for i in range(n):
                    hist[b, here, i] = s[b, i]
                    hist[b, here, n + i] = v[b, i]
            first = max(k - back, 0) % depth
            second = max(k - back - 1, 0) % depth
            for i in range(n):
                if frac == 0.0:
                    s_delayed[b, i], vd[b, i] = hist[b, first, i], hist[b, first, n + i]
                else:
                    s_delayed[b, i] = (1.0 - frac) * hist[b, first, i] + frac * hist[b, second, i]
                    vd[b, i] = (1.0 - frac) * hist[b, first, n + i] + frac * hist[b, second, n + i]
            _leader_difference(b, vd, dsd)
            hdv(_data(s_delayed[b]), _data(dsd[b]), _data(vd[b]), _data(theta[b]), _data(raw[b]), n)
        else:
            _leader_difference(b, v, ds)
            hdv(_data(s[b]), _data(ds[b]), _data(v[b]), _data(theta[b]), _data(raw[b]), n)
        for i in range(n):
            x = raw[b, i]
            a[b, i] = low if x < low else (high if x > high else x)
        if code == PI_SATURATION:  # the CAV's velocity window, from t = 0
            slot = k % window
            for j in range(m):
                u = v[b, cavs[j]]
                if k >= window:
                    pi_total[b, j] = (pi_total[b, j] - pi_buffer[b, j, slot]) + u
                else:
                    pi_total[b, j] = pi_total[b, j] + u
                pi_buffer[b, j, slot] = u
        if code and k >= on_step:
            for j in range(m):
                i, lead = cavs[j], leaders[j]
                if code == GAIN:
                    for q in range(n):
                        product[b, 2 * q] = (s[b, q] - x_eq[2 * q]) * K[j, 2 * q]
                        product[b, 2 * q + 1] = (v[b, q] - x_eq[2 * q + 1]) * K[j, 2 * q + 1]
                    u = -_sum(product[b], 0, 2 * n)
                    if additive:
                        u = u + raw[b, i]
                elif code == FOLLOWER_STOPPER:
                    u = (_follower_stopper(s[b, i], v[b, i], v[b, lead], params) - v[b, i]) / params[7]
                else:
                    if k == on_step:
                        pi_command[b, j] = v[b, i]
                    mean_j = pi_total[b, j] / min(k + 1, window)
                    pi_command[b, j] = _pi_saturation(s[b, i], v[b, i], v[b, lead], params, mean_j, pi_command[b, j])
                    u = (pi_command[b, j] - v[b, i]) / params[6]
                a[b, i] = low if u < low else (high if u > high else u)
        for i in range(n):
            old = v[b, i]
            new = old + dt * a[b, i]
            new = 0.0 if new < 0.0 else new
            v[b, i] = new
            acceleration = (new - old) / dt
            work[b, i] = _max(new * (c0 * acceleration + c1) + c2 * (new * new * new), 0.0)
        energy[b] += dt * _sum(work[b], 0, n)
        distance[b] += dt * _sum(v[b], 0, n)
        for i in range(n):
            y[b, i] = y[b, i] + dt * v[b, i]


@numba.njit(cache=True, error_model="numpy")
def _run_serial(hdv, theta, steps, dt, low, high, length, ell, cavs, leaders, code, params, K, x_eq, on_step,  # type: ignore[no-untyped-def]
                additive, window, y, v, delayed, back, frac, depth, sd, mean_velocity, min_gap, energy, distance,
                status, stop_vehicle, stop_step):
    rows, n = y.shape
    m = cavs.size
    s, ds, a, raw, work = np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n)), \
        np.empty((rows, n))
    product = np.empty((rows, 2 * n))
    hist = np.empty((rows, depth, 2 * n))
    s_delayed, vd, dsd = np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n))
    pi_buffer, pi_total, pi_command = np.zeros((rows, m, window)), np.zeros((rows, m)), np.zeros((rows, m))
    for b in range(rows):
        _run_row(b, hdv, theta, steps, dt, low, high, length, ell, cavs, leaders, code, params, K, x_eq, on_step,
                 additive, window, y, v, s, ds, a, raw, work, product, delayed, back, frac, hist, s_delayed, vd, dsd,
                 pi_buffer, pi_total, pi_command, sd, mean_velocity, min_gap, energy, distance, status, stop_vehicle,
                 stop_step)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _run_parallel(hdv, theta, steps, dt, low, high, length, ell, cavs, leaders, code, params, K, x_eq, on_step,  # type: ignore[no-untyped-def]
                  additive, window, y, v, delayed, back, frac, depth, sd, mean_velocity, min_gap, energy, distance,
                  status, stop_vehicle, stop_step):
    rows, n = y.shape
    m = cavs.size
    s, ds, a, raw, work = np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n)), \
        np.empty((rows, n))
    product = np.empty((rows, 2 * n))
    hist = np.empty((rows, depth, 2 * n))
    s_delayed, vd, dsd = np.empty((rows, n)), np.empty((rows, n)), np.empty((rows, n))
    pi_buffer, pi_total, pi_command = np.zeros((rows, m, window)), np.zeros((rows, m)), np.zeros((rows, m))
    for b in prange(rows):
        _run_row(b, hdv, theta, steps, dt, low, high, length, ell, cavs, leaders, code, params, K, x_eq, on_step,
                 additive, window, y, v, s, ds, a, raw, work, product, delayed, back, frac, hist, s_delayed, vd, dsd,
                 pi_buffer, pi_total, pi_command, sd, mean_velocity, min_gap, energy, distance, status, stop_vehicle,
                 stop_step)


def run_ring(hdv: Any, theta: NDArray[np.float64], geometry: RingGeometry, controller: EncodedController,
             y0: NDArray[np.float64], v0: NDArray[np.float64], config: SimulationConfig,
             delay: tuple[int, float, int] | None, out: RingOutputs) -> None:
    """Simulate every run (initial ``y0``, ``v0`` of shape ``(B, N)``), writing ``out``'s metrics, stops and final states.

    ``hdv`` is a :func:`~symplatoon.simulation._row_law.row_law` callback, ``theta`` its per-vehicle
    parameters ``(B, P N)``; ``delay``: None, or the HDV delay's sample shift, fraction and the
    history depth (:class:`~symplatoon.simulation._history.Tap`). ``config.threads = 1`` runs a serial
    loop (no thread pool); more run ``prange`` over the runs, as the straight road's backend does.
    """
    rows = y0.shape[0]
    y, v = np.ascontiguousarray(y0, dtype=float).copy(), np.ascontiguousarray(v0, dtype=float).copy()
    stop_step = np.full(rows, -1, dtype=np.int64)
    back, frac, depth = (0, 0.0, 1) if delay is None else delay
    acc = out.acc
    low, high = config.acceleration_bounds
    c = controller
    arguments = (hdv, np.ascontiguousarray(theta, dtype=float), int(config.n_steps), float(config.dt), float(low),
                 float(high), float(geometry.length), float(geometry.vehicle_length),
                 np.ascontiguousarray(geometry.cavs, dtype=np.int64), np.ascontiguousarray(geometry.leaders, dtype=np.int64),
                 int(c.code), np.ascontiguousarray(c.params, dtype=float), np.ascontiguousarray(c.K, dtype=float),
                 np.ascontiguousarray(c.x_eq, dtype=float), int(c.on_step), bool(c.additive), int(c.history), y, v,
                 delay is not None, int(back), float(frac), int(depth), acc.sd, acc.mean_velocity, acc.min_gap,
                 acc.energy, acc.distance, out.status, out.stop_vehicle, stop_step)
    threads = min(config.threads, numba.config.NUMBA_NUM_THREADS, rows)
    if threads <= 1:
        _run_serial(*arguments)
    else:
        if numba.config.THREADING_LAYER == "default" and not os.environ.get("NUMBA_THREADING_LAYER"):
            numba.config.THREADING_LAYER = "forksafe"  # GNU OpenMP aborts a process forked after using it
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            _run_parallel(*arguments)
        finally:
            numba.set_num_threads(previous)
    stopped = stop_step >= 0
    out.stop_time[stopped] = stop_step[stopped] * config.dt
    out.final_positions[:] = y
    out.final_velocities[:] = v
