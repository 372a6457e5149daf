"""Linear quadratic regulator from the continuous algebraic Riccati equation.

Convention: the control law is ``u = -K x`` and the closed loop is ``A - B K``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix, is_hurwitz
from .errors import DimensionError, NotDetectableError, NotStabilizableError, SolverError

__all__ = ["LQRResult", "bryson", "lqr", "uncontrollable_unstable_modes"]

#: Riccati residual, relative to ``||Q|| + ||P|| ||A||``, above which a solution is rejected.
_RESIDUAL_TOLERANCE = 1e-8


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
    A: NDArray[np.float64], B: NDArray[np.float64], tol: float = 1e-9
) -> list[complex]:
    """Eigenvalues of ``A`` with non-negative real part that fail the PBH rank test.

    ``rank [A - lambda I, B] < n`` means the mode ``lambda`` cannot be moved by the input.
    An empty list means (A, B) is stabilizable.

    Examples
    --------
    >>> import numpy as np
    >>> uncontrollable_unstable_modes(np.diag([1.0, -1.0]), np.array([[0.0], [1.0]]))
    [(1+0j)]
    """
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)), float(np.linalg.norm(B)))
    bad = []
    for lam in np.linalg.eigvals(A):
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
    for name, W in (("Q", Q), ("R", R)):
        if not np.allclose(W, W.T, atol=1e-12 * max(1.0, float(np.abs(W).max()))):
            raise DimensionError(f"matrix {name} must be symmetric")
    if np.linalg.eigvalsh(Q)[0] < -1e-12 * max(1.0, float(np.abs(Q).max())):
        raise DimensionError("matrix Q must be positive semidefinite")
    if np.linalg.eigvalsh(R)[0] <= 0:
        raise DimensionError(f"matrix R must be positive definite; eigenvalues {np.linalg.eigvalsh(R)}")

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
    A_cl = A - B @ K
    if not is_hurwitz(A_cl):
        raise SolverError("the Riccati solution does not stabilize the closed loop")
    return LQRResult(K=K, P=P, closed_loop_poles=np.linalg.eigvals(A_cl), riccati_residual=relative)
