"""Intelligent driver model (Treiber, Hennecke and Helbing, 2000)."""

from __future__ import annotations

from typing import Any

from ._compiled import BuiltinLaw
from .base import CarFollowingModel, Parameter, builtin_model

__all__ = ["idm"]


def _symbolic() -> tuple[Any, Any, Any, Any]:
    """The IDM law in its parameter symbols: acceleration, spacing and velocity ranges, constraints (sympy)."""
    import sympy as sp

    from .base import DS, S, V

    v0_, T_, s0_, a_, b_, d_ = (sp.Symbol(n, real=True) for n in ("v0", "T", "s0", "a", "b", "delta"))
    desired_gap = s0_ + V * T_ - V * DS / (2 * sp.sqrt(a_ * b_))
    return a_ * (1 - (V / v0_) ** d_ - (desired_gap / S) ** 2), (s0_, sp.oo), (0, v0_), ()


_LAW = BuiltinLaw("idm", "IDM", "intelligent driver model", _symbolic)


def idm(v0: float = 30.0, T: float = 1.5, s0: float = 2.0, a: float = 1.0, b: float = 1.5,
        delta: float = 4.0) -> CarFollowingModel:
    """IDM ``dv/dt = a (1 - (v/v0)^delta - (s*/s)^2)``, ``s* = s0 + v T - v ds / (2 sqrt(a b))``.

    ``ds = v_{i-1} - v_i``, so a closing speed (``ds < 0``) enlarges the desired gap.

    Examples
    --------
    >>> model = idm()
    >>> s_eq = model.equilibrium_spacing(15.0)
    >>> round(s_eq, 9) == round((2.0 + 15.0 * 1.5) / (1 - 0.5**4) ** 0.5, 9)
    True
    """
    return builtin_model(_LAW, (
        Parameter("v0", v0, lower=0.0, unit="m/s", description="desired velocity"),
        Parameter("T", T, lower=0.0, unit="s", description="safe time headway"),
        Parameter("s0", s0, lower=0.0, lower_open=False, unit="m", description="jam distance"),
        Parameter("a", a, lower=0.0, unit="m/s^2", description="maximum acceleration"),
        Parameter("b", b, lower=0.0, unit="m/s^2", description="comfortable deceleration"),
        Parameter("delta", delta, lower=0.0, description="acceleration exponent"),
    ))
