"""Exception hierarchy of :mod:`synthesis`.

Every class subclasses a builtin (``ValueError`` or ``RuntimeError``), so callers
that do not know this package can still catch the usual exceptions.
"""

from __future__ import annotations

__all__ = [
    "SynthesisError",
    "DimensionError",
    "NotStabilizableError",
    "NotDetectableError",
    "NotStableError",
    "SolverError",
    "InfeasibleError",
    "UnboundedError",
    "InaccurateError",
    "SolverUnavailableError",
    "ArgumentError",
    "SynthesisWarning",
]


class SynthesisError(Exception):
    """Base class of every error raised by :mod:`synthesis`.

    Examples
    --------
    Catch every failure of the package in one clause:

    >>> import numpy as np
    >>> from synthesis import lqr
    >>> try:
    ...     lqr(np.diag([1.0, -1.0]), [[0.0], [1.0]], np.eye(2), 1.0)
    ... except SynthesisError as exc:
    ...     print(type(exc).__name__)
    NotStabilizableError

    Every subclass is also a builtin ``ValueError`` or ``RuntimeError``:

    >>> issubclass(DimensionError, ValueError), issubclass(SolverError, RuntimeError)
    (True, True)
    """


class DimensionError(SynthesisError, ValueError):
    """A matrix has the wrong shape, or holds non-finite entries.

    Examples
    --------
    The message names the matrix, the expected and the actual shape:

    >>> import numpy as np
    >>> from synthesis import lqr
    >>> try:
    ...     lqr([[0, 1], [0, 0]], [[0], [1], [2]], np.eye(2), 1.0)
    ... except DimensionError as exc:
    ...     print(type(exc).__name__, "-", exc)
    DimensionError - matrix B has the wrong shape; expected (2, 1), got (3, 1)
    """


class NotStabilizableError(SynthesisError, ValueError):
    """The pair (A, B) has an unstable mode that the input cannot reach.

    Examples
    --------
    The unstable first state of ``A = diag(1, -1)`` is not driven by ``B = [0; 1]``:

    >>> import numpy as np
    >>> from synthesis import lqr
    >>> try:
    ...     lqr(np.diag([1.0, -1.0]), [[0.0], [1.0]], np.eye(2), 1.0)
    ... except NotStabilizableError as exc:
    ...     print(type(exc).__name__, "-", exc)
    NotStabilizableError - (A, B) is not stabilizable: unstable modes [(1+0j)] are unreachable from B
    """


class NotDetectableError(SynthesisError, ValueError):
    """The pair (Q^1/2, A) has an unstable mode that the cost does not see.

    Examples
    --------
    ``Q = diag(0, 1)`` puts no weight on the unstable first state, so LQR has no reason to
    stabilize it:

    >>> import numpy as np
    >>> from synthesis import lqr
    >>> try:
    ...     lqr(np.diag([1.0, -1.0]), np.eye(2), np.diag([0.0, 1.0]), np.eye(2))
    ... except NotDetectableError as exc:
    ...     print(type(exc).__name__, "-", exc)
    NotDetectableError - (Q^1/2, A) is not detectable: unstable modes [(1+0j)] carry no cost
    """


class NotStableError(SynthesisError, ValueError):
    """A computation that needs a Hurwitz matrix was given an unstable one.

    Examples
    --------
    ``1 / (s - 1)`` has no finite H-infinity norm:

    >>> from synthesis import hinf_norm
    >>> try:
    ...     hinf_norm(1.0, 1.0, 1.0)
    ... except NotStableError as exc:
    ...     print(type(exc).__name__, "-", exc)
    NotStableError - matrix A must be Hurwitz; its spectral abscissa is 1 (expected < 0)
    """


class SolverError(SynthesisError, RuntimeError):
    """A numerical solver failed or returned a result that does not verify.

    Examples
    --------
    The base of the four solver outcomes, so one clause handles any failed program:

    >>> [issubclass(cls, SolverError) for cls in
    ...  (InfeasibleError, UnboundedError, InaccurateError, SolverUnavailableError)]
    [True, True, True, True]
    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant, h2_synthesis
    >>> plant = GeneralizedPlant.from_weights(A=np.diag([1.0, -1.0]), Bw=np.eye(2), Bu=[[0.0], [1.0]],
    ...                                       Q=np.eye(2), R=1.0)
    >>> try:
    ...     h2_synthesis(plant)
    ... except SolverError as exc:
    ...     print(type(exc).__name__)
    InfeasibleError
    """


