"""Structured (sparse) H-infinity state feedback: ``K`` restricted to a boolean pattern.

Two methods, both returning a certified bound and the norm actually achieved:

``"block-lyapunov"`` (convex inner approximation)
    The bounded-real-lemma SDP of :func:`synthesis.lmi.hinf_synthesis` with ``Z`` restricted
    to the pattern and ``X`` block diagonal on groups of states whose pattern columns are
    equal. Then ``X^-1`` is block diagonal too and ``K = Z X^-1`` keeps the pattern exactly
    (sparsity invariance with the coarsest such partition). Conservative: the common
    block-diagonal ``X`` is only sufficient.

``"nonsmooth"`` (local optimization of the true norm)
    Starting from the convex solution (or a given gain), BFGS on the free entries of ``K``
    minimizes ``||T_zw(K)||_inf`` itself, with the gradient of the largest singular value
    at the peak frequency -- BFGS copes well with this non-smooth objective (Lewis and
    Overton, 2013), in the spirit of MATLAB's ``hinfstruct``. The best stabilizing point
    seen is kept and certified afterwards by :func:`synthesis.lmi.hinf_lmi_bound`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from ..errors import ArgumentError, DimensionError
from ..norms import HinfNorm, hinf_norm
from ..plant import ClosedLoop, GeneralizedPlant
from .._scaling import balance
from ._hinf import check_bound, hinf_lmi_bound, solve_brl
from ._solve import Certificate, SolveInfo, check_margin

__all__ = ["METHODS", "StructuredHinfResult", "structured_hinf_synthesis", "hinf_gradient"]

#: Method names of :func:`structured_hinf_synthesis`.
METHODS: tuple[str, ...] = ("block-lyapunov", "nonsmooth")


@dataclass(frozen=True, eq=False)
class StructuredHinfResult:
    """Result of :func:`structured_hinf_synthesis`.

    Attributes
    ----------
    K : ndarray, shape (nu, n)
        Gain (``u = -K x``); entries off ``pattern`` are exactly 0.
    pattern : ndarray of bool, shape (nu, n)
    method : str
    bound : float
        Certified ``||T_zw||_inf < bound`` (the structured SDP's level for ``"block-lyapunov"``,
        the analysis LMI at the final gain for ``"nonsmooth"``).
    achieved : float
        H-infinity norm of the closed loop at ``K``.
    peak_frequency : float
        Where ``achieved`` is reached, rad/s.
    initial_achieved : float
        Norm at the starting gain of the local search (``achieved`` for the convex method).
    evaluations : int
        Norm evaluations of the local search (0 for the convex method).
    closed_loop : ClosedLoop
    solve : SolveInfo
        Of the certifying program.
    certificate : Certificate
    seconds : float
        Wall time of the whole design.

    Examples
    --------
    A lightly damped oscillator with velocity feedback only (``pattern = [[False, True]]``),
    improved by the local search from a hand-picked gain:

    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant, structured_hinf_synthesis
    >>> plant = GeneralizedPlant.from_weights(A=[[0.0, 1.0], [-1.0, -0.2]], Bw=[[0.0], [1.0]],
    ...                                       Bu=[[0.0], [1.0]], Q=np.eye(2), R=1.0)
    >>> result = structured_hinf_synthesis(plant, [[False, True]], method="nonsmooth", initial=[[0.0, 1.0]])
    >>> result.method, result.pattern.tolist(), float(result.K[0, 0])
    ('nonsmooth', [[False, True]], 0.0)
    >>> round(result.initial_achieved, 4), round(result.achieved, 4), result.evaluations > 0
    (1.4794, 1.0, True)
    >>> bool(result.achieved <= result.bound), result.solve.status
    (True, 'optimal')

    Without position feedback the DC gain from ``w`` to the position is 1 whatever the gain,
    so 1.0 is the best this pattern can do.
    """

    K: NDArray[np.float64]
    pattern: NDArray[np.bool_]
    method: str
    bound: float
    achieved: float
    peak_frequency: float
    initial_achieved: float
    evaluations: int
    closed_loop: ClosedLoop
    solve: SolveInfo
    certificate: Certificate
    seconds: float

    @property
    def closed_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A - Bu K``."""
        return np.linalg.eigvals(self.closed_loop.A)


