"""Controller designs: callables from a platoon plant to a state-feedback gain ``K`` (``u = -K x``).

Any callable ``design(plant) -> K`` with ``K`` of shape ``(1, 2m)`` plugs into the
string-stability analysis; :class:`LQRDesign` is the paper's choice (eq. 24-28).
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

import synthesis
from synthesis.errors import SynthesisError
from synthesis.lqr import lqr_cascade, lqr_newton, uncontrollable_unstable_modes

from .._validation import real
from ..errors import ParameterError
from ..traffic.plant import PlatoonPlant

__all__ = ['Design', 'LQRDesign']


@runtime_checkable
class Design(Protocol):
    """A controller design: ``K = design(plant)``, with ``u = -K x``.

    Examples
    --------
    Any callable from a :class:`~symplatoon.traffic.plant.PlatoonPlant` to a ``(1, 2m)`` gain is a
    design; here an LQR with a cheaper control (``R = 0.1`` instead of 1), which lowers the
    critical penetration of MSL with M = 4 from 30 % to 20 % on the paper's grid:

    >>> import numpy as np
    >>> import synthesis
    >>> from symplatoon import Topology, TrafficSetup, critical_penetration
    >>> def cheap_control(plant):
    ...     return synthesis.lqr(plant.A, plant.B, np.eye(plant.n_states), 0.1).K
    >>> isinstance(cheap_control, Design), isinstance(LQRDesign(), Design)
    (True, True)
    >>> critical_penetration(Topology.msl(4), TrafficSetup(design=cheap_control)).grid_critical
    0.2
    """

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class LQRDesign:
    """LQR (eq. 24-28) with weights from Bryson's rule or given directly.

    By default ``Q = diag(1/spacing_max^2, 1/velocity_max^2, ...)`` and ``R = 1/u_max^2``
    (Bryson's rule: the largest acceptable spacing error, m, velocity error, m/s, and
    control, m/s^2). The paper's Table I (``Q_i = 1``, ``R = 1``) is the default, all bounds 1.
    ``state_weights=(q_s, q_v)`` and ``input_weight=r`` set the per-vehicle diagonal of Q
    and R directly instead. For a full (non-diagonal) Q, pass any callable ``plant -> K``
    built on :func:`synthesis.lqr` as the design.

    Parameters
    ----------
    spacing_max, velocity_max, u_max : float
        Bryson bounds (positive).
    state_weights : (float, float), optional
        ``(q_s, q_v) >= 0`` repeated for every vehicle; overrides the spacing / velocity bounds.
    input_weight : float, optional
        ``r > 0``; overrides ``u_max``.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> K = LQRDesign()(plant)
    >>> K.shape
    (1, 4)
    >>> Q, R = LQRDesign(spacing_max=2.0, u_max=0.5).weights(plant)
    >>> np.diag(Q).tolist(), R.tolist()
    ([0.25, 1.0, 0.25, 1.0], [[4.0]])
    >>> bool(np.allclose(LQRDesign(state_weights=(0.25, 1.0), input_weight=4.0)(plant),
    ...                  LQRDesign(spacing_max=2.0, u_max=0.5)(plant)))
    True
    """

    spacing_max: float = 1.0
    velocity_max: float = 1.0
    u_max: float = 1.0
    state_weights: tuple[float, float] | None = None
    input_weight: float | None = None
    name: str = "LQR"

    def __post_init__(self) -> None:
        for name in ("spacing_max", "velocity_max", "u_max"):
            object.__setattr__(self, name, real(name, getattr(self, name), low=0.0, low_open=True))
        if self.state_weights is not None:
            values = tuple(self.state_weights)
            if len(values) != 2:
                raise ParameterError(f"state_weights must be (q_spacing, q_velocity); got {self.state_weights!r}")
            object.__setattr__(self, "state_weights",
                               tuple(real(f"state_weights[{i}]", q, low=0.0) for i, q in enumerate(values)))
        if self.input_weight is not None:
            object.__setattr__(self, "input_weight", real("input_weight", self.input_weight, low=0.0, low_open=True))

    def weights(self, plant: PlatoonPlant) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(Q, R)`` for ``plant`` (built once per design and platoon size; each call returns copies)."""
        Q, R = _weights(self, plant.m)
        return Q.copy(), R.copy()

    def __call__(self, plant: PlatoonPlant) -> NDArray[np.float64]:
        Q, R = self.weights(plant)
        return synthesis.lqr(plant.A, plant.B, Q, R).K

    def family(self, plants: Sequence[PlatoonPlant]) -> list[NDArray[np.float64]]:
        """The gains of many plants at once, reusing the work that their shapes share.

        No input reaches the HDVs ahead of a platoon's CAV, so a gain is the LQR gain of the
        **reachable part** (the CAV and the HDVs behind it) completed by one Sylvester equation
        for the HDVs ahead (:func:`synthesis.lqr.lqr_cascade`, exact, linear in their number).
        The reachable parts depend only on the HDVs behind: each is designed once for the
        whole family (every MPF platoon shares the CAV's 2x2 one), by increasing size, with
        :func:`synthesis.lqr.lqr_newton` warm-started from the part one HDV smaller,
        extrapolated linearly from the one two smaller when it exists (``2 K_{j-1} - K_{j-2}``,
        zero gains for the missing vehicles), else padded with zeros for the new vehicle (the
        closed loop is then block triangular: stabilizing whenever the HDVs are internally
        stable). The first part starts from ``K = 0`` when its open loop is already Hurwitz;
        a part left without a stabilizing start gets the QZ Riccati solve, and a plant whose
        route fails for any reason gets :meth:`__call__` itself (which reports the failure).
        Newton-Kleinman converges to the stabilizing solution and the cascade is exact, so
        every gain is the one :meth:`__call__` returns up to rounding (the tests hold them to
        1e-10).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> from symplatoon.traffic.plant import assemble
        >>> from symplatoon.traffic.topology import Topology
        >>> plants = [assemble(shape, ovm().linearize(15.0)) for shape in Topology.msl(8).platoons]
        >>> gains = LQRDesign().family(plants)
        >>> [K.shape[1] for K in gains]
        [4, 6, 8, 10, 12, 14, 16]
        >>> max(float(np.abs(K - LQRDesign()(p)).max() / np.abs(K).max()) for K, p in zip(gains, plants)) < 1e-12
        True
        """
        parts: dict[tuple[int, str], list[tuple[tuple[NDArray[np.float64], ...], synthesis.LQRResult]]] = {}
        gains: list[NDArray[np.float64] | None] = [None] * len(plants)
        for index in sorted(range(len(plants)), key=lambda i: (plants[i].platoon.behind, plants[i].m)):
            plant = plants[index]
            Q, R = self.weights(plant)
            split = 2 * plant.platoon.cav_index
            K = None
            if not _refused_by_lqr(plant, Q):
                try:
                    inner = _reachable(plant, Q, R, split, parts)
                    K = inner.K if split == 0 else lqr_cascade(plant.A, plant.B, Q, R, split, inner)
                except SynthesisError:
                    K = None
            if K is None:  # the Riccati solve itself, which reports a refusal as it always has
                K = synthesis.lqr(plant.A, plant.B, Q, R).K
            gains[index] = K
        return gains  # type: ignore[return-value]


