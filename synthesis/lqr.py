"""Linear quadratic regulator from the continuous algebraic Riccati equation.

Convention: the control law is ``u = -K x`` and the closed loop is ``A - B K``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix
from .errors import (
    DimensionError,
    NotDetectableError,
    NotStabilizableError,
    NotStableError,
    SolverError,
)

__all__ = ["LQRResult", "bryson", "lqr", "lqr_cascade", "lqr_newton", "lyapunov_sign", "uncontrollable_unstable_modes"]

#: Riccati residual, relative to ``||Q|| + ||P|| ||A||``, above which a solution is rejected.
_RESIDUAL_TOLERANCE = 1e-8
#: Relative step of the sign iteration that ends it: the iterate's error is then about its square (~eps).
_SIGN_STEP = 1e-8
#: Relative steps of the sign iteration above which it is scaled by ``|det Z|^(-1/n)``.
_SIGN_SCALED = 1e-2
#: Predicted relative error of the Newton-Kleinman gain that ends the iteration (see :func:`lqr_newton`).
_NEWTON_ERROR = 1e-13
#: Most iterations of the sign function and of Newton-Kleinman before :class:`SolverError`.
_MAX_ITERATIONS = 60
#: Size from which :func:`lqr_newton` solves its Lyapunov equations by :func:`lyapunov_sign` (below,
#: Bartels-Stewart, :func:`scipy.linalg.solve_continuous_lyapunov`, is faster: 75 against 260 us at n = 4,
#: 990 against 930 us at n = 48, 7.7 against 3.8 ms at n = 100).
_SIGN_FROM = 48


@dataclass(frozen=True)
class LQRResult:
    """Result of :func:`lqr`.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        State-feedback gain, ``u = -K x``.
    P : ndarray, shape (n, n)
        Stabilizing solution of ``A'P + PA - PBR^-1B'P + Q = 0``.
    closed_loop_poles : ndarray, shape (n,)
        Eigenvalues of ``A - B K``.
    riccati_residual : float
        Relative Frobenius norm of the Riccati residual.

    Examples
    --------
    The double integrator with unit weights:

    >>> import numpy as np
    >>> res = lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0)
    >>> np.round(res.K, 6).tolist(), np.round(res.P, 6).tolist()
    ([[1.0, 1.732051]], [[1.732051, 1.0], [1.0, 1.732051]])
    >>> np.round(np.sort_complex(res.closed_loop_poles), 6).tolist()
    [(-0.866025-0.5j), (-0.866025+0.5j)]
    >>> res.riccati_residual < 1e-10, round(res.cost, 6)
    (True, 2.732051)
    """

    K: NDArray[np.float64]
    P: NDArray[np.float64]
    closed_loop_poles: NDArray[np.complex128]
    riccati_residual: float

    @property
    def cost(self) -> float:
        """Worst-case cost ``x0' P x0`` over unit initial states (largest eigenvalue of P)."""
        return float(np.linalg.eigvalsh(self.P)[-1])


