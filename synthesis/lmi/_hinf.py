"""H-infinity state feedback from the bounded real lemma, and the LMI bound of a fixed loop.

For the closed loop ``(Acl, Bw, Ccl)`` the bounded real lemma in the variable
``X = gamma^2 P^-1`` reads: ``||Ccl (sI - Acl)^-1 Bw||_inf < gamma`` iff some ``X > 0`` gives::

    [[Acl X + X Acl' + Bw Bw',  X Ccl'],
     [Ccl X,                   -gamma^2 I]]  < 0

With ``Z = K X`` the block is affine in ``(X, Z, gamma^2)``; minimizing ``gamma^2`` is an
SDP. The same builder serves the analysis of a fixed gain (no ``Z``) and the structured
designs (block-diagonal ``X``, ``Z`` restricted to a pattern).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._riccati import hinf_level, hinf_riccati, regular
from .._scaling import Scaling, balance, lmi_scaling, riccati_balance
from .._validation import as_matrix
from ..errors import (
    ArgumentError,
    InaccurateError,
    InfeasibleError,
    NotStableError,
    SolverError,
    SolverUnavailableError,
    UnboundedError,
)
from ..lqr import uncontrollable_unstable_modes
from ..norms import hinf_norm
from ..plant import ClosedLoop, GeneralizedPlant
from ._route import run_route
from ._solve import Certificate, SolveInfo, certify, check_margin, solve_program

__all__ = ["LEVEL_TOLERANCE", "HinfResult", "LMIBound", "hinf_synthesis", "hinf_lmi_bound", "BRLProgram",
           "certified_gamma", "check_bound", "solve_brl", "tighter_certificate"]


@dataclass(frozen=True, eq=False)
class HinfResult:
    """Result of :func:`hinf_synthesis`.

    Attributes
    ----------
    K : ndarray, shape (nu, n)
        Gain, ``u = -K x``.
    gamma : float
        Bound ``||T_zw||_inf <= gamma`` certified at ``K`` by the returned ``X``
        (see :func:`certified_gamma`).
    gamma_optimal : float
        The smallest level of the synthesis program (equals ``gamma`` unless ``backoff > 0``).
    achieved : float
        H-infinity norm of the closed loop at ``K`` (:func:`synthesis.norms.hinf_norm`).
    peak_frequency : float
        Where ``achieved`` is reached, rad/s.
    closed_loop : ClosedLoop
    X : ndarray
        Lyapunov matrix of the certificate.
    solve : SolveInfo
        Of the last program solved.
    certificate : Certificate

    Examples
    --------
    ``dx = -x + w + u``, ``z = [x; u]``: the optimal level is ``1 / sqrt(2)`` at ``K = 1``.
    A 10 % backoff certifies ``gamma = 1.1 gamma_optimal`` with a smaller gain:

    >>> from synthesis import GeneralizedPlant, hinf_synthesis
    >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    >>> result = hinf_synthesis(plant)
    >>> round(float(result.K[0, 0]), 2), round(result.gamma, 5), round(result.achieved, 5), result.peak_frequency
    (1.0, 0.70711, 0.70711, 0.0)
    >>> backed = hinf_synthesis(plant, backoff=0.1)
    >>> backed.method, round(backed.gamma_optimal, 5), round(backed.gamma / backed.gamma_optimal, 4)
    ('lmi', 0.70711, 1.1)
    >>> bool(backed.K[0, 0] < result.K[0, 0]), bool(backed.achieved <= backed.gamma)
    (True, True)
    """

    K: NDArray[np.float64]
    gamma: float
    gamma_optimal: float
    achieved: float
    peak_frequency: float
    closed_loop: ClosedLoop
    X: NDArray[np.float64]
    solve: SolveInfo
    certificate: Certificate
    method: str = "lmi"

    @property
    def closed_loop_poles(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A - Bu K``."""
        return np.linalg.eigvals(self.closed_loop.A)


