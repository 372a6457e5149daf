"""The Riccati route of state-feedback synthesis: H2 by the CARE, H-infinity by bisection on gamma.

For the plant of :mod:`synthesis.plant` (``z = Cz x + Dzu u``, ``u = -K x``) with
``R = Dzu' Dzu`` nonsingular and ``S = Cz' Dzu`` (not assumed zero):

- **H2.** The stabilizing solution of ``A'X + XA - (XBu + S) R^-1 (Bu'X + S') + Cz'Cz = 0``
  gives ``K = R^-1 (Bu'X + S')`` (:func:`scipy.linalg.solve_continuous_are`).
- **H-infinity.** With ``At = A - Bu R^-1 S'`` and ``Qt = Cz'Cz - S R^-1 S'`` (``>= 0``), a
  gain with ``||T_zw||_inf < gamma`` exists iff the Hamiltonian::

      H(gamma) = [[At,  Bw Bw' / gamma^2 - Bu R^-1 Bu'],
                  [-Qt, -At'                          ]]

  has no imaginary-axis eigenvalue and its stable invariant subspace ``[X1; X2]`` gives
  ``X = X2 X1^-1 >= 0`` (Doyle, Glover, Khargonekar and Francis, 1989; the state-feedback
  case needs no second Riccati equation). Then the *central* gain ``K = R^-1 (Bu'X + S')``
  achieves ``gamma``: at that gain ``Acl'X + X Acl + X Bw Bw' X / gamma^2 + Ccl'Ccl = 0``
  (completing the square). Feasibility is monotone in ``gamma``, so bisection finds the optimum.

The routines here return numbers, not results: :mod:`synthesis.lmi` turns them into certified
:class:`~synthesis.lmi.H2Result` / :class:`~synthesis.lmi.HinfResult` objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .errors import DimensionError, NotStableError, SolverError
from .norms import hinf_norm
from .plant import GeneralizedPlant

__all__ = ["RegularPlant", "h2_riccati", "hinf_level", "hinf_riccati", "regular"]

#: Real part, relative to ``||H||``, below which a Hamiltonian eigenvalue counts as imaginary.
_AXIS_TOLERANCE = 1e-10
#: Relative Riccati residual above which a solution is rejected.
_RESIDUAL_TOLERANCE = 1e-8


@dataclass(frozen=True, eq=False)
class RegularPlant:
    """The quantities of a regular plant (``Dzu`` of full column rank) that the Riccati equations use."""

    plant: GeneralizedPlant
    R: NDArray[np.float64]
    S: NDArray[np.float64]
    At: NDArray[np.float64]
    Qt: NDArray[np.float64]
    BRB: NDArray[np.float64]

    def gain(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        """``K = R^-1 (Bu'X + S')``."""
        return np.linalg.solve(self.R, self.plant.Bu.T @ X + self.S.T)


def regular(plant: GeneralizedPlant) -> RegularPlant:
    """The Riccati data of ``plant``; :class:`DimensionError` when ``Dzu`` lacks full column rank.

    Examples
    --------
    >>> from synthesis import GeneralizedPlant
    >>> data = regular(GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=4.0))
    >>> data.R.tolist(), data.S.tolist(), data.Qt.tolist()
    ([[4.0]], [[0.0]], [[1.0]])
    """
    Dzu, Cz, Bu = plant.Dzu, plant.Cz, plant.Bu
    R = Dzu.T @ Dzu
    nu = plant.n_inputs
    if np.linalg.matrix_rank(Dzu) < nu:
        raise DimensionError(f"matrix Dzu must have full column rank {nu} for the Riccati route; got rank "
                             f"{np.linalg.matrix_rank(Dzu)}")
    S = Cz.T @ Dzu
    RinvS = np.linalg.solve(R, S.T)
    Qt = Cz.T @ Cz - S @ RinvS
    BRB = Bu @ np.linalg.solve(R, Bu.T)
    return RegularPlant(plant=plant, R=R, S=S, At=plant.A - Bu @ RinvS, Qt=(Qt + Qt.T) / 2,
                        BRB=(BRB + BRB.T) / 2)


def h2_riccati(data: RegularPlant) -> NDArray[np.float64]:
    """The stabilizing solution ``X`` of the H2 (LQR) Riccati equation; :class:`SolverError` otherwise.

    Examples
    --------
    The double integrator with unit weights:

    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant
    >>> data = regular(GeneralizedPlant.from_weights(A=[[0, 1], [0, 0]], Bw=np.eye(2), Bu=[[0], [1]],
    ...                                              Q=np.eye(2), R=1.0))
    >>> np.round(data.gain(h2_riccati(data)), 6).tolist()
    [[1.0, 1.732051]]
    """
    p = data.plant
    try:
        X = scipy.linalg.solve_continuous_are(p.A, p.Bu, p.Cz.T @ p.Cz, data.R, s=data.S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"the H2 Riccati equation has no stabilizing solution: {exc}") from exc
    X = (X + X.T) / 2
    _check_residual(data, X, 0.0, "H2")
    if not np.all(np.linalg.eigvals(p.A - p.Bu @ data.gain(X)).real < 0.0):
        raise SolverError("the H2 Riccati solution does not stabilize the closed loop")
    return X


def _check_residual(data: RegularPlant, X: NDArray[np.float64], inv_gamma2: float, what: str) -> None:
    G = data.BRB - inv_gamma2 * (data.plant.Bw @ data.plant.Bw.T)
    residual = data.At.T @ X + X @ data.At - X @ G @ X + data.Qt
    scale = np.linalg.norm(data.Qt) + np.linalg.norm(X) * (2 * np.linalg.norm(data.At) + np.linalg.norm(G @ X))
    relative = float(np.linalg.norm(residual) / max(scale, np.finfo(float).tiny))
    if not np.isfinite(relative) or relative > _RESIDUAL_TOLERANCE:
        raise SolverError(f"the {what} Riccati solution does not verify: relative residual {relative:.2e}")


def hinf_riccati(data: RegularPlant, gamma: float) -> NDArray[np.float64] | None:
    """``X >= 0`` of the H-infinity Riccati equation at level ``gamma``, or None when ``gamma`` is too small.

    None means: the Hamiltonian has eigenvalues on (or within rounding of) the imaginary axis,
    its stable subspace is not a graph (``X1`` singular), ``X`` is not positive semidefinite,
    or the residual check fails.

    Examples
    --------
    ``dx = -x + w + u``, ``z = [x; u]``: the optimal level is ``1 / sqrt(2)``:

    >>> from synthesis import GeneralizedPlant
    >>> data = regular(GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))
    >>> hinf_riccati(data, 0.70) is None, hinf_riccati(data, 0.71) is None
    (True, False)
    """
    n = data.At.shape[0]
    inv_gamma2 = 1.0 / float(gamma) ** 2
    G = data.BRB - inv_gamma2 * (data.plant.Bw @ data.plant.Bw.T)
    H = np.block([[data.At, -G], [-data.Qt, -data.At.T]])
    scale = max(1.0, float(np.linalg.norm(H, 1)))
    T, Z, stable = scipy.linalg.schur(H, sort=lambda re, im: re < -_AXIS_TOLERANCE * scale, output="real")
    eigenvalues = np.linalg.eigvals(T)
    if stable != n or np.any(np.abs(eigenvalues.real) <= _AXIS_TOLERANCE * scale):
        return None
    X1, X2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(X1) > 1e12:
        return None
    X = np.linalg.solve(X1.T, X2.T).T
    if np.linalg.norm(X - X.T) > 1e-8 * max(1.0, float(np.linalg.norm(X))):
        return None
    X = (X + X.T) / 2
    if np.linalg.eigvalsh(X)[0] < -1e-10 * max(1.0, float(np.linalg.norm(X, 2))):
        return None
    try:
        _check_residual(data, X, inv_gamma2, "H-infinity")
    except SolverError:
        return None
    p = data.plant
    if not np.all(np.linalg.eigvals(p.A - p.Bu @ data.gain(X)).real < 0.0):
        return None
    return X


def hinf_level(data: RegularPlant, rtol: float = 1e-7) -> tuple[float, float]:
    """Bracket ``(low, high)`` of the optimal H-infinity level, ``high / low - 1 <= rtol``.

    ``low`` is infeasible (no solution of :func:`hinf_riccati`), ``high`` feasible. The search
    starts from the closed-loop norm of the H2 gain (feasible by construction), halves until
    infeasible, then bisects in ``log gamma``.

    Raises
    ------
    SolverError
        The H2 gain does not exist, or even its closed-loop norm is not a feasible level
        (for example an imaginary-axis zero of the plant), or every level down to
        ``1e-12`` times it is feasible.

    Examples
    --------
    >>> from synthesis import GeneralizedPlant
    >>> low, high = hinf_level(regular(GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)))
    >>> low < 0.5 ** 0.5 < high, high / low - 1 <= 1e-7
    (True, True)
    """
    p = data.plant
    K2 = data.gain(h2_riccati(data))
    try:
        start = hinf_norm(p.A - p.Bu @ K2, p.Bw, p.Cz - p.Dzu @ K2).norm
    except NotStableError as exc:  # pragma: no cover - h2_riccati checks stability
        raise SolverError(f"the H2 gain does not stabilize: {exc}") from exc
    high = start * (1.0 + 1e-6) + np.finfo(float).tiny
    for _ in range(8):
        if hinf_riccati(data, high) is not None:
            break
        high *= 1.1
    else:
        raise SolverError(f"the H-infinity Riccati equation has no solution even at gamma = {high:.6g} "
                          f"(the H2 gain achieves {start:.6g}); the plant may have a zero on the imaginary axis")
    low = high / 2.0
    while hinf_riccati(data, low) is not None:
        high, low = low, low / 2.0
        if low < 1e-12 * start:
            raise SolverError(f"every H-infinity level down to {low:.3g} is feasible; the problem is degenerate")
    while high / low - 1.0 > rtol:
        middle = float(np.sqrt(low * high))
        if hinf_riccati(data, middle) is None:
            low = middle
        else:
            high = middle
    return low, high
