"""LMI designs on a platoon plant: H2, H-infinity and structured H-infinity (cvxpy, through :mod:`synthesis`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

import synthesis

from .._validation import integer, real
from ..errors import ParameterError
from ..traffic.plant import PlatoonPlant
from .lqr import LQRDesign

__all__ = ['H2Design', 'HinfDesign', 'StructuredHinfDesign']


@dataclass(frozen=True)
class _WeightedDesign:
    """Shared part of the LMI designs: the generalized plant on the LQR weights.

    The disturbance is the velocity of the vehicle ahead (``Bw = plant.H``), the control is the
    CAV's input (``Bu = plant.B``) and ``z = [Q^1/2 x; R^1/2 u]`` with the weights of
    :attr:`weights`, so every design is judged on the same performance output as the LQR.
    """

    weights: LQRDesign = field(default_factory=LQRDesign)
    solver: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.weights, LQRDesign):
            raise ParameterError(f"weights must be an LQRDesign; got {type(self.weights).__name__}")
        if self.solver is not None and not isinstance(self.solver, str):
            raise ParameterError(f"solver must be a solver name or None; got {self.solver!r}")

    def generalized_plant(self, plant: PlatoonPlant) -> synthesis.GeneralizedPlant:
        """``dx = A x + H v_p + B u``, ``z = [Q^1/2 x; R^1/2 u]``."""
        if not isinstance(plant, PlatoonPlant):
            raise ParameterError(f"plant must be a PlatoonPlant; got {type(plant).__name__}")
        Q, R = self.weights.weights(plant)
        return synthesis.GeneralizedPlant.from_weights(A=plant.A, Bw=plant.H, Bu=plant.B, Q=Q, R=R)


@dataclass(frozen=True)
class H2Design(_WeightedDesign):
    """H2-optimal state feedback by LMIs (:func:`synthesis.h2_synthesis`) on the LQR weights.

    The state-feedback H2 gain does not depend on the disturbance input, so this design
    reproduces :class:`LQRDesign` by an independent route (a cross-check, not a new controller).

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> bool(np.allclose(H2Design()(plant), LQRDesign()(plant), rtol=1e-4, atol=1e-6))
    True
    """

    name: str = "H2"

    def synthesize(self, plant: PlatoonPlant) -> synthesis.H2Result:
        """The full :class:`synthesis.H2Result`."""
        return synthesis.h2_synthesis(self.generalized_plant(plant), solver=self.solver)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K


@dataclass(frozen=True)
class HinfDesign(_WeightedDesign):
    """H-infinity state feedback from the bounded real lemma (:func:`synthesis.hinf_synthesis`).

    Minimizes the worst-case gain from the velocity of the vehicle ahead to
    ``z = [Q^1/2 x; R^1/2 u]``. ``backoff`` (default 1 %) accepts a slightly larger level
    in exchange for moderate gains: on MSL platoons the optimal level is approached only by
    gains of order ``1 / margin`` (1e7 and more).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
    >>> HinfDesign()(assemble(Topology.mpf(2), ovm().linearize(15.0))).shape
    (1, 4)
    """

    backoff: float = 0.01
    name: str = "Hinf"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "backoff", real("backoff", self.backoff, low=0.0, high=1.0))

    def synthesize(self, plant: PlatoonPlant) -> synthesis.HinfResult:
        """The full :class:`synthesis.HinfResult`."""
        return synthesis.hinf_synthesis(self.generalized_plant(plant), solver=self.solver, backoff=self.backoff)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K


@dataclass(frozen=True)
class StructuredHinfDesign(_WeightedDesign):
    """Sparse H-infinity feedback: the CAV uses only its own states and those of its ``neighbors`` nearest vehicles.

    The CAV's ``k`` nearest vehicles are those at most ``k`` places ahead of or behind it in
    its platoon (the ``k`` adjacent ones when it sits at an end, as under MPF and MSL);
    ``neighbors >= m - 1`` gives the full pattern.

    Parameters
    ----------
    neighbors : int
        ``k >= 0``, vehicles whose ``[s~, v~]`` the CAV may feed back.
    method : str
        ``"block-lyapunov"`` (convex) or ``"nonsmooth"`` (local optimization of the true norm
        from the convex solution), see :func:`synthesis.structured_hinf_synthesis`.
    backoff : float
        Of the convex program.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.mpf(4), ovm().linearize(15.0))
    >>> StructuredHinfDesign(neighbors=1).pattern(plant).astype(int).tolist()
    [[0, 0, 0, 0, 1, 1, 1, 1]]
    >>> K = StructuredHinfDesign(neighbors=1)(plant)
    >>> K[0, :4].tolist()
    [0.0, 0.0, 0.0, 0.0]
    """

    neighbors: int = 1
    method: str = "block-lyapunov"
    backoff: float = 0.01
    max_iter: int = 100
    name: str = "Hinf-struct"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "neighbors", integer("neighbors", self.neighbors, low=0))
        object.__setattr__(self, "max_iter", integer("max_iter", self.max_iter, low=1))
        object.__setattr__(self, "backoff", real("backoff", self.backoff, low=0.0, high=1.0))
        from synthesis.lmi import METHODS

        if self.method not in METHODS:
            raise ParameterError(f"method must be one of {list(METHODS)}; got {self.method!r}")

    def pattern(self, plant: PlatoonPlant) -> NDArray[np.bool_]:
        """Boolean ``(1, 2m)`` mask of the states the CAV may use."""
        cav = plant.platoon.cav_index
        vehicles = np.arange(plant.m)
        allowed = np.abs(vehicles - cav) <= self.neighbors
        return np.repeat(allowed, 2).reshape(1, -1)

    def synthesize(self, plant: PlatoonPlant) -> synthesis.StructuredHinfResult:
        """The full :class:`synthesis.StructuredHinfResult`."""
        return synthesis.structured_hinf_synthesis(
            self.generalized_plant(plant), self.pattern(plant), method=self.method, solver=self.solver,
            backoff=self.backoff, max_iter=self.max_iter)

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        return self.synthesize(plant).K
