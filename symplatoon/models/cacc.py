"""CACC law of the independent CAVs (paper eq. 21-22, Milanes et al. 2014)."""

from __future__ import annotations

from typing import Any

from ._compiled import BuiltinLaw
from .base import CarFollowingModel, Parameter, builtin_model

__all__ = ["cacc"]


def _symbolic() -> tuple[Any, Any, Any, Any]:
    """The CACC law in its parameter symbols: acceleration, spacing and velocity ranges, constraints (sympy)."""
    import sympy as sp

    from .base import DS, S, V

    kp_, kd_, th_, s0_, dt_ = (sp.Symbol(n, real=True) for n in ("kp", "kd", "t_h", "s0", "dt"))
    return (kp_ * (S - s0_ - th_ * V) + kd_ * DS) / (kd_ * th_ + dt_), (0, sp.oo), (0, sp.oo), ()


_LAW = BuiltinLaw("cacc", "CACC", "cooperative adaptive cruise control, constant time headway", _symbolic)


def cacc(kp: float = 0.45, kd: float = 0.25, t_h: float = 1.0, s0: float = 2.0,
         dt: float = 0.1) -> CarFollowingModel:
    """CACC ``dv/dt = (kp (s - s0 - t_h v) + kd ds) / (kd t_h + dt)`` (eq. 22).

    Its linearization gives the CAV transfer function of eq. 23. Defaults are Table I.

    Examples
    --------
    >>> lin = cacc().linearize(15.0)
    >>> lin.s_eq, round(lin.alpha1, 12), round(lin.alpha3, 12)
    (17.0, 1.285714285714, 0.714285714286)
    """
    return builtin_model(_LAW, (
        Parameter("kp", kp, lower=0.0, unit="1/s", description="gap-error gain"),
        Parameter("kd", kd, lower=0.0, description="gap-error-rate gain"),
        Parameter("t_h", t_h, lower=0.0, unit="s", description="desired time headway"),
        Parameter("s0", s0, lower=0.0, lower_open=False, unit="m", description="standstill gap"),
        Parameter("dt", dt, lower=0.0, unit="s", description="sampling interval"),
    ))
