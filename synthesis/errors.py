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
