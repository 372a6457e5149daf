"""Orosz's range-policy HDV: a piecewise-linear optimal velocity (Orosz, Wilson, Stepan 2010)."""

from __future__ import annotations

from typing import Any

from ._compiled import BuiltinLaw
from .base import CarFollowingModel, Parameter, builtin_model

__all__ = ["range_policy"]


def _symbolic() -> tuple[Any, Any, Any, Any]:
    """The range law in its parameter symbols: acceleration, spacing and velocity ranges, constraints (sympy)."""
    import sympy as sp

    from .base import DS, S, V

    a, b, k, hst, vm = (sp.Symbol(n, real=True) for n in ("alpha", "beta", "kappa", "h_st", "v_max"))
    optimal_velocity = sp.Piecewise(
        (0, S <= hst),
        (k * (S - hst), S < hst + vm / k),
        (vm, True),
    )
    return a * (optimal_velocity - V) + b * DS, (hst, hst + vm / k), (0, vm), ()


_LAW = BuiltinLaw("range", "range", "range policy (Orosz et al.), piecewise-linear V(h)", _symbolic)


def range_policy(alpha: float = 0.4, beta: float = 0.25, kappa: float = 0.6, h_st: float = 5.0,
                 v_max: float = 30.0) -> CarFollowingModel:
    """Range policy ``dv/dt = alpha (V(h) - v) + beta ds`` with a piecewise-linear ``V``.

    ``V(h) = 0`` for ``h <= h_st``, ``kappa (h - h_st)`` up to ``h_go = h_st + v_max / kappa``,
    ``v_max`` above. At an equilibrium in the linear part (``0 < v* < v_max``) the
    linearization is ``alpha1 = alpha kappa``, ``alpha2 = alpha + beta``, ``alpha3 = beta``,
    whatever v*. The delay literature (Orosz et al.; Orosz and Molnar's book) states its
    results with this model and a reaction delay ``tau`` on every term
    (:class:`~symplatoon.traffic.delays.Delays`).

    Examples
    --------
    >>> lin = range_policy().linearize(15.0)
    >>> round(lin.s_eq, 12), [round(a, 12) for a in lin.alphas]
    (30.0, [0.24, 0.65, 0.25])
    """
    return builtin_model(_LAW, (
        Parameter("alpha", alpha, lower=0.0, unit="1/s", description="headway sensitivity"),
        Parameter("beta", beta, lower=0.0, lower_open=False, unit="1/s",
                  description="velocity-difference sensitivity"),
        Parameter("kappa", kappa, lower=0.0, unit="1/s", description="slope of the range policy V(h)"),
        Parameter("h_st", h_st, lower=0.0, lower_open=False, unit="m", description="standstill gap"),
        Parameter("v_max", v_max, lower=0.0, unit="m/s", description="maximum velocity"),
    ))
