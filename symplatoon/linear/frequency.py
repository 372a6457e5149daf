"""Frequency grids of the responses, rad/s, and the search of a magnitude's peak on them.

:class:`FrequencyGrid` is the one options class of every frequency grid of the package: the
criterion's (:mod:`symplatoon.criterion.spectra`, its defaults), the LCC analyses'
(:data:`symplatoon.lcc.analysis.LCC_GRID`) and the optimization's. A grid is logarithmic
between two bounds, both included; a peak found on it is refined around the local maximum by
zooms (:func:`refine_maxima` on the nested :attr:`FrequencyGrid.finest` grid, or continuously
by the criterion), and judged against a tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError

__all__ = ["from_db", "to_db", "FrequencyGrid", "check_omega", "interior_maxima", "refine_maxima"]


def check_omega(omega: ArrayLike) -> NDArray[np.float64]:
    """``omega`` as a 1-D float array of finite, non-negative frequencies (rad/s).

    Examples
    --------
    >>> check_omega(0.5).tolist()
    [0.5]
    >>> check_omega([-1.0])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: omega must be a 1-D array of finite, non-negative frequencies (rad/s)
    """
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if omega.ndim != 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ParameterError("omega must be a 1-D array of finite, non-negative frequencies (rad/s)")
    return omega


def to_db(magnitude: ArrayLike) -> NDArray[np.float64]:
    """``20 log10 |G|``: a magnitude in dB (the package's one conversion; scalars give 0-d arrays).

    Examples
    --------
    >>> float(to_db(10.0)), to_db([1.0, 0.1]).tolist()
    (20.0, [0.0, -20.0])
    """
    return 20.0 * np.log10(magnitude)


def from_db(db: ArrayLike) -> NDArray[np.float64]:
    """``10^(dB / 20)``: the magnitude of a value in dB, the inverse of :func:`to_db` (NaN stays NaN).

    Examples
    --------
    >>> float(from_db(20.0)), bool(np.isnan(from_db(float("nan"))))
    (10.0, True)
    """
    return 10.0 ** (np.asarray(db, dtype=float) / 20.0)


@dataclass(frozen=True)
class FrequencyGrid:
    """A logarithmic frequency grid, the zoom that refines a peak on it, and the tolerance of the verdict.

    The defaults are the criterion's (eq. 15-16: 2000 frequencies from 1e-4 to 100 rad/s); the
    LCC analyses use :data:`~symplatoon.lcc.analysis.LCC_GRID` (251 frequencies, 50 per decade,
    from 1e-3 to 100 rad/s), the optimization's NLP ``FrequencyGrid(omega_min=1e-3,
    omega_max=10.0, n_omega=120)`` (its grid only).

    Parameters
    ----------
    omega_min, omega_max : float
        Grid bounds, rad/s (both on the grid).
    n_omega : int
        Number of logarithmically spaced frequencies (:attr:`omega`).
    zoom, levels : int
        The refinement around a local maximum of the grid: ``levels`` times, each time on
        ``2 zoom + 1`` points spanning the two intervals next to the best point so far, so the
        finest spacing is ``1 / zoom^levels`` of the grid's.
    tolerance_db : float
        Allowed peak above 0 dB (the default only absorbs rounding).

    Examples
    --------
    >>> grid = FrequencyGrid(n_omega=17, omega_min=0.01, omega_max=1.0)
    >>> grid.omega[::4].round(4).tolist()
    [0.01, 0.0316, 0.1, 0.3162, 1.0]
    >>> grid.stride, grid.finest.size, bool(np.array_equal(grid.finest[::grid.stride], grid.omega))
    (256, 4097, True)
    >>> FrequencyGrid(omega_min=1.0, omega_max=0.5)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: omega_max must be > 1; got 0.5
    >>> FrequencyGrid(zoom=1)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: zoom must be >= 2; got 1
    """

    omega_min: float = 1e-4
    omega_max: float = 100.0
    n_omega: int = 2000
    zoom: int = 16
    levels: int = 2
    tolerance_db: float = 1e-6

    def __post_init__(self) -> None:
        low = real("omega_min", self.omega_min, low=0.0, low_open=True)
        object.__setattr__(self, "omega_min", low)
        object.__setattr__(self, "omega_max", real("omega_max", self.omega_max, low=low, low_open=True))
        object.__setattr__(self, "n_omega", integer("n_omega", self.n_omega, low=2))
        object.__setattr__(self, "zoom", integer("zoom", self.zoom, low=2))
        object.__setattr__(self, "levels", integer("levels", self.levels, low=1, high=4))
        object.__setattr__(self, "tolerance_db", real("tolerance_db", self.tolerance_db, low=0.0))

    @property
    def omega(self) -> NDArray[np.float64]:
        """The grid, rad/s: ``logspace(log10 omega_min, log10 omega_max, n_omega)``."""
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max), self.n_omega)

    @property
    def stride(self) -> int:
        """Points of :attr:`finest` per interval of the grid, ``zoom^levels``."""
        return self.zoom ** self.levels

    @property
    def finest(self) -> NDArray[np.float64]:
        """Every frequency the zoom of :func:`refine_maxima` can visit: the grid, :attr:`stride` times denser.

        Its every :attr:`stride`-th point is :attr:`omega`, bit for bit when the stride is a
        power of two (the defaults), to rounding otherwise.
        """
        return np.logspace(math.log10(self.omega_min), math.log10(self.omega_max),
                           (self.n_omega - 1) * self.stride + 1)

    @property
    def magnitude_limit(self) -> float:
        """``|G|`` allowed by :attr:`tolerance_db`, ``10^(tolerance_db / 20)``."""
        return float(from_db(self.tolerance_db))


def interior_maxima(values: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Where a row of ``values`` has an interior local maximum (``>`` left, ``>=`` right).

    A plateau counts at its left end, even one that rises again (refining it only costs time).

    Examples
    --------
    >>> interior_maxima(np.array([0.0, 2.0, 1.0, 3.0, 3.0, 4.0])).tolist()
    [False, True, False, True, False, False]
    """
    mask = np.zeros(values.shape, dtype=bool)
    mask[..., 1:-1] = (values[..., 1:-1] > values[..., :-2]) & (values[..., 1:-1] >= values[..., 2:])
    return mask


