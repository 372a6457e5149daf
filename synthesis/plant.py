"""Generalized plant for state-feedback synthesis.

The plant is::

    dx/dt = A x + Bw w + Bu u
        z = Cz x + Dzu u

with disturbance ``w``, control ``u`` and performance output ``z``. The whole state is
measured and the control law is ``u = -K x``, so the closed loop from ``w`` to ``z`` is
``(A - Bu K, Bw, Cz - Dzu K)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import as_matrix
from .errors import DimensionError

__all__ = ["GeneralizedPlant", "ClosedLoop", "psd_sqrt"]


def psd_sqrt(matrix: ArrayLike, name: str) -> NDArray[np.float64]:
    """Symmetric square root of a symmetric positive semidefinite matrix.

    Parameters
    ----------
    matrix : array_like, shape (n, n)
    name : str
        Name used in error messages.

    Returns
    -------
    ndarray, shape (n, n)
        ``S`` with ``S = S'`` and ``S @ S = matrix``.

    Raises
    ------
    DimensionError
        Not square, not symmetric or not positive semidefinite.

    Examples
    --------
    >>> psd_sqrt([[4.0, 0.0], [0.0, 9.0]], "Q").tolist()
    [[2.0, 0.0], [0.0, 3.0]]
    """
    W = as_matrix(matrix, name, square=True)
    scale = max(1.0, float(np.abs(W).max(initial=0.0)))
    if not np.allclose(W, W.T, atol=1e-12 * scale):
        raise DimensionError(f"matrix {name} must be symmetric")
    eigvals, eigvecs = np.linalg.eigh((W + W.T) / 2)
    if eigvals.size and eigvals[0] < -1e-12 * scale:
        raise DimensionError(
            f"matrix {name} must be positive semidefinite; smallest eigenvalue {eigvals[0]:.3g}")
    root = (eigvecs * np.sqrt(np.clip(eigvals, 0.0, None))) @ eigvecs.T
    return (root + root.T) / 2


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The closed loop ``w -> z`` of a :class:`GeneralizedPlant` under ``u = -K x``.

    Attributes
    ----------
    A : ndarray, shape (n, n)
        ``A - Bu K``.
    B : ndarray, shape (n, nw)
        ``Bw``.
    C : ndarray, shape (nz, n)
        ``Cz - Dzu K``.

    Examples
    --------
    ``dx = u + w``, ``z = [x; u]`` under ``u = -x``; the loop feeds the norm functions directly:

    >>> from synthesis import h2_norm, hinf_norm
    >>> loop = GeneralizedPlant.from_weights(A=0.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0).closed_loop([[1.0]])
    >>> loop.A.tolist(), loop.B.tolist(), loop.C.tolist()
    ([[-1.0]], [[1.0]], [[1.0], [-1.0]])
    >>> round(h2_norm(loop.A, loop.B, loop.C), 6), round(hinf_norm(loop.A, loop.B, loop.C).norm, 6)
    (1.0, 1.414214)
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    """``dx/dt = A x + Bw w + Bu u``, ``z = Cz x + Dzu u`` (state feedback, ``u = -K x``).

    Matrices are validated in ``__post_init__`` (shape and finiteness; the error names the
    matrix, the expected and the actual shape) and stored as read-only float arrays.

    Parameters
    ----------
    A : array_like, shape (n, n)
    Bw : array_like, shape (n, nw)
        Disturbance input.
    Bu : array_like, shape (n, nu)
        Control input.
    Cz : array_like, shape (nz, n)
        Performance output, state part.
    Dzu : array_like, shape (nz, nu)
        Performance output, control part.

    Examples
    --------
    >>> import numpy as np
    >>> plant = GeneralizedPlant.from_weights(A=[[0, 1], [0, 0]], Bw=[[0], [1]], Bu=[[0], [1]],
    ...                                       Q=np.eye(2), R=1.0)
    >>> plant.Cz.shape, plant.Dzu.ravel().tolist()
    ((3, 2), [0.0, 0.0, 1.0])
    >>> GeneralizedPlant(A=np.eye(2), Bw=np.ones((3, 1)), Bu=np.ones((2, 1)), Cz=np.eye(2), Dzu=np.zeros((2, 1)))
    Traceback (most recent call last):
    ...
    synthesis.errors.DimensionError: matrix Bw has the wrong shape; expected (2, 1), got (3, 1)
    """

    A: NDArray[np.float64]
    Bw: NDArray[np.float64]
    Bu: NDArray[np.float64]
    Cz: NDArray[np.float64]
    Dzu: NDArray[np.float64]

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A", square=True)
        n = A.shape[0]
        Bw = as_matrix(self.Bw, "Bw", rows=n)
        Bu = as_matrix(self.Bu, "Bu", rows=n)
        Cz = as_matrix(self.Cz, "Cz", cols=n)
        Dzu = as_matrix(self.Dzu, "Dzu", rows=Cz.shape[0], cols=Bu.shape[1])
        for name, value in (("A", A), ("Bw", Bw), ("Bu", Bu), ("Cz", Cz), ("Dzu", Dzu)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_weights(cls, *, A: ArrayLike, Bw: ArrayLike, Bu: ArrayLike, Q: ArrayLike,
                     R: ArrayLike) -> GeneralizedPlant:
        """The plant whose ``||z||^2 = x'Qx + u'Ru``: ``z = [Q^1/2 x; R^1/2 u]``.

        With this output the H2 problem is the LQR problem with weights ``(Q, R)``, so
        LQR, H2 and H-infinity designs can be compared on the same weights.

        Parameters
        ----------
        A, Bw, Bu : array_like
            As in the class.
        Q : array_like, shape (n, n)
            Symmetric positive semidefinite state weight.
        R : array_like, shape (nu, nu)
            Symmetric positive definite input weight.

        Returns
        -------
        GeneralizedPlant

        Examples
        --------
        >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=4.0, R=9.0)
        >>> plant.Cz.tolist(), plant.Dzu.tolist()
        ([[2.0], [0.0]], [[0.0], [3.0]])
        """
        A = as_matrix(A, "A", square=True)
        n = A.shape[0]
        Bu = as_matrix(Bu, "Bu", rows=n)
        nu = Bu.shape[1]
        Q_half = psd_sqrt(as_matrix(Q, "Q", rows=n, cols=n), "Q")
        R_half = psd_sqrt(as_matrix(R, "R", rows=nu, cols=nu), "R")
        if np.linalg.eigvalsh(R_half)[0] <= 0.0:
            raise DimensionError("matrix R must be positive definite")
        Cz = np.vstack([Q_half, np.zeros((nu, n))])
        Dzu = np.vstack([np.zeros((n, nu)), R_half])
        return cls(A=A, Bw=Bw, Bu=Bu, Cz=Cz, Dzu=Dzu)

    @property
    def n_states(self) -> int:
        """``n``."""
        return self.A.shape[0]

    @property
    def n_disturbances(self) -> int:
        """``nw``, the number of columns of ``Bw``."""
        return self.Bw.shape[1]

    @property
    def n_inputs(self) -> int:
        """``nu``, the number of columns of ``Bu``."""
        return self.Bu.shape[1]

    @property
    def n_outputs(self) -> int:
        """``nz``, the number of rows of ``Cz``."""
        return self.Cz.shape[0]

    def as_gain(self, K: ArrayLike) -> NDArray[np.float64]:
        """``K`` validated as a ``(nu, n)`` matrix."""
        return as_matrix(K, "K", rows=self.n_inputs, cols=self.n_states)

    def closed_loop(self, K: ArrayLike) -> ClosedLoop:
        """The closed loop ``w -> z`` under ``u = -K x``.

        Examples
        --------
        >>> plant = GeneralizedPlant.from_weights(A=0.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
        >>> loop = plant.closed_loop([[2.0]])
        >>> loop.A.tolist(), loop.C.tolist()
        ([[-2.0]], [[1.0], [-2.0]])
        """
        K = self.as_gain(K)
        return ClosedLoop(A=self.A - self.Bu @ K, B=np.array(self.Bw), C=self.Cz - self.Dzu @ K)
