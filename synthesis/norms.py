"""H-infinity and H2 norms of stable continuous-time LTI systems ``(A, B, C, D)``.

- :func:`hinf_norm` runs the level-set iteration of Boyd and Balakrishnan (1990) with the
  midpoint rule of Bruinsma and Steinbuch (1990): for a level ``gamma`` the frequencies
  where some singular value of ``G(jw)`` equals ``gamma`` are the imaginary-axis
  eigenvalues of a Hamiltonian matrix; evaluating ``G`` at the midpoints between them
  raises the lower bound, and the iteration stops when no level above the bound is
  crossed. The returned norm is always a value of ``sigma_max(G(jw))`` at the returned
  frequency, so it never overshoots.
- :func:`h2_norm` uses the controllability Gramian from a Lyapunov equation.

``G(jw)`` is evaluated by one linear solve per frequency, never through an
eigendecomposition of ``A``: closed loops with repeated, defective eigenvalues (the MPF
platoon) would otherwise give wrong magnitudes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix
from .errors import ArgumentError, NotStableError, SolverError

__all__ = ["HinfNorm", "h2_norm", "hinf_norm", "max_singular_value"]

#: Real part, relative to ``max(1, ||H||)``, below which a Hamiltonian eigenvalue counts as imaginary.
#: Loose on purpose: a spurious candidate costs one evaluation, a missed one a wrong norm.
_IMAGINARY_TOLERANCE = 1e-7


@dataclass(frozen=True)
class HinfNorm:
    """Result of :func:`hinf_norm`.

    Attributes
    ----------
    norm : float
        ``sup_w sigma_max(G(jw))``.
    peak_frequency : float
        A frequency (rad/s) where the supremum is reached; ``inf`` when it is the limit
        ``sigma_max(D)`` at infinite frequency.
    iterations : int
        Level-set iterations used.

    Examples
    --------
    ``1 / (s + 1)`` is largest at DC; the resonance ``1 / (s^2 + 0.2 s + 1)`` peaks near 1 rad/s:

    >>> hinf_norm(-1.0, 1.0, 1.0)
    HinfNorm(norm=1.0, peak_frequency=0.0, iterations=1)
    >>> result = hinf_norm([[0, 1], [-1, -0.2]], [[0], [1]], [[1, 0]])
    >>> round(result.norm, 6), round(result.peak_frequency, 6), result.iterations >= 1
    (5.025189, 0.989949, True)
    """

    norm: float
    peak_frequency: float
    iterations: int


def _system(A: ArrayLike, B: ArrayLike, C: ArrayLike,
            D: ArrayLike | None) -> tuple[NDArray[np.float64], ...]:
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", rows=n)
    C = as_matrix(C, "C", cols=n)
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else as_matrix(D, "D", rows=C.shape[0], cols=B.shape[1])
    return A, B, C, D


def _require_stable(A: NDArray[np.float64]) -> NDArray[np.complex128]:
    poles = np.linalg.eigvals(A)
    if poles.size and not np.all(poles.real < 0.0):
        raise NotStableError(
            f"matrix A must be Hurwitz; its spectral abscissa is {poles.real.max():.6g} (expected < 0)")
    return poles


def _sigma(A: NDArray[np.float64], B: NDArray[np.float64], C: NDArray[np.float64],
           D: NDArray[np.float64], omega: ArrayLike) -> NDArray[np.float64]:
    """``sigma_max(G(jw))`` for a 1-D array of frequencies (one batched solve; ``inf`` allowed)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    out = np.full(omega.size, float(np.linalg.norm(D, 2)) if D.size else 0.0)
    finite = np.isfinite(omega)
    if np.any(finite) and B.size and C.size:
        n = A.shape[0]
        pencil = 1j * omega[finite, None, None] * np.eye(n) - A
        G = C @ np.linalg.solve(pencil, np.broadcast_to(B, (pencil.shape[0], *B.shape))) + D
        out[finite] = np.linalg.norm(G, ord=2, axis=(1, 2))
    return out


def max_singular_value(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike | None = None, *,
                       omega: ArrayLike) -> NDArray[np.float64]:
    """``sigma_max(C (jwI - A)^-1 B + D)`` at each frequency ``w`` (rad/s), by linear solves.

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices; ``D`` defaults to zero.
    omega : array_like
        Frequencies, rad/s (``inf`` allowed).

    Returns
    -------
    ndarray
        One value per frequency.

    Examples
    --------
    >>> max_singular_value(-1.0, 1.0, 1.0, omega=[0.0, 1.0]).round(6).tolist()
    [1.0, 0.707107]
    """
    A, B, C, D = _system(A, B, C, D)
    return _sigma(A, B, C, D, omega)