def bryson(x_max: ArrayLike, u_max: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weights from Bryson's rule: ``Q = diag(1/x_max^2)``, ``R = diag(1/u_max^2)``.

    Parameters
    ----------
    x_max, u_max : array_like
        Largest acceptable value of each state and each input (positive).

    Returns
    -------
    Q, R : ndarray
        Diagonal weight matrices.

    Examples
    --------
    >>> Q, R = bryson([1.0, 2.0], 0.5)
    >>> Q.diagonal().tolist(), R.tolist()
    ([1.0, 0.25], [[4.0]])
    """
    weights = []
    for name, value in (("x_max", x_max), ("u_max", u_max)):
        array = np.atleast_1d(np.asarray(value, dtype=float))
        if array.ndim != 1 or array.size == 0 or not np.all(np.isfinite(array)) or np.any(array <= 0):
            raise DimensionError(f"{name} must be positive and finite; got {value!r}")
        weights.append(np.diag(1.0 / array**2))
    return weights[0], weights[1]


def uncontrollable_unstable_modes(
    A: NDArray[np.float64], B: NDArray[np.float64], tol: float = 1e-9, eigenvalues: ArrayLike | None = None
) -> list[complex]:
    """Eigenvalues of ``A`` with non-negative real part that fail the PBH rank test.

    ``rank [A - lambda I, B] < n`` means the mode ``lambda`` cannot be moved by the input.
    An empty list means (A, B) is stabilizable. ``eigenvalues``: those of ``A`` when already
    known (e.g. from the diagonal blocks of a block triangular ``A``), instead of
    :func:`numpy.linalg.eigvals`.

    Examples
    --------
    >>> import numpy as np
    >>> uncontrollable_unstable_modes(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]))
    [(1+0j)]
    """
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)), float(np.linalg.norm(B)))
    bad = []
    for lam in (np.linalg.eigvals(A) if eigenvalues is None else np.asarray(eigenvalues)):
        if lam.real < -tol * scale:
            continue
        pencil = np.hstack([A - lam * np.eye(n), B])
        singular = np.linalg.svd(pencil, compute_uv=False)
        if singular.size < n or singular[n - 1] <= tol * scale:
            bad.append(complex(lam))
    return bad


def lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LQRResult:
    """Infinite-horizon continuous-time LQR, ``u = -K x``.

    Minimizes ``integral(x'Qx + u'Ru) dt`` subject to ``dx/dt = A x + B u``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : array_like, shape (m, m)
        Symmetric positive definite input weight.

    Returns
    -------
    LQRResult

    Raises
    ------
    DimensionError
        Shapes disagree, weights are not symmetric or not (semi)definite.
    NotStabilizableError
        An unstable mode of A is not reachable from B.
    NotDetectableError
        An unstable mode of A is invisible to Q.
    SolverError
        The Riccati solution does not verify (residual or closed-loop stability).

    Examples
    --------
    Double integrator with unit weights; the gain is ``[1, sqrt(3)]``:

    >>> import numpy as np
    >>> res = lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0)
    >>> np.round(res.K, 6).tolist()
    [[1.0, 1.732051]]
    """
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", rows=n)
    Q = as_matrix(Q, "Q", rows=n, cols=n)
    R = as_matrix(R, "R", rows=B.shape[1], cols=B.shape[1])
    _check_weights(Q, R)

    modes = uncontrollable_unstable_modes(A, B)
    if modes:
        raise NotStabilizableError(
            f"(A, B) is not stabilizable: unstable modes {np.round(modes, 6).tolist()} are unreachable from B"
        )
    eigvals, eigvecs = np.linalg.eigh((Q + Q.T) / 2)
    Q_half = (eigvecs * np.sqrt(np.clip(eigvals, 0.0, None))).T
    modes = uncontrollable_unstable_modes(A.T, Q_half.T)
    if modes:
        raise NotDetectableError(
            f"(Q^1/2, A) is not detectable: unstable modes {np.round(modes, 6).tolist()} carry no cost"
        )

    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"the Riccati equation could not be solved: {exc}") from exc
    P = (P + P.T) / 2
    K = np.linalg.solve(R, B.T @ P)
    residual = A.T @ P + P @ A - P @ B @ K + Q
    scale = np.linalg.norm(Q) + np.linalg.norm(P) * max(1.0, np.linalg.norm(A))
    relative = float(np.linalg.norm(residual) / scale)
    if not np.isfinite(relative) or relative > _RESIDUAL_TOLERANCE:
        raise SolverError(f"the Riccati solution does not verify: relative residual {relative:.2e}")
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(poles.real < 0.0):
        raise SolverError("the Riccati solution does not stabilize the closed loop")
    return LQRResult(K=K, P=P, closed_loop_poles=poles, riccati_residual=relative)


def _check_weights(Q: NDArray[np.float64], R: NDArray[np.float64]) -> None:
    """Raise :class:`DimensionError` unless ``Q`` is symmetric semidefinite and ``R`` symmetric definite."""
    for name, W in (("Q", Q), ("R", R)):  # np.allclose's test, |W - W'| <= atol + rtol |W'|, at a fraction of its cost
        if np.any(np.abs(W - W.T) > 1e-12 * max(1.0, float(np.abs(W).max())) + 1e-5 * np.abs(W.T)):
            raise DimensionError(f"matrix {name} must be symmetric")
    if np.linalg.eigvalsh(Q)[0] < -1e-12 * max(1.0, float(np.abs(Q).max())):
        raise DimensionError("matrix Q must be positive semidefinite")
    if np.linalg.eigvalsh(R)[0] <= 0:
        raise DimensionError(f"matrix R must be positive definite; eigenvalues {np.linalg.eigvalsh(R)}")


#: LAPACK's real Schur decomposition and triangular Sylvester solver, and the workspace of ``gees`` per size.
_GEES, _TRSYL = scipy.linalg.get_lapack_funcs(("gees", "trsyl"), (np.zeros((1, 1)),))
_GEES_WORK: dict[int, int] = {}


def _lyapunov(a: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``X`` with ``a X + X a' = q`` for a real ``a``: :func:`scipy.linalg.solve_continuous_lyapunov`'s steps.

    The same LAPACK calls as scipy's (real Schur form of ``a`` by ``gees`` with its optimal
    workspace, ``trsyl`` on ``u' q u``, back-transformed), without its argument checks and
    workspace query on every call: :func:`lqr_newton` solves one per iteration on checked arrays.
    """
    n = a.shape[0]
    if n not in _GEES_WORK:
        _GEES_WORK[n] = int(_GEES(lambda x, y=None: None, a, lwork=-1)[-2][0].real)
    result = _GEES(lambda x, y=None: None, a, lwork=_GEES_WORK[n], overwrite_a=False, sort_t=0)
    if result[-1] != 0:
        raise SolverError(f"the Schur form of the Lyapunov equation was not found (gees info {result[-1]})")
    r, u = result[0], result[-3]
    f = u.T.dot(q.dot(u))
    y, scale, info = _TRSYL(r, r, f, tranb="T")
    if info < 0:
        raise SolverError(f"the Lyapunov equation could not be solved (trsyl info {info})")
    y *= scale
    return u.dot(y).dot(u.T)


