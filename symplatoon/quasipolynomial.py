"""Rightmost roots of the characteristic quasi-polynomial of a linear delay system.

``dx/dt = sum_k A_k x(t - tau_k)`` (retarded, ``tau_k >= 0``) is asymptotically stable iff every
root of ``det(s I - sum_k A_k exp(-s tau_k)) = 0`` has a strictly negative real part. There are
infinitely many roots, but only finitely many to the right of any vertical line, so the
rightmost ones decide.

They are found as DDE-BIFTOOL does:

1. **spectral discretisation** of the infinitesimal generator of the solution semigroup
   (Breda, Maset and Vermiglio): the state is a function on ``[-tau_max, 0]``, represented by
   its values at ``N + 1`` Chebyshev points; the generator differentiates it (Chebyshev
   differentiation matrix) and, at ``theta = 0``, applies the system
   ``sum_k A_k phi(-tau_k)`` (barycentric interpolation at ``-tau_k``). The eigenvalues of that
   ``n (N + 1)`` matrix approximate the rightmost roots with spectral accuracy;
2. **Newton's method** on ``det Delta(s) = 0``, whose step is ``1 / tr(Delta(s)^-1 Delta'(s))``,
   refines the candidates to machine precision.

:func:`winding_number` counts the roots inside a rectangle by the argument principle, an
independent check used in the tests.

Examples
--------
The scalar ``x' = -x(t - 1)``: the rightmost pair solves ``s = -exp(-s)``:

>>> import numpy as np
>>> roots = rightmost_roots([(1.0, np.array([[-1.0]]))])
>>> np.round(roots[0], 10)
np.complex128(-0.3181315052+1.3372357014j)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

__all__ = ["characteristic_matrix", "rightmost_roots", "spectral_abscissa_delayed", "winding_number"]

#: Chebyshev intervals of the default discretisation.
DEFAULT_NODES = 12
#: Candidates refined by Newton's method (the rightmost ones, upper half plane).
_REFINED = 6
_NEWTON_STEPS = 40


def _terms(terms: Sequence[tuple[float, ArrayLike]]) -> list[tuple[float, NDArray[np.float64]]]:
    checked = []
    n = None
    for delay, A in terms:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        delay = float(delay)
        if not np.isfinite(delay) or delay < 0.0:
            raise ParameterError(f"delay must be finite and >= 0; got {delay!r}")
        if A.ndim != 2 or A.shape[0] != A.shape[1] or (n is not None and A.shape[0] != n):
            raise ParameterError(f"delay term matrices must be square of one size; got shape {A.shape}")
        n = A.shape[0]
        checked.append((delay, A))
    if not checked:
        raise ParameterError("terms: expected at least one (delay, A) pair; got none")
    return checked


def characteristic_matrix(terms: Sequence[tuple[float, ArrayLike]], s: ArrayLike) -> NDArray[np.complex128]:
    """``Delta(s) = s I - sum_k A_k exp(-s tau_k)`` for every ``s`` (shape ``s.shape + (n, n)``).

    Examples
    --------
    >>> characteristic_matrix([(0.0, [[-2.0]]), (1.0, [[1.0]])], [0.0]).real.tolist()
    [[[1.0]]]
    """
    terms = _terms(terms)
    s = np.asarray(s, dtype=complex)
    n = terms[0][1].shape[0]
    out = s[..., None, None] * np.eye(n)
    for delay, A in terms:
        out = out - (np.exp(-s * delay)[..., None, None] if delay else 1.0) * A
    return out


def _chebyshev(N: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points ``x_j = cos(j pi / N)`` and the differentiation matrix on them."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    dx = x[:, None] - x[None, :] + np.eye(N + 1)
    D = np.outer(c, 1.0 / c) / dx
    D -= np.diag(D.sum(axis=1))  # rows of a differentiation matrix sum to zero
    return x, D


def _interpolation_row(x: NDArray[np.float64], point: float) -> NDArray[np.float64]:
    """Weights ``l_j(point)`` of the Lagrange basis on the Chebyshev points ``x`` (barycentric form)."""
    N = x.size - 1
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = point - x
    exact = np.flatnonzero(np.abs(diff) < 1e-14)
    if exact.size:
        row = np.zeros(N + 1)
        row[exact[0]] = 1.0
        return row
    q = w / diff
    return q / q.sum()


def generator_matrix(terms: Sequence[tuple[float, ArrayLike]], nodes: int = DEFAULT_NODES) -> NDArray[np.float64]:
    """The ``n (N + 1)`` square discretisation of the infinitesimal generator (module docs).

    Examples
    --------
    >>> generator_matrix([(1.0, [[-1.0]])], nodes=4).shape
    (5, 5)
    """
    terms = _terms(terms)
    n = terms[0][1].shape[0]
    tau = max(delay for delay, _ in terms)
    if tau == 0.0:
        return sum(A for _, A in terms)
    x, D = _chebyshev(nodes)
    # theta = tau (x - 1) / 2 maps [-1, 1] onto [-tau, 0]; node 0 is theta = 0
    G = np.kron((2.0 / tau) * D, np.eye(n))
    first = np.zeros((n, n * (nodes + 1)))
    for delay, A in terms:
        row = _interpolation_row(x, 1.0 - 2.0 * delay / tau)
        first += np.kron(row[None, :], A)
    G[:n] = first
    return G


def _newton(terms: list[tuple[float, NDArray[np.float64]]], s: complex) -> complex | None:
    """Newton's method on ``det Delta(s)``; None when it does not converge."""
    n = terms[0][1].shape[0]
    eye = np.eye(n)
    for _ in range(_NEWTON_STEPS):
        delta = s * eye - sum((np.exp(-s * d) if d else 1.0) * A for d, A in terms)
        derivative = eye + sum(d * np.exp(-s * d) * A for d, A in terms if d)
        try:
            trace = np.trace(np.linalg.solve(delta, derivative))
        except np.linalg.LinAlgError:
            return s  # Delta(s) is exactly singular: s is a root
        if trace == 0 or not np.isfinite(trace):
            return None
        step = 1.0 / trace
        s = s - step
        if abs(step) <= 1e-14 * max(1.0, abs(s)):
            return s
    return None


