"""Mixed-platoon state-space models under MPF and MSL (paper eq. 8-14).

A mixed platoon holds one CAV and ``m - 1`` HDVs. Its state stacks the per-vehicle
error states ``[s~_i, v~_i]`` front to back (eq. 8-9); the input ``u`` is the CAV's
control and the disturbance is the velocity deviation ``v~_p`` of the vehicle just
ahead of the platoon. The output is the velocity deviation of the platoon's last
vehicle, so ``G_m`` is the platoon's contribution to the head-to-tail string.

- **MPF** ("looking ahead"): the CAV is the tail; ``dv/dt = u`` (eq. 6).
- **MSL** ("looking behind"): the CAV is the head; ``dv/dt = HDV law + u`` (eq. 7).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from ._validation import integer
from .errors import ParameterError
from .models.base import Linearization

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["Topology", "PlatoonPlant", "assemble", "assemble_symbolic", "block_pattern", "vehicle_chain"]


class Topology(str, enum.Enum):
    """Information flow topology of a mixed platoon.

    Examples
    --------
    >>> [t.value for t in Topology]
    ['MPF', 'MSL']
    >>> Topology.MPF.cav_index, Topology.MSL.cav_index  # the CAV is the tail, or the head
    (-1, 0)
    >>> Topology.MSL == "MSL"  # a str enum: compares equal to its name
    True
    """

    MPF = "MPF"  #: multi-predecessor following: the CAV at the tail looks ahead
    MSL = "MSL"  #: multi-successor leading: the CAV at the head looks behind

    @classmethod
    def parse(cls, value: object) -> Topology:
        """Accept a :class:`Topology` or its name in any case.

        Examples
        --------
        >>> Topology.parse("msl")
        <Topology.MSL: 'MSL'>
        """
        if isinstance(value, Topology):
            return value
        try:
            return cls(str(value).upper())
        except ValueError:
            raise ParameterError(f"topology must be one of {[t.value for t in cls]}; got {value!r}") from None

    @property
    def cav_index(self) -> int:
        """Position of the CAV inside the platoon's vehicle list (0 = front)."""
        return -1 if self is Topology.MPF else 0


def vehicle_chain(m: int, alpha1: Any, alpha2: Any, alpha3: Any, zero: Any = 0,
                  one: Any = 1) -> tuple[list[list[Any]], list[Any], list[Any]]:
    """A, H, C of ``m`` vehicles that all follow the linearized HDV law (eq. 5), front to back.

    Block diagonal ``A1``, sub-diagonal ``A2``, ``H = [H1; 0...]``, ``C = [0 ... C2]`` (eq. 11-14);
    ``m = 1`` is one HDV, whose transfer function is eq. 20. This is the single place where the
    HDV blocks are written.

    Examples
    --------
    >>> A, H, C = vehicle_chain(1, 0.9, 1.5, 0.9)
    >>> A, H, C
    ([[0, -1], [0.9, -1.5]], [1, 0.9], [0, 1])
    """
    n = 2 * m
    A = [[zero] * n for _ in range(n)]
    H = [zero] * n
    C = [zero] * n
    for i in range(m):
        r = 2 * i
        A[r][r + 1] = -one  # s~_i' = v~_{i-1} - v~_i   (A1 row 1 and A2 row 1)
        A[r + 1][r] = alpha1  # v~_i' = a1 s~_i - a2 v~_i + a3 v~_{i-1}  (A1 row 2)
        A[r + 1][r + 1] = -alpha2
        if i > 0:
            A[r][r - 1] = one
            A[r + 1][r - 1] = alpha3
    H[0], H[1] = one, alpha3  # the first vehicle follows the one ahead of the chain (H1)
    C[n - 1] = one  # output: the last vehicle's velocity (C2)
    return A, H, C


def block_pattern(topology: Topology | str, m: int, alpha1: Any, alpha2: Any, alpha3: Any,
                  zero: Any = 0, one: Any = 1) -> tuple[list[list[Any]], list[Any], list[Any], list[Any]]:
    """The entries of A, B, H, C of eq. 10-14 as nested lists of scalars (numeric or symbolic).

    :func:`assemble` and :func:`assemble_symbolic` both call it; the HDV blocks come from
    :func:`vehicle_chain`, the CAV's changes are made here.

    Examples
    --------
    >>> A, B, H, C = block_pattern("MPF", 2, 0.9, 1.5, 0.9)
    >>> A[3], B
    ([0, 0, 0, 0], [0, 0, 0, 1])
    """
    topology = Topology.parse(topology)
    m = integer("platoon size m", m, low=2)
    A, H, C = vehicle_chain(m, alpha1, alpha2, alpha3, zero=zero, one=one)
    n = 2 * m
    B = [zero] * n
    if topology is Topology.MPF:  # tail CAV: A4 A3 in its block row, input acceleration (B2 at the end)
        A[n - 1][n - 3], A[n - 1][n - 2], A[n - 1][n - 1] = zero, zero, zero
        B[n - 1] = one
    else:  # head CAV keeps the HDV law plus u (B2 at the top)
        B[1] = one
    return A, B, H, C