def lyapunov_sign(A: ArrayLike, W: ArrayLike) -> NDArray[np.float64]:
    """The solution ``P`` of ``A' P + P A + W = 0`` for a Hurwitz ``A``, by the matrix sign function.

    The iteration ``Z <- (c Z + Z^-1 / c) / 2``, ``X <- (c X + Z^-T X Z^-1 / c) / 2`` from
    ``Z = A``, ``X = W`` converges quadratically to ``Z = sign(A) = -I`` and ``X = 2 P``
    (Roberts, 1971; ``c = |det Z|^(-1/n)`` scales the steps until they are small, Byers, 1987). It
    stops after a step of relative size at most 1e-8: the iterate's error is then about the
    square of that, the rounding level. Each step is
    one inverse and two products (level-3 BLAS): about 2.5 times faster than the Bartels-Stewart
    method of :func:`scipy.linalg.solve_continuous_lyapunov` (whose triangular Sylvester solve
    is level 2) at n = 100, as accurate for the closed loops of an LQR.

    Raises
    ------
    NotStableError
        ``A`` is not Hurwitz (the iteration does not reach ``-I``).
    SolverError
        No convergence in 60 steps.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    >>> P = lyapunov_sign(A, np.eye(2))
    >>> bool(np.allclose(A.T @ P + P @ A + np.eye(2), 0.0, atol=1e-14))
    True
    >>> lyapunov_sign(np.diag([-1.0, 0.5]), np.eye(2))
    Traceback (most recent call last):
    ...
    synthesis.errors.NotStableError: matrix A must be Hurwitz for the Lyapunov equation; the sign iteration reached 1 eigenvalue(s) +1
    """
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    X = as_matrix(W, "W", rows=n, cols=n)
    Z = A
    change = np.inf
    for step in range(_MAX_ITERATIONS):
        try:
            Zi = np.linalg.inv(Z)
        except np.linalg.LinAlgError:
            raise NotStableError("matrix A must be Hurwitz for the Lyapunov equation; it has an eigenvalue 0") from None
        c = 1.0
        if change > _SIGN_SCALED:
            sign, logdet = np.linalg.slogdet(Z)
            c = float(np.exp(-logdet / n)) if sign != 0 and np.isfinite(logdet) else 1.0
        new = 0.5 * (c * Z + Zi / c)
        X = 0.5 * (c * X + (Zi.T @ X @ Zi) / c)
        X = 0.5 * (X + X.T)
        change = np.linalg.norm(new - Z, 1) / max(np.linalg.norm(new, 1), np.finfo(float).tiny)
        Z = new
        if change <= _SIGN_STEP:
            break
    else:
        raise SolverError(f"the sign iteration of the Lyapunov equation did not converge in {_MAX_ITERATIONS} steps")
    positive = int(np.sum(np.diag(Z) > 0.0))
    if positive or np.linalg.norm(Z + np.eye(n), 1) > 1e-6:
        raise NotStableError("matrix A must be Hurwitz for the Lyapunov equation; the sign iteration reached "
                             f"{positive} eigenvalue(s) +1")
    return 0.5 * X


