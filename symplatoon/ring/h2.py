"""H2-optimal control of the ring: mixed-traffic's SDP and the Riccati equation of the reduced ring.

The performance output is ``z = [Q^1/2 x; R^1/2 u]`` with ``Q = diag(gamma_s, gamma_v)`` for every
vehicle and ``R = gamma_u I`` (:class:`RingWeights`), the disturbance ``w`` is a velocity
disturbance on every vehicle (:attr:`RingPlant.B1 <symplatoon.ring.plant.RingPlant.B1>`), and the
objective is the squared H2 norm of ``w -> z`` (Wang, Zheng et al., "Controllability analysis and
optimal control of mixed traffic flow with human-driven and autonomous vehicles", IEEE T-ITS 2021;
soc-ucsd/mixed-traffic, ``cooperative_formation_multiple_AVs/_fcn/ReturnObjectiveValue.m``).

**Two routes to one gain** (``u = -K x``):

- ``"sdp"``, mixed-traffic's program on the full ring::

      minimize    tr(Q X) + tr(R Y)
      subject to  A X - B Z + (A X - B Z)' + B1 B1' <= 0,   X >= eps I,   [[Y, Z], [Z', X]] >= 0

  with ``K = Z X^-1``. The conserved total spacing ``d`` (``d'A = 0``, ``d'B = 0``, ``d'B1 = 0``)
  gives ``d' L d = 0`` for the Lyapunov block ``L`` at every ``(X, Z)``: the LMI has no strictly
  feasible point, it holds with ``L d = 0``, and ``X >= eps I`` charges the uncontrollable direction
  a cost proportional to ``eps``: the SDP optimum lies above the true H2 optimum (by a relative
  ``1e-7 .. 1e-5`` at ``eps = 1e-5`` on the rings of the tests), while its gain is the optimal one
  to the solver's accuracy. mixed-traffic's published values are these lifted optima.
- ``"riccati"``, the CARE on the ring without its conserved mode
  (:class:`~symplatoon.ring.plant.ReducedRing`, ``x = T z``): ``Q_r = T'Q T``, the same ``R``,
  ``K = K_r E``. The full ring's CARE has no stabilizing solution (``0`` stays an eigenvalue of
  ``A - B K`` for every ``K``); the reduced one is the same problem without that mode, exactly.
  It is solved by Laub's method (the stable invariant subspace of the ``2n`` Hamiltonian from its
  ordered real Schur form; Laub, IEEE TAC 1979), several times faster on these rings than
  scipy's :func:`~scipy.linalg.solve_continuous_are`, which runs QZ on the ``2n + m`` extended
  pencil (``benchmarks/bench_ring_design.py`` measures both). It is checked by its residual and
  the closed loop's stability; :func:`synthesis.lqr` (scipy's route, with its stabilizability and
  detectability tests) answers when that check fails.

**The objective** is recomputed from the gain whatever the route (:func:`ring_objective`): ``P``
solves ``A_cl P + P A_cl' + B1_r B1_r' = 0`` for the reduced closed loop ``A_cl = A_r - B_r K T``,
and the objective is ``tr((Q_r + T'K'R K T) P)``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

import synthesis

from .._validation import real
from ..errors import AnalysisError, ParameterError
from .plant import ReducedRing, RingPlant

if TYPE_CHECKING:  # pragma: no cover
    import cvxpy

__all__ = ["RingWeights", "RingDesign", "SDPCertificate", "ring_h2", "ring_objective"]

#: Relative tolerance of every certificate check (LMI eigenvalues against their scale, the
#: closed loop's objective against the SDP's). The solvers stop at residuals near 1e-9.
CERTIFICATE_TOLERANCE = 1e-7
#: Relative residual of the reduced CARE above which a solution is rejected (as :func:`synthesis.lqr`).
RESIDUAL_TOLERANCE = 1e-8
#: Tried in this order when ``solver=None``: SCS (at the 1e-9 tolerances of :mod:`synthesis.lmi`)
#: is far faster on these programs than Clarabel's interior point (dense PSD blocks in its KKT
#: system), and Clarabel is the fallback.
RING_SOLVERS: tuple[str, ...] = ("SCS", "CLARABEL")
_SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}
_METHODS = ("riccati", "sdp")


@dataclass(frozen=True)
class RingWeights:
    """The weights of the ring's H2 objective: ``Q = diag(gamma_s, gamma_v)`` per vehicle, ``R = gamma_u I``.

    The defaults are mixed-traffic's set S1.

    Parameters
    ----------
    gamma_s, gamma_v, gamma_u : float
        Weights of the gap errors, the velocity errors and the CAV inputs (each > 0).

    Examples
    --------
    >>> w = RingWeights()
    >>> w.state_weight(2).diagonal().tolist(), w.input_weight(1).tolist()
    ([0.01, 0.05, 0.01, 0.05], [[0.1]])
    >>> RingWeights(gamma_u=0.0)
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: gamma_u must be > 0; got 0
    """

    gamma_s: float = 0.01
    gamma_v: float = 0.05
    gamma_u: float = 0.1

    def __post_init__(self) -> None:
        for name in ("gamma_s", "gamma_v", "gamma_u"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))

    def state_weight(self, n_vehicles: int) -> NDArray[np.float64]:
        """``Q`` (2N x 2N) in the ring's state order ``[s~_0, v~_0, s~_1, ...]``."""
        return np.diag(np.tile([self.gamma_s, self.gamma_v], n_vehicles))

    def input_weight(self, n_inputs: int) -> NDArray[np.float64]:
        """``R = gamma_u I``."""
        return self.gamma_u * np.eye(n_inputs)


