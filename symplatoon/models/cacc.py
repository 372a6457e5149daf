"""CACC law of the independent CAVs (paper eq. 21-22, Milanes et al. 2014)."""

from __future__ import annotations

import sympy as sp

from .base import DS, S, V, CarFollowingModel, Parameter

__all__ = ["cacc"]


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
    kp_, kd_, th_, s0_, dt_ = (sp.Symbol(n, real=True) for n in ("kp", "kd", "t_h", "s0", "dt"))
    return CarFollowingModel(
        name="CACC",
        acceleration=(kp_ * (S - s0_ - th_ * V) + kd_ * DS) / (kd_ * th_ + dt_),
        parameters=(
            Parameter("kp", kp, lower=0.0, unit="1/s", description="gap-error gain"),
            Parameter("kd", kd, lower=0.0, description="gap-error-rate gain"),
            Parameter("t_h", t_h, lower=0.0, unit="s", description="desired time headway"),
            Parameter("s0", s0, lower=0.0, lower_open=False, unit="m", description="standstill gap"),
            Parameter("dt", dt, lower=0.0, unit="s", description="sampling interval"),
        ),
        spacing_range=(0, sp.oo),
        velocity_range=(0, sp.oo),
        description="cooperative adaptive cruise control, constant time headway",
    )
