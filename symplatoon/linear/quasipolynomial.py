"""Rightmost roots of the characteristic quasi-polynomial of a linear delay system.

``dx/dt = sum_k A_k x(t - tau_k)`` (retarded, ``tau_k >= 0``) is asymptotically stable iff every
root of ``det(s I - sum_k A_k exp(-s tau_k)) = 0`` has a strictly negative real part. There are
infinitely many roots, but only finitely many to the right of any vertical line, so the
rightmost ones decide.

They are found as DDE-BIFTOOL does:

1. **spectral discretization** of the infinitesimal generator of the solution semigroup
   (Breda, Maset and Vermiglio): the state is a function on ``[-tau_max, 0]``, represented by
   its values at ``N + 1`` Chebyshev points; the generator differentiates it (Chebyshev
   differentiation matrix) and, at ``theta = 0``, applies the system
   ``sum_k A_k phi(-tau_k)`` (barycentric interpolation at ``-tau_k``). The eigenvalues of that
   ``n (N + 1)`` matrix approximate the rightmost roots with spectral accuracy;
2. **Newton's method** on ``det Delta(s) = 0``, whose step is ``1 / tr(Delta(s)^-1 Delta'(s))``,
   refines the candidates to machine precision, started also from the delay-free eigenvalues
   (of ``sum_k A_k``);
3. only **true roots** are kept: a candidate counts when its relative backward error (the
   smallest singular value of ``Delta(s)`` with each row scaled by the size of its terms) is
   tiny. The generator's entries are of order ``1 / tau_max``, so its eigenvalues carry errors of
   order ``eps / tau_max``; with a tiny delay some of them are noise, with any delay some are
   spurious, and none of these is a root.

**Tiny delays.** The systems are retarded: as ``tau -> 0`` the rightmost roots tend to the
delay-free eigenvalues and every other root to ``Re s = -inf``. When ``tau_max`` is small
against ``a = sum_k ||A_k||`` (``sum_k ||A_k|| (e^{r tau_k} - 1) < (r - a) / 2`` with
``r = 2 a + 1``), Rouche's theorem proves that exactly ``n`` roots lie in ``|s| < r`` and every
other one has ``Re s < -ln(r / a) / tau_max``; those ``n`` are then found by Newton's method
from the delay-free eigenvalues, without the discretization. Delays down to the smallest
double (5e-324) give the delay-free spectrum to within about ``tau`` (tests/linear/test_tiny_delays.py).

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

from ..errors import AnalysisError, ParameterError

__all__ = ["characteristic_matrix", "rightmost_roots", "spectral_abscissa_delayed", "winding_number"]

#: Chebyshev intervals of the default discretization.
DEFAULT_NODES = 12
#: Candidates refined by Newton's method (the rightmost ones, upper half plane).
_REFINED = 6
_NEWTON_STEPS = 40
#: Relative residual (:func:`_residual`) above which a discretization eigenvalue is not refined.
_NEWTON_RESIDUAL = 0.5
#: Relative residual below which a converged Newton iterate is a root.
_ROOT_RESIDUAL = 1e-9
#: Relative residual below which an unrefined estimate is kept as a root (its error is about this, relative).
_ESTIMATE_RESIDUAL = 1e-6
#: Roots closer than this (relative) are one root found twice.
_SAME_ROOT = 1e-8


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
    """The ``n (N + 1)`` square discretization of the infinitesimal generator (module docs).

    Examples
    --------
    >>> generator_matrix([(1.0, [[-1.0]])], nodes=4).shape
    (5, 5)
    """
    terms = _terms(terms)
    tau = max(delay for delay, _ in terms)
    if tau == 0.0:
        return sum(A for _, A in terms)
    # theta = tau (x - 1) / 2 maps [-1, 1] onto [-tau, 0]; node 0 is theta = 0
    G = (2.0 / tau) * _scaled_generator(terms, nodes)
    G[:terms[0][1].shape[0]] = _boundary_rows(terms, nodes)
    return G


def _boundary_rows(terms: list[tuple[float, NDArray[np.float64]]], nodes: int) -> NDArray[np.float64]:
    """The generator's first ``n`` rows: ``sum_k A_k phi(-tau_k)`` by interpolation at the nodes."""
    n = terms[0][1].shape[0]
    tau = max(delay for delay, _ in terms)
    x = np.cos(np.pi * np.arange(nodes + 1) / nodes)
    first = np.zeros((n, n * (nodes + 1)))
    for delay, A in terms:
        first += np.kron(_interpolation_row(x, 1.0 - 2.0 * delay / tau)[None, :], A)
    return first


