"""Gain-region maps of leading cruise control: where a grid of ``(mu, k)`` is magnitude bounded, plant stable, both.

One monitored vehicle's gains ``(mu, k)`` run over a grid, the other gains stay fixed. Every
grid point is decided exactly from the affine structure of :class:`~symplatoon.lcc.affine.AffineResponse`
(the verdicts are those of :mod:`symplatoon.lcc.analysis`; string stable is both):

- **plant stability**: the characteristic polynomial ``p0 + mu p1 + k p2`` is affine in the
  gains, so its coefficients for a whole chunk of points are one broadcast, and a vectorized
  Routh-Hurwitz test (all first-column entries positive) decides it: ``O(n^2)`` array operations
  per chunk, against a batched ``eigvals`` of ``(P, n, n)`` matrices that costs about 100 times
  more. :func:`hurwitz` is checked against eigenvalues in the tests;
- **magnitude bound**: ``|G(jw)| <= L`` iff ``|N|^2 - L^2 |D|^2 <= 0``, a quadratic in
  ``(mu, k)`` whose six coefficients per frequency are computed once
  (:meth:`~symplatoon.lcc.affine.AffineResponse.quadratic_forms`). On the coarse grid of the
  :class:`~symplatoon.linear.frequency.FrequencyGrid` (:data:`~symplatoon.lcc.analysis.LCC_GRID` by
  default) the forms of a chunk of points are one matrix product (points x 6) @ (6 x frequencies).
  A point is unbounded as soon as one value is positive (an exact witness) or the ``w -> 0``
  coefficient is (decided analytically); every interior local maximum of the others is refined
  by zooming on the grid's finest grid (:func:`~symplatoon.linear.frequency.refine_maxima`, forms
  precomputed there too), and only a point whose refined maxima all stay ``<= 0`` is magnitude
  bounded.

**With delays** (the setup's ``delays``) the response keeps its affine form per frequency and the
magnitude test is unchanged, but the characteristic function is a quasi-polynomial, so plant stability is
decided by D-subdivision instead of Routh-Hurwitz (:func:`~symplatoon.lcc.crossings.plant_stability`:
the curves where a root crosses the imaginary axis cut the grid into regions, one rightmost-root
search per region). Zero delays take the delay-free route, bit for bit.

Chunks of ``mu`` rows are independent tasks, so a map runs on any
``concurrent.futures.Executor`` (a dask cluster's ``client.get_executor()`` included); each chunk
holds at most ``chunk_points`` points, which bounds the memory (about 3 kB per point with the
default grid of 251 frequencies).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._progress import progress_bar
from .._validation import integer, real
from ..design.static import StaticGainDesign
from ..errors import ParameterError
from ..linear.frequency import FrequencyGrid, interior_maxima, refine_maxima
from ..setup import TrafficSetup
from ..traffic.delays import Delays
from ..traffic.topology import Platoon
from .affine import AffineResponse, _forms
from .analysis import _grid, _lcc_plant
from .crossings import gain_axis

__all__ = ["MAX_POINTS", "RegionMap", "grid_axis", "hurwitz", "region_map"]

#: Largest grid the command line accepts without ``--force``.
MAX_POINTS = 10 ** 8
#: Points per task by default (bounds the memory of one chunk to about 0.3 GB).
CHUNK_POINTS = 1 << 16


def grid_axis(low: float, high: float, step: float, *, name: str = "range") -> NDArray[np.float64]:
    """``low, low + step, ...`` up to and including ``high`` (added when the steps miss it).

    Examples
    --------
    >>> grid_axis(-1.0, 1.0, 0.5).tolist()
    [-1.0, -0.5, 0.0, 0.5, 1.0]
    >>> grid_axis(0.0, 1.0, 0.4).tolist()
    [0.0, 0.4, 0.8, 1.0]
    >>> grid_axis(1.0, 1.0, 0.1, name="--mu-range")
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --mu-range: expected LO < HI; got LO = 1, HI = 1
    """
    return _axis(low, high, step, axis_size(low, high, step, name=name))


def axis_size(low: float, high: float, step: float, *, name: str = "range") -> int:
    """Number of points of :func:`grid_axis` (validated; computed without building the axis).

    Examples
    --------
    >>> axis_size(-10, 10, 0.02)
    1001
    """
    low, high = real(f"{name} LO", low), real(f"{name} HI", high)
    step = real(f"{name}: step", step)
    if not low < high:
        raise ParameterError(f"{name}: expected LO < HI; got LO = {low:g}, HI = {high:g}")
    if not step > 0:
        raise ParameterError(f"{name}: the step must be > 0; got {step:g}")
    whole = math.floor((high - low) / step + 1e-9)
    reaches = abs(low + whole * step - high) <= 1e-9 * max(abs(low), abs(high), step)
    return whole + 1 if reaches else whole + 2


def _axis(low: float, high: float, step: float, size: int) -> NDArray[np.float64]:
    values = low + step * np.arange(size, dtype=float)
    values[-1] = high
    return values


def hurwitz(coefficients: ArrayLike) -> NDArray[np.bool_]:
    """Whether each polynomial (rows, highest power first, leading coefficient > 0) is Hurwitz.

    The Routh array, vectorized over rows: stable iff every first-column entry is strictly
    positive. A zero or negative entry (a root on or right of the imaginary axis) is unstable.

    Examples
    --------
    >>> hurwitz([[1.0, 3.0, 3.0, 1.0], [1.0, 0.0, 1.0, 0.0], [1.0, 1.0, 2.0, 8.0]]).tolist()
    [True, False, False]
    """
    a = np.atleast_2d(np.asarray(coefficients, dtype=float))
    if a.shape[1] < 2:
        return np.ones(a.shape[0], dtype=bool)
    width = (a.shape[1] + 1) // 2
    top = np.zeros((a.shape[0], width))
    bottom = np.zeros((a.shape[0], width))
    top[:, :a[:, 0::2].shape[1]] = a[:, 0::2]
    bottom[:, :a[:, 1::2].shape[1]] = a[:, 1::2]
    stable = a[:, 0] > 0
    for _ in range(a.shape[1] - 1):
        pivot = bottom[:, 0]
        stable &= pivot > 0
        safe = np.where(pivot > 0, pivot, 1.0)
        following = np.zeros_like(top)
        following[:, :-1] = top[:, 1:] - (top[:, 0] / safe)[:, None] * bottom[:, 1:]
        top, bottom = bottom, following
    return stable


@dataclass(frozen=True, eq=False)
class _Chunk:
    """One task: the precomputed structure and a block of ``mu`` rows (plain arrays: picklable)."""

    forms: NDArray[np.float64]  # (6, finest frequencies)
    upper: NDArray[np.float64]  # (6, coarse frequencies): each form's largest value the refinement can visit
    lower: NDArray[np.float64]  # and its smallest
    low: NDArray[np.float64]  # (6,)
    parts: NDArray[np.float64] | None  # (3, n + 1); None: plant stability is decided elsewhere (delays)
    mu: NDArray[np.float64]
    k: NDArray[np.float64]
    frequency_grid: FrequencyGrid


def _monomials(mu: NDArray[np.float64], k: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([np.ones_like(mu), mu, k, mu * mu, mu * k, k * k])


def _evaluate(chunk: _Chunk) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """``(magnitude_bounded, plant_stable)`` of the chunk's points, shape ``(len(mu), len(k))``."""
    mu = np.repeat(chunk.mu, chunk.k.size)
    k = np.tile(chunk.k, chunk.mu.size)
    shape = (chunk.mu.size, chunk.k.size)
    if chunk.parts is None:
        plant = np.zeros(mu.size, dtype=bool)
    else:
        plant = hurwitz(chunk.parts[0] + mu[:, None] * chunk.parts[1] + k[:, None] * chunk.parts[2])
    z = _monomials(mu, k)
    stride = chunk.frequency_grid.stride
    bounded = (chunk.low @ z) <= 0.0
    candidates = np.flatnonzero(bounded)
    coarse = chunk.forms[:, ::stride]
    values = z[:, candidates].T @ coarse
    bounded[candidates] = np.max(values, axis=1) <= 0.0
    keep = np.max(values, axis=1) <= 0.0
    candidates, values = candidates[keep], values[keep]
    rows, peaks = np.nonzero(interior_maxima(values))
    zc = z[:, candidates[rows]]
    # the same sum as `at` below, term by term no smaller: where it is <= 0, so is every refined value
    bound = np.sum(np.where(zc >= 0.0, zc * chunk.upper[:, peaks], zc * chunk.lower[:, peaks]), axis=0)
    rows, peaks, zc = rows[bound > 0.0], peaks[bound > 0.0], zc[:, bound > 0.0]
    if rows.size:

        def at(row: NDArray[np.intp], index: NDArray[np.intp]) -> NDArray[np.float64]:
            return np.sum(zc[:, row] * chunk.forms[:, index], axis=0)

        best, _ = refine_maxima(at, peaks * stride, chunk.frequency_grid)
        bounded[candidates[rows[best > 0.0]]] = False
    return bounded.reshape(shape), plant.reshape(shape)


