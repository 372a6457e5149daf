"""Mixed-platoon state-space models of any topology (paper eq. 8-14, generalized).

A mixed platoon holds ``i`` HDVs ahead of its CAV and ``j`` behind it
(:class:`~symplatoon.traffic.topology.Platoon`). Its state stacks the per-vehicle error states
``[s~, v~]`` front to back (eq. 8-9); the input ``u`` is the CAV's control and the
disturbance is the velocity deviation ``v~_p`` of the vehicle just ahead of the platoon. The
output is the velocity deviation of the platoon's last vehicle, so ``G`` is the platoon's
contribution to the head-to-tail string.

The CAV's law decides its row: ``"replace"`` (``dv/dt = u``, eq. 6; the paper's MPF, where
the CAV is the tail) or ``"add"`` (``dv/dt = HDV law + u``, eq. 7; the paper's MSL, where the
CAV is the head).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._lazy import sympy as sp
from ..errors import ParameterError
from ..models.base import Linearization
from .topology import Platoon, Topology

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["PlatoonPlant", "assemble", "assemble_symbolic", "block_pattern", "vehicle_chain"]


def _platoon(platoon: Platoon | Topology) -> Platoon:
    """The shape itself, or a topology's full-size platoon."""
    if isinstance(platoon, Topology):
        if not platoon.platoons:
            raise ParameterError(f"platoon: the {platoon.name} topology forms no mixed platoon")
        return Platoon(platoon.ahead, platoon.behind, platoon.cav_law)
    if not isinstance(platoon, Platoon):
        raise ParameterError(f"platoon must be a Platoon or a Topology; got {type(platoon).__name__}")
    if platoon.size < 2 or min(platoon.ahead, platoon.behind) < 0:
        raise ParameterError(f"platoon must hold at least one HDV; got {platoon!r}")
    return Topology(platoon.ahead, platoon.behind, platoon.cav_law).platoons[-1]  # validates the law


def vehicle_chain(m: int, alpha1: Any, alpha2: Any, alpha3: Any, zero: Any = 0,
                  one: Any = 1) -> tuple[list[list[Any]], list[Any], list[Any]]:
    """A, H, C of ``m`` vehicles that all follow the linearized HDV law (eq. 5), front to back.

    Block diagonal ``A1``, sub-diagonal ``A2``, ``H = [H1; 0...]``, ``C = [0 ... C2]`` (eq. 11-14);
    ``m = 1`` is one HDV, whose transfer function is eq. 20. This is the single place where the
    HDV blocks are written. Each ``alpha`` is one scalar for every vehicle, or a list/tuple of
    ``m`` scalars, one per vehicle front to back (heterogeneous drivers).

    Examples
    --------
    >>> A, H, C = vehicle_chain(1, 0.9, 1.5, 0.9)
    >>> A, H, C
    ([[0, -1], [0.9, -1.5]], [1, 0.9], [0, 1])
    >>> vehicle_chain(2, [0.9, 0.6], 1.5, [0.9, 0.8])[0][3]  # the second vehicle's own alphas
    [0, 0.8, 0.6, -1.5]
    """
    alpha1, alpha2, alpha3 = (_per_vehicle(name, value, m) for name, value
                              in (("alpha1", alpha1), ("alpha2", alpha2), ("alpha3", alpha3)))
    n = 2 * m
    A = [[zero] * n for _ in range(n)]
    H = [zero] * n
    C = [zero] * n
    for i in range(m):
        r = 2 * i
        A[r][r + 1] = -one  # s~_i' = v~_{i-1} - v~_i   (A1 row 1 and A2 row 1)
        A[r + 1][r] = alpha1[i]  # v~_i' = a1 s~_i - a2 v~_i + a3 v~_{i-1}  (A1 row 2)
        A[r + 1][r + 1] = -alpha2[i]
        if i > 0:
            A[r][r - 1] = one
            A[r + 1][r - 1] = alpha3[i]
    H[0], H[1] = one, alpha3[0]  # the first vehicle follows the one ahead of the chain (H1)
    C[n - 1] = one  # output: the last vehicle's velocity (C2)
    return A, H, C


def _per_vehicle(name: str, value: Any, m: int) -> list[Any]:
    """``value`` repeated for ``m`` vehicles, or the list/tuple of ``m`` per-vehicle values itself."""
    if isinstance(value, (list, tuple)):
        if len(value) != m:
            raise ParameterError(f"{name} must be one value or {m} values (one per vehicle); got {len(value)}")
        return list(value)
    return [value] * m