def _scaled_generator(terms: list[tuple[float, NDArray[np.float64]]], nodes: int) -> NDArray[np.float64]:
    """``(tau_max / 2)`` times the generator: ``D kron I`` below its first ``n`` rows, entries of order 1.

    Its eigenvalues times ``2 / tau_max`` are the generator's; it has no entry that overflows
    however small ``tau_max`` (the generator's ``2 / tau_max`` does for ``tau_max < 1e-308``).
    """
    n = terms[0][1].shape[0]
    tau = max(delay for delay, _ in terms)
    _, D = _chebyshev(nodes)
    G = np.kron(D, np.eye(n))
    G[:n] = (0.5 * tau) * _boundary_rows(terms, nodes)
    return G


def _newton(terms: list[tuple[float, NDArray[np.float64]]], start: ArrayLike) -> tuple[NDArray[np.complex128],
                                                                                    NDArray[np.bool_]]:
    """Newton's method on ``det Delta(s)`` from every point of ``start`` at once (batched solves).

    Returns the last finite iterates and whether each converged (its step fell below ``1e-14``
    relative, or ``Delta`` was exactly singular). An iterate whose exponentials overflow, or
    whose step is not finite, stops where it was, unconverged.
    """
    s = np.array(start, dtype=complex).ravel()
    n = terms[0][1].shape[0]
    eye = np.eye(n)
    converged = np.zeros(s.size, dtype=bool)
    active = np.ones(s.size, dtype=bool)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for _ in range(_NEWTON_STEPS):
            index = np.flatnonzero(active)
            if index.size == 0:
                break
            z = s[index]
            delta = z[:, None, None] * eye
            derivative = np.broadcast_to(eye, (z.size, n, n)).astype(complex)
            for d, A in terms:
                if d:
                    phase = np.exp(-z * d)[:, None, None]
                    delta = delta - phase * A
                    derivative = derivative + (d * phase) * A
                else:
                    delta = delta - A
            finite = np.all(np.isfinite(delta), axis=(1, 2)) & np.all(np.isfinite(derivative), axis=(1, 2))
            trace = np.full(z.size, np.nan, dtype=complex)
            trace[finite] = _traces(delta[finite], derivative[finite])
            step = np.where(np.isinf(trace), 0.0, 1.0 / trace)
            moved = z - step
            ok = np.isfinite(moved) & (trace != 0)
            s[index[ok]] = moved[ok]
            done = ok & (np.abs(step) <= 1e-14 * np.maximum(1.0, np.abs(moved)))
            converged[index[done]] = True
            active[index[done | ~ok]] = False
    return s, converged