@dataclass(frozen=True, eq=False)
class LMIBound:
    """Result of :func:`hinf_lmi_bound`: a certified H-infinity bound of a fixed system.

    Attributes
    ----------
    gamma : float
        Certified bound on the H-infinity norm.
    X : ndarray
        Lyapunov matrix of the certificate.
    solve : SolveInfo
    certificate : Certificate

    Examples
    --------
    ``1 / (s + 2)`` has H-infinity norm 1/2 (at DC); the LMI bound agrees with the
    level-set computation of :func:`synthesis.norms.hinf_norm`:

    >>> from synthesis import hinf_norm
    >>> bound = hinf_lmi_bound(-2.0, 1.0, 1.0)
    >>> round(bound.gamma, 5), round(hinf_norm(-2.0, 1.0, 1.0).norm, 5), bound.X.shape
    (0.5, 0.5, (1, 1))
    >>> bound.solve.status, bool(bound.certificate.lmi_max_eigenvalue < 0)
    ('optimal', True)
    """

    gamma: float
    X: NDArray[np.float64]
    solve: SolveInfo
    certificate: Certificate


def certified_gamma(loop: ClosedLoop, X: NDArray[np.float64], margin: float) -> tuple[float, Certificate]:
    """The smallest ``gamma`` for which ``(X, loop)`` satisfies the bounded real lemma, and its check.

    With ``N = Acl X + X Acl' + Bw Bw' < 0`` and ``X > 0`` (checked by eigenvalues), the block
    is ``<= 0`` exactly when ``gamma^2 >= lambda_max(Ccl X (-N)^-1 X Ccl')`` (Schur complement).
    The level is thus recomputed from the returned ``X`` and ``K`` rather than read from the
    solver, so a slightly violated constraint cannot inflate or deflate the certified bound.
    """
    N = loop.A @ X + X @ loop.A.T + loop.B @ loop.B.T
    try:
        certificate = certify(X, N, margin, "bounded-real-lemma")
    except InaccurateError as exc:
        raise InaccurateError(f"{exc}; the optimal level may be approached only by unbounded gains "
                              "(try backoff > 0 or a larger margin)") from exc
    XC = X @ loop.C.T
    S = XC.T @ np.linalg.solve(-(N + N.T) / 2, XC)
    return float(np.sqrt(max(float(np.linalg.eigvalsh((S + S.T) / 2)[-1]), 0.0))), certificate


class BRLProgram:
    """The bounded-real-lemma SDP in ``(X, Z, g = gamma^2)`` (``Z`` absent for a fixed loop).

    Parameters
    ----------
    A, Bw, Cz : ndarray
        Open loop (or closed loop when ``Bu`` is None).
    Bu, Dzu : ndarray or None
        Control input and feedthrough; None analyzes the fixed system ``(A, Bw, Cz)``.
    margin : float
    blocks : sequence of index arrays, optional
        Restrict ``X`` to be block diagonal on these state groups (a partition).
    mask : ndarray of bool, shape (nu, n), optional
        Entries of ``Z`` allowed to be non-zero.
    """

    def __init__(self, A: NDArray[np.float64], Bw: NDArray[np.float64], Cz: NDArray[np.float64],
                 Bu: NDArray[np.float64] | None = None, Dzu: NDArray[np.float64] | None = None, *,
                 margin: float, blocks: Sequence[NDArray[np.intp]] | None = None,
                 mask: NDArray[np.bool_] | None = None) -> None:
        import cvxpy as cp

        n, nz = A.shape[0], Cz.shape[0]
        self.margin, self.blocks, self.mask = margin, blocks, mask
        if blocks is None:
            self.X = cp.Variable((n, n), symmetric=True)
        else:
            parts = []
            for index in blocks:
                block = cp.Variable((index.size, index.size), symmetric=True)
                E = np.eye(n)[:, index]
                parts.append(E @ block @ E.T)
            self.X = cp.sum(parts) if len(parts) > 1 else parts[0]
        self.g = cp.Variable()
        if Bu is None:
            self.Z = None
            AX, CX = A @ self.X, Cz @ self.X
        else:
            Z = cp.Variable((Bu.shape[1], n))
            self.Z = Z if mask is None else cp.multiply(mask.astype(float), Z)
            AX, CX = A @ self.X - Bu @ self.Z, Cz @ self.X - Dzu @ self.Z
        self.lmi = cp.bmat([[AX + AX.T + Bw @ Bw.T, CX.T], [CX, -self.g * np.eye(nz)]])
        self.constraints = [self.lmi << -margin * np.eye(n + nz), self.X >> margin * np.eye(n)]

    def problem(self, gamma2: float | None = None, *, feasibility: bool = False) -> Any:
        """Minimize ``g``; or, with ``g = gamma2`` fixed, minimize ``t >= lambda_max(K X K')``.

        ``feasibility=True`` (with ``gamma2``) drops the gain objective: any ``(X, Z)`` meeting
        the constraints at ``g = gamma2``, which an interior-point solver returns strictly inside.
        """
        import cvxpy as cp

        if gamma2 is None:
            return cp.Problem(cp.Minimize(self.g), self.constraints)
        if feasibility:
            return cp.Problem(cp.Minimize(0), [*self.constraints, self.g == gamma2])
        t = cp.Variable()
        nu = self.Z.shape[0]
        gain = cp.bmat([[t * np.eye(nu), self.Z], [self.Z.T, self.X]])
        return cp.Problem(cp.Minimize(t), [*self.constraints, self.g == gamma2, gain >> 0])

    def values(self) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, float]:
        """``X``, ``K = Z X^-1`` (block by block, exact zeros off the mask) and ``g``."""
        X = np.asarray(self.X.value, dtype=float)
        X = (X + X.T) / 2
        if self.Z is None:
            return X, None, float(self.g.value)
        Z = np.asarray(self.Z.value, dtype=float)
        if self.blocks is None:
            K = np.linalg.solve(X, Z.T).T
        else:
            K = np.zeros_like(Z)
            for index in self.blocks:
                K[:, index] = np.linalg.solve(X[np.ix_(index, index)], Z[:, index].T).T
        if self.mask is not None:
            K[~self.mask] = 0.0
        return X, K, float(self.g.value)