def block_pattern(platoon: Platoon | Topology, alpha1: Any, alpha2: Any, alpha3: Any,
                  zero: Any = 0, one: Any = 1) -> tuple[list[list[Any]], list[Any], list[Any], list[Any]]:
    """The entries of A, B, H, C of eq. 10-14 as nested lists of scalars (numeric or symbolic).

    :func:`assemble` and :func:`assemble_symbolic` both call it; the HDV blocks come from
    :func:`vehicle_chain`, the CAV's row is changed here: the input enters its velocity row
    (``B``), and under the ``"replace"`` law that row loses the HDV law (its entries of ``A``,
    and of ``H`` when the CAV is the platoon's front vehicle).

    Examples
    --------
    >>> from symplatoon.traffic.topology import Platoon
    >>> A, B, H, C = block_pattern(Platoon(1, 0, "replace"), 0.9, 1.5, 0.9)   # MPF, m = 2
    >>> A[3], B
    ([0, 0, 0, 0], [0, 0, 0, 1])
    >>> A, B, H, C = block_pattern(Platoon(0, 1, "replace"), 0.9, 1.5, 0.9)   # CAV in front, dv/dt = u
    >>> A[1], B, H
    ([0, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0])
    """
    platoon = _platoon(platoon)
    A, H, C = vehicle_chain(platoon.size, alpha1, alpha2, alpha3, zero=zero, one=one)
    row = 2 * platoon.cav_index + 1  # the CAV's velocity row
    B = [zero] * (2 * platoon.size)
    B[row] = one
    if platoon.cav_law == "replace":
        A[row] = [zero] * (2 * platoon.size)
        H[row] = zero
    return A, B, H, C


@dataclass(frozen=True, eq=False)
class PlatoonPlant:
    """Linear mixed-platoon model ``dx/dt = A x + B u + H v~_p``, ``y = C x``.

    Attributes
    ----------
    platoon : Platoon
        The shape: HDVs ahead of the CAV, behind it, and the CAV's law.
    A, B, H, C : ndarray
        Shapes ``(2m, 2m)``, ``(2m, 1)``, ``(2m, 1)``, ``(1, 2m)``.
    linearization : Linearization
        The HDV linearization the matrices were built from.

    Examples
    --------
    An MSL platoon of three vehicles (the CAV at the head, two OVM HDVs behind it):

    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.design.lqr import LQRDesign
    >>> from symplatoon.traffic.topology import Topology
    >>> plant = assemble(Topology.msl(3), ovm().linearize(15.0))
    >>> str(plant.platoon), plant.m, plant.n_states, plant.A.shape
    ('0C2+', 3, 6, (6, 6))
    >>> plant.B.ravel().tolist(), plant.H.ravel().tolist()
    ([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.9, 0.0, 0.0, 0.0, 0.0])
    >>> K = LQRDesign()(plant)
    >>> bool(np.all(np.linalg.eigvals(plant.closed_loop_matrix(K)).real < 0))  # A - B K is Hurwitz
    True
    """

    platoon: Platoon
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    H: NDArray[np.float64]
    C: NDArray[np.float64]
    linearization: Linearization

    @property
    def m(self) -> int:
        """Platoon size: one CAV and ``m - 1`` HDVs."""
        return self.platoon.size

    @property
    def n_states(self) -> int:
        """Number of states, ``2 m``."""
        return 2 * self.m

    def closed_loop_matrix(self, K: NDArray[np.float64]) -> NDArray[np.float64]:
        """``A - B K`` for the gain ``K`` of shape (1, 2m) (``u = -K x``).

        Raises
        ------
        ParameterError
            ``K`` is not numeric, has the wrong number of entries, or holds a NaN or infinity.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> from symplatoon.traffic.topology import Topology
        >>> plant = assemble(Topology.mpf(2), ovm().linearize(15.0))
        >>> plant.closed_loop_matrix([[0.0, 1.0, float("nan"), 0.0]])
        Traceback (most recent call last):
        ...
        symplatoon.errors.ParameterError: gain K must be finite; got nan at entry 2 of [0.0, 1.0, nan, 0.0]
        """
        try:
            K = np.asarray(K, dtype=float).reshape(1, -1)
        except (TypeError, ValueError):
            raise ParameterError(f"gain K must be an array of {self.n_states} numbers; got {K!r}") from None
        if K.shape[1] != self.n_states:
            raise ParameterError(f"gain K must have shape (1, {self.n_states}); got {K.shape}")
        bad = np.flatnonzero(~np.isfinite(K[0]))
        if bad.size:
            raise ParameterError(f"gain K must be finite; got {K[0, bad[0]]} at entry {bad[0]} of {K[0].tolist()}")
        return self.A - self.B @ K

    def to_control(self, K: NDArray[np.float64] | None = None) -> control.StateSpace:
        """python-control ``StateSpace`` with inputs ``[u, v_p]`` (open loop) or ``v_p`` (``K`` given).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> from symplatoon.traffic.topology import Topology
        >>> plant = assemble(Topology.mpf(3), ovm().linearize(15.0))
        >>> plant.to_control().ninputs
        2
        """
        import control

        if K is None:
            return control.ss(self.A, np.hstack([self.B, self.H]), self.C, np.zeros((1, 2)),
                              inputs=["u", "v_p"], outputs=["v_tail"])
        return control.ss(self.closed_loop_matrix(K), self.H, self.C, np.zeros((1, 1)),
                          inputs=["v_p"], outputs=["v_tail"])


