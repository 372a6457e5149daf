"""The fused numba stepping loop of the semi-implicit Euler scheme (the ``"numba"`` backend).

Imported only when that backend runs; ``import symplatoon`` never imports numba.

One jitted function advances every realization of a batch (``prange`` over rows) through all
steps and, per step, does what the numpy kernel (:class:`~symplatoon.simulation._numpy.NumpyKernel`)
does: gaps and ``ds``, the HDV / CACC / platoon-CAV accelerations, clipping, the velocity
floor, the position update, the head profile, the metrics of
:class:`~symplatoon.simulation.metrics.MetricAccumulator` and the collision / non-finite
checks, in the same order and with the same rounding (fastmath off, numpy's error model, and
the per-sample sums over vehicles in numpy's pairwise order). The laws come from the models'
sympy expressions: the CACC law as the CAV model's
:meth:`~symplatoon.models.CarFollowingModel.compiled_acceleration`, the HDV law as a row
callback (:func:`symplatoon.simulation._row_law.row_law`: the whole row at once, vectorized,
with ``cos``/``sin`` kernels within about an ulp but not libm's bits). So the two backends
agree to rounding, not bit for bit (the tests check 1e-9 and the same stops); with OVM the
paper setup's metrics even come out bit-identical (measured, docs/simulation.md).

The models enter as C callbacks of fixed types, so the loop compiles once, and is cached
on disk (``cache=True``), for every model; a process pays the compilation (seconds) once,
and each law's callback (a fraction of a second).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numba
import numpy as np
from numba import prange
from numba.extending import intrinsic
from numpy.typing import NDArray

from ._layout import CACC, PLATOON, RowTables
from .metrics import MetricAccumulator

__all__ = ["callback", "run_euler"]

_SIGNATURE = numba.types.float64(numba.types.float64, numba.types.float64, numba.types.float64)
_OK, _COLLISION, _NON_FINITE = 0, 1, 2  # results.Status codes
#: ``s > h v (1 + 1e-12)`` implies ``fl(s / v) > h`` whatever the rounding (NaN and inf fail the test).
_NO_CLOSER = 1.0 + 1e-12


@lru_cache(maxsize=128)
def callback(jitted: Any) -> Any:
    """A C callback ``float64(float64, float64, float64)`` calling ``jitted`` (a model's compiled law)."""

    def call(s: float, ds: float, v: float) -> float:
        return jitted(s, ds, v)

    return numba.cfunc(_SIGNATURE, error_model="numpy")(call)


@intrinsic
def _data(typingctx, array):  # type: ignore[no-untyped-def]
    """The data pointer of a contiguous 1-D float64 array (to hand a row to a C callback)."""

    def codegen(context, builder, signature, arguments):  # type: ignore[no-untyped-def]
        return context.make_array(signature.args[0])(context, builder, arguments[0]).data

    return numba.types.CPointer(numba.types.float64)(array), codegen


@numba.njit(cache=True, error_model="numpy", inline="always")
def _max(a: float, b: float) -> float:  # np.maximum: NaN wins
    return a if (a > b or a != a) else b


@numba.njit(cache=True, error_model="numpy", inline="always")
def _min(a: float, b: float) -> float:  # np.minimum: NaN wins
    return a if (a < b or a != a) else b


@numba.njit(cache=True, error_model="numpy", inline="always")
def _fmin(a: float, b: float) -> float:  # np.fmin: NaN loses
    return a if (a <= b or b != b) else b


@numba.njit(cache=True, error_model="numpy")
def _block_sum(a, lo, n):  # type: ignore[no-untyped-def]
    """numpy's pairwise leaf (``n <= 128``): 8 partial sums combined as a tree, then the rest."""
    if n < 8:
        total = 0.0
        for i in range(lo, lo + n):
            total += a[i]
        return total
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    whole = lo + n - n % 8
    while i < whole:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        total += a[i]
        i += 1
    return total


@numba.njit(cache=True, error_model="numpy")
def _sum(a, lo, n):  # type: ignore[no-untyped-def]
    """``a[lo:lo + n].sum()`` in numpy's pairwise order, bit for bit.

    numpy halves a range longer than 128 (the first half a multiple of 8 long) and adds the
    two sums; the recursion is unrolled into an explicit stack (numba's cache and recursion
    do not mix).
    """
    if n <= 128:
        return _block_sum(a, lo, n)
    starts = np.empty(64, dtype=np.int64)
    sizes = np.empty(64, dtype=np.int64)
    stage = np.zeros(64, dtype=np.int8)  # 0: not split, 1: left half pending, 2: right half pending
    left = np.empty(64)
    top = 0
    starts[0], sizes[0] = lo, n
    while True:
        if sizes[top] > 128 and stage[top] == 0:
            half = sizes[top] // 2
            half -= half % 8
            stage[top] = 1
            top += 1
            starts[top], sizes[top], stage[top] = starts[top - 1], half, 0
            continue
        value = _block_sum(a, starts[top], sizes[top])
        while True:  # hand the finished frame's value to its parent
            top -= 1
            if top < 0:
                return value
            if stage[top] == 1:
                left[top] = value
                stage[top] = 2
                half = sizes[top] // 2
                half -= half % 8
                top += 1
                starts[top], sizes[top], stage[top] = starts[top - 1] + half, sizes[top - 1] - half, 0
                break
            value = left[top] + value


@numba.njit(cache=True, error_model="numpy")
def _first_bad_gap(b, z, n):  # type: ignore[no-untyped-def]
    """``argmax(~(s > 0)) + 1`` of row ``b``: the vehicle whose gap failed."""
    for j in range(n):
        if not z[b, j] > 0.0:
            return j + 1
    return 1


@numba.njit(cache=True, error_model="numpy")
def _collision_status(b, z):  # type: ignore[no-untyped-def]
    """COLLISION if every gap and velocity of row ``b`` is finite, else NON_FINITE."""
    for q in range(z.shape[1]):
        if not np.isfinite(z[b, q]):
            return _NON_FINITE
    return _COLLISION


@numba.njit(cache=True, error_model="numpy")
def _first_non_finite_velocity(b, z, n):  # type: ignore[no-untyped-def]
    for q in range(n + 1):
        if not np.isfinite(z[b, n + q]):
            return q
    return 0


@numba.njit(cache=True, error_model="numpy")
def _absolute_deviation(dev, n, mean):  # type: ignore[no-untyped-def]
    """``sum_i |dev_i - mean|`` (``dev`` is one row's ``v_i - v*``, overwritten)."""
    for j in range(n):
        dev[j] = abs(dev[j] - mean)
    return _sum(dev, 0, n)


@numba.njit(cache=True, error_model="numpy")
def _advance(b, y, z, ds, dev, square, accel, head, dt, v_eq, vmax, vmin):  # type: ignore[no-untyped-def]
    """One Euler update of row ``b`` fused with the next sample's gaps, ds and velocity sums.

    Returns ``(sum_i (v_i - v*), sum_i (v_i - v*)^2, min_i s_i, min_i s_i / v_i)`` of the new
    sample (NaN-propagating minima, as numpy's ``min``); ``vmax``/``vmin`` are updated here.
    """
    n = ds.shape[1]
    gap, headway = np.inf, np.inf
    z[b, n] = head
    y[b, 0] += head * dt
    vmax[b, 0] = _max(vmax[b, 0], head)
    vmin[b, 0] = _min(vmin[b, 0], head)
    for q in range(1, n + 1):
        v = z[b, n + q] + accel[b, q - 1] * dt
        v = 0.0 if v < 0.0 else v
        z[b, n + q] = v
        y[b, q] += v * dt
        vmax[b, q] = _max(vmax[b, q], v)
        vmin[b, q] = _min(vmin[b, q], v)
        d = v - v_eq
        dev[b, q - 1] = d
        square[b, q - 1] = d * d
        s = y[b, q - 1] - y[b, q]
        z[b, q - 1] = s
        ds[b, q - 1] = z[b, n + q - 1] - v
        gap = _min(gap, s)
        if not s > headway * v * _NO_CLOSER:  # else s / v > headway for sure: spare the division
            headway = _min(headway, s / v)
    return _sum(dev[b], 0, n), _sum(square[b], 0, n), gap, headway


@numba.njit(cache=True, error_model="numpy")
def _delayed_rows(b, k, z, hist, zd, dsd, back, frac):  # type: ignore[no-untyped-def]
    """Store sample ``k`` of row ``b`` in its ring buffer and read the delayed rows ``zd[b, c]`` and their ds.

    Delay ``c`` reads ``(1 - f) z_{k-m} + f z_{k-m-1}`` (``m = back[c]``, ``f = frac[c]``; the sample
    itself when ``f = 0``), as :class:`~symplatoon.simulation._history.DelayHistory` does; sample 0
    fills every slot (the history before t = 0).
    """
    depth = hist.shape[1]
    n = dsd.shape[2]
    width = z.shape[1]
    for slot in range(depth if k == 0 else 1):
        here = slot if k == 0 else k % depth
        for q in range(width):
            hist[b, here, q] = z[b, q]
    for c in range(back.size):
        m, f = back[c], frac[c]
        first = max(k - m, 0) % depth
        if f == 0.0:
            for q in range(width):
                zd[b, c, q] = hist[b, first, q]
        else:
            second = max(k - m - 1, 0) % depth
            for q in range(width):
                zd[b, c, q] = (1.0 - f) * hist[b, first, q] + f * hist[b, second, q]
        for j in range(n):
            dsd[b, c, j] = zd[b, c, n + j] - zd[b, c, n + j + 1]


@numba.njit(cache=True, error_model="numpy")
def _accelerations(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, zh, dsh, zc, dsc, zs, za,  # type: ignore[no-untyped-def]
                   low, high, out, theta):
    """Clipped accelerations of row ``b`` from the rows the laws read.

    ``zh``/``dsh`` (the HDV law), ``zc``/``dsc`` (CACC), ``zs`` (a platoon CAV's feedback on the
    other members) and ``za`` (on its own two states) are row states ``[s, v]`` and their ds:
    the current ones without delays, the delayed ones otherwise. The HDV law is evaluated for
    the whole row first (one vectorized call, into ``out``); each vehicle then takes it, the
    CACC law or its platoon feedback. ``theta[b]`` holds the row's HDV parameters (read by a
    parameterized row law only).
    """
    n = dsh.shape[0]
    hdv(_data(zh), _data(dsh), _data(zh[n + 1:]), _data(theta[b]), _data(out[b]), n)
    for j in range(n):
        role = kind[b, j]
        if role == CACC:
            a = cav(zc[j], dsc[j], zc[n + 1 + j])
        elif role == PLATOON:
            c = platoon[b, j]
            a = 0.0
            for e in range(start[c], start[c + 1]):
                a += (za[index[e]] if own[e] else zs[index[e]]) * weight[e]
            a = a + offset[c]
            if additive:
                a = a + out[b, j]
        else:
            a = out[b, j]
        if a < low:
            a = low
        elif a > high:
            a = high
        out[b, j] = a


@numba.njit(cache=True, error_model="numpy")
def _run_row(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, y, z, ds, dev, square, accel,  # type: ignore[no-untyped-def]
             head, dt, low, high, v_eq, sumsq, sumabs, samples, vmax, vmin, min_gap, min_headway, status,
             stop_vehicle, stop_step, delayed, hist, zd, dsd, back, frac, theta):
    """All steps of realization ``b``, in the order of the numpy kernel's ``run_block``."""
    n = kind.shape[1]
    steps = head.size - 1
    accel[b, :] = 0.0  # sample 0: an update with dt = 0 changes no bit, it only fills s, ds and the sums
    total, squares, gap, headway = _advance(b, y, z, ds, dev, square, accel, z[b, n], 0.0, v_eq, vmax, vmin)
    for k in range(steps + 1):
        # sample k: velocities (checked from k = 1 on, as the numpy engine does), then gaps
        sumsq[b] += _max(squares - total * total / n, 0.0)
        sumabs[b] += _absolute_deviation(dev[b], n, total / n)
        samples[b] += 1
        if k and not np.isfinite(squares):
            status[b] = _NON_FINITE
            stop_vehicle[b] = _first_non_finite_velocity(b, z, n)
            stop_step[b] = k
            return
        min_gap[b] = _fmin(min_gap[b], gap)
        min_headway[b] = _fmin(min_headway[b], headway)
        if not gap > 0.0:
            status[b] = _collision_status(b, z)
            stop_vehicle[b] = _first_bad_gap(b, z, n)
            stop_step[b] = k
            return
        if k == steps:
            return
        if delayed:
            _delayed_rows(b, k, z, hist, zd, dsd, back, frac)
            _accelerations(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, zd[b, 0], dsd[b, 0],
                           zd[b, 1], dsd[b, 1], zd[b, 1], zd[b, 2], low, high, accel, theta)
        else:
            _accelerations(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, z[b], ds[b], z[b],
                           ds[b], z[b], z[b], low, high, accel, theta)
        total, squares, gap, headway = _advance(b, y, z, ds, dev, square, accel, head[k + 1], dt, v_eq, vmax, vmin)


@numba.njit(cache=True, error_model="numpy")
def _run_serial(hdv, cav, kind, platoon, start, index, weight, offset, own, additive, y, z, head, dt, low, high, v_eq,  # type: ignore[no-untyped-def]
                sumsq, sumabs, samples, vmax, vmin, min_gap, min_headway, status, stop_vehicle, stop_step, delayed,
                hist, zd, dsd, back, frac, theta):
    ds, dev, square, accel = np.empty(kind.shape), np.empty(kind.shape), np.empty(kind.shape), np.empty(kind.shape)
    for b in range(kind.shape[0]):
        _run_row(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, y, z, ds, dev, square, accel,
                 head, dt, low, high, v_eq, sumsq, sumabs, samples, vmax, vmin, min_gap, min_headway, status,
                 stop_vehicle, stop_step, delayed, hist, zd, dsd, back, frac, theta)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def _run_parallel(hdv, cav, kind, platoon, start, index, weight, offset, own, additive, y, z, head, dt, low, high,  # type: ignore[no-untyped-def]
                  v_eq, sumsq, sumabs, samples, vmax, vmin, min_gap, min_headway, status, stop_vehicle, stop_step,
                  delayed, hist, zd, dsd, back, frac, theta):
    ds, dev, square, accel = np.empty(kind.shape), np.empty(kind.shape), np.empty(kind.shape), np.empty(kind.shape)
    for b in prange(kind.shape[0]):
        _run_row(b, hdv, cav, kind, platoon, start, index, weight, offset, own, additive, y, z, ds, dev, square, accel,
                 head, dt, low, high, v_eq, sumsq, sumabs, samples, vmax, vmin, min_gap, min_headway, status,
                 stop_vehicle, stop_step, delayed, hist, zd, dsd, back, frac, theta)


def run_euler(hdv: Any, cav: Any, tables: RowTables, additive: bool, head: NDArray[np.float64], dt: float,
              bounds: tuple[float, float], v_eq: float, threads: int,
              delays: tuple[Sequence[int], Sequence[float], int] | None = None,
              theta: NDArray[np.float64] | None = None,
              ) -> tuple[MetricAccumulator, NDArray[np.int8], NDArray[np.int64], NDArray[np.int64]]:
    """Simulate every row of ``tables``; returns the accumulator, status, stop vehicle and stop step (-1: none).

    ``delays``: None (no delays), or the sample shifts ``m`` and fractions ``f`` of the HDV,
    CAV and actuation delays (:class:`~symplatoon.simulation._history.Tap`) and the ring-buffer
    depth; each row then keeps ``depth`` samples of its state. ``theta``: ``(B, P N)``, row ``b``'s HDV
    parameters for a parameterized ``hdv`` law (parameter ``p`` of vehicle ``i`` at ``p N + i``).

    ``hdv`` is a :func:`~symplatoon.simulation._row_law.row_law`, ``cav`` a :func:`callback`;
    ``head`` holds the head velocity at the samples ``0..K``. ``threads = 1`` runs a serial loop (numba starts no thread pool); more
    run ``prange`` over the rows with that many threads, on a fork-safe threading layer
    unless one was chosen (``NUMBA_THREADING_LAYER``), so process pools forked afterwards work.
    """
    rows, n = tables.kind.shape
    acc = MetricAccumulator(rows, n, v_eq)
    z = np.empty((rows, 2 * n + 1))
    z[:, n:] = v_eq
    y = tables.y0.copy()
    status = np.zeros(rows, dtype=np.int8)
    stop_vehicle = np.full(rows, -1, dtype=np.int64)
    stop_step = np.full(rows, -1, dtype=np.int64)
    if delays is None:
        back, frac, hist, zd, dsd = np.zeros(0, np.int64), np.zeros(0), np.empty((0, 1, 0)), np.empty((0, 0, 0)), \
            np.empty((0, 0, 0))
    else:
        back, frac = np.asarray(delays[0], dtype=np.int64), np.asarray(delays[1], dtype=float)
        hist = np.empty((rows, delays[2], 2 * n + 1))
        zd, dsd = np.empty((rows, back.size, 2 * n + 1)), np.empty((rows, back.size, n))
    arguments = (hdv, cav, tables.kind, tables.platoon, tables.start, tables.index, tables.weight, tables.offset,
                 tables.own, additive, y, z, np.ascontiguousarray(head, dtype=float), float(dt), float(bounds[0]),
                 float(bounds[1]), float(v_eq), acc.sumsq, acc.sumabs, acc.samples, acc.vmax, acc.vmin, acc.min_gap,
                 acc.min_headway, status, stop_vehicle, stop_step, delays is not None, hist, zd, dsd, back, frac,
                 np.zeros((rows, 1)) if theta is None else np.ascontiguousarray(theta, dtype=float))
    threads = min(threads, numba.config.NUMBA_NUM_THREADS, rows)
    if threads <= 1:  # no thread pool at all: a later fork (process pools) stays safe
        _run_serial(*arguments)
        return acc, status, stop_vehicle, stop_step
    if numba.config.THREADING_LAYER == "default" and not os.environ.get("NUMBA_THREADING_LAYER"):
        numba.config.THREADING_LAYER = "forksafe"  # GNU OpenMP aborts a process forked after using it
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        _run_parallel(*arguments)
    finally:
        numba.set_num_threads(previous)
    return acc, status, stop_vehicle, stop_step