@lru_cache(maxsize=128)
def _weights(design: LQRDesign, m: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:meth:`LQRDesign.weights` of a platoon of ``m`` vehicles."""
    Q, R = synthesis.bryson(np.tile([design.spacing_max, design.velocity_max], m), design.u_max)
    if design.state_weights is not None:
        Q = np.diag(np.tile(design.state_weights, m))
    if design.input_weight is not None:
        R = np.array([[design.input_weight]])
    return Q, R


#: The relative tolerance of the PBH tests of :func:`synthesis.lqr` (the default of ``uncontrollable_unstable_modes``).
_PBH_TOLERANCE = float(inspect.signature(uncontrollable_unstable_modes).parameters["tol"].default)


def _refused_by_lqr(plant: PlatoonPlant, Q: NDArray[np.float64]) -> bool:
    """Whether :func:`synthesis.lqr` refuses the plant: its PBH tests of stabilizability and detectability, as it runs them.

    The open-loop plant is lower bidiagonal in 2x2 blocks (one vehicle follows another), so its
    eigenvalues are those of its diagonal blocks; only the ones the tests flag (real part
    above ``-tol * scale``: the CAV's double 0 under the law ``"replace"``, nearly marginal HDVs)
    cost a singular value decomposition. A family gain is given only where ``lqr`` gives one.
    """
    n = plant.n_states
    if np.any(plant.A[_outside_chain(n)]):
        eigenvalues = np.linalg.eigvals(plant.A)  # not a chain: numpy's eigenvalues, as lqr computes them
    else:
        eigenvalues = np.linalg.eigvals(plant.A.reshape(n // 2, 2, n // 2, 2)[np.arange(n // 2), :, np.arange(n // 2), :])
    eigenvalues = np.unique(eigenvalues.ravel())  # a repeated eigenvalue has one PBH test
    if uncontrollable_unstable_modes(plant.A, plant.B, eigenvalues=eigenvalues):
        return True
    diagonal = np.diagonal(Q)
    if np.count_nonzero(Q) == np.count_nonzero(diagonal):  # a diagonal Q (every LQRDesign's): its own eigenvalues
        values = np.sort(diagonal)
        Q_half = np.diag(np.sqrt(np.clip(diagonal, 0.0, None)))
    else:
        values, vectors = np.linalg.eigh((Q + Q.T) / 2)
        Q_half = (vectors * np.sqrt(np.clip(values, 0.0, None))).T
    scale = max(1.0, float(np.linalg.norm(plant.A)), float(np.linalg.norm(Q_half)))
    if np.sqrt(max(values[0], 0.0)) > _PBH_TOLERANCE * scale:
        # sigma_min([A' - lambda I, Q_half']) >= sigma_min(Q_half): every mode is detectable, as lqr's test finds
        return False
    return bool(uncontrollable_unstable_modes(plant.A.T, Q_half.T, eigenvalues=eigenvalues))


@lru_cache(maxsize=64)
def _outside_chain(n: int) -> NDArray[np.bool_]:
    """The entries of an ``n x n`` plant outside the block lower bidiagonal pattern of a vehicle chain."""
    lower = np.arange(n)[:, None] // 2 - np.arange(n)[None, :] // 2
    mask = (lower != 0) & (lower != 1)
    mask.setflags(write=False)
    return mask


def _reachable(plant: PlatoonPlant, Q: NDArray[np.float64], R: NDArray[np.float64], split: int,
               parts: dict[tuple[int, str], list]) -> synthesis.LQRResult:
    """The LQR of the plant's reachable part (states ``split:``), designed once per distinct part (see ``family``)."""
    matrices = (plant.A[split:, split:], plant.B[split:], Q[split:, split:], R)
    behind, law = plant.platoon.behind, plant.platoon.cav_law
    for known, result in parts.get((behind, law), []):
        if all(np.array_equal(a, b) for a, b in zip(known, matrices)):
            return result
    A, B, Qr, Rr = matrices
    starts = []
    one, two = parts.get((behind - 1, law)), parts.get((behind - 2, law))
    if one:
        padded = _pad(one[-1][1].K, 1)
        if two:
            starts.append(2.0 * padded - _pad(two[-1][1].K, 2))
        starts.append(padded)
    elif not parts and np.all(np.linalg.eigvals(A).real < 0.0):
        starts.append(np.zeros((B.shape[1], A.shape[0])))
    result = None
    for K0 in starts:
        try:
            result = lqr_newton(A, B, Qr, Rr, K0)
            break
        except SynthesisError:
            continue
    if result is None:
        result = synthesis.lqr(A, B, Qr, Rr)
    parts.setdefault((behind, law), []).append((matrices, result))
    return result


def _pad(K: NDArray[np.float64], vehicles: int) -> NDArray[np.float64]:
    """``K`` with zero gains on ``vehicles`` new vehicles at the back."""
    return np.hstack([K, np.zeros((K.shape[0], 2 * vehicles))])