@dataclass(frozen=True)
class SDPCertificate:
    """What the check of an SDP solution found at the returned point (relative values, see the bounds).

    Attributes
    ----------
    lmi : float
        Largest eigenvalue of ``A X - B Z + (A X - B Z)' + B1 B1'`` over
        ``||B1 B1'|| + 2 ||A X - B Z||`` (2-norms); at most ``tolerance``. It is about zero, not
        negative: the conserved direction is in its kernel.
    floor : float
        Smallest eigenvalue of ``X - eps I`` over ``||X||``; at least ``-tolerance``.
    schur : float
        Smallest eigenvalue of ``[[Y, Z], [Z', X]]`` over its 2-norm; at least ``-tolerance``.
    bound_gap : float
        ``(sdp_objective - objective) / sdp_objective``: the SDP's value bounds the closed loop's
        true objective; at least ``-tolerance``.
    tolerance : float
        :data:`CERTIFICATE_TOLERANCE`.

    Examples
    --------
    >>> cert = SDPCertificate(lmi=1e-12, floor=0.0, schur=-1e-13, bound_gap=7e-7, tolerance=1e-7)
    >>> cert.holds
    True
    """

    lmi: float
    floor: float
    schur: float
    bound_gap: float
    tolerance: float

    @property
    def holds(self) -> bool:
        """Every check within its tolerance."""
        t = self.tolerance
        return self.lmi <= t and self.floor >= -t and self.schur >= -t and self.bound_gap >= -t


