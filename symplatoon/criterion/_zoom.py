"""The zoom that refines a grid peak of :meth:`SubsystemSpectra.evaluate <symplatoon.criterion.spectra.SubsystemSpectra.evaluate>`.

Around a row's grid peak at index ``i``, ``levels`` zooms of ``2 zoom + 1`` points each: the first
spans ``[omega_{i-1}, omega_{i+1}]`` (logarithmically), each next one the two intervals next to the
best point so far (:class:`~symplatoon.linear.frequency.FrequencyGrid`). Two things make it cheap
without changing a number:

- a zoom's points depend only on the grid index and the zoom's path from it, so their
  log-magnitudes are kept per spectra (:func:`local_moments`): flows at nearby rates and the
  steps of a bisection come back to them;
- for one flow at the default two levels (:func:`refine_one`, every :meth:`at
  <symplatoon.criterion.stability.StringStabilityAnalysis.at>`), the second zoom's points around
  the first zoom's best point as the grid's parabola predicts it (and its neighbor on the
  vertex's side, :func:`guess_pair`) are evaluated with the first zoom's, in one sweep; after a
  wrong guess they are evaluated on their own.

The chain sweep treats every frequency alike, so a point evaluated with others has the value it
has alone (the tests hold the fast paths to the zoom written out).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from .spectra import SubsystemSpectra

#: ``20 / ln 10``: dB per neper, so that ``20 log10 |G| = DB_PER_NEPER * ln |G|``.
DB_PER_NEPER = 20.0 / math.log(10.0)
#: Refinement rows (one zoom level of one flow) kept per spectra.
LOCAL_ROWS = 256

Moments = tuple[NDArray[np.float64], NDArray[np.float64]]


def guess_pair(left: float, middle: float, right: float, zoom: int) -> list[int]:
    """The first zoom's point (``0..2 zoom``) nearest the vertex of the parabola through a grid peak
    (``left < middle >= right``), then its neighbor on the vertex's side (within the zoom's points).

    The first zoom's best point is nearly always one of the two; a wrong guess costs one more
    sweep and changes no value.
    """
    curvature = left - 2.0 * middle + right
    offset = 0.5 * (left - right) / curvature if curvature < 0.0 else 0.0
    vertex = zoom * (1.0 + min(max(offset, -1.0), 1.0)) if math.isfinite(offset) else float(zoom)
    guess = round(vertex)
    side = guess + 1 if vertex > guess else guess - 1
    return [guess, side if 0 <= side <= 2 * zoom else 2 * guess - side]


def local_moments(spectra: SubsystemSpectra, blocks: Sequence[NDArray[np.float64]],
                  active: NDArray[np.bool_]) -> list[Moments]:
    """``spectra.log_moments`` of blocks of zoom points ``(R, L)``, shapes ``(K, R, L)``, each row kept.

    The rows not yet known are computed in one call, one after the other (as one block of rows
    always was), ``active`` the same mask.
    """
    cache = spectra.__dict__.setdefault("_local", {})
    mask = active.tobytes()
    keys = [[(mask, row.tobytes()) for row in block] for block in blocks]
    missing: dict[tuple[bytes, bytes], NDArray[np.float64]] = {}
    for block, block_keys in zip(blocks, keys):
        for row, key in zip(block, block_keys):
            if key not in cache:
                missing.setdefault(key, row)
    if missing:
        logs, errors = spectra.log_moments(np.concatenate(list(missing.values())), active=active)
        if len(cache) + len(missing) > LOCAL_ROWS:
            cache.clear()
        start = 0
        for key, row in missing.items():
            cache[key] = (logs[:, start:start + row.size], errors[:, start:start + row.size])
            start += row.size
    out = []
    for block_keys in keys:
        if len(block_keys) == 1:
            logs, errors = cache[block_keys[0]]
            out.append((logs[:, None], errors[:, None]))
        else:
            out.append((np.stack([cache[key][0] for key in block_keys], axis=1),
                        np.stack([cache[key][1] for key in block_keys], axis=1)))
    return out


def values_db(weights: NDArray[np.float64], moments: Moments, band: float) -> NDArray[np.float64]:
    """The aggregates in dB of rows ``weights`` ``(R, K)`` on their zoom points (``moments`` ``(K, R, L)``)."""
    logs, errors = moments
    values = DB_PER_NEPER * np.einsum("rk,krl->rl", weights, logs)
    if band:
        values = values + band * DB_PER_NEPER * np.sqrt(np.einsum("rk,krl->rl", weights ** 2, errors**2))
    return values


def refine_rows(spectra: SubsystemSpectra, weights: NDArray[np.float64], magnitude: NDArray[np.float64],
                index: NDArray[np.intp], rows: NDArray[np.intp], band: float, local_w: NDArray[np.float64],
                local_db: NDArray[np.float64]) -> None:
    """Every zoom of the rows ``rows`` (grid peaks ``index``), written into ``local_w`` and ``local_db``."""
    grid = spectra.frequency_grid
    width = 2 * grid.zoom + 1
    logw, fractions = spectra._zoom_grid(width)
    low, high = logw[index[rows] - 1], logw[index[rows] + 1]
    active = np.any(weights[rows] != 0.0, axis=0)
    for level in range(grid.levels):
        points = 10.0 ** (low[:, None] + (high - low)[:, None] * fractions)
        values = values_db(weights[rows], local_moments(spectra, [points], active)[0], band)
        local_w[rows, level * width:(level + 1) * width] = points
        local_db[rows, level * width:(level + 1) * width] = values
        best = np.log10(points[np.arange(rows.size), np.argmax(values, axis=1)])
        step = (high - low) / (2 * grid.zoom)
        low, high = best - step, best + step


def refine_one(spectra: SubsystemSpectra, weights: NDArray[np.float64], magnitude: NDArray[np.float64], i: int,
               band: float, local_w: NDArray[np.float64], local_db: NDArray[np.float64]) -> None:
    """The two zooms around grid index ``i`` of one row ``weights`` ``(1, K)`` into ``local_w``, ``local_db`` ``(L,)``.

    :func:`refine_rows`'s arithmetic on scalars where it had one-element arrays (the same IEEE
    operations); the second zoom's points around the guessed best point and its neighbor come
    with the first zoom's, in one sweep.
    """
    width = 2 * spectra.frequency_grid.zoom + 1
    logw, fractions = spectra._zoom_grid(width)
    zoom = (width - 1) // 2
    active = weights[0] != 0.0
    low, high = logw[i - 1], logw[i + 1]
    points = 10.0 ** (low + (high - low) * fractions)
    step = (high - low) / (2 * zoom)
    guesses = guess_pair(*magnitude[i - 1:i + 2].tolist(), zoom)
    following = []
    for guess in guesses:
        best = np.log10(points[guess])
        low1, high1 = best - step, best + step
        following.append(10.0 ** (low1 + (high1 - low1) * fractions))
    found = local_moments(spectra, [points[None]] + [f[None] for f in following], active)
    values = values_db(weights, found[0], band)[0]
    chosen = int(np.argmax(values))
    if chosen in guesses:
        second, moments = following[guesses.index(chosen)], found[1 + guesses.index(chosen)]
    else:
        best = np.log10(points[chosen])
        low1, high1 = best - step, best + step
        second = 10.0 ** (low1 + (high1 - low1) * fractions)
        moments = local_moments(spectra, [second[None]], active)[0]
    local_w[:width], local_w[width:] = points, second
    local_db[:width], local_db[width:] = values, values_db(weights, moments, band)[0]
