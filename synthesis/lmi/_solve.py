"""Running the semidefinite programs: solver choice, status checks and certificates.

Every LMI routine of :mod:`synthesis.lmi` goes through :func:`solve_program`, so the mapping
from solver outcomes to errors is written once:

==========================================  ===========================
outcome                                     error
==========================================  ===========================
solver not installed / no SDP support       SolverUnavailableError
``infeasible`` (also ``..._inaccurate``)    InfeasibleError
``unbounded`` (also ``..._inaccurate``)     UnboundedError
``optimal_inaccurate``, ``user_limit``      InaccurateError
certificate check fails                     InaccurateError (raised by the caller's ``verify``)
numerical breakdown of the solver           SolverError
==========================================  ===========================

With ``solver=None`` Clarabel is tried first and SCS second: the fallback is taken on an
inaccurate or failed solve, never on an infeasible or unbounded verdict.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..errors import (
    ArgumentError,
    InaccurateError,
    InfeasibleError,
    SolverError,
    SolverUnavailableError,
    UnboundedError,
)

if TYPE_CHECKING:  # pragma: no cover
    import cvxpy

__all__ = ["Certificate", "SolveInfo", "DEFAULT_SOLVERS", "TIGHT_OPTIONS", "certify", "check_margin", "solve_program"]

#: Tried in this order when ``solver=None``.
DEFAULT_SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS")
#: cvxpy solvers that accept semidefinite constraints.
_SDP_SOLVERS = frozenset({"CLARABEL", "SCS", "MOSEK", "CVXOPT", "SDPA", "COPT"})
#: Solver options used unless the caller overrides them (SCS's defaults, 1e-4, are too loose
#: for a certificate with a 1e-8 margin).
_DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20_000},
}
#: Tighter tolerances for programs whose gain ``Z X^-1`` needs more digits (the H2 program).
TIGHT_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}

T = TypeVar("T")


@dataclass(frozen=True)
class SolveInfo:
    """How a semidefinite program was solved.

    Attributes
    ----------
    solver : str
        cvxpy name of the solver that produced the answer.
    status : str
        cvxpy status string (``"optimal"`` for every returned result).
    solve_time : float
        Seconds spent in the solver itself.
    wall_time : float
        Seconds for the whole call (cvxpy compilation included).
    iterations : int or None
        Solver iterations, when reported.

    Examples
    --------
    Every LMI result carries one (``solver=None`` tries Clarabel first):

    >>> from synthesis import hinf_lmi_bound
    >>> info = hinf_lmi_bound(-2.0, 1.0, 1.0).solve
    >>> info.solver, info.status, isinstance(info.iterations, int), info.wall_time >= 0.0
    ('CLARABEL', 'optimal', True, True)
    """

    solver: str
    status: str
    solve_time: float
    wall_time: float
    iterations: int | None


@dataclass(frozen=True)
class Certificate:
    """Independent check of an LMI solution, recomputed from the returned gain.

    Attributes
    ----------
    lyapunov_min_eigenvalue : float
        Smallest eigenvalue of the Lyapunov matrix ``X`` (must be > 0).
    lmi_max_eigenvalue : float
        Largest eigenvalue of the Lyapunov block evaluated at the returned gain (must be < 0):
        ``Acl X + X Acl' + Bw Bw'`` for both the H2 and the bounded-real-lemma programs.
    margin : float
        The margin ``eps`` the program imposed (``X >= eps I``, ``LMI <= -eps I``).
    coordinates : str
        Where the eigenvalues were computed: ``"original"`` (the plant's coordinates, the
        returned ``X``), or ``"balanced"`` (the balanced coordinates the program was solved in,
        ``x = T x~``, where ``X`` is ``T^-1 X T^-T`` up to a power-of-two factor; the same
        certificate by a similarity transform, chosen by :func:`synthesis.lmi.hinf_synthesis`
        when it gives the tighter level because rounding in badly conditioned original
        coordinates loosens it, or because rounding made the original level undercut the
        closed loop's norm).

    Examples
    --------
    The certificate of an H2 design: ``X > 0`` and a negative definite Lyapunov block:

    >>> from synthesis import GeneralizedPlant, h2_synthesis
    >>> cert = h2_synthesis(GeneralizedPlant.from_weights(A=0.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)).certificate
    >>> bool(cert.lyapunov_min_eigenvalue > cert.margin), bool(cert.lmi_max_eigenvalue < -cert.margin), cert.margin
    (True, True, 1e-08)
    """

    lyapunov_min_eigenvalue: float
    lmi_max_eigenvalue: float
    margin: float
    coordinates: str = "original"


def check_margin(margin: float, name: str = "margin") -> float:
    """``margin`` as a float in (0, 1e-2), or :class:`ArgumentError`."""
    value = float(margin)
    if not (0.0 < value < 1e-2):
        raise ArgumentError(f"{name} must be in (0, 0.01); got {margin!r}")
    return value


def certify(X: NDArray[np.float64], lmi: NDArray[np.float64], margin: float, what: str) -> Certificate:
    """Eigenvalue check of ``X > 0`` and ``lmi < 0``; raises :class:`InaccurateError` when either fails.

    Examples
    --------
    >>> import numpy as np
    >>> certify(np.eye(2), -np.eye(2), 1e-8, "test").lmi_max_eigenvalue
    -1.0
    """
    x_min = float(np.linalg.eigvalsh((X + X.T) / 2)[0])
    lmi_max = float(np.linalg.eigvalsh((lmi + lmi.T) / 2)[-1])
    if not (x_min > 0.0 and lmi_max < 0.0):
        raise InaccurateError(
            f"the {what} certificate does not verify at the returned gain: expected min eig(X) > 0 and "
            f"max eig(LMI) < 0; got {x_min:.3e} and {lmi_max:.3e}")
    return Certificate(lyapunov_min_eigenvalue=x_min, lmi_max_eigenvalue=lmi_max, margin=margin)


def _sequence(solver: str | None) -> tuple[str, ...]:
    import cvxpy

    installed = set(cvxpy.installed_solvers())
    if solver is None:
        names = tuple(name for name in DEFAULT_SOLVERS if name in installed)
        if not names:
            raise SolverUnavailableError(
                f"none of the default solvers {list(DEFAULT_SOLVERS)} is installed; installed: {sorted(installed)}")
        return names
    if not isinstance(solver, str):
        raise ArgumentError(f"solver must be a solver name or None; got {solver!r}")
    name = solver.upper()
    if name not in installed:
        raise SolverUnavailableError(
            f"solver {solver!r} is not installed; installed SDP solvers: {sorted(installed & _SDP_SOLVERS)}")
    if name not in _SDP_SOLVERS:
        raise SolverUnavailableError(
            f"solver {solver!r} cannot solve semidefinite programs; expected one of "
            f"{sorted(installed & _SDP_SOLVERS)}")
    return (name,)


def _solve_once(problem: cvxpy.Problem, solver: str, options: Mapping[str, Any],
                defaults: Mapping[str, Mapping[str, Any]], accept_inaccurate: bool) -> SolveInfo:
    import cvxpy

    merged = {**_DEFAULT_OPTIONS.get(solver, {}), **defaults.get(solver, {}), **options}
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():  # the status is checked below; cvxpy's warning repeats it
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **merged)
    except cvxpy.error.SolverError as exc:
        raise SolverError(f"solver {solver} broke down: {exc}") from exc
    except TypeError as exc:  # an option the solver does not know
        raise ArgumentError(f"solver {solver} rejected the options {sorted(options)}: {exc}") from exc
    wall = time.perf_counter() - start
    status = str(problem.status)
    stats = problem.solver_stats
    info = SolveInfo(solver=solver, status=status,
                     solve_time=float(stats.solve_time) if stats.solve_time is not None else wall,
                     wall_time=wall, iterations=None if stats.num_iters is None else int(stats.num_iters))
    if status in ("infeasible", "infeasible_inaccurate"):
        raise InfeasibleError(f"solver {solver} reports the program {status}")
    if status in ("unbounded", "unbounded_inaccurate", "infeasible_or_unbounded"):
        raise UnboundedError(f"solver {solver} reports the program {status}")
    if status == "optimal_inaccurate" and accept_inaccurate:
        return info
    if status in ("optimal_inaccurate", "user_limit"):
        raise InaccurateError(f"solver {solver} stopped with status {status!r} (expected 'optimal')")
    if status != "optimal":
        raise SolverError(f"solver {solver} returned status {status!r} (expected 'optimal')")
    return info


def solve_program(problem: cvxpy.Problem, verify: Callable[[SolveInfo], T], *, solver: str | None = None,
                  solver_options: Mapping[str, Any] | None = None,
                  defaults: Mapping[str, Mapping[str, Any]] | None = None, accept_inaccurate: bool = False) -> T:
    """Solve ``problem`` and return ``verify(info)``, trying the default solvers in turn.

    Parameters
    ----------
    problem : cvxpy.Problem
    verify : callable
        Reads the variable values, checks the certificate and builds the result; raises
        :class:`InaccurateError` when the certificate fails.
    solver : str, optional
        cvxpy solver name; ``None`` tries Clarabel, then SCS.
    solver_options : mapping, optional
        Passed to ``problem.solve`` (overrides the package's tolerances).
    defaults : mapping, optional
        Per-solver options of the calling routine (for example :data:`TIGHT_OPTIONS`).
    accept_inaccurate : bool
        Let ``optimal_inaccurate`` through (only for an intermediate solve whose answer is
        certified by a later program).

    Returns
    -------
    Whatever ``verify`` returns.

    Examples
    --------
    >>> import cvxpy as cp
    >>> x = cp.Variable()
    >>> solve_program(cp.Problem(cp.Minimize(x), [x >= 2]), lambda info: (round(float(x.value), 6), info.solver))
    (2.0, 'CLARABEL')
    >>> solve_program(cp.Problem(cp.Minimize(x)), lambda info: x.value)
    Traceback (most recent call last):
    ...
    synthesis.errors.UnboundedError: solver CLARABEL reports the program unbounded
    """
    names = _sequence(solver)
    options = dict(solver_options or {})
    failure = SolverError(f"no solver ran (tried {list(names)})")
    for name in names:
        try:
            return verify(_solve_once(problem, name, options, defaults or {}, accept_inaccurate))
        except (InfeasibleError, UnboundedError, SolverUnavailableError, ArgumentError):
            raise
        except SolverError as exc:  # inaccurate, failed certificate or breakdown: try the next solver
            failure = exc
    raise failure