@dataclass(frozen=True, eq=False)
class RingDesign:
    """An H2 design of the ring (:func:`ring_h2`).

    Attributes
    ----------
    K : ndarray (n_cav, 2N)
        The gain, ``u = -K x``; row ``j`` is the CAV at ``cav_positions[j]``.
    objective : float
        The squared H2 norm of ``w -> z`` of the closed loop (:func:`ring_objective`).
    sdp_objective : float or None
        The SDP's optimum ``tr(QX) + tr(RY)`` (None for the Riccati route).
    closed_loop_spectral_abscissa : float
        Largest real part of the reduced closed loop's eigenvalues (every mode but the conserved one).
    method : str
        ``"riccati"`` or ``"sdp"``.
    weights : RingWeights
    cav_positions : tuple of int
    solver : str
        ``"SCHUR"`` (the CARE by Laub's method), ``"QZ"`` (by :func:`synthesis.lqr`, the fallback)
        or the cvxpy solver that answered.
    riccati_residual : float or None
        Relative residual of the reduced CARE (Riccati route).
    certificate : SDPCertificate or None
        The SDP's certificate (SDP route).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> design = ring_h2(RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant)
    >>> round(design.objective, 6), design.K.shape, sorted(design.gains())
    (0.43476, (2, 16), [3, 7])
    """

    K: NDArray[np.float64]
    objective: float
    sdp_objective: float | None
    closed_loop_spectral_abscissa: float
    method: str
    weights: RingWeights
    cav_positions: tuple[int, ...]
    solver: str
    riccati_residual: float | None = None
    certificate: SDPCertificate | None = None

    def gains(self) -> dict[int, tuple[float, ...]]:
        """Position -> that CAV's row of ``K`` (``u = -K x``)."""
        return {p: tuple(float(k) for k in row) for p, row in zip(self.cav_positions, self.K)}


def _plant(plant: object) -> RingPlant:
    if not isinstance(plant, RingPlant):
        raise ParameterError(f"plant must be a RingPlant (RingRoad(...).plant); got {type(plant).__name__}")
    if not plant.cav_positions:
        raise ParameterError("the ring has no CAV: a design needs at least one (cav_positions is empty)")
    return plant


def _weights(weights: object) -> RingWeights:
    if not isinstance(weights, RingWeights):
        raise ParameterError(f"weights must be a RingWeights; got {type(weights).__name__}")
    return weights


def _reduced_loop(plant: RingPlant, K: ArrayLike) -> tuple[ReducedRing, NDArray[np.float64], NDArray[np.float64]]:
    """``(reduced ring, K T, A_r - B_r K T)``; the shape of ``K`` is checked by the plant."""
    plant.closed_loop_matrix(K)
    reduced = plant.reduced()
    K_r = reduced.reduced_gain(K)
    return reduced, K_r, reduced.A - reduced.B @ K_r


def ring_objective(plant: RingPlant, K: ArrayLike, weights: RingWeights = RingWeights()) -> float:
    """The squared H2 norm from the velocity disturbances to ``z = [Q^1/2 x; R^1/2 u]`` at ``u = -K x``.

    Computed on the reduced ring by a Lyapunov equation (module notes): the full ring's closed
    loop keeps the conserved eigenvalue ``0``, which no disturbance reaches.

    Parameters
    ----------
    plant : RingPlant
    K : array_like (n_cav, 2N)
    weights : RingWeights

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        ``K`` of the wrong shape or not finite.
    AnalysisError
        The gain leaves a mode of the reduced ring unstable (the norm is infinite).

    Examples
    --------
    A stabilizing hand-made gain costs more than the optimum:

    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant
    >>> K = np.zeros((2, 16))
    >>> K[0, 6] = K[1, 14] = -0.5; K[0, 7] = K[1, 15] = 1.0   # u = 0.5 s~ - v~ on each CAV
    >>> round(ring_objective(plant, K), 6), round(ring_h2(plant).objective, 6)
    (0.787531, 0.43476)
    """
    return _objective(_plant(plant), K, _weights(weights))[0]


def _objective(plant: RingPlant, K: ArrayLike, weights: RingWeights) -> tuple[float, float]:
    """``(objective, spectral abscissa of the reduced closed loop)``; :class:`AnalysisError` when unstable."""
    reduced, K_r, A_cl = _reduced_loop(plant, K)
    abscissa = float(np.linalg.eigvals(A_cl).real.max())
    if not abscissa < 0.0:
        raise AnalysisError(f"the gain does not stabilize the ring: the reduced closed loop has spectral "
                            f"abscissa {abscissa:+.3g} (must be < 0), so the H2 norm is infinite")
    P = scipy.linalg.solve_continuous_lyapunov(A_cl, -reduced.B1 @ reduced.B1.T)
    Q_r = reduced.T.T @ weights.state_weight(plant.n_vehicles) @ reduced.T
    cost = Q_r + K_r.T @ weights.input_weight(K_r.shape[0]) @ K_r
    return float(np.sum(cost * P)), abscissa