@dataclass(frozen=True)
class RegionMap:
    """Magnitude-bounded, plant-stable and string-stable regions over a grid of one vehicle's gains ``(mu, k)``.

    Attributes
    ----------
    platoon : Platoon
    vary : int
        The vehicle id whose gains run over the grid.
    gains : tuple of (id, mu, k)
        The fixed gains of the other vehicles.
    mu, k : ndarray
        Grid axes (both ends included).
    magnitude_bounded, plant_stable : ndarray of bool, shape ``(mu.size, k.size)``
        The verdicts of :mod:`symplatoon.lcc.analysis` at each point, indexed ``[i_mu, i_k]``;
        :attr:`string_stable` is both.
    seconds : float
        Wall time of the computation.
    delays : Delays
        The delays the map was computed with (the setup's; none by default).

    Examples
    --------
    >>> region = region_map(Platoon(2, 2, "add"), -2, np.linspace(-10, 10, 41), np.linspace(-10, 10, 41))
    >>> region.points, region.magnitude_bounded.shape, round(region.magnitude_bounded_fraction, 4)
    (1681, (41, 41), 0.0428)
    >>> bool(region.magnitude_bounded[26, 15]), bool(region.plant_stable[26, 15])  # mu = 3, k = -2.5
    (True, True)
    >>> bool(np.array_equal(region.string_stable, region.magnitude_bounded & region.plant_stable))
    True
    >>> sorted(region.to_dict())[:3]
    ['ahead', 'behind', 'both_fraction']
    """

    platoon: Platoon
    vary: int
    gains: tuple[tuple[int, float, float], ...]
    mu: NDArray[np.float64] = field(repr=False)
    k: NDArray[np.float64] = field(repr=False)
    magnitude_bounded: NDArray[np.bool_] = field(repr=False)
    plant_stable: NDArray[np.bool_] = field(repr=False)
    seconds: float = 0.0
    delays: Delays = Delays()

    @property
    def string_stable(self) -> NDArray[np.bool_]:
        """Magnitude bounded and plant stable (the LCC papers' "both")."""
        return self.magnitude_bounded & self.plant_stable

    @property
    def points(self) -> int:
        """Grid points."""
        return int(self.mu.size * self.k.size)

    @property
    def magnitude_bounded_fraction(self) -> float:
        """Share of grid points that are magnitude bounded (whatever the plant)."""
        return float(np.mean(self.magnitude_bounded))

    @property
    def plant_stable_fraction(self) -> float:
        """Share of grid points whose closed loop is internally stable."""
        return float(np.mean(self.plant_stable))

    @property
    def string_stable_fraction(self) -> float:
        """Share of grid points that are string stable (magnitude bounded and plant stable)."""
        return float(np.mean(self.string_stable))

    def to_dict(self) -> dict[str, Any]:
        """The summary of ``symplatoon region --json`` (no arrays); ``both_fraction`` is ``string_stable_fraction``."""
        both = self.string_stable_fraction
        return {"ahead": self.platoon.ahead, "behind": self.platoon.behind, "vary": self.vary,
                "gains": [{"id": v, "mu": mu, "k": k} for v, mu, k in self.gains],
                "mu_range": [float(self.mu[0]), float(self.mu[-1])], "k_range": [float(self.k[0]), float(self.k[-1])],
                "grid": [int(self.mu.size), int(self.k.size)],
                "magnitude_bounded_fraction": self.magnitude_bounded_fraction,
                "plant_stable_fraction": self.plant_stable_fraction, "both_fraction": both,
                "string_stable_fraction": both,
                "points": self.points, "seconds": self.seconds, "delays": self.delays.to_dict()}

    def save(self, path: str | Path) -> None:
        """Write ``mu``, ``k``, ``magnitude_bounded``, ``plant_stable``, ``string_stable`` to an ``.npz``, atomically.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> region = region_map(Platoon(1, 0, "add"), 0, [0.0, 1.0], [0.0, 1.0])
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "region.npz"
        >>> region.save(path)
        >>> sorted(np.load(path).files)
        ['k', 'magnitude_bounded', 'mu', 'plant_stable', 'string_stable']
        """
        from .._files import atomic_path

        with atomic_path(Path(path)) as temporary, open(temporary, "wb") as handle:
            np.savez_compressed(handle, mu=self.mu, k=self.k, magnitude_bounded=self.magnitude_bounded,
                                plant_stable=self.plant_stable, string_stable=self.string_stable)

    def plot(self, ax: Any = None) -> Any:
        """The map in the style of the LCC papers: magnitude-bounded region shaded, plant-unstable hatched.

        Axes ``mu`` (horizontal) and ``k`` (vertical); shaded and not hatched is string stable.
        Returns the matplotlib axes.

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> ax = region_map(Platoon(2, 2, "add"), -2, np.linspace(-10, 10, 21), np.linspace(-10, 10, 21)).plot()
        >>> ax.get_xlabel(), ax.get_ylabel()
        ('$\\\\mu_{-2}$', '$k_{-2}$')
        """
        import matplotlib.pyplot as plt
        from matplotlib.patches import Patch

        if ax is None:
            _, ax = plt.subplots(figsize=(5.0, 4.8), layout="constrained")
        extent = (self.mu[0], self.mu[-1], self.k[0], self.k[-1])
        ax.imshow(self.magnitude_bounded.T, origin="lower", extent=extent, aspect="auto", cmap="Blues",
                  vmin=0.0, vmax=1.6, interpolation="nearest")
        if (~self.plant_stable).any() and self.plant_stable.any():
            ax.contourf(self.mu, self.k, (~self.plant_stable).T.astype(float), levels=[0.5, 1.5], colors="none",
                        hatches=["///"])
            ax.contour(self.mu, self.k, self.plant_stable.T.astype(float), levels=[0.5], colors="0.3",
                       linewidths=0.8)
        elif not self.plant_stable.any():
            ax.contourf(self.mu, self.k, np.ones((self.k.size, self.mu.size)), levels=[0.5, 1.5], colors="none",
                        hatches=["///"])
        ax.set_xlabel(f"$\\mu_{{{self.vary}}}$")
        ax.set_ylabel(f"$k_{{{self.vary}}}$")
        ax.set_title(f"{self.platoon}, vehicle {self.vary}: magnitude bounded {self.magnitude_bounded_fraction:.2%}, "
                     f"string stable {self.string_stable_fraction:.2%}", fontsize=9)
        ax.legend(handles=[Patch(facecolor=plt.get_cmap("Blues")(1 / 1.6), label="magnitude bounded"),
                           Patch(facecolor="white", edgecolor="0.3", hatch="///", label="plant unstable")],
                  loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, frameon=False)
        return ax


