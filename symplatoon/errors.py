"""Exception hierarchy of :mod:`symplatoon`.

Every class subclasses a builtin, so ``except ValueError`` keeps working. Messages
name the offending argument, what was expected and what was given.
"""

from __future__ import annotations

__all__ = [
    "SymplatoonError",
    "ParameterError",
    "ModelError",
    "EquilibriumError",
    "AnalysisError",
]


class SymplatoonError(Exception):
    """Base class of every error raised by :mod:`symplatoon`."""


class ParameterError(SymplatoonError, ValueError):
    """An argument or model parameter is unknown, of the wrong type or out of range."""


class ModelError(SymplatoonError, ValueError):
    """A car-following model is malformed (unknown symbols, non-real expression, ...)."""


class EquilibriumError(SymplatoonError, ValueError):
    """A model has no (unique) equilibrium spacing at the requested velocity."""


class AnalysisError(SymplatoonError, RuntimeError):
    """A numerical analysis could not reach a trustworthy result."""
