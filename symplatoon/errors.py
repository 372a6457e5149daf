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
    """Base class of every error raised by :mod:`symplatoon`.

    Examples
    --------
    One ``except`` clause catches every error of the package, whatever its kind:

    >>> from symplatoon import Topology, ovm
    >>> for attempt in (lambda: ovm().linearize(35.0), lambda: Topology.mpf(4).weights(1.5)):
    ...     try:
    ...         attempt()
    ...     except SymplatoonError as exc:
    ...         print(type(exc).__name__)
    EquilibriumError
    ParameterError
    """


class ParameterError(SymplatoonError, ValueError):
    """An argument or model parameter is unknown, of the wrong type or out of range.

    Examples
    --------
    The message names the argument, the expected and the given value:

    >>> from symplatoon import Topology
    >>> try:
    ...     Topology.mpf(4).weights(1.5)
    ... except ParameterError as exc:
    ...     print(type(exc).__name__, "-", exc)
    ParameterError - penetration rate p must be <= 1; got 1.5

    It is a ``ValueError``, so generic code keeps working:

    >>> issubclass(ParameterError, ValueError)
    True
    """


class ModelError(SymplatoonError, ValueError):
    """A car-following model is malformed (unknown symbols, non-real expression, ...).

    Examples
    --------
    An acceleration law that uses a symbol which is neither a state nor a parameter:

    >>> import sympy as sp
    >>> from symplatoon.models import V, CarFollowingModel
    >>> try:
    ...     CarFollowingModel("bad", 0.5 * (sp.Symbol("v0") - V), {"alpha": 0.5})
    ... except ModelError as exc:
    ...     print(type(exc).__name__, "-", exc)
    ModelError - model bad: acceleration uses symbols ['v0'] that are neither s, ds, v nor parameters ['alpha']
    """


class EquilibriumError(SymplatoonError, ValueError):
    """A model has no (unique) equilibrium spacing at the requested velocity.

    Examples
    --------
    The OVM of Table I cannot cruise faster than ``v_max = 30`` m/s:

    >>> from symplatoon import ovm
    >>> try:
    ...     ovm().linearize(35.0)
    ... except EquilibriumError as exc:
    ...     print(type(exc).__name__, "-", exc)
    EquilibriumError - model OVM has no equilibrium at v = 35 m/s; admissible velocities are 0 < v < 30 m/s
    """


class AnalysisError(SymplatoonError, RuntimeError):
    """A numerical analysis could not reach a trustworthy result.

    Examples
    --------
    A design whose gain leaves the platoon unstable (here ``K = 0`` for an MPF platoon, whose
    tail CAV then never reacts) is refused before any frequency response is computed:

    >>> import numpy as np
    >>> from symplatoon import Topology, TrafficSetup
    >>> setup = TrafficSetup(design=lambda plant: np.zeros((1, plant.n_states)))
    >>> try:
    ...     setup.gain(setup.plant(Topology.mpf(2)))
    ... except AnalysisError as exc:
    ...     print(type(exc).__name__, "-", exc)
    AnalysisError - the design does not stabilize the platoon 1C0 (size 2): A - B K has spectral abscissa +0 (must be < 0)
    >>> issubclass(AnalysisError, RuntimeError)
    True
    """