def _pattern(pattern: ArrayLike, plant: GeneralizedPlant) -> NDArray[np.bool_]:
    array = np.asarray(pattern)
    expected = (plant.n_inputs, plant.n_states)
    if array.ndim == 1 and plant.n_inputs == 1:
        array = array.reshape(1, -1)
    if array.shape != expected:
        raise DimensionError(f"matrix pattern has the wrong shape; expected {expected}, got {array.shape}")
    if array.dtype != bool:
        if not np.all(np.isin(array, (0, 1))):
            raise ArgumentError("pattern must be boolean (or 0/1)")
        array = array.astype(bool)
    return array


def state_groups(pattern: NDArray[np.bool_]) -> list[NDArray[np.intp]]:
    """Partition of the states into groups whose pattern columns are equal (first-seen order).

    Examples
    --------
    >>> [g.tolist() for g in state_groups(np.array([[True, False, True, False]]))]
    [[0, 2], [1, 3]]
    """
    groups: dict[tuple[bool, ...], list[int]] = {}
    for j in range(pattern.shape[1]):
        groups.setdefault(tuple(pattern[:, j].tolist()), []).append(j)
    return [np.array(index, dtype=np.intp) for index in groups.values()]


def hinf_gradient(plant: GeneralizedPlant, K: NDArray[np.float64],
                  omega: float) -> tuple[float, NDArray[np.float64]]:
    """``sigma_max(T_zw(jw))`` and its gradient with respect to ``K`` at a fixed frequency.

    With ``Phi = (jwI - A + Bu K)^-1`` and top singular vectors ``u, v`` of
    ``T = (Cz - Dzu K) Phi Bw``: ``d sigma / dK = -Re[(u^H (Dzu + Ccl Phi Bu))' (Phi Bw v)']``.
    At the peak frequency of a simple peak this is the gradient of the H-infinity norm.

    Examples
    --------
    For ``dx = -x + w + u``, ``z = [x; u]`` at DC, ``sigma(K) = sqrt(1 + K^2) / (1 + K)`` and
    ``d sigma / dK = (K - 1) / ((1 + K)^2 sqrt(1 + K^2))``; it vanishes at the optimum ``K = 1``:

    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    >>> sigma, gradient = hinf_gradient(plant, [[0.5]], 0.0)
    >>> round(sigma, 6), np.round(gradient, 6).tolist(), round((0.5 - 1) / (1.5 ** 2 * 1.25 ** 0.5), 6)
    (0.745356, [[-0.198762]], -0.198762)
    >>> bool(abs(hinf_gradient(plant, [[1.0]], 0.0)[1][0, 0]) < 1e-12)
    True
    """
    loop = plant.closed_loop(K)
    n = plant.n_states
    solved = scipy.linalg.solve(1j * omega * np.eye(n) - loop.A, np.hstack([plant.Bw, plant.Bu]))
    phi_bw, phi_bu = solved[:, :plant.n_disturbances], solved[:, plant.n_disturbances:]
    U, s, Vh = np.linalg.svd(loop.C @ phi_bw)
    left = U[:, 0].conj() @ (plant.Dzu + loop.C @ phi_bu)
    right = phi_bw @ Vh[0].conj()
    return float(s[0]), -np.real(np.outer(left, right))