#: Relative amount by which the certified level of a backed-off LMI design may exceed its design
#: level ``(1 + backoff) gamma_optimal`` (the solver's feasibility tolerance: up to 9.2e-7 seen on
#: the seeded plants of ``tests/synthesis/test_conditioning.py``); a larger excess is refined
#: (see :func:`solve_brl`) or raises :class:`InaccurateError`.
LEVEL_TOLERANCE = 1e-5


def tighter_certificate(original: Callable[[], tuple[float, Certificate]],
                        balanced: Callable[[], tuple[float, Certificate]],
                        scaling: Scaling, achieved: float) -> tuple[float, Certificate]:
    """The smaller certified level of the same certificate checked in the original and in the balanced coordinates.

    ``original()`` and ``balanced()`` are :func:`certified_gamma` of the returned ``(K, X)`` and
    of the same gain and certificate on the scaled plant (a similarity transform; its level is
    mapped back by ``scaling.level``). In badly conditioned original coordinates (a Riccati
    balancing ``T`` with ``cond(T) ~ 1e5``, gains ~ 1e6) rounding in ``Acl X + X Acl'`` alone
    loosens the level by percents; in the coordinates of the solve it is accurate to the
    solver's tolerance.

    Rounding can also make a check optimistic: a level below ``achieved`` (the H-infinity norm
    of the closed loop at ``K``, a value of ``sigma_max(G(jw))`` that the loop attains, so a
    lower bound no valid certificate can undercut) is refuted, and that coordinates' level is
    discarded (with ``cond(T) = 1.25e8``, OpenBLAS's Prescott kernel, the original coordinates
    certified 1.06e-3 below the norm). Raises :class:`InaccurateError` when no level both
    verifies and stays at or above ``achieved (1 - 1e-6)``.

    Examples
    --------
    >>> from synthesis import GeneralizedPlant
    >>> from synthesis._scaling import balance
    >>> from synthesis.lmi._solve import Certificate
    >>> cert = Certificate(lyapunov_min_eigenvalue=1.0, lmi_max_eigenvalue=-1.0, margin=1e-8)
    >>> scaling = balance(GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0))
    >>> level, chosen = tighter_certificate(lambda: (0.9, cert), lambda: (1.2, cert), scaling, achieved=1.0)
    >>> round(level / scaling.level(1.2), 12), chosen.coordinates
    (1.0, 'balanced')
    """
    candidates: list[tuple[float, Certificate]] = []
    failure: InaccurateError | None = None
    for coordinates, check in (("original", original), ("balanced", balanced)):
        try:
            level, certificate = check()
        except (InaccurateError, np.linalg.LinAlgError) as exc:
            failure = failure or (exc if isinstance(exc, InaccurateError) else InaccurateError(str(exc)))
            continue
        if coordinates == "balanced":
            level, certificate = scaling.level(level), replace(certificate, coordinates="balanced")
        if level < achieved * (1.0 - 1e-6):
            failure = failure or InaccurateError(
                f"the certified bound {level:.10g} ({coordinates} coordinates) lies below the computed "
                f"norm {achieved:.10g}")
            continue
        candidates.append((level, certificate))
    if not candidates:
        assert failure is not None
        raise failure
    return min(candidates, key=lambda candidate: candidate[0])