def _design(plant: RingPlant, K: NDArray[np.float64], weights: RingWeights, method: str, solver: str, *,
            sdp_objective: float | None = None, riccati_residual: float | None = None,
            certificate: SDPCertificate | None = None) -> RingDesign:
    """The result at gain ``K`` (objective and abscissa recomputed; :class:`AnalysisError` when unstable)."""
    objective, abscissa = _objective(plant, K, weights)
    return RingDesign(K=K, objective=objective, sdp_objective=sdp_objective,
                      closed_loop_spectral_abscissa=abscissa, method=method, weights=weights,
                      cav_positions=plant.cav_positions, solver=solver, riccati_residual=riccati_residual,
                      certificate=certificate)


def _care_schur(A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64],
                R: NDArray[np.float64]) -> tuple[NDArray[np.float64], float] | None:
    """``(X, relative residual)`` of ``A'X + XA - X B R^-1 B'X + Q = 0`` by Laub's method, or None.

    The stable invariant subspace ``[U11; U21]`` of the Hamiltonian ``[[A, -G], [-Q, -A']]``
    (``G = B R^-1 B'``) from its ordered real Schur form gives ``X = U21 U11^-1``. None when the
    Hamiltonian has not ``n`` eigenvalues with negative real part, ``U11`` is singular, or the
    residual (relative to ``||Q|| + ||X|| (2 ||A|| + ||G X||)``) exceeds :data:`RESIDUAL_TOLERANCE`.
    """
    n = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    _, U, stable = scipy.linalg.schur(np.block([[A, -G], [-Q, -A.T]]), output="real", sort="lhp")
    if stable != n:
        return None
    try:
        X = np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T
    except np.linalg.LinAlgError:
        return None
    X = (X + X.T) / 2
    residual = A.T @ X + X @ A - X @ G @ X + Q
    scale = np.linalg.norm(Q) + np.linalg.norm(X) * (2 * np.linalg.norm(A) + np.linalg.norm(G @ X))
    relative = float(np.linalg.norm(residual) / scale)
    return (X, relative) if np.isfinite(relative) and relative <= RESIDUAL_TOLERANCE else None


def _riccati(plant: RingPlant, weights: RingWeights) -> RingDesign:
    reduced = plant.reduced()
    Q_r = reduced.T.T @ weights.state_weight(plant.n_vehicles) @ reduced.T
    R = weights.input_weight(reduced.B.shape[1])
    solved = _care_schur(reduced.A, reduced.B, Q_r, R)
    if solved is not None:
        X, residual = solved
        try:
            return _design(plant, reduced.full_gain(np.linalg.solve(R, reduced.B.T @ X)), weights, "riccati",
                           "SCHUR", riccati_residual=residual)
        except AnalysisError:  # not the stabilizing solution: scipy's route says why
            pass
    try:
        result = synthesis.lqr(reduced.A, reduced.B, Q_r, R)
    except synthesis.SynthesisError as exc:
        raise AnalysisError(f"the Riccati equation of the reduced ring (CAVs at {list(plant.cav_positions)}) "
                            f"has no stabilizing solution: {exc}") from exc
    return _design(plant, reduced.full_gain(result.K), weights, "riccati", "QZ",
                   riccati_residual=result.riccati_residual)