def _local_search(plant: GeneralizedPlant, pattern: NDArray[np.bool_], K0: NDArray[np.float64],
                  max_iter: int) -> tuple[NDArray[np.float64], float, int]:
    """BFGS over the free entries; returns the best stabilizing gain, its norm and the evaluation count."""
    free = np.flatnonzero(pattern.ravel())
    shape = pattern.shape
    best = {"K": K0, "value": _norm(plant.closed_loop(K0)).norm, "count": 0}
    penalty = 1e3 * (1.0 + best["value"])

    def objective(theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        best["count"] += 1
        K = np.zeros(shape)
        K.ravel()[free] = theta
        loop = plant.closed_loop(K)
        if not np.all(np.linalg.eigvals(loop.A).real < 0.0):
            return penalty, np.zeros_like(theta)
        norm = _norm(loop)
        if norm.norm < best["value"]:
            best.update(K=K, value=norm.norm)
        omega = norm.peak_frequency if np.isfinite(norm.peak_frequency) else 0.0
        _, gradient = hinf_gradient(plant, K, omega)
        return norm.norm, gradient.ravel()[free]

    scipy.optimize.minimize(objective, K0.ravel()[free], jac=True, method="BFGS",
                            options={"maxiter": max_iter, "gtol": 1e-9})
    return best["K"], best["value"], best["count"]


def _norm(loop: ClosedLoop) -> HinfNorm:
    return hinf_norm(loop.A, loop.B, loop.C)


def structured_hinf_synthesis(plant: GeneralizedPlant, pattern: ArrayLike, *, method: str = "block-lyapunov",
                              initial: ArrayLike | None = None, solver: str | None = None,
                              solver_options: Mapping[str, Any] | None = None, margin: float = 1e-8,
                              backoff: float = 0.0, max_iter: int = 100) -> StructuredHinfResult:
    """H-infinity state feedback whose gain is zero off ``pattern``.

    Parameters
    ----------
    plant : GeneralizedPlant
    pattern : array_like of bool, shape (nu, n)
        ``True`` where ``K`` may be non-zero.
    method : {"block-lyapunov", "nonsmooth"}
        See the module documentation.
    initial : array_like, optional
        Starting gain of ``"nonsmooth"`` (must stabilize and respect the pattern); default:
        the ``"block-lyapunov"`` solution.
    solver, solver_options, margin
        As in :func:`synthesis.lmi.hinf_synthesis`.
    backoff : float
        Of the convex program (see :func:`synthesis.lmi.hinf_synthesis`).
    max_iter : int
        BFGS iterations of ``"nonsmooth"``.

    Returns
    -------
    StructuredHinfResult

    Raises
    ------
    InfeasibleError
        The convex program has no solution (the pattern, with a block-diagonal ``X``,
        cannot stabilize the plant).
    ArgumentError
        Unknown method, bad pattern values, or an initial gain off the pattern / not stabilizing.

    Examples
    --------
    Two decoupled unstable states, each input allowed to see only its own state:

    >>> import numpy as np
    >>> from synthesis.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=np.diag([1.0, 2.0]), Bw=np.eye(2), Bu=np.eye(2),
    ...                                       Q=np.eye(2), R=np.eye(2))
    >>> result = structured_hinf_synthesis(plant, np.eye(2, dtype=bool))
    >>> float(result.K[0, 1]), float(result.K[1, 0]), bool(result.achieved <= result.bound)
    (0.0, 0.0, True)
    """
    start = time.perf_counter()
    if not isinstance(plant, GeneralizedPlant):
        raise ArgumentError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}")
    if method not in METHODS:
        raise ArgumentError(f"method must be one of {list(METHODS)}; got {method!r}")
    mask = _pattern(pattern, plant)
    margin = check_margin(margin)
    if method == "nonsmooth" and initial is not None:
        K0 = plant.as_gain(initial)
        if np.any(K0[~mask] != 0.0):
            raise ArgumentError("initial gain has non-zero entries off the pattern")
        if not np.all(np.linalg.eigvals(plant.closed_loop(K0).A).real < 0.0):
            raise ArgumentError("initial gain does not stabilize the plant")
    else:
        convex = solve_brl(plant, balance(plant), margin=margin, backoff=backoff, solver=solver,
                           solver_options=solver_options, what="structured H-infinity (block-diagonal Lyapunov)",
                           blocks=state_groups(mask), mask=mask)
        if method == "block-lyapunov":
            return StructuredHinfResult(
                K=convex.K, pattern=mask, method=method, bound=convex.gamma, achieved=convex.achieved,
                peak_frequency=convex.peak_frequency, initial_achieved=convex.achieved, evaluations=0,
                closed_loop=convex.closed_loop, solve=convex.solve, certificate=convex.certificate,
                seconds=time.perf_counter() - start)
        K0 = convex.K
    K, _, count = _local_search(plant, mask, K0, int(max_iter))
    loop = plant.closed_loop(K)
    initial_norm = _norm(plant.closed_loop(K0)).norm
    norm = _norm(loop)
    certified = hinf_lmi_bound(loop.A, loop.B, loop.C, solver=solver, solver_options=solver_options,
                               margin=margin)
    check_bound(certified.gamma, norm.norm)
    return StructuredHinfResult(
        K=K, pattern=mask, method=method, bound=certified.gamma, achieved=norm.norm,
        peak_frequency=norm.peak_frequency, initial_achieved=initial_norm, evaluations=count,
        closed_loop=loop, solve=certified.solve, certificate=certified.certificate,
        seconds=time.perf_counter() - start)
