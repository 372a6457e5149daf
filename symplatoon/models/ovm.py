"""Optimal velocity model (paper eq. 17-19, Table I)."""

from __future__ import annotations

from typing import Any

from ._compiled import BuiltinLaw
from .base import CarFollowingModel, Parameter, builtin_model

__all__ = ["ovm"]


def _symbolic() -> tuple[Any, Any, Any, Any]:
    """The OVM law in its parameter symbols: acceleration, spacing and velocity ranges, constraints (sympy)."""
    import sympy as sp

    from .base import DS, S, V

    a, b, lo, hi, vm = (sp.Symbol(n, real=True) for n in ("alpha", "beta", "s_min", "s_max", "v_max"))
    optimal_velocity = sp.Piecewise(
        (0, S <= lo),
        (vm / 2 * (1 - sp.cos(sp.pi * (S - lo) / (hi - lo))), S < hi),
        (vm, True),
    )
    return a * (optimal_velocity - V) + b * DS, (lo, hi), (0, vm), (hi > lo,)


_LAW = BuiltinLaw("ovm", "OVM", "optimal velocity model (Bando et al.), cosine V(s)", _symbolic)


def ovm(alpha: float = 0.6, beta: float = 0.9, s_min: float = 2.0, s_max: float = 32.0,
        v_max: float = 30.0) -> CarFollowingModel:
    """OVM ``dv/dt = alpha (V(s) - v) + beta ds`` with the cosine optimal-velocity function.

    ``V(s) = 0`` for ``s <= s_min``, ``v_max/2 (1 - cos(pi (s - s_min)/(s_max - s_min)))``
    in between, and ``v_max`` for ``s >= s_max``. Defaults are the paper's Table I.

    Examples
    --------
    >>> lin = ovm().linearize(15.0)
    >>> round(lin.s_eq, 12), round(lin.alpha2, 12), round(lin.alpha3, 12)
    (17.0, 1.5, 0.9)
    """
    return builtin_model(_LAW, (
        Parameter("alpha", alpha, lower=0.0, unit="1/s", description="headway sensitivity"),
        Parameter("beta", beta, lower=0.0, lower_open=False, unit="1/s",
                  description="velocity-difference sensitivity"),
        Parameter("s_min", s_min, lower=0.0, lower_open=False, unit="m", description="stopping gap"),
        Parameter("s_max", s_max, lower=0.0, unit="m", description="free-flow gap"),
        Parameter("v_max", v_max, lower=0.0, unit="m/s", description="maximum velocity"),
    ))
