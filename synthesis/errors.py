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
]


class SynthesisError(Exception):
    """Base class of every error raised by :mod:`synthesis`."""


class DimensionError(SynthesisError, ValueError):
    """A matrix has the wrong shape, or holds non-finite entries."""


class NotStabilizableError(SynthesisError, ValueError):
    """The pair (A, B) has an unstable mode that the input cannot reach."""


class NotDetectableError(SynthesisError, ValueError):
    """The pair (Q^1/2, A) has an unstable mode that the cost does not see."""


class NotStableError(SynthesisError, ValueError):
    """A computation that needs a Hurwitz matrix was given an unstable one."""


class SolverError(SynthesisError, RuntimeError):
    """A numerical solver failed or returned a result that does not verify."""


class InfeasibleError(SolverError):
    """The convex program has no solution: no gain meets the constraints (for example an
    unstable mode that the input cannot reach, or a sparsity pattern too poor to stabilize)."""


class UnboundedError(SolverError):
    """The convex program is unbounded below (a malformed problem: the objective has no floor)."""


class InaccurateError(SolverError):
    """The solver stopped without the requested accuracy (inaccurate status, iteration or time
    limit), or its answer failed the independent check of the certificate."""


class SolverUnavailableError(SolverError):
    """The requested solver is not installed, or cannot solve semidefinite programs."""


class ArgumentError(SynthesisError, ValueError):
    """A scalar or option argument (tolerance, method name, pattern) is out of range or unknown."""