def lqr_newton(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, K0: ArrayLike) -> LQRResult:
    """Infinite-horizon LQR (``u = -K x``) by Newton-Kleinman iteration from a stabilizing gain ``K0``.

    ``P_k`` solves ``(A - B K_k)' P + P (A - B K_k) + Q + K_k' R K_k = 0`` (by :func:`lyapunov_sign`
    from n = 48 on, by Bartels-Stewart below, where it is faster) and ``K_{k+1} = R^-1 B' P_k``
    (Kleinman, 1968): every iterate is stabilizing and the iteration converges quadratically to
    the stabilizing solution of the Riccati equation, the one :func:`lqr` returns, so a good
    ``K0`` (the gain of a neighboring problem) needs a few Lyapunov solves instead of one QZ
    decomposition of twice the size. The error of an iterate is about the next change,
    ``rate * change^2`` with the rate measured on the last two changes (``change_k /
    change_{k-1}^2``) once they fall quadratically: the iteration stops when that predicted
    error, or the change itself, is at most 1e-13. The result is verified as :func:`lqr`'s is
    (relative Riccati residual, closed-loop poles). A stabilizing ``K0`` proves ``(A, B)`` stabilizable;
    a Hurwitz ``A - B K`` with a small residual proves ``P`` the stabilizing solution, so the
    PBH tests of :func:`lqr` are not repeated.

    Raises
    ------
    DimensionError
        Shapes disagree, weights are not symmetric or not (semi)definite.
    NotStableError
        ``A - B K0`` is not Hurwitz.
    SolverError
        No convergence, or the solution does not verify.

    Examples
    --------
    The double integrator from ``K0 = [1, 1]``; the gain is ``[1, sqrt(3)]``, as :func:`lqr` gives:

    >>> import numpy as np
    >>> res = lqr_newton([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0, [[1.0, 1.0]])
    >>> reference = lqr([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0).K
    >>> np.round(res.K, 12).tolist(), bool(np.abs(res.K - reference).max() < 1e-14)
    ([[1.0, 1.732050807569]], True)
    >>> lqr_newton([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 1.0, [[-1.0, 1.0]])
    Traceback (most recent call last):
    ...
    synthesis.errors.NotStableError: gain K0 must stabilize A - B K0: A - B K0 has an eigenvalue with real part >= 0
    """
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", rows=n)
    Q = as_matrix(Q, "Q", rows=n, cols=n)
    R = as_matrix(R, "R", rows=B.shape[1], cols=B.shape[1])
    K = as_matrix(K0, "K0", rows=B.shape[1], cols=n)
    _check_weights(Q, R)
    if n < _SIGN_FROM and not np.all(np.linalg.eigvals(A - B @ K).real < 0.0):
        raise NotStableError("gain K0 must stabilize A - B K0: A - B K0 has an eigenvalue with real part >= 0")
    previous = np.inf
    for iteration in range(_MAX_ITERATIONS):
        closed, weight = A - B @ K, Q + K.T @ R @ K
        try:
            if n < _SIGN_FROM:  # every iterate is stabilizing (Kleinman): checked on K0 above and on K below
                P = _lyapunov(closed.T, -weight)
                P = 0.5 * (P + P.T)
            else:
                P = lyapunov_sign(closed, weight)
        except NotStableError as exc:
            if iteration == 0:
                raise NotStableError(f"gain K0 must stabilize A - B K0: {exc}") from None
            raise SolverError(f"Newton-Kleinman lost stability at iteration {iteration}: {exc}") from None
        new = np.linalg.solve(R, B.T @ P)
        change = float(np.abs(new - K).max() / max(float(np.abs(new).max()), np.finfo(float).tiny))
        K = new
        # the error of K is about the next change, rate * change^2 (quadratic convergence)
        quadratic = change <= 1e-2 * previous and change <= 1e-6
        if change <= _NEWTON_ERROR or (quadratic and change / previous**2 * change**2 <= _NEWTON_ERROR):
            break
        previous = change
    else:
        raise SolverError(f"Newton-Kleinman did not converge in {_MAX_ITERATIONS} iterations")
    residual = A.T @ P + P @ A - P @ B @ K + Q
    scale = np.linalg.norm(Q) + np.linalg.norm(P) * max(1.0, np.linalg.norm(A))
    relative = float(np.linalg.norm(residual) / scale)
    if not np.isfinite(relative) or relative > _RESIDUAL_TOLERANCE:
        raise SolverError(f"the Riccati solution does not verify: relative residual {relative:.2e}")
    poles = np.linalg.eigvals(A - B @ K)
    if not np.all(poles.real < 0.0):
        raise SolverError("the Riccati solution does not stabilize the closed loop")
    return LQRResult(K=K, P=P, closed_loop_poles=poles, riccati_residual=relative)


