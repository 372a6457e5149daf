"""H2-optimal state feedback by a semidefinite program in ``(X, Z)``, ``K = Z X^-1``."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._riccati import h2_riccati, regular
from .._scaling import Scaling, balance, lmi_scaling
from ..errors import ArgumentError, DimensionError
from ..norms import h2_norm
from ..plant import ClosedLoop, GeneralizedPlant, psd_sqrt
from ._route import run_route
from ._solve import TIGHT_OPTIONS, Certificate, SolveInfo, certify, check_margin, solve_program

__all__ = ["H2Result", "h2_synthesis"]


@dataclass(frozen=True, eq=False)
class H2Result:
    """Result of :func:`h2_synthesis`.

    Attributes
    ----------
    K : ndarray, shape (nu, n)
        Gain, ``u = -K x``.
    cost : float
        H2 norm of the closed loop ``w -> z`` at ``K`` (Lyapunov equation, exact).
    bound : float
        Upper bound on the H2 norm certified by the LMI solution ``X`` (``>= cost``; the gap is
        the regularization, see :func:`h2_synthesis`).
    closed_loop : ClosedLoop
        ``(A - Bu K, Bw, Cz - Dzu K)``.
    X : ndarray, shape (n, n)
        Lyapunov matrix of the certificate.
    solve : SolveInfo
    certificate : Certificate

    Examples
    --------
    ``dx = u + w`` with unit weights: the H2 gain is the LQR gain ``K = 1``, and the exact
    cost lies below the bound certified by ``X``:

    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant, h2_synthesis, lqr
    >>> result = h2_synthesis(GeneralizedPlant.from_weights(A=0.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))
    >>> np.round(result.K, 4).tolist(), round(result.cost, 6), bool(result.bound >= result.cost)
    ([[1.0]], 1.0, True)
    >>> bool(np.allclose(result.K, lqr(0.0, 1.0, 1.0, 1.0).K, atol=1e-6))
    True
    >>> np.round(result.closed_loop_poles.real, 4).tolist(), result.solve.status
    ([-1.0], 'optimal')
    """

    K: NDArray[np.float64]
    cost: float
    bound: float
    closed_loop: ClosedLoop
    X: NDArray[np.float64]
    solve: SolveInfo
    certificate: Certificate
    method: str = "lmi"

    @property
    def closed_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A - Bu K``."""
        return np.linalg.eigvals(self.closed_loop.A)


def h2_synthesis(plant: GeneralizedPlant, *, solver: str | None = None,
                 solver_options: Mapping[str, Any] | None = None, margin: float = 1e-8,
                 regularization: float = 1e-2, method: str = "auto") -> H2Result:
    """H2-optimal state feedback ``u = -K x`` for a :class:`~synthesis.plant.GeneralizedPlant`.

    Solves::

        minimize    trace(Cz X Cz') - 2 trace(Dzu' Cz Z') + trace(W)
        subject to  A X + X A' - Bu Z - Z' Bu' + Bw Bw' + rho I <= -margin I
                    [[W, R^1/2 Z], [Z' R^1/2, X]] >= 0,   X >= margin I

    with ``R = Dzu' Dzu`` and ``K = Z X^-1``; the objective is ``trace(Ccl X Ccl')``, the H2
    cost of the closed loop when ``X`` is its controllability Gramian.

    **Regularization.** The state-feedback H2-optimal gain does not depend on ``Bw`` (it is
    the LQR gain of the weights ``Cz' Cz``, ``Dzu' Dzu``), so the program is solved for the
    disturbance input ``[Bw, sqrt(rho) I]`` with ``rho = regularization * ||Bw||^2``. This
    leaves the optimal gain unchanged and keeps ``X`` well conditioned when ``Bw`` has few
    columns (a single-disturbance plant has a nearly singular Gramian, and ``Z X^-1`` would
    then lose digits). It loosens only :attr:`H2Result.bound`; :attr:`H2Result.cost` is the
    exact H2 norm at the returned gain.

    Parameters
    ----------
    plant : GeneralizedPlant
        ``Dzu`` must have full column rank (a regular problem).
    solver : str, optional
        cvxpy solver name; default Clarabel, then SCS.
    solver_options : mapping, optional
        Passed to the solver.
    margin : float
        Margin ``eps`` of the strict inequalities.
    regularization : float
        Relative weight ``rho / ||Bw||^2`` of the regularizing disturbance (``>= 0``).

    Returns
    -------
    H2Result

    Raises
    ------
    DimensionError
        ``Dzu' Dzu`` is singular.
    InfeasibleError
        No stabilizing state feedback exists (``(A, Bu)`` is not stabilizable).
    InaccurateError, SolverError, SolverUnavailableError
        See :mod:`synthesis.lmi`.

    Examples
    --------
    The double integrator with unit weights has the LQR gain ``[1, sqrt(3)]``:

    >>> import numpy as np
    >>> from synthesis.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=[[0, 1], [0, 0]], Bw=np.eye(2), Bu=[[0], [1]],
    ...                                       Q=np.eye(2), R=1.0)
    >>> result = h2_synthesis(plant)
    >>> np.round(result.K, 4).tolist(), result.solve.status
    ([[1.0, 1.7321]], 'optimal')
    """
    if not isinstance(plant, GeneralizedPlant):
        raise ArgumentError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}")
    margin = check_margin(margin)
    if not (0.0 <= float(regularization) < 1e3):
        raise ArgumentError(f"regularization must be in [0, 1000); got {regularization!r}")
    nu = plant.n_inputs
    rank = np.linalg.matrix_rank(plant.Dzu.T @ plant.Dzu)
    if rank < nu:
        raise DimensionError(f"matrix Dzu must have full column rank {nu} for the H2 problem; got rank {rank}")
    scaling = balance(plant)
    return run_route(
        method, plant, lambda: _h2_riccati(plant, scaling, margin, float(regularization)),
        lambda: _h2_lmi(plant, lmi_scaling(plant)[0], margin, float(regularization), solver, solver_options),
        solver=solver, solver_options=solver_options, what="H2 synthesis")