def certify_sdp(plant: RingPlant, weights: RingWeights, epsilon: float, X: NDArray[np.float64],
                Z: NDArray[np.float64], Y: NDArray[np.float64], sdp_objective: float,
                objective: float) -> SDPCertificate:
    """The checks of :class:`SDPCertificate` at the point ``(X, Z, Y)`` of the ring's H2 program.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(4, (0,), s_eq=17.0).plant
    >>> X, Z, Y = np.eye(8), np.zeros((1, 8)), np.zeros((1, 1))     # not feasible: A X + X A' is indefinite
    >>> certify_sdp(plant, RingWeights(), 1e-5, X, Z, Y, 1.0, 1.0).holds
    False
    """
    AX = plant.A @ X - plant.B @ Z
    W = plant.B1 @ plant.B1.T
    lmi = AX + AX.T + W
    lmi_scale = float(np.linalg.norm(W, 2) + 2.0 * np.linalg.norm(AX, 2))
    schur = np.block([[Y, Z], [Z.T, X]])
    x_norm = float(np.linalg.norm(X, 2))
    return SDPCertificate(
        lmi=float(np.linalg.eigvalsh((lmi + lmi.T) / 2)[-1]) / lmi_scale,
        floor=float(np.linalg.eigvalsh(X - epsilon * np.eye(X.shape[0]))[0]) / x_norm,
        schur=float(np.linalg.eigvalsh((schur + schur.T) / 2)[0]) / float(np.linalg.norm(schur, 2)),
        bound_gap=(sdp_objective - objective) / abs(sdp_objective),
        tolerance=CERTIFICATE_TOLERANCE)


def solver_sequence(solver: str | None) -> tuple[str, ...]:
    """The cvxpy solvers to try: ``solver`` alone, or the installed ones of :data:`RING_SOLVERS` in order.

    Examples
    --------
    >>> solver_sequence(None)
    ('SCS', 'CLARABEL')
    >>> solver_sequence("clarabel")
    ('CLARABEL',)
    """
    import cvxpy

    installed = set(cvxpy.installed_solvers())
    if solver is None:
        names = tuple(name for name in RING_SOLVERS if name in installed)
        if not names:
            raise ParameterError(f"none of the SDP solvers {list(RING_SOLVERS)} is installed; "
                                 f"installed: {sorted(installed)}")
        return names
    if not isinstance(solver, str):
        raise ParameterError(f"solver must be a cvxpy solver name or None; got {solver!r}")
    return (solver.upper(),)


def solve_sdp(problem: cvxpy.Problem, verify: Any, solver: str | None, what: str, hint: str = "") -> Any:
    """Solve ``problem`` with the solvers of :func:`solver_sequence` until ``verify(info)`` accepts one.

    ``verify`` reads the variables and returns the result, or raises
    :class:`synthesis.errors.InaccurateError` when the certificate fails (the next solver is tried).
    An infeasible or unbounded program (its message ends with ``hint``), or every solver failing,
    is an :class:`AnalysisError`; a solver that is not installed or cannot solve SDPs a
    :class:`ParameterError`.

    Examples
    --------
    >>> import cvxpy as cp
    >>> x = cp.Variable()
    >>> solve_sdp(cp.Problem(cp.Minimize(x), [x >= 2]), lambda info: round(float(x.value), 6), None, "a test")
    2.0
    """
    from synthesis.errors import InfeasibleError, SolverUnavailableError, UnboundedError
    from synthesis.lmi import solve_program

    failures = []
    for name in solver_sequence(solver):
        try:
            return solve_program(problem, verify, solver=name, defaults=_SOLVER_OPTIONS)
        except SolverUnavailableError as exc:
            raise ParameterError(str(exc)) from None
        except (InfeasibleError, UnboundedError) as exc:
            raise AnalysisError(f"the {what} has no solution: {exc}{hint}") from exc
        except synthesis.SolverError as exc:
            failures.append(f"{name}: {exc}")
    raise AnalysisError(f"the {what} was not solved to a verified certificate: {'; '.join(failures)}")