def _traces(delta: NDArray[np.complex128], derivative: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """``tr(delta^-1 derivative)`` of each matrix pair; infinite where ``delta`` is exactly singular."""
    try:
        return np.trace(np.linalg.solve(delta, derivative), axis1=-2, axis2=-1)
    except np.linalg.LinAlgError:  # one singular matrix fails the batch: one by one
        out = np.empty(delta.shape[0], dtype=complex)
        for i in range(delta.shape[0]):
            try:
                out[i] = np.trace(np.linalg.solve(delta[i], derivative[i]))
            except np.linalg.LinAlgError:
                out[i] = np.inf  # Delta(s) is exactly singular: s is a root, the step is 0
        return out


def _residual(terms: list[tuple[float, NDArray[np.float64]]], s: ArrayLike) -> NDArray[np.float64]:
    """How far each ``s`` is from being a root: the smallest singular value of ``Delta(s)`` with each
    row divided by the size of its terms, ``|s| + sum_k |exp(-s tau_k)| ||row of A_k||``.

    A relative backward error: the rows (equations) would have to change by about this fraction
    of their size for ``s`` to be a root. 0 at a root, of order 1 far from every root. Each row
    is scaled in logarithms, so no exponential overflows.
    """
    s = np.array(s, dtype=complex).ravel()
    n = terms[0][1].shape[0]
    with np.errstate(divide="ignore"):
        logs = [np.broadcast_to(np.log(np.abs(s))[:, None], (s.size, n))]
        logs += [np.log(np.linalg.norm(A, axis=1))[None, :] - np.outer(s.real, np.full(n, d)) for d, A in terms]
    top = np.max(logs, axis=0)  # (points, rows)
    top[~np.isfinite(top)] = 0.0  # an all-zero row at s = 0: Delta(0) is singular
    scaled = (s[:, None] * np.exp(-top))[:, :, None] * np.eye(n)
    for d, A in terms:
        scaled = scaled - np.exp(-s[:, None] * d - top)[:, :, None] * A
    return np.linalg.svd(scaled, compute_uv=False)[:, -1]


def rightmost_roots(terms: Sequence[tuple[float, ArrayLike]], nodes: int = DEFAULT_NODES,
                    count: int = _REFINED) -> NDArray[np.complex128]:
    """The rightmost characteristic roots (upper half plane and real), refined, rightmost first.

    The system is first split into the strongly connected components of its coupling graph
    (state ``i`` depends on state ``j`` when some ``A_k[i, j] != 0``): in that order the
    matrices are block triangular, so ``det Delta`` is the product of the diagonal blocks'
    determinants and each block is solved on its own. A platoon's HDVs ahead of its CAV are
    such blocks (copies of the independent HDV): their repeated roots are then found once, as
    simple roots, to full accuracy, and the discretization stays small.

    Parameters
    ----------
    terms : sequence of (delay, A)
        ``dx/dt = sum_k A_k x(t - tau_k)``; a delay of 0 is the undelayed part.
    nodes : int
        Chebyshev intervals ``N`` of the discretization on ``[-tau_max, 0]``.
    count : int
        At most this many roots per block, the rightmost. Fewer when fewer true roots were
        found: a candidate that does not satisfy the characteristic equation (module docs) is
        left out; one whose Newton iteration does not converge (a multiple root) keeps its
        approximate value if that nearly does.

    Raises
    ------
    AnalysisError
        When no candidate of a block is a root (then more ``nodes`` may help).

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
    if pattern.shape[0] == 1:
        n_blocks, labels = 1, np.zeros(1, dtype=int)
    else:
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


def _continued_roots(terms: list[tuple[float, NDArray[np.float64]]],
                     delay_free: NDArray[np.complex128]) -> NDArray[np.complex128] | None:
    """The ``n`` roots that continue the delay-free eigenvalues, when the delays are small enough that
    no other root lies near them (module docs); None otherwise, or when Newton does not find all ``n``.

    With ``a = sum_k ||A_k||`` and ``r = 2 a + 1``: on ``|s| = r``, ``||(sI - A)^-1|| <= 1 / (r - a)``
    (``A = sum_k A_k``) and ``||sum_k A_k (e^{-s tau_k} - 1)|| <= sum_k ||A_k|| (e^{r tau_k} - 1)``; when
    that is below ``(r - a) / 2``, Rouche's theorem (for ``det``) leaves exactly ``n`` roots in the disc,
    as many as ``sI - A`` has, and any root outside has ``r <= |s| <= sum_k ||A_k|| e^{-Re(s) tau_k}``,
    so ``Re s < -ln(r / a) / tau_max``, far to the left. Newton from the delay-free eigenvalues, which
    are close to them, finds them.
    """
    n = terms[0][1].shape[0]
    norms = [np.linalg.norm(A, 2) for _, A in terms]
    a = sum(norms)
    r = 2.0 * a + 1.0
    if sum(norm * np.expm1(r * d) for norm, (d, _) in zip(norms, terms)) > 0.5 * (r - a):
        return None
    start = delay_free[delay_free.imag >= 0]
    roots, converged = _newton(terms, start)
    if not (np.all(converged) and np.all(_residual(terms, roots) <= _ROOT_RESIDUAL) and np.all(np.abs(roots) < r)):
        return None
    roots = np.array([complex(z.real, abs(z.imag)) for z in roots])
    real = np.abs(roots.imag) <= _SAME_ROOT * np.maximum(1.0, np.abs(roots))
    distinct = np.abs(roots[:, None] - roots[None, :]) > _SAME_ROOT * np.maximum(1.0, np.abs(roots))[:, None]
    counted = np.count_nonzero(real) + 2 * np.count_nonzero(~real)
    if counted != n or not np.all(distinct | np.eye(roots.size, dtype=bool)):
        return None  # a multiple root split, or two seeds met one root: leave it to the discretization
    return roots[np.argsort(-roots.real, kind="stable")]


def _block_roots(terms: list[tuple[float, NDArray[np.float64]]], nodes: int, count: int) -> NDArray[np.complex128]:
    """Rightmost roots of one irreducible block: candidates, Newton, only true roots kept (module docs)."""
    delay_free = np.linalg.eigvals(sum(A for _, A in terms))
    if max(delay for delay, _ in terms) == 0.0 or not any(np.any(A) for d, A in terms if d):
        return delay_free[delay_free.imag >= 0]
    continued = _continued_roots(terms, delay_free)
    if continued is not None:
        return continued[:count]
    tau = max(delay for delay, _ in terms)
    with np.errstate(over="ignore", invalid="ignore"):
        eigenvalues = np.linalg.eigvals(_scaled_generator(terms, nodes)) * (2.0 / tau)
    eigenvalues = eigenvalues[np.isfinite(eigenvalues)]
    eigenvalues = eigenvalues[eigenvalues.imag >= -1e-12 * np.maximum(1.0, np.abs(eigenvalues))]
    seeds = delay_free[delay_free.imag >= 0]
    # the discretization's rightmost eigenvalues, as many more as the delay-free ones they may hide
    candidates = eigenvalues[np.argsort(-eigenvalues.real, kind="stable")][:count + seeds.size]
    # no root near a candidate this far from being one (the discretization's spurious eigenvalues,
    # or its noise, of order eps / tau, for a tiny tau): Newton from it would only wander
    candidates = candidates[_residual(terms, candidates) <= _NEWTON_RESIDUAL]
    start = np.concatenate([candidates, seeds])
    refined, converged = _newton(terms, start)
    converged &= _residual(terms, refined) <= _ROOT_RESIDUAL
    # z's own root when Newton stayed near; otherwise Newton found another one and z may still be one
    near = converged & (np.abs(refined - start) <= 0.5 * np.maximum(1.0, np.abs(start)))
    estimates = ~near & (_residual(terms, start) <= _ESTIMATE_RESIDUAL)  # unrefined: a multiple root
    roots = [*refined[converged], *start[estimates]]
    if not roots:
        raise AnalysisError(f"no characteristic root found for a block of {terms[0][1].shape[0]} states with delays "
                            f"up to {tau:g} s: neither the discretization's {candidates.size} nor the delay-free "
                            f"{seeds.size} candidates led to one; try more nodes (got {nodes})")
    roots = [complex(r.real, abs(r.imag)) for r in roots]
    roots.sort(key=lambda r: -r.real)
    distinct: list[complex] = []
    for r in roots:
        if all(abs(r - q) > _SAME_ROOT * max(1.0, abs(r)) for q in distinct):
            distinct.append(r)
    return np.array(distinct[:count])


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