def _rho(Bw: NDArray[np.float64], regularization: float) -> float:
    scale = float(np.linalg.norm(Bw, 2)) ** 2 if Bw.size else 0.0
    return regularization * (scale if scale > 0.0 else 1.0)


def _h2_riccati(plant: GeneralizedPlant, scaling: Scaling, margin: float, regularization: float) -> H2Result:
    """CARE in the scaled coordinates; the certificate is the regularized closed-loop Gramian."""
    start = time.perf_counter()
    scaled = scaling.plant(plant)
    data = regular(scaled)
    K_scaled = data.gain(h2_riccati(data))
    K, scaled_loop = scaling.gain(K_scaled), scaled.closed_loop(K_scaled)
    # A X + X A' + Bw Bw' + (rho + margin) I = 0, solved as its congruent image in scaled coordinates
    W = plant.Bw @ plant.Bw.T + (_rho(plant.Bw, regularization) + margin) * np.eye(plant.n_states)
    X = scaling.lyapunov(scipy.linalg.solve_continuous_lyapunov(
        scaled_loop.A, -(scaling.T_inv @ W @ scaling.T_inv.T) * scaling.sw**2))
    elapsed = time.perf_counter() - start
    info = SolveInfo(solver="RICCATI", status="optimal", solve_time=elapsed, wall_time=elapsed, iterations=None)
    return _result(plant, K, X, margin, info, "riccati")


def _result(plant: GeneralizedPlant, K: NDArray[np.float64], X: NDArray[np.float64], margin: float,
            info: SolveInfo, method: str) -> H2Result:
    loop = plant.closed_loop(K)
    lyapunov = loop.A @ X + X @ loop.A.T + plant.Bw @ plant.Bw.T
    certificate = certify(X, lyapunov, margin, "H2 Lyapunov")
    bound = float(np.sqrt(max(float(np.trace(loop.C @ X @ loop.C.T)), 0.0)))
    return H2Result(K=K, cost=h2_norm(loop.A, loop.B, loop.C), bound=bound,
                    closed_loop=loop, X=X, solve=info, certificate=certificate, method=method)


def _h2_lmi(plant: GeneralizedPlant, scaling: Scaling, margin: float, regularization: float,
            solver: str | None, solver_options: Mapping[str, Any] | None) -> H2Result:
    """The SDP on the scaled plant; the gain and ``X`` are mapped back and certified in the original coordinates."""
    import cvxpy as cp

    scaled = scaling.plant(plant)
    A, Bw, Bu, Cz, Dzu = scaled.A, scaled.Bw, scaled.Bu, scaled.Cz, scaled.Dzu
    n, nu = scaled.n_states, scaled.n_inputs
    R_half = psd_sqrt(Dzu.T @ Dzu, "Dzu'Dzu")
    rho = _rho(Bw, regularization)

    X = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((nu, n))
    W = cp.Variable((nu, nu), symmetric=True)
    AX = A @ X - Bu @ Z
    objective = cp.trace(Cz @ X @ Cz.T) - 2 * cp.trace(Dzu.T @ Cz @ Z.T) + cp.trace(W)
    constraints = [
        AX + AX.T + Bw @ Bw.T + (rho + margin) * np.eye(n) << 0,
        cp.bmat([[W, R_half @ Z], [(R_half @ Z).T, X]]) >> 0,
        X >> margin * np.eye(n),
    ]
    problem = cp.Problem(cp.Minimize(objective), constraints)

    def verify(info: SolveInfo) -> H2Result:
        Xv = (X.value + X.value.T) / 2
        K = scaling.gain(np.linalg.solve(Xv, Z.value.T).T)
        X_original = scaling.lyapunov(Xv)
        return _result(plant, K, (X_original + X_original.T) / 2, margin, info, "lmi")

    return solve_program(problem, verify, solver=solver, solver_options=solver_options, defaults=TIGHT_OPTIONS)