def rightmost_roots(terms: Sequence[tuple[float, ArrayLike]], nodes: int = DEFAULT_NODES,
                    count: int = _REFINED) -> NDArray[np.complex128]:
    """The rightmost characteristic roots (upper half plane and real), refined, rightmost first.

    The system is first split into the strongly connected components of its coupling graph
    (state ``i`` depends on state ``j`` when some ``A_k[i, j] != 0``): in that order the
    matrices are block triangular, so ``det Delta`` is the product of the diagonal blocks'
    determinants and each block is solved on its own. A platoon's HDVs ahead of its CAV are
    such blocks (copies of the independent HDV): their repeated roots are then found once, as
    simple roots, to full accuracy, and the discretisation stays small.

    Parameters
    ----------
    terms : sequence of (delay, A)
        ``dx/dt = sum_k A_k x(t - tau_k)``; a delay of 0 is the undelayed part.
    nodes : int
        Chebyshev intervals ``N`` of the discretisation on ``[-tau_max, 0]``.
    count : int
        How many of the rightmost approximate roots of each block are refined by Newton's
        method (a candidate whose iteration does not converge keeps its approximate value).

    Examples
    --------
    ``x' = a x + b x(t - tau)`` has its rightmost root on the principal branch of Lambert's W,
    ``s = a + W_0(b tau exp(-a tau)) / tau``:

    >>> import numpy as np
    >>> from scipy.special import lambertw
    >>> a, b, tau = -0.5, -1.2, 0.8
    >>> root = rightmost_roots([(0.0, [[a]]), (tau, [[b]])])[0]
    >>> bool(abs(root - (a + lambertw(b * tau * np.exp(-a * tau)) / tau)) < 1e-12)
    True
    """
    from scipy.sparse.csgraph import connected_components

    terms = _terms(terms)
    if int(nodes) < 2:
        raise ParameterError(f"nodes must be >= 2; got {nodes}")
    pattern = sum(np.abs(A) for _, A in terms) != 0.0
    n_blocks, labels = connected_components(pattern, directed=True, connection="strong")
    found: dict[bytes, NDArray[np.complex128]] = {}
    roots = []
    for block in range(n_blocks):
        index = np.flatnonzero(labels == block)
        sub = [(d, A[np.ix_(index, index)]) for d, A in terms]
        key = b"".join(np.float64(d).tobytes() + A.tobytes() for d, A in sub)
        if key not in found:
            found[key] = _block_roots(sub, int(nodes), count)
        roots.append(found[key])
    merged = np.concatenate(roots)
    return merged[np.argsort(-merged.real, kind="stable")]