class InfeasibleError(SolverError):
    """The convex program has no solution: no gain meets the constraints (for example an
    unstable mode that the input cannot reach, or a sparsity pattern too poor to stabilize).

    Examples
    --------
    An unreachable unstable mode; the message names it:

    >>> import numpy as np
    >>> from synthesis import GeneralizedPlant, hinf_synthesis, structured_hinf_synthesis
    >>> plant = GeneralizedPlant.from_weights(A=np.diag([1.0, -1.0]), Bw=np.eye(2), Bu=[[0.0], [1.0]],
    ...                                       Q=np.eye(2), R=1.0)
    >>> try:
    ...     hinf_synthesis(plant)
    ... except InfeasibleError as exc:
    ...     print(type(exc).__name__, "-", exc)
    InfeasibleError - the H-infinity synthesis program is infeasible: (A, Bu) is not stabilizable:
    unstable modes [(1+0j)] are unreachable (solver CLARABEL reports the program infeasible)

    A stabilizable plant, but a pattern that hides the state the input must react to
    (``A - Bu K`` keeps trace 2 for every ``K = [k, 0]``):

    >>> plant = GeneralizedPlant.from_weights(A=[[1.0, 1.0], [0.0, 1.0]], Bw=np.eye(2), Bu=[[0.0], [1.0]],
    ...                                       Q=np.eye(2), R=1.0)
    >>> try:
    ...     structured_hinf_synthesis(plant, [[True, False]])
    ... except InfeasibleError as exc:
    ...     print(type(exc).__name__)
    InfeasibleError
    """


class UnboundedError(SolverError):
    """The convex program is unbounded below (a malformed problem: the objective has no floor).

    Examples
    --------
    The synthesis programs of :mod:`synthesis.lmi` are bounded by construction; a malformed
    program run through the same solver layer shows the error:

    >>> import cvxpy as cp
    >>> from synthesis.lmi._solve import solve_program
    >>> x = cp.Variable()
    >>> try:
    ...     solve_program(cp.Problem(cp.Minimize(x)), lambda info: x.value)
    ... except UnboundedError as exc:
    ...     print(type(exc).__name__, "-", exc)
    UnboundedError - solver CLARABEL reports the program unbounded
    """


class InaccurateError(SolverError):
    """The solver stopped without the requested accuracy (inaccurate status, iteration or time
    limit), or its answer failed the independent check of the certificate.

    Examples
    --------
    The certificate check refuses an ``LMI`` block that is not negative definite:

    >>> import numpy as np
    >>> from synthesis.lmi._solve import certify
    >>> try:
    ...     certify(np.eye(2), np.diag([-1.0, 1e-3]), 1e-8, "demo")
    ... except InaccurateError as exc:
    ...     print(type(exc).__name__, "-", exc)
    InaccurateError - the demo certificate does not verify at the returned gain: expected min eig(X) > 0
    and max eig(LMI) < 0; got 1.000e+00 and 1.000e-03
    """


class SolverUnavailableError(SolverError):
    """The requested solver is not installed, or cannot solve semidefinite programs.

    Examples
    --------
    The message goes on to list the SDP solvers that are installed:

    >>> from synthesis import GeneralizedPlant, h2_synthesis
    >>> plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    >>> try:
    ...     h2_synthesis(plant, solver="NOT_A_SOLVER")
    ... except SolverUnavailableError as exc:
    ...     print(type(exc).__name__, "-", str(exc).split(";")[0])
    SolverUnavailableError - solver 'NOT_A_SOLVER' is not installed
    """


class ArgumentError(SynthesisError, ValueError):
    """A scalar or option argument (tolerance, method name, pattern) is out of range or unknown.

    Examples
    --------
    >>> from synthesis import hinf_norm
    >>> try:
    ...     hinf_norm(-1.0, 1.0, 1.0, tol=0.5)
    ... except ArgumentError as exc:
    ...     print(type(exc).__name__, "-", exc)
    ArgumentError - tol must be in (0, 0.01); got 0.5
    >>> issubclass(ArgumentError, ValueError)
    True
    """


class SynthesisWarning(UserWarning):
    """A routine of :mod:`synthesis` took a documented fallback (for example the Riccati route
    of :func:`synthesis.hinf_synthesis` failed and the LMI was solved instead).

    Examples
    --------
    >>> import warnings
    >>> issubclass(SynthesisWarning, UserWarning)
    True
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn("the Riccati route failed; solved the LMI instead", SynthesisWarning)
    >>> caught[0].category.__name__
    'SynthesisWarning'
    """