def check_bound(bound: float, achieved: float) -> None:
    """A certified bound below the computed norm means the numbers cannot be trusted."""
    if bound < achieved * (1.0 - 1e-6):
        raise InaccurateError(f"the certified bound {bound:.10g} lies below the computed norm {achieved:.10g}")


def explain_infeasible(exc: InfeasibleError, A: NDArray[np.float64], Bu: NDArray[np.float64],
                       what: str) -> InfeasibleError:
    """An :class:`InfeasibleError` that names the unreachable unstable modes, when there are any."""
    modes = uncontrollable_unstable_modes(A, Bu)
    reason = (f"(A, Bu) is not stabilizable: unstable modes {np.round(modes, 6).tolist()} are unreachable"
              if modes else "no gain satisfies the constraints")
    return InfeasibleError(f"the {what} program is infeasible: {reason} ({exc})")


def _check_plant(plant: object) -> GeneralizedPlant:
    if not isinstance(plant, GeneralizedPlant):
        raise ArgumentError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}")
    return plant


def hinf_synthesis(plant: GeneralizedPlant, *, solver: str | None = None,
                   solver_options: Mapping[str, Any] | None = None, margin: float = 1e-8,
                   backoff: float = 0.0, method: str = "auto") -> HinfResult:
    """H-infinity state feedback ``u = -K x`` minimizing ``gamma``.

    Two routes, chosen by ``method``; both return a ``gamma`` certified by the
    bounded-real-lemma block recomputed at the returned ``K`` and ``X`` (eigenvalue check).

    ``"riccati"``
        Bisection on ``gamma`` with the H-infinity Riccati equation as the existence test
        (see :mod:`synthesis._riccati`), on the balanced plant. The gain is the central one at
        the level; the certificate is ``X_lmi = gamma^2 X_ric^-1``. Needs ``Dzu`` of full
        column rank.
    ``"lmi"``
        Minimizes ``g = gamma^2`` subject to the bounded-real-lemma block at ``(X, Z = K X)``
        being ``<= -margin I`` and ``X >= margin I``, on the balanced plant (diagonal state,
        input, disturbance and output scalings; ``K`` and ``X`` are mapped back and verified
        in the original coordinates).
    ``"auto"`` (default)
        When the Riccati route applies (``Dzu`` of full column rank, ``(A, Bu)``
        stabilizable, no ``solver`` / ``solver_options`` given): with ``backoff = 0`` the
        Riccati route, with ``backoff > 0`` the LMI at the Riccati-bisected optimum, on
        coordinates balanced by the H-infinity Riccati solution (the minimal-gain design
        below); either falls back to the other route with a
        :class:`~synthesis.errors.SynthesisWarning`. Otherwise the LMI.
        :attr:`HinfResult.method` says which route answered.

    The infimum of ``gamma`` is often approached only by growing gains (the optimum is not
    attained). ``backoff > 0`` designs at the level ``(1 + backoff) gamma_opt`` instead: the
    LMI minimizes ``lambda_max(K X K')`` there, the Riccati route takes the central gain
    there; both trade a slightly larger certified ``gamma`` for moderate gains. With
    ``backoff = 0`` the Riccati route designs at ``(1 + 2e-7) gamma_opt`` (then ``1e-6``, ``1e-5``,
    ``1e-4``, ``1e-3``, ``1e-2`` while the certificate does not verify in floating point or is loose,
    that is above ``(1 + 10 step)`` times the level; ``achieved`` is the true norm).

    **What a result guarantees** (otherwise an :class:`~synthesis.errors.InaccurateError`):

    - ``achieved`` (:func:`synthesis.norms.hinf_norm` of the closed loop at ``K``, in the
      original coordinates) ``<= gamma / (1 - 1e-6)``, and ``gamma`` is the level of an
      eigenvalue-checked bounded-real-lemma certificate at ``K``;
    - the Riccati route: ``gamma <= (1 + step) (1 + 10 step) gamma_opt`` for the step taken
      (``backoff``, or the first of the steps above that certifies; at most ``1.111 gamma_opt``);
    - the LMI with ``backoff > 0``: ``gamma <= (1 + backoff) gamma_optimal (1 + LEVEL_TOLERANCE)``
      (``LEVEL_TOLERANCE = 1e-5``). ``gamma_optimal`` is the Riccati-bisected optimal level when
      the Riccati route applies (bracketed to 1e-8 relative; its existence test is exact up to
      rounding, a few 1e-6), else the LMI's own minimum. When the minimal-gain program breaks
      down or certifies above that bound, the feasibility program at the same level is solved
      instead (a larger gain, certified below the level);
    - the certificate is checked both in the original coordinates and in balanced ones (those
      the LMI was solved in; for the Riccati route those making ``X_ric`` and ``X_lmi`` equal and
      diagonal), a similarity transform of the same certificate, and the tighter level is
      returned (:attr:`Certificate.coordinates` says which): with a balancing of
      ``cond(T) ~ 1e5`` rounding in the original coordinates alone loosened it by 6 % (LMI)
      and 21 % (Riccati route, OpenBLAS's Nehalem kernel). A level below ``achieved`` is
      refuted by it (no valid certificate undercuts the norm) and not taken: with
      ``cond(T) = 1.25e8`` rounding made the original-coordinate check 1.06e-3 optimistic
      (OpenBLAS's Prescott kernel); see :func:`tighter_certificate`.

    Parameters
    ----------
    plant : GeneralizedPlant
    solver : str, optional
        cvxpy solver name for the LMI; default Clarabel, then SCS. Giving one selects the
        LMI under ``method="auto"``.
    solver_options : mapping, optional
    margin : float
        Margin of the strict inequalities.
    backoff : float
        Relative increase of ``gamma`` allowed to reduce the gain (``0`` = pure minimization).
    method : {"auto", "riccati", "lmi"}

    Returns
    -------
    HinfResult

    Raises
    ------
    InfeasibleError
        ``(A, Bu)`` is not stabilizable.
    DimensionError
        ``method="riccati"`` with ``Dzu`` rank deficient.
    InaccurateError, SolverError, SolverUnavailableError
        See :mod:`synthesis.lmi`.

    Examples
    --------
    For ``dx = -x + w + u``, ``z = [x; u]`` and ``u = -k x`` the norm is
    ``sqrt(1 + k^2) / (1 + k)``, smallest at ``k = 1`` with ``gamma = 1 / sqrt(2)``; the
    certified ``gamma`` matches the closed loop's norm on both routes:

    >>> from synthesis.plant import GeneralizedPlant
    >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    >>> result = hinf_synthesis(plant)
    >>> result.method, round(result.gamma, 5), abs(result.gamma - result.achieved) < 1e-6
    ('riccati', 0.70711, True)
    >>> lmi = hinf_synthesis(plant, method="lmi")
    >>> lmi.method, round(lmi.gamma, 5), lmi.solve.solver
    ('lmi', 0.70711, 'CLARABEL')
    """
    plant = _check_plant(plant)
    margin = check_margin(margin)
    if not (0.0 <= float(backoff) <= 1.0):
        raise ArgumentError(f"backoff must be in [0, 1]; got {backoff!r}")
    scaling = balance(plant)

    def lmi() -> HinfResult:
        lmi_scaled, optimum = lmi_scaling(plant, float(backoff)) if backoff > 0.0 else (lmi_scaling(plant)[0], None)
        return solve_brl(plant, lmi_scaled, margin=margin, backoff=backoff, solver=solver,
                         solver_options=solver_options, what="H-infinity synthesis", optimum=optimum)

    return run_route(method, plant, lambda: _hinf_riccati(plant, scaling, margin, float(backoff)), lmi,
                     solver=solver, solver_options=solver_options, what="H-infinity synthesis",
                     prefer_lmi=backoff > 0.0)