def _block_roots(terms: list[tuple[float, NDArray[np.float64]]], nodes: int, count: int) -> NDArray[np.complex128]:
    """Rightmost roots of one irreducible block: discretised generator, then Newton."""
    if max(delay for delay, _ in terms) == 0.0 or not any(np.any(A) for d, A in terms if d):
        eigenvalues = np.linalg.eigvals(sum(A for _, A in terms))
        return eigenvalues[eigenvalues.imag >= 0]
    eigenvalues = np.linalg.eigvals(generator_matrix(terms, nodes))
    candidates = eigenvalues[eigenvalues.imag >= -1e-12]
    candidates = candidates[np.argsort(-candidates.real, kind="stable")][:count]
    refined = []
    for z in candidates:
        root = _newton(terms, complex(z))
        if root is None or abs(root - z) > 0.5 * max(1.0, abs(z)):
            root = complex(z)  # Newton left the candidate's neighbourhood: keep the estimate
        refined.append(complex(root.real, abs(root.imag)))
    return np.array(refined)


def spectral_abscissa_delayed(terms: Sequence[tuple[float, ArrayLike]], nodes: int = DEFAULT_NODES) -> float:
    """``max Re(s)`` over the characteristic roots: stable iff strictly negative (no margin).

    Examples
    --------
    ``x' = -x(t - tau)`` is stable iff ``tau < pi / 2``:

    >>> spectral_abscissa_delayed([(1.5, [[-1.0]])]) < 0 < spectral_abscissa_delayed([(1.65, [[-1.0]])])
    True
    """
    return float(rightmost_roots(terms, nodes, count=_REFINED)[0].real)


def winding_number(terms: Sequence[tuple[float, ArrayLike]], real: tuple[float, float],
                   imag: tuple[float, float], points: int = 4000) -> int:
    """Roots of ``det Delta(s)`` inside a rectangle, by the argument principle.

    ``det Delta`` is entire, so the change of its argument along the boundary (counter-clockwise,
    ``points`` samples per side) divided by ``2 pi`` counts its zeros inside. The boundary must
    not pass through a root.

    Examples
    --------
    ``x' = x(t - 1)`` has exactly one root with a positive real part (a real one, 0.567):

    >>> winding_number([(1.0, [[1.0]])], real=(0.0, 5.0), imag=(-50.0, 50.0))
    1
    """
    terms = _terms(terms)
    (x0, x1), (y0, y1) = real, imag
    t = np.linspace(0.0, 1.0, int(points), endpoint=False)
    path = np.concatenate([x0 + (x1 - x0) * t + 1j * y0, x1 + 1j * (y0 + (y1 - y0) * t),
                           x1 + (x0 - x1) * t + 1j * y1, x0 + 1j * (y1 + (y0 - y1) * t)])
    path = np.append(path, path[0])
    values = np.linalg.det(characteristic_matrix(terms, path))
    angle = np.unwrap(np.angle(values))
    return int(round((angle[-1] - angle[0]) / (2.0 * np.pi)))