def lqr_cascade(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, split: int,
                inner: LQRResult) -> NDArray[np.float64]:
    """The LQR gain (``u = -K x``) of a plant whose first ``split`` states no input reaches, from the LQR of the rest.

    With ``A = [[A11, 0], [A21, A22]]`` and ``B = [0; B2]`` (the first ``split`` states evolve on
    their own), the blocks of the stabilizing Riccati solution that the gain uses are
    ``P22``, the solution of ``(A22, B2, Q22, R)`` (``inner``, e.g. from :func:`lqr` or
    :func:`lqr_newton`), and ``P21 = X``, the solution of the Sylvester equation
    ``(A22 - B2 K2)' X + X A11 + Q21 + P22 A21 = 0``; then ``K = R^-1 B2' [X, P22] =
    [R^-1 B2' X, K2]``. Neither ``P11`` nor any equation of the size of ``A`` is needed. When
    ``A11`` is lower bidiagonal in 2x2 blocks (a chain of vehicles ahead of the one input), the
    Sylvester equation is solved block column by block column from the last (one small
    Kronecker solve each, factored once per distinct block); otherwise by
    :func:`scipy.linalg.solve_sylvester`. Verified: ``A11`` Hurwitz, the Sylvester residual.

    Raises
    ------
    DimensionError
        Shapes disagree, or ``A``, ``B`` do not have the structure above.
    NotStabilizableError
        ``A11`` is not Hurwitz: its unstable modes are unreachable.
    SolverError
        The Sylvester solution does not verify.

    Examples
    --------
    A free double integrator driving a second one through its velocity:

    >>> import numpy as np
    >>> A = np.array([[-1.0, 0.0, 0.0, 0.0], [0.0, -2.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    >>> B = np.array([[0.0], [0.0], [0.0], [1.0]])
    >>> inner = lqr(A[2:, 2:], B[2:], np.eye(2), 1.0)
    >>> K = lqr_cascade(A, B, np.eye(4), 1.0, 2, inner)
    >>> bool(np.abs(K - lqr(A, B, np.eye(4), 1.0).K).max() < 1e-12), K[0, 2:].round(6).tolist()
    (True, [1.0, 1.732051])
    """
    A = as_matrix(A, "A", square=True)
    n = A.shape[0]
    B = as_matrix(B, "B", rows=n)
    Q = as_matrix(Q, "Q", rows=n, cols=n)
    R = as_matrix(R, "R", rows=B.shape[1], cols=B.shape[1])
    if not 0 < split < n or np.any(A[:split, split:]) or np.any(B[:split]):
        raise DimensionError(f"split must leave A = [[A11, 0], [A21, A22]] and B = [0; B2] with 0 < split < {n}; "
                             f"got split = {split}")
    K2 = np.asarray(inner.K, dtype=float)
    if K2.shape != (B.shape[1], n - split):
        raise DimensionError(f"inner must be the LQR of the last {n - split} states; got a gain of shape {K2.shape}")
    A11, A21, A22 = A[:split, :split], A[split:, :split], A[split:, split:]
    blocks = split % 2 == 0 and _lower_bidiagonal(A11)
    if blocks:  # block triangular: the eigenvalues of its 2x2 diagonal blocks
        diagonal = A11.reshape(split // 2, 2, split // 2, 2)[np.arange(split // 2), :, np.arange(split // 2), :]
        poles = np.linalg.eigvals(diagonal).ravel()
    else:
        poles = np.linalg.eigvals(A11)
    if not np.all(poles.real < 0.0):
        raise NotStabilizableError(f"(A, B) is not stabilizable: unstable modes "
                                   f"{np.round(poles[poles.real >= 0.0], 6).tolist()} are unreachable from B")
    closed = (A22 - B[split:] @ K2).T
    q = -(Q[split:, :split] + inner.P @ A21)
    X = _sylvester_lower(closed, A11, q) if blocks else scipy.linalg.solve_sylvester(closed, A11, q)
    residual = np.linalg.norm(closed @ X + X @ A11 - q)
    scale = np.linalg.norm(q) + np.linalg.norm(X) * (np.linalg.norm(closed) + np.linalg.norm(A11))
    if not np.isfinite(residual) or residual > _RESIDUAL_TOLERANCE * max(scale, np.finfo(float).tiny):
        raise SolverError(f"the Sylvester equation of the unreachable states does not verify: relative residual "
                          f"{residual / max(scale, np.finfo(float).tiny):.2e}")
    return np.hstack([np.linalg.solve(R, B[split:].T @ X), K2])


def _lower_bidiagonal(M: NDArray[np.float64]) -> bool:
    """Whether ``M`` is lower bidiagonal in 2x2 blocks."""
    block = np.arange(M.shape[0]) // 2
    offset = block[None, :] - block[:, None]
    return not np.any(M[(offset != 0) & (offset != -1)])


def _sylvester_lower(a: NDArray[np.float64], b: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``X`` with ``a X + X b = q`` for ``b`` lower bidiagonal in 2x2 blocks, block column by column from the last.

    Block column ``t``: ``a X_t + X_t b_tt = q_t - X_{t+1} b_{t+1,t}``, the Kronecker system
    ``[[a + b00 I, b10 I], [b01 I, a + b11 I]] vec X_t = vec(rhs)`` of size ``2 rows(a)`` (nonsingular:
    ``a`` and ``b`` are Hurwitz), inverted once per distinct ``b_tt``; the caller checks the residual.
    """
    rows, columns = q.shape
    X = np.zeros_like(q)
    inverses: dict[bytes, NDArray[np.float64]] = {}
    eye = np.eye(rows)
    for t in range(columns // 2 - 1, -1, -1):
        own = b[2 * t:2 * t + 2, 2 * t:2 * t + 2]
        rhs = q[:, 2 * t:2 * t + 2]
        if t + 1 < columns // 2:
            rhs = rhs - X[:, 2 * t + 2:2 * t + 4] @ b[2 * t + 2:2 * t + 4, 2 * t:2 * t + 2]
        key = own.tobytes()
        if key not in inverses:
            inverses[key] = np.linalg.inv(np.block([[a + own[0, 0] * eye, own[1, 0] * eye],
                                                    [own[0, 1] * eye, a + own[1, 1] * eye]]))
        X[:, 2 * t:2 * t + 2] = (inverses[key] @ rhs.T.reshape(-1)).reshape(2, rows).T
    return X
