"""D-subdivision of one vehicle's gain plane: where a characteristic root crosses the imaginary axis.

For the gains ``(mu, k)`` of one monitored vehicle the characteristic function of the LCC
loop is ``det M(s) (1 + mu D1(s) + k D2(s))`` (:class:`~symplatoon.lcc.affine.AffineResponse`; with
delays a quasi-polynomial, without a polynomial). Its roots move continuously with the gains,
so the number of them in the right half plane can change only where one lies on the imaginary
axis, ``1 + mu D1(jw) + k D2(jw) = 0``:

- at ``w > 0`` these are two real equations, **linear** in ``(mu, k)``:
  ``mu = -Im D2 / q``, ``k = Im D1 / q`` with ``q = Im(conj(D1) D2)``, a curve parametrized by ``w``;
- at ``w = 0`` one: the line ``1 + mu D1(0) + k D2(0) = 0``, where the curve also starts.

No root crosses beyond ``w = a + max|mu| + max|k|`` (``a = sum_k ||A_k||``: there
``||M(jw)^-1|| < 1 / (w - a)``), so a finite stretch of ``w`` covers a bounded grid. The curve is
sampled on a frequency grid, bisected where a chord inside the box is longer than half a grid
step, and every grid edge a chord crosses is cut. The grid points then fall into connected
regions (``scipy.ndimage.label`` on the grid doubled, cut edges blocked) of constant root count,
and each region is decided by the rightmost root at its point farthest from any cut: one
quasi-polynomial root search per region instead of one per point. A chord through a pole of the
curve cuts a region in two for nothing (both halves are evaluated: harmless); a missed crossing
would merge two regions, which the sampling is made fine enough to avoid, and the tests compare
the result with a root search at every point.

Examples
--------
>>> from symplatoon.models import ovm
>>> from symplatoon.traffic.plant import assemble
>>> from symplatoon.lcc.affine import AffineResponse
>>> from symplatoon.traffic.delays import Delays
>>> from symplatoon.traffic.topology import Platoon
>>> plant = assemble(Platoon(1, 1, "add"), ovm().linearize(15.0))
>>> response = AffineResponse.of(plant, 0, delays=Delays(hdv=0.3, cav=0.3))
>>> axis = np.linspace(-4.0, 4.0, 33)
>>> result = plant_stability(response, axis, axis)
>>> result.plant_stable.shape, result.regions > 1
((33, 33), True)
>>> bool(result.plant_stable[16, 16]), response.spectral_abscissa(0.0, 0.0) < 0  # zero gains: three delayed HDV-like cars
(True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import AnalysisError, ParameterError

__all__ = ["PlantStability", "crossing_gains", "plant_stability"]

#: Bisection rounds of the frequency sampling (each halves the offending intervals).
_ROUNDS = 40
#: Longest chord inside the box, in grid steps.
_CHORD = 0.5


def gain_axis(name: str, values: ArrayLike | Sequence[float]) -> NDArray[np.float64]:
    """``values`` as a non-empty 1-D array of finite gains (one axis of a gain map)."""
    array = np.atleast_1d(np.asarray(values, dtype=float))
    if array.ndim != 1 or array.size == 0 or not np.all(np.isfinite(array)):
        raise ParameterError(f"{name} must be a non-empty 1-D array of finite gains; got shape {array.shape}")
    return array


def crossing_gains(d1: ArrayLike, d2: ArrayLike) -> NDArray[np.float64]:
    """``(mu, k)`` with ``1 + mu d1 + k d2 = 0`` for complex ``d1, d2`` (one frequency each), shape ``(F, 2)``.

    NaN where ``d1`` and ``d2`` are parallel (no crossing at that frequency, or a whole line).

    Examples
    --------
    >>> crossing_gains([0.5 + 0.5j], [-0.5j]).tolist()
    [[-2.0, -2.0]]
    """
    d1, d2 = np.asarray(d1, dtype=complex), np.asarray(d2, dtype=complex)
    q = np.imag(np.conj(d1) * d2)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.stack([-d2.imag / q, d1.imag / q], axis=-1)
    out[q == 0.0] = np.nan
    return out


@dataclass(frozen=True)
class PlantStability:
    """Plant stability over a gain grid by D-subdivision.

    Attributes
    ----------
    plant_stable : ndarray of bool, shape ``(mu.size, k.size)``
    regions : int
        Regions the crossing curves cut the grid into (one root search each).
    abscissae : ndarray
        The rightmost root's real part at each region's representative point.
    frequencies : int
        Frequencies at which the crossing curve was sampled.

    Examples
    --------
    >>> result = PlantStability(np.array([[True, False]]), regions=2, abscissae=np.array([-0.5, 0.1]), frequencies=10)
    >>> result.regions, float(result.plant_stable.mean())
    (2, 0.5)
    """

    plant_stable: NDArray[np.bool_] = field(repr=False)
    regions: int
    abscissae: NDArray[np.float64] = field(repr=False)
    frequencies: int


def plant_stability(response: object, mu: ArrayLike, k: ArrayLike, omega: ArrayLike | None = None,
                    denominators: ArrayLike | None = None) -> PlantStability:
    """Plant stability at every point of the grid ``mu x k`` of ``response``'s varied gains (module docs).

    Parameters
    ----------
    response : AffineResponse
        The varied vehicle's structure (delayed or not).
    mu, k : array_like
        Grid axes (any order; duplicates allowed).
    omega, denominators : array_like, optional
        Frequencies and ``[D1, D2]`` there (shape ``(2, F)``), when already computed; more are
        added below and above and wherever the curve needs them.

    Examples
    --------
    Without delays it agrees with the eigenvalues (and with Routh-Hurwitz):

    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.lcc.affine import AffineResponse
    >>> from symplatoon.traffic.topology import Platoon
    >>> response = AffineResponse.of(assemble(Platoon(0, 2, "add"), ovm().linearize(15.0)), 0)
    >>> axis = np.linspace(-3.0, 3.0, 14)
    >>> stable = plant_stability(response, axis, axis).plant_stable
    >>> bool(all(stable[i, j] == (response.spectral_abscissa(axis[i], axis[j]) < 0)
    ...          for i in range(14) for j in range(14)))
    True
    """
    from scipy import ndimage

    mu_axis, k_axis = gain_axis("mu", mu), gain_axis("k", k)
    mu_order, k_order = np.argsort(mu_axis, kind="stable"), np.argsort(k_axis, kind="stable")
    mu_sorted, k_sorted = mu_axis[mu_order], k_axis[k_order]
    unit = np.array([_unit_step(mu_sorted), _unit_step(k_sorted)])
    origin = np.array([mu_sorted[0], k_sorted[0]])
    extent = (np.array([mu_sorted[-1], k_sorted[-1]]) - origin) / unit
    polylines, frequencies = _curves(response, origin, unit, extent, mu_sorted, k_sorted, omega, denominators)
    cut_mu = np.zeros((mu_sorted.size - 1, k_sorted.size), dtype=bool)  # edge (i, j) - (i + 1, j)
    cut_k = np.zeros((mu_sorted.size, k_sorted.size - 1), dtype=bool)  # edge (i, j) - (i, j + 1)
    for line in polylines:
        _cut(line[:, 0], line[:, 1], mu_sorted, k_sorted, cut_mu)
        _cut(line[:, 1], line[:, 0], k_sorted, mu_sorted, cut_k.T)
    passable = np.zeros((2 * mu_sorted.size - 1, 2 * k_sorted.size - 1), dtype=bool)
    passable[::2, ::2] = True
    passable[1::2, ::2] = ~cut_mu
    passable[::2, 1::2] = ~cut_k
    labels, count = ndimage.label(passable)
    labels = labels[::2, ::2]
    near = np.zeros(labels.shape, dtype=bool)
    near[:-1] |= cut_mu
    near[1:] |= cut_mu
    near[:, :-1] |= cut_k
    near[:, 1:] |= cut_k
    depth = ndimage.distance_transform_edt(~near) if near.any() else np.ones(labels.shape)
    where = ndimage.maximum_position(depth, labels, index=np.arange(1, count + 1))
    abscissae = np.array([response.spectral_abscissa(mu_sorted[i], k_sorted[j])  # type: ignore[attr-defined]
                          for i, j in where])
    stable_sorted = np.concatenate([[False], abscissae < 0.0])[labels]
    stable = np.empty_like(stable_sorted)
    stable[np.ix_(mu_order, k_order)] = stable_sorted
    return PlantStability(plant_stable=stable, regions=int(count), abscissae=abscissae, frequencies=frequencies)


def _unit_step(axis: NDArray[np.float64]) -> float:
    """The median positive spacing of a sorted axis (1 for a single value)."""
    gaps = np.diff(axis)
    gaps = gaps[gaps > 0]
    return float(np.median(gaps)) if gaps.size else 1.0


def _curves(response: object, origin: NDArray[np.float64], unit: NDArray[np.float64], extent: NDArray[np.float64],
            mu: NDArray[np.float64], k: NDArray[np.float64], omega: ArrayLike | None,
            denominators: ArrayLike | None) -> tuple[list[NDArray[np.float64]], int]:
    """The crossing curve (split where undefined) and the ``w = 0`` line, as polylines in gain coordinates."""

    def gains(w: NDArray[np.float64]) -> NDArray[np.float64]:
        d = response.coefficients(w)[3:]  # type: ignore[attr-defined]
        return crossing_gains(d[0], d[1])

    terms = getattr(response, "terms", ()) or ((0.0, response.A, None),)  # type: ignore[attr-defined]
    top = sum(np.linalg.norm(A, 2) for _, A, _ in terms) + np.max(np.abs(mu)) + np.max(np.abs(k))
    parts = [np.logspace(-7.0, -3.0, 401)]
    if omega is not None:
        known_w = np.asarray(omega, dtype=float).ravel()
        d = np.asarray(denominators, dtype=complex).reshape(2, -1)
        known_z = crossing_gains(d[0], d[1])
    else:
        known_w = np.logspace(-3.0, 2.0, 5001)
        known_z = gains(known_w)
    parts.append(np.logspace(np.log10(max(known_w.max(), 1e-3)), np.log10(max(top, 1e-3) * 1.01), 2001))
    extra = np.setdiff1d(np.concatenate(parts), known_w)
    w = np.concatenate([known_w, extra])
    z = np.concatenate([known_z, gains(extra)])
    order = np.argsort(w)
    w, z = w[order], z[order]
    lines = []
    try:
        t = response.taylor(2)[3:]  # type: ignore[attr-defined]
    except AnalysisError:
        t = None  # a root at s = 0 for every gain: no w = 0 line, and no limit point
    if t is not None:
        system = np.array([[t[0, 0], t[1, 0]], [t[0, 1], t[1, 1]]])
        if abs(np.linalg.det(system)) > 1e-300:
            start = np.linalg.solve(system, [-1.0, 0.0])
            w, z = np.concatenate([[0.0], w]), np.concatenate([start[None, :], z])
        normal = np.array([t[0, 0], t[1, 0]])
        if np.any(normal != 0.0):
            foot = -normal / normal.dot(normal)  # the line's point nearest the origin
            center = origin + unit * extent / 2
            along = np.array([-normal[1], normal[0]]) / np.linalg.norm(normal)
            reach = np.linalg.norm(center - foot) + np.linalg.norm(unit * (extent + 2))
            lines.append(np.array([foot - reach * along, foot + reach * along]))
    low, high = -1.0, extent + 1.0
    for _ in range(_ROUNDS):
        scaled = (z - origin) / unit
        a, b = scaled[:-1], scaled[1:]
        finite = np.all(np.isfinite(a) & np.isfinite(b), axis=1)
        inside = finite & np.all(np.maximum(a, b) >= low, axis=1) & np.all(np.minimum(a, b) <= high, axis=1)
        with np.errstate(invalid="ignore"):
            long = inside & (np.linalg.norm(b - a, axis=1) > _CHORD)
        index = np.flatnonzero(long & (w[1:] - w[:-1] > 1e-12 * w[1:]))
        if index.size == 0:
            break
        middle = 0.5 * (w[index] + w[index + 1])
        w = np.insert(w, index + 1, middle)
        z = np.insert(z, index + 1, gains(middle), axis=0)
    defined = np.all(np.isfinite(z), axis=1)
    breaks = np.flatnonzero(np.diff(defined.astype(int)) != 0) + 1
    for piece, ok in zip(np.split(z, breaks), np.split(defined, breaks)):
        if ok[0] and piece.shape[0] > 1:
            lines.append(piece)
    return lines, int(w.size)


def _cut(x: NDArray[np.float64], y: NDArray[np.float64], x_axis: NDArray[np.float64], y_axis: NDArray[np.float64],
         cut: NDArray[np.bool_]) -> None:
    """Mark ``cut[i, j]`` (edge ``x_i .. x_{i+1}`` on the line ``y = y_j``) for every chord crossing it."""
    x0, x1, y0, y1 = x[:-1], x[1:], y[:-1], y[1:]
    lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
    first = np.searchsorted(y_axis, lo, side="left")
    last = np.searchsorted(y_axis, hi, side="right")
    counts = np.maximum(last - first, 0)
    counts[y0 == y1] = 0
    if not counts.any():
        return
    segment = np.repeat(np.arange(x0.size), counts)
    offsets = np.arange(segment.size) - np.repeat(np.cumsum(counts) - counts, counts)
    j = first[segment] + offsets
    t = (y_axis[j] - y0[segment]) / (y1[segment] - y0[segment])
    at = x0[segment] + t * (x1[segment] - x0[segment])
    i = np.searchsorted(x_axis, at, side="right") - 1
    ok = (i >= 0) & (i < x_axis.size - 1)
    cut[i[ok], j[ok]] = True