def refine_maxima(values: Callable[[NDArray[np.intp], NDArray[np.intp]], NDArray[np.float64]],
                  start: NDArray[np.intp], grid: FrequencyGrid) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """Zoom around the :attr:`~FrequencyGrid.finest`-grid indices ``start`` (one maximum per row).

    ``values(rows, index)`` evaluates the objective of each row at finest-grid indices (arrays
    of the same shape). Each level ``l = levels - 1 .. 0`` tries ``2 zoom + 1`` points
    ``zoom^l`` finest steps apart around the best so far (clipped to the grid) and keeps a
    strictly better one. Returns the best value and its finest-grid index per row.

    Examples
    --------
    A parabola peaking at finest index 300 of a 3-point grid (stride 256), found from index 256:

    >>> grid = FrequencyGrid(n_omega=3)
    >>> best, index = refine_maxima(lambda rows, i: -((i - 300.0) ** 2), np.array([256]), grid)
    >>> float(best[0]), index.tolist()
    (-0.0, [300])
    """
    rows = np.arange(start.size)
    size = (grid.n_omega - 1) * grid.stride + 1  # of the finest grid
    best = start.copy()
    best_value = values(rows[:, None], best[:, None])[:, 0]
    for level in range(grid.levels - 1, -1, -1):
        offsets = grid.zoom ** level * np.arange(-grid.zoom, grid.zoom + 1)
        index = np.clip(best[:, None] + offsets, 0, size - 1)
        trial = values(np.broadcast_to(rows[:, None], index.shape), index)
        pick = np.argmax(trial, axis=1)
        better = trial[rows, pick] > best_value
        best = np.where(better, index[rows, pick], best)
        best_value = np.where(better, trial[rows, pick], best_value)
    return best_value, best