def region_map(platoon: Platoon, vary: int, mu: ArrayLike, k: ArrayLike, setup: TrafficSetup | None = None, *,
               design: StaticGainDesign | None = None, frequency_grid: FrequencyGrid | None = None,
               executor: Executor | None = None, chunk_points: int = CHUNK_POINTS,
               progress: bool = False) -> RegionMap:
    """Magnitude bound and plant stability over the grid ``mu x k`` of vehicle ``vary``'s gains.

    Parameters
    ----------
    platoon : Platoon
        ``Platoon(i, j, "add")``.
    vary : int
        Vehicle id (``-i..j``) whose ``(mu, k)`` run over the grid.
    mu, k : array_like
        The grid axes (e.g. :func:`grid_axis`).
    setup : TrafficSetup, optional
        The HDV model at its equilibrium and the delays, as in
        :func:`~symplatoon.lcc.analysis.analyze_lcc` (module docs for the delays); ``TrafficSetup()``
        by default.
    design : StaticGainDesign, optional
        The other vehicles' fixed gains (a gain it gives ``vary`` is ignored).
    frequency_grid : FrequencyGrid, optional
        Frequency grid, refinement and tolerance; :data:`~symplatoon.lcc.analysis.LCC_GRID` by default.
    executor : concurrent.futures.Executor, optional
        Runs the chunks (tasks of whole ``mu`` rows); in this process when omitted.
    chunk_points : int
        Points per task, at least one ``mu`` row.
    progress : bool
        Draw a bar of the grid points on stderr (rate and time left), advanced as each chunk
        is done; with delays, the D-subdivision of plant stability follows it.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> shape, axis = Platoon(2, 2, "add"), np.linspace(-10, 10, 21)
    >>> with ThreadPoolExecutor(2) as pool:
    ...     pooled = region_map(shape, -2, axis, axis, executor=pool, chunk_points=50)
    >>> bool(np.array_equal(pooled.magnitude_bounded, region_map(shape, -2, axis, axis).magnitude_bounded))
    True

    Vehicle 1 behind the CAV with a reaction time of 0.2 s: plant stable on 0.29 of this grid
    (0.55 without the delay), string stable (magnitude bounded and plant stable) on 0.195 (0.438):

    >>> delayed = region_map(shape, 1, axis, axis, TrafficSetup(delays=Delays(hdv=0.2)))
    >>> round(delayed.plant_stable_fraction, 4), round(delayed.string_stable_fraction, 4)
    (0.2902, 0.195)
    """
    started = time.perf_counter()
    plant, setup = _lcc_plant(platoon, setup)
    design = StaticGainDesign() if design is None else design
    if not isinstance(design, StaticGainDesign):
        raise ParameterError(f"design must be a StaticGainDesign; got {type(design).__name__}")
    frequency_grid = _grid(frequency_grid)
    mu_axis, k_axis = gain_axis("mu", mu), gain_axis("k", k)
    chunk_points = integer("chunk_points", chunk_points, low=1)
    delays = setup.delays
    response = AffineResponse.of(plant, vary, design, delays=delays)
    finest = frequency_grid.finest
    n0, n1, n2, d1, d2 = response.coefficients(finest)
    forms = _forms((n0, n1, n2), (np.ones_like(d1), d1, d2), frequency_grid.magnitude_limit)
    low = response.low_frequency_form()
    parts = None if response.delayed else response.characteristic_parts()
    upper, lower = _window_extremes(forms, frequency_grid)
    rows = max(1, chunk_points // k_axis.size)
    chunks = (_Chunk(forms, upper, lower, low, parts, mu_axis[i:i + rows], k_axis, frequency_grid)
              for i in range(0, mu_axis.size, rows))
    with progress_bar(mu_axis.size * k_axis.size, "region map", enabled=progress, unit="pt") as tick:
        results = list(_evaluate_all(chunks, executor, tick))
    bounded = np.concatenate([r[0] for r in results])
    if parts is None:
        from .crossings import plant_stability

        plant_ok = plant_stability(response, mu_axis, k_axis, finest, np.stack([d1, d2])).plant_stable
    else:
        plant_ok = np.concatenate([r[1] for r in results])
    return RegionMap(platoon=plant.platoon, vary=int(vary), gains=design.without(vary).gains, mu=mu_axis, k=k_axis,
                     magnitude_bounded=bounded, plant_stable=plant_ok, seconds=time.perf_counter() - started,
                     delays=delays)


def _evaluate_all(chunks: Iterator[_Chunk], executor: Executor | None,
                  tick: Callable[[int], None]) -> Iterator[tuple[NDArray[np.bool_], NDArray[np.bool_]]]:
    """The results of :func:`_evaluate` in the chunks' order, ``tick`` advanced by each chunk's points when it is done
    (on an executor in the order they finish)."""
    if executor is None:
        for chunk in chunks:
            result = _evaluate(chunk)
            tick(chunk.mu.size * chunk.k.size)
            yield result
        return
    futures = {executor.submit(_evaluate, chunk): chunk.mu.size * chunk.k.size for chunk in chunks}
    for future in as_completed(futures):
        tick(futures[future])
    yield from (future.result() for future in futures)


def _window_extremes(forms: NDArray[np.float64], grid: FrequencyGrid) -> tuple[NDArray[np.float64],
                                                                              NDArray[np.float64]]:
    """Per coarse frequency, the max and min of each form over the finest-grid points its zoom can reach.

    The zoom of :func:`~symplatoon.linear.frequency.refine_maxima` moves at most
    ``zoom + zoom^2 + ... + zoom^levels`` finest-grid points away from its start.
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    reach = sum(grid.zoom ** (level + 1) for level in range(grid.levels))
    size = 2 * reach + 1
    return (maximum_filter1d(forms, size, axis=1, mode="nearest")[:, ::grid.stride],
            minimum_filter1d(forms, size, axis=1, mode="nearest")[:, ::grid.stride])