@dataclass(frozen=True, eq=False)
class PlatoonPlant:
    """Linear mixed-platoon model ``dx/dt = A x + B u + H v~_p``, ``y = C x``.

    Attributes
    ----------
    topology : Topology
    m : int
        Platoon size (one CAV and ``m - 1`` HDVs).
    A, B, H, C : ndarray
        Shapes ``(2m, 2m)``, ``(2m, 1)``, ``(2m, 1)``, ``(1, 2m)``.
    linearization : Linearization
        The HDV linearization the matrices were built from.

    Examples
    --------
    An MSL platoon of three vehicles (the CAV at the head, two OVM HDVs behind it):

    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> from symplatoon.design import LQRDesign
    >>> plant = assemble("MSL", 3, ovm().linearize(15.0))
    >>> plant.topology, plant.m, plant.n_states, plant.A.shape
    (<Topology.MSL: 'MSL'>, 3, 6, (6, 6))
    >>> plant.B.ravel().tolist(), plant.H.ravel().tolist()
    ([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [1.0, 0.9, 0.0, 0.0, 0.0, 0.0])
    >>> K = LQRDesign()(plant)
    >>> bool(np.all(np.linalg.eigvals(plant.closed_loop(K)).real < 0))  # A - B K is Hurwitz
    True
    """

    topology: Topology
    m: int
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    H: NDArray[np.float64]
    C: NDArray[np.float64]
    linearization: Linearization

    @property
    def n_states(self) -> int:
        """Number of states, ``2 m``."""
        return 2 * self.m

    def closed_loop(self, K: NDArray[np.float64]) -> NDArray[np.float64]:
        """``A - B K`` for the gain ``K`` of shape (1, 2m) (``u = -K x``)."""
        K = np.asarray(K, dtype=float).reshape(1, -1)
        if K.shape[1] != self.n_states:
            raise ParameterError(f"gain K must have shape (1, {self.n_states}); got {K.shape}")
        return self.A - self.B @ K

    def to_control(self, K: NDArray[np.float64] | None = None) -> control.StateSpace:
        """python-control ``StateSpace`` with inputs ``[u, v_p]`` (open loop) or ``v_p`` (``K`` given).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> plant = assemble("MPF", 3, ovm().linearize(15.0))
        >>> plant.to_control().ninputs
        2
        """
        import control

        if K is None:
            return control.ss(self.A, np.hstack([self.B, self.H]), self.C, np.zeros((1, 2)),
                              inputs=["u", "v_p"], outputs=["v_tail"])
        return control.ss(self.closed_loop(K), self.H, self.C, np.zeros((1, 1)),
                          inputs=["v_p"], outputs=["v_tail"])


def assemble(topology: Topology | str, m: int, linearization: Linearization) -> PlatoonPlant:
    """Build the numeric A, B, H, C of eq. 10-14 for a platoon of size ``m >= 2``.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> plant = assemble("MSL", 2, ovm().linearize(15.0))
    >>> plant.B.ravel().tolist(), plant.C.ravel().tolist()
    ([0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    """
    if not isinstance(linearization, Linearization):
        raise ParameterError(f"linearization must be a Linearization; got {type(linearization).__name__}")
    topology = Topology.parse(topology)
    A, B, H, C = block_pattern(topology, m, *linearization.alphas, zero=0.0, one=1.0)
    return PlatoonPlant(topology=topology, m=m, A=np.array(A, dtype=float),
                        B=np.array(B, dtype=float).reshape(-1, 1), H=np.array(H, dtype=float).reshape(-1, 1),
                        C=np.array(C, dtype=float).reshape(1, -1), linearization=linearization)


def assemble_symbolic(topology: Topology | str, m: int) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix, sp.Matrix]:
    """The same matrices with ``alpha1``..``alpha3`` as sympy symbols.

    Examples
    --------
    >>> A, B, H, C = assemble_symbolic("MPF", 2)
    >>> A
    Matrix([
    [      0,       -1, 0,  0],
    [alpha_1, -alpha_2, 0,  0],
    [      0,        1, 0, -1],
    [      0,        0, 0,  0]])
    """
    a1, a2, a3 = sp.symbols("alpha_1 alpha_2 alpha_3", real=True)
    A, B, H, C = block_pattern(topology, m, a1, a2, a3, zero=sp.Integer(0), one=sp.Integer(1))
    return sp.Matrix(A), sp.Matrix(B), sp.Matrix(H), sp.Matrix([C])
