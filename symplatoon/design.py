"""Controller designs: callables from a platoon plant to a state-feedback gain ``K`` (``u = -K x``).

Any callable ``design(plant) -> K`` with ``K`` of shape ``(1, 2m)`` plugs into the
string-stability analysis; :class:`LQRDesign` is the paper's choice (eq. 24-28).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

import synthesis

from ._validation import real
from .platoon import PlatoonPlant

__all__ = ["Design", "LQRDesign"]


@runtime_checkable
class Design(Protocol):
    """A controller design: ``K = design(plant)``, with ``u = -K x``."""

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class LQRDesign:
    """LQR with Bryson's rule weights ``Q = I / x_max^2``, ``R = 1 / u_max^2``.

    Each state's largest acceptable deviation is ``x_max`` (spacing, m, and velocity,
    m/s, alike) and the largest acceptable control is ``u_max`` (m/s^2). The paper's
    Table I (``Q_i = 1``, ``R = 1``) is the default ``x_max = u_max = 1``.

    Parameters
    ----------
    spacing_max : float
        Bryson bound on the spacing errors (m).
    velocity_max : float
        Bryson bound on the velocity errors (m/s).
    u_max : float
        Bryson bound on the CAV control input (m/s^2).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> K = LQRDesign()(assemble("MSL", 2, ovm().linearize(15.0)))
    >>> K.shape
    (1, 4)
    """

    spacing_max: float = 1.0
    velocity_max: float = 1.0
    u_max: float = 1.0
    name: str = "LQR"

    def __post_init__(self) -> None:
        for field in ("spacing_max", "velocity_max", "u_max"):
            object.__setattr__(self, field, real(field, getattr(self, field), low=0.0, low_open=True))

    def weights(self, plant: PlatoonPlant) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Q, R)`` for ``plant`` from Bryson's rule."""
        x_max = np.tile([self.spacing_max, self.velocity_max], plant.m)
        return synthesis.bryson(x_max, self.u_max)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        Q, R = self.weights(plant)
        return synthesis.lqr(plant.A, plant.B, Q, R).K
