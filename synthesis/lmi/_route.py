"""Choosing between the Riccati route and the LMI route of an unstructured state-feedback design.

``method="auto"`` (the default of :func:`~synthesis.lmi.h2_synthesis` and
:func:`~synthesis.lmi.hinf_synthesis`) uses both routes when the Riccati route applies --
``Dzu`` of full column rank, ``(A, Bu)`` stabilizable, and neither ``solver`` nor
``solver_options`` given (naming a solver asks for the SDP): it runs the preferred one
(the Riccati route, except for a backed-off H-infinity design, whose minimal-gain answer only
the LMI gives) and, when that raises a :class:`~synthesis.errors.SolverError`, the other one,
with a :class:`~synthesis.errors.SynthesisWarning`. Otherwise it solves the LMI. The result's
``method`` field says which route produced it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import numpy as np

from ..errors import ArgumentError, SolverError, SynthesisWarning
from ..lqr import uncontrollable_unstable_modes
from ..plant import GeneralizedPlant

__all__ = ["ROUTES", "check_route", "run_route"]

#: Values of the ``method`` argument of the unstructured designs.
ROUTES: tuple[str, ...] = ("auto", "riccati", "lmi")

T = TypeVar("T")


def check_route(method: object) -> str:
    """``method`` if it is one of :data:`ROUTES`, else :class:`ArgumentError`.

    Examples
    --------
    >>> check_route("riccati")
    'riccati'
    >>> check_route("newton")
    Traceback (most recent call last):
    ...
    synthesis.errors.ArgumentError: method must be one of ['auto', 'riccati', 'lmi']; got 'newton'
    """
    if not isinstance(method, str) or method not in ROUTES:
        raise ArgumentError(f"method must be one of {list(ROUTES)}; got {method!r}")
    return method


def _riccati_applies(plant: GeneralizedPlant, solver: str | None, solver_options: Mapping[str, Any] | None) -> bool:
    if solver is not None or solver_options:
        return False
    if np.linalg.matrix_rank(plant.Dzu) < plant.n_inputs:
        return False
    return not uncontrollable_unstable_modes(plant.A, plant.Bu)


def run_route(method: str, plant: GeneralizedPlant, riccati: Callable[[], T], lmi: Callable[[], T], *,
              solver: str | None, solver_options: Mapping[str, Any] | None, what: str,
              prefer_lmi: bool = False) -> T:
    """Run ``riccati()`` or ``lmi()`` as ``method`` asks (see the module documentation)."""
    method = check_route(method)
    if method == "lmi":
        return lmi()
    if method == "riccati":
        return riccati()
    if not _riccati_applies(plant, solver, solver_options):
        return lmi()
    first, second = (lmi, riccati) if prefer_lmi else (riccati, lmi)
    names = ("LMI", "Riccati route") if prefer_lmi else ("Riccati route", "LMI")
    try:
        return first()
    except SolverError as exc:
        warnings.warn(f"the {names[0]} of the {what} failed ({exc}); using the {names[1]} instead",
                      SynthesisWarning, stacklevel=3)
        return second()