#: Relative steps above the bisected level tried by the Riccati route when ``backoff = 0``.
_SHARP_STEPS = (2e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


def _hinf_riccati(plant: GeneralizedPlant, scaling: Scaling, margin: float, backoff: float) -> HinfResult:
    """Bisection on the scaled plant, central gain at the level, certificate ``gamma^2 X^-1`` checked unscaled."""
    start = time.perf_counter()
    data = regular(scaling.plant(plant))
    _, high = hinf_level(data, rtol=1e-8)
    failure: Exception = SolverError("no level tried")
    for step in (backoff,) if backoff > 0.0 else _SHARP_STEPS:
        level = high * (1.0 + step)
        X = hinf_riccati(data, level)
        if X is None:
            failure = SolverError(
                f"the H-infinity Riccati equation has no solution at gamma = {scaling.level(level):.6g}")
            continue
        K = scaling.gain(data.gain(X))
        loop = plant.closed_loop(K)
        try:
            Y = level**2 * np.linalg.inv(X)
            X_lmi = scaling.lyapunov(Y)
            norm = hinf_norm(loop.A, loop.B, loop.C)
            gamma, certificate = tighter_certificate(
                lambda: certified_gamma(loop, (X_lmi + X_lmi.T) / 2, margin),
                lambda: _balanced_certificate(plant, scaling, X, Y, K, margin), scaling, norm.norm)
            check_bound(gamma, norm.norm)
            loose = gamma > scaling.level(level) * (1.0 + 10.0 * step)
            if loose:
                # rounding at the huge gains near the optimum loosens the certificate: step up
                raise InaccurateError(
                    f"the certified level {gamma:.10g} is loose at gamma = {scaling.level(level):.10g}")
        except (InaccurateError, NotStableError, np.linalg.LinAlgError) as exc:
            failure = exc
            continue
        elapsed = time.perf_counter() - start
        info = SolveInfo(solver="RICCATI", status="optimal", solve_time=elapsed, wall_time=elapsed, iterations=None)
        return HinfResult(K=K, gamma=gamma, gamma_optimal=gamma if backoff == 0.0 else scaling.level(high),
                          achieved=norm.norm, peak_frequency=norm.peak_frequency, closed_loop=loop,
                          X=(X_lmi + X_lmi.T) / 2, solve=info, certificate=certificate, method="riccati")
    raise InaccurateError(f"the Riccati route found gamma_opt ~ {scaling.level(high):.6g} but no certified gain: "
                          f"{failure}")


def _balanced_certificate(plant: GeneralizedPlant, scaling: Scaling, P: NDArray[np.float64],
                          Y: NDArray[np.float64], K: NDArray[np.float64], margin: float) -> tuple[float, Certificate]:
    """:func:`certified_gamma` of the Riccati route's certificate in the coordinates balancing ``P`` and ``Y``.

    ``P`` and ``Y = gamma^2 P^-1`` are in the coordinates of ``scaling`` (diagonal); the level
    returned is in those coordinates (``scaling.level`` maps it back, as for the LMI).
    """
    balanced = riccati_balance(scaling, P, Y)
    T_inv = balanced.T_inv @ scaling.T  # the non-diagonal part, x~ = T_inv x_scaled
    Y_balanced = T_inv @ Y @ T_inv.T
    loop = balanced.plant(plant).closed_loop(balanced.scaled_gain(K))
    return certified_gamma(loop, (Y_balanced + Y_balanced.T) / 2, margin)


def solve_brl(plant: GeneralizedPlant, scaling: Scaling, *, margin: float, backoff: float, solver: str | None,
              solver_options: Mapping[str, Any] | None, what: str,
              blocks: Sequence[NDArray[np.intp]] | None = None, mask: NDArray[np.bool_] | None = None,
              optimum: float | None = None) -> HinfResult:
    """Solve the synthesis :class:`BRLProgram` on the scaled plant (then its backed-off version), certify unscaled.

    ``optimum``, the optimal level of the scaled plant when known (the Riccati bisection), replaces
    the first program of a backed-off design (whose answer is allowed to be inaccurate). A
    backed-off result certifies at most ``(1 + backoff) optimum (1 + LEVEL_TOLERANCE)``: the
    minimal-gain program first, the feasibility program at the same level when that fails.
    """
    if not (0.0 <= float(backoff) <= 1.0):
        raise ArgumentError(f"backoff must be in [0, 1]; got {backoff!r}")
    scaled = scaling.plant(plant)
    program = BRLProgram(scaled.A, scaled.Bw, scaled.Cz, scaled.Bu, scaled.Dzu, margin=margin, blocks=blocks,
                         mask=mask)

    design: list[float] = []  # the level of the backed-off program, once known (scaled coordinates)

    def verify(info: SolveInfo) -> HinfResult:
        X_scaled, K_scaled, _ = program.values()
        K = scaling.gain(K_scaled)
        if mask is not None:
            K[~mask] = 0.0
        X = scaling.lyapunov(X_scaled)
        loop = plant.closed_loop(K)
        try:
            norm = hinf_norm(loop.A, loop.B, loop.C)
        except NotStableError as exc:  # only when rounding defeats the Lyapunov certificate
            raise InaccurateError(f"the certified gain does not stabilize in floating point: {exc}") from exc
        # the balanced check is of the returned gain's own loop: K~ = Su^-1 K T, not the solver's K~
        gamma, certificate = tighter_certificate(
            lambda: certified_gamma(loop, (X + X.T) / 2, program.margin),
            lambda: certified_gamma(scaled.closed_loop(scaling.scaled_gain(K)), X_scaled, program.margin),
            scaling, norm.norm)
        check_bound(gamma, norm.norm)
        if design and gamma > scaling.level(design[0]) * (1.0 + LEVEL_TOLERANCE):
            raise InaccurateError(
                f"the certified level {gamma:.10g} exceeds the design level {scaling.level(design[0]):.10g} "
                f"by more than the relative tolerance {LEVEL_TOLERANCE:g}")
        return HinfResult(K=K, gamma=gamma, gamma_optimal=gamma, achieved=norm.norm,
                          peak_frequency=norm.peak_frequency, closed_loop=loop, X=(X + X.T) / 2, solve=info,
                          certificate=certificate, method="lmi")

    def level(info: SolveInfo) -> float:
        g = program.values()[2]
        if not (np.isfinite(g) and g > 0.0):
            raise InaccurateError(f"solver {info.solver} returned the level gamma^2 = {g!r} (expected > 0)")
        return float(np.sqrt(g))

    try:
        if backoff == 0.0:
            return solve_program(program.problem(), verify, solver=solver, solver_options=solver_options)
        # Only the optimal level is needed here: the backed-off program is certified instead.
        optimal = optimum if optimum is not None else solve_program(
            program.problem(), level, solver=solver, solver_options=solver_options, accept_inaccurate=True)
        design.append((1.0 + float(backoff)) * optimal)
        try:
            backed = solve_program(program.problem(design[0] ** 2), verify, solver=solver,
                                   solver_options=solver_options)
        except (InfeasibleError, UnboundedError, SolverUnavailableError):
            raise
        except SolverError:
            # Refinement: the minimal-gain program broke down or its certificate exceeds the design
            # level (huge gains at badly scaled plants); the feasibility program at the same level
            # has a wide interior, and its solution certifies below the design level.
            backed = solve_program(program.problem(design[0] ** 2, feasibility=True), verify, solver=solver,
                                   solver_options=solver_options)
    except InfeasibleError as exc:
        raise explain_infeasible(exc, plant.A, plant.Bu, what) from exc
    return replace(backed, gamma_optimal=scaling.level(optimal))


def hinf_lmi_bound(A: ArrayLike, B: ArrayLike, C: ArrayLike, *, solver: str | None = None,
                   solver_options: Mapping[str, Any] | None = None, margin: float = 1e-8) -> LMIBound:
    """Smallest ``gamma`` with a bounded-real-lemma certificate for the fixed system ``(A, B, C)``.

    An LMI counterpart of :func:`synthesis.norms.hinf_norm` (equal to it up to the margin and
    the solver's accuracy); used to certify gains found by other means.

    Examples
    --------
    >>> round(hinf_lmi_bound(-2.0, 1.0, 1.0).gamma, 5)
    0.5
    """
    A = as_matrix(A, "A", square=True)
    B = as_matrix(B, "B", rows=A.shape[0])
    C = as_matrix(C, "C", cols=A.shape[0])
    margin = check_margin(margin)
    program = BRLProgram(A, B, C, margin=margin)
    loop = ClosedLoop(A=A, B=B, C=C)

    def verify(info: SolveInfo) -> LMIBound:
        X, _, _ = program.values()
        gamma, certificate = certified_gamma(loop, X, margin)
        return LMIBound(gamma=gamma, X=X, solve=info, certificate=certificate)

    return solve_program(program.problem(), verify, solver=solver, solver_options=solver_options)