def _sdp(plant: RingPlant, weights: RingWeights, epsilon: float, solver: str | None) -> RingDesign:
    import cvxpy as cp

    A, B, B1 = plant.A, plant.B, plant.B1
    n, m = A.shape[0], B.shape[1]
    Q, R = weights.state_weight(plant.n_vehicles), weights.input_weight(m)
    X = cp.Variable((n, n), symmetric=True)
    Z = cp.Variable((m, n))
    Y = cp.Variable((m, m), symmetric=True)
    AX = A @ X - B @ Z
    problem = cp.Problem(cp.Minimize(cp.trace(Q @ X) + cp.trace(R @ Y)), [
        AX + AX.T + B1 @ B1.T << 0,
        X >> epsilon * np.eye(n),
        cp.bmat([[Y, Z], [Z.T, X]]) >> 0,
    ])

    def verify(info: synthesis.SolveInfo) -> RingDesign:
        Xv, Zv, Yv = (X.value + X.value.T) / 2, Z.value, (Y.value + Y.value.T) / 2
        return _verified(plant, weights, epsilon, Xv, Zv, Yv, float(problem.value), "sdp", info.solver)

    return solve_sdp(problem, verify, solver, "H2 SDP of the ring")


def _verified(plant: RingPlant, weights: RingWeights, epsilon: float, X: NDArray[np.float64],
              Z: NDArray[np.float64], Y: NDArray[np.float64], value: float, method: str,
              solver: str, K: NDArray[np.float64] | None = None) -> RingDesign:
    """The design at an SDP point, its certificate checked (``InaccurateError`` when it fails)."""
    from synthesis.errors import InaccurateError

    if K is None:
        K = np.linalg.solve(X, Z.T).T
    try:
        design = _design(plant, K, weights, method, solver, sdp_objective=value)
    except AnalysisError as exc:
        raise InaccurateError(f"the SDP's gain Z X^-1 is not stabilizing ({exc})") from None
    certificate = certify_sdp(plant, weights, epsilon, X, Z, Y, value, design.objective)
    if not certificate.holds:
        raise InaccurateError(f"the certificate does not verify at the returned point: {certificate} "
                              f"(tolerance {certificate.tolerance:g})")
    return dataclasses.replace(design, certificate=certificate)


def ring_h2(plant: RingPlant, weights: RingWeights = RingWeights(), *,
            method: Literal["riccati", "sdp"] = "riccati", epsilon: float = 1e-5,
            solver: str | None = None) -> RingDesign:
    """The H2-optimal state feedback ``u = -K x`` of the ring (module notes: the two routes).

    Parameters
    ----------
    plant : RingPlant
        With at least one CAV.
    weights : RingWeights
    method : {"riccati", "sdp"}
        The CARE of the reduced ring, or mixed-traffic's SDP on the full ring (cvxpy).
    epsilon : float
        The SDP's floor ``X >= eps I`` (0 < eps < 0.01; mixed-traffic's 1e-5).
    solver : str, optional
        The SDP's cvxpy solver; default SCS, then Clarabel (:data:`RING_SOLVERS`). Only for ``"sdp"``.

    Returns
    -------
    RingDesign

    Raises
    ------
    ParameterError
        Not a ring plant, no CAV, a bad argument, a solver that is not installed.
    AnalysisError
        No stabilizing gain, or the SDP not solved to a verified certificate.

    Examples
    --------
    mixed-traffic's ring (N = 8, OVM, s* = 20 m), two CAVs four apart, by both routes:

    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant
    >>> lqr, sdp = ring_h2(plant), ring_h2(plant, method="sdp")
    >>> round(lqr.objective, 6), round(sdp.sdp_objective, 6), sdp.certificate.holds
    (0.43476, 0.43476, True)
    >>> abs(sdp.sdp_objective / lqr.objective - 1) < 1e-6, lqr.closed_loop_spectral_abscissa < 0
    (True, True)
    """
    plant = _plant(plant)
    weights = _weights(weights)
    if method not in _METHODS:
        raise ParameterError(f"method must be one of {list(_METHODS)}; got {method!r}")
    epsilon = real("epsilon", epsilon, low=0.0, high=1e-2, low_open=True, high_open=True)
    if method == "riccati":
        if solver is not None:
            raise ParameterError(f"solver applies to method='sdp' only; got solver={solver!r} with method='riccati'")
        return _riccati(plant, weights)
    return _sdp(plant, weights, epsilon, solver)