def _hamiltonian(A: NDArray[np.float64], B: NDArray[np.float64], C: NDArray[np.float64],
                 D: NDArray[np.float64], gamma: float) -> NDArray[np.float64]:
    """Its imaginary eigenvalues ``jw`` are the frequencies where ``gamma`` is a singular value of ``G(jw)``."""
    R = gamma * gamma * np.eye(B.shape[1]) - D.T @ D
    RinvDt = np.linalg.solve(R, D.T)
    F = A + B @ RinvDt @ C
    top = np.hstack([F, B @ np.linalg.solve(R, B.T)])
    bottom = np.hstack([-C.T @ (np.eye(C.shape[0]) + D @ RinvDt) @ C, -F.T])
    return np.vstack([top, bottom])


def hinf_norm(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike | None = None, *,
              tol: float = 1e-10, max_iter: int = 100) -> HinfNorm:
    """H-infinity norm of a stable system and the frequency where it peaks.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Must be Hurwitz.
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m), optional
        Zero by default.
    tol : float
        Relative gap between the tested level and the lower bound.
    max_iter : int
        Iteration cap (the iteration converges quadratically; a handful is typical).

    Returns
    -------
    HinfNorm

    Raises
    ------
    NotStableError
        ``A`` is not Hurwitz (the norm would be infinite or meaningless).
    DimensionError
        Shapes disagree or entries are not finite.
    SolverError
        The iteration did not settle within ``max_iter`` levels.

    Examples
    --------
    A lightly damped resonance ``1 / (s^2 + 0.2 s + 1)`` peaks near ``w = 1`` at about
    ``1 / (2 zeta sqrt(1 - zeta^2))`` with ``zeta = 0.1``:

    >>> result = hinf_norm([[0, 1], [-1, -0.2]], [[0], [1]], [[1, 0]])
    >>> round(result.norm, 6), round(result.peak_frequency, 6)
    (5.025189, 0.989949)
    """
    A, B, C, D = _system(A, B, C, D)
    if not (0.0 < tol < 1e-2):
        raise ArgumentError(f"tol must be in (0, 0.01); got {tol!r}")
    poles = _require_stable(A)
    candidates = np.concatenate([[0.0, 1.0, math.inf], np.abs(poles), np.abs(poles.imag)])
    values = _sigma(A, B, C, D, candidates)
    best = int(np.argmax(values))
    gamma_lb, peak = float(values[best]), float(candidates[best])
    if gamma_lb == 0.0:  # G vanishes at every probe: test a tiny level
        gamma_lb = np.finfo(float).tiny ** 0.25
    for iteration in range(1, max_iter + 1):
        gamma = (1.0 + 2.0 * tol) * gamma_lb
        H = _hamiltonian(A, B, C, D, gamma)
        eigvals = np.linalg.eigvals(H)
        threshold = _IMAGINARY_TOLERANCE * max(1.0, float(np.linalg.norm(H, 1)))
        crossings = np.unique(np.abs(eigvals[np.abs(eigvals.real) <= threshold].imag))
        if crossings.size == 0:
            break
        points = crossings if crossings.size == 1 else 0.5 * (crossings[:-1] + crossings[1:])
        trial = _sigma(A, B, C, D, points)
        index = int(np.argmax(trial))
        if trial[index] <= gamma_lb * (1.0 + tol):
            break
        gamma_lb, peak = float(trial[index]), float(points[index])
    else:
        raise SolverError(f"the H-infinity level-set iteration did not settle in max_iter={max_iter} levels")
    if gamma_lb == np.finfo(float).tiny ** 0.25:
        gamma_lb, peak = 0.0, 0.0
    return HinfNorm(norm=float(gamma_lb), peak_frequency=float(peak), iterations=iteration)


def h2_norm(A: ArrayLike, B: ArrayLike, C: ArrayLike) -> float:
    """H2 norm ``sqrt(trace(C W C'))`` of a stable, strictly proper system.

    ``W`` solves the Lyapunov equation ``A W + W A' + B B' = 0`` (controllability Gramian).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Must be Hurwitz.
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)

    Returns
    -------
    float

    Raises
    ------
    NotStableError
        ``A`` is not Hurwitz.

    Examples
    --------
    ``1 / (s + 1)`` has H2 norm ``sqrt(1/2)``:

    >>> round(h2_norm(-1.0, 1.0, 1.0), 12)
    0.707106781187
    """
    A, B, C, _ = _system(A, B, C, None)
    _require_stable(A)
    W = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(math.sqrt(max(float(np.trace(C @ W @ C.T)), 0.0)))