def assemble(platoon: Platoon | Topology, linearization: Linearization,
             members: Sequence[Linearization] | None = None) -> PlatoonPlant:
    """Build the numeric A, B, H, C of eq. 10-14 for a platoon shape (or a topology's full-size platoon).

    ``linearization`` is every vehicle's law (and the CAV's base law under ``"add"``);
    ``members`` optionally gives each HDV of the platoon its own linearization (front to back,
    ``size - 1`` of them: heterogeneous drivers), the CAV keeping ``linearization``.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.topology import Platoon, Topology
    >>> plant = assemble(Topology.msl(2), ovm().linearize(15.0))
    >>> plant.B.ravel().tolist(), plant.C.ravel().tolist()
    ([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    >>> assemble(Platoon(1, 1, "add"), ovm().linearize(15.0)).B.ravel().tolist()  # the CAV in the middle
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    >>> slow = ovm(alpha=0.4).linearize(15.0)
    >>> assemble(Platoon(1, 1, "add"), ovm().linearize(15.0), [slow, slow]).A[5, 4].round(4)  # last HDV's alpha1
    np.float64(0.6283)
    """
    if not isinstance(linearization, Linearization):
        raise ParameterError(f"linearization must be a Linearization; got {type(linearization).__name__}")
    platoon = _platoon(platoon)
    alphas: Any = linearization.alphas
    if members is not None:
        members = tuple(members)
        if len(members) != platoon.size - 1 or not all(isinstance(m, Linearization) for m in members):
            raise ParameterError(f"members must be {platoon.size - 1} Linearization objects (the HDVs of "
                                 f"{platoon}, front to back); got {len(members)} values")
        per_vehicle = list(members)
        per_vehicle.insert(platoon.cav_index, linearization)
        alphas = tuple(list(column) for column in zip(*(lin.alphas for lin in per_vehicle)))
    A, B, H, C = block_pattern(platoon, *alphas, zero=0.0, one=1.0)
    return PlatoonPlant(platoon=platoon, A=np.array(A, dtype=float), B=np.array(B, dtype=float).reshape(-1, 1),
                        H=np.array(H, dtype=float).reshape(-1, 1), C=np.array(C, dtype=float).reshape(1, -1),
                        linearization=linearization)


def assemble_symbolic(platoon: Platoon | Topology) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """The same matrices with ``alpha1``..``alpha3`` as sympy symbols.

    Examples
    --------
    >>> from symplatoon.traffic.topology import Topology
    >>> A, B, H, C = assemble_symbolic(Topology.mpf(2))
    >>> A
    Matrix([
    [      0,       -1, 0,  0],
    [alpha_1, -alpha_2, 0,  0],
    [      0,        1, 0, -1],
    [      0,        0, 0,  0]])
    """
    a1, a2, a3 = sp.symbols("alpha_1 alpha_2 alpha_3", real=True)
    A, B, H, C = block_pattern(platoon, a1, a2, a3, zero=sp.Integer(0), one=sp.Integer(1))
    return sp.Matrix(A), sp.Matrix(B), sp.Matrix(H), sp.Matrix([C])
