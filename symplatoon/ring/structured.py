"""Structured H2 designs of the ring: each CAV feeds back only the vehicles within its communication range.

A communication range ``r`` lets the CAV at position ``c`` use the states of the vehicles at ring
distance at most ``r`` from it, ahead and behind (``r >= N // 2``: every vehicle). The gain is
restricted to that pattern (:func:`communication_pattern`) by mixed-traffic's convex formulation
(soc-ucsd/mixed-traffic, ``Python Implementations/structured_optimal_control``: ``optsi.py``,
``pattern_invariance.py``; Wang, Zheng et al., IEEE T-ITS 2021, Section IV), which rests on
*sparsity invariance* (Furieri, Zheng, Papachristodoulou and Kamgarpour, "On separable quadratic
Lyapunov functions for convex design of distributed controllers", ECC 2019): the H2 program of
:mod:`symplatoon.ring.h2` with ``Z`` zero outside the gain's pattern ``S`` and ``X`` zero outside
a pattern ``R`` with ``S R <= S``. Then ``K = Z X^-1`` lies in ``S``.

**The pattern of X.** The largest symmetric ``R`` with ``S R <= S`` (their "maximally
sparsity-wise invariant" subspace) has ``R_jk = 1`` exactly when columns ``j`` and ``k`` of ``S``
are equal: ``X`` is block diagonal over the groups of states that the same CAVs see, and ``X^-1``
keeps those blocks, so ``K = Z X^-1`` is computed block by block and is exactly zero outside ``S``.
**The conserved direction.** ``d' L d = 0`` for the Lyapunov block ``L`` at every point
(:mod:`symplatoon.ring.h2`), so ``L <= 0`` means ``L d = 0`` and ``V' L V <= 0`` for an
orthonormal basis ``V`` of ``d``'s complement. The program states it so: the same feasible set as
``L <= 0``, without the direction where ``L`` is structurally singular. With a block-diagonal
``X`` that direction stalls both SCS and Clarabel ("inaccurate" for most ranges); without the
structure (a range covering the ring) both forms give the same optimum.

**Conservatism.** Sparsity invariance is only sufficient: it restricts the Lyapunov function, not
only the gain. Some ranges have no block-diagonal certificate at all (the program is infeasible:
an :class:`~symplatoon.errors.AnalysisError`), the SDP's value can lie far above the gain's true
objective, and the objective need not fall as the range grows. The true objective of the gain is
recomputed by the Lyapunov equation of the reduced ring (:func:`~symplatoon.ring.h2.ring_objective`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .._validation import integer, real
from .h2 import RingDesign, RingWeights, _plant, _verified, _weights, solve_sdp
from .plant import RingPlant

__all__ = ["StructuredRingDesign", "communication_pattern", "invariant_blocks", "structured_ring_h2"]


@dataclass(frozen=True, eq=False)
class StructuredRingDesign:
    """A structured H2 design (:func:`structured_ring_h2`).

    Attributes
    ----------
    design : RingDesign
        The gain and its numbers (``method == "structured"``; ``sdp_objective`` is the program's
        optimum, an upper bound of ``objective``).
    communication_range : int
    pattern : ndarray of bool (n_cav, 2N)
        Where the gain may be nonzero.
    blocks : tuple of tuple of int
        The diagonal blocks of ``X`` (state indices; :func:`invariant_blocks`).

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant
    >>> own = structured_ring_h2(plant, 0)               # each CAV sees its own gap and velocity
    >>> bool((own.K[~own.pattern] == 0).all()), own.pattern.sum(axis=1).tolist(), len(own.blocks)
    (True, [2, 2], 3)
    """

    design: RingDesign
    communication_range: int
    pattern: NDArray[np.bool_]
    blocks: tuple[tuple[int, ...], ...]

    @property
    def K(self) -> NDArray[np.float64]:
        """The gain, ``u = -K x``, zero outside :attr:`pattern`."""
        return self.design.K

    @property
    def objective(self) -> float:
        """The closed loop's squared H2 norm (reduced-ring Lyapunov equation)."""
        return self.design.objective


def communication_pattern(plant: RingPlant, communication_range: int) -> NDArray[np.bool_]:
    """Which states each CAV may feed back: the vehicles within ``communication_range`` of it, both ways.

    Parameters
    ----------
    plant : RingPlant
    communication_range : int
        ``r >= 0`` vehicles (ring distance ``min(|i - c|, N - |i - c|) <= r``).

    Returns
    -------
    ndarray of bool (n_cav, 2N)
        Row ``j`` for the CAV at ``plant.cav_positions[j]``; a vehicle's gap and velocity together.

    Examples
    --------
    >>> from symplatoon.ring.plant import RingRoad
    >>> pattern = communication_pattern(RingRoad(6, (0,), s_eq=17.0).plant, 1)
    >>> pattern[0, ::2].astype(int).tolist()      # vehicles 5, 0, 1
    [1, 1, 0, 0, 0, 1]
    """
    plant = _plant(plant)
    r = integer("communication_range", communication_range, low=0)
    n = plant.n_vehicles
    vehicles = np.arange(n)
    rows = []
    for c in plant.cav_positions:
        gap = np.abs(vehicles - c)
        rows.append(np.repeat(np.minimum(gap, n - gap) <= r, 2))
    return np.array(rows, dtype=bool)


def invariant_blocks(pattern: NDArray[np.bool_]) -> tuple[tuple[int, ...], ...]:
    """The diagonal blocks of the largest symmetric ``R`` with ``S R <= S``: the groups of equal columns of ``S``.

    ``(S R)_ik = OR_j S_ij R_jk <= S_ik`` asks ``R_jk = 0`` whenever some row sees ``j`` and not
    ``k``; symmetric, ``R_jk = 1`` exactly when columns ``j`` and ``k`` agree. Equal columns are an
    equivalence, so ``R`` is block diagonal (up to a permutation) and closed under products and
    inverses.

    Examples
    --------
    >>> import numpy as np
    >>> invariant_blocks(np.array([[1, 1, 0, 0], [0, 1, 1, 0]], dtype=bool))
    ((0,), (1,), (2,), (3,))
    >>> invariant_blocks(np.array([[1, 1, 0, 0]], dtype=bool))
    ((0, 1), (2, 3))
    """
    columns: dict[bytes, list[int]] = {}
    for k, column in enumerate(np.asarray(pattern, dtype=bool).T):
        columns.setdefault(column.tobytes(), []).append(k)
    return tuple(tuple(group) for group in sorted(columns.values()))


def structured_ring_h2(plant: RingPlant, communication_range: int, weights: RingWeights = RingWeights(), *,
                       epsilon: float = 1e-5, solver: str | None = None) -> StructuredRingDesign:
    """The H2 design restricted to a communication range, by sparsity invariance (module notes).

    Parameters
    ----------
    plant : RingPlant
        With at least one CAV.
    communication_range : int
        ``r >= 0`` (:func:`communication_pattern`).
    weights : RingWeights
    epsilon : float
        ``X >= eps I`` (0 < eps < 0.01).
    solver : str, optional
        cvxpy solver; default SCS, then Clarabel.

    Returns
    -------
    StructuredRingDesign

    Raises
    ------
    ParameterError
        Bad input.
    AnalysisError
        The program is infeasible or not solved to a verified certificate.

    Examples
    --------
    A range covering the ring gives back the unstructured optimum:

    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.h2 import ring_h2
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant
    >>> full, local = structured_ring_h2(plant, 4), structured_ring_h2(plant, 3)
    >>> bool(abs(full.objective / ring_h2(plant).objective - 1) < 1e-8), local.objective > full.objective
    (True, True)
    >>> structured_ring_h2(plant, 1, solver="clarabel")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.AnalysisError: the structured H2 SDP of the ring (communication range 1) has no solution: ...
    """
    import cvxpy as cp

    plant = _plant(plant)
    weights = _weights(weights)
    epsilon = real("epsilon", epsilon, low=0.0, high=1e-2, low_open=True, high_open=True)
    pattern = communication_pattern(plant, communication_range)
    blocks = invariant_blocks(pattern)
    A, B, B1 = plant.A, plant.B, plant.B1
    n, m = A.shape[0], B.shape[1]
    Q, R = weights.state_weight(plant.n_vehicles), weights.input_weight(m)

    pieces = []
    for block in blocks:  # X = sum_g P_g X_g P_g'
        X_g = cp.Variable((len(block), len(block)), symmetric=True)
        P_g = np.eye(n)[:, block]
        pieces.append((block, X_g, P_g))
    X = sum(P_g @ X_g @ P_g.T for _, X_g, P_g in pieces)
    rows, cols = np.nonzero(pattern)
    z = cp.Variable(rows.size)
    select = np.zeros((m * n, rows.size))
    select[rows * n + cols, np.arange(rows.size)] = 1.0
    Z = cp.reshape(select @ z, (m, n), order="C")
    Y = cp.Variable((m, m), symmetric=True)
    AX = A @ X - B @ Z
    d = plant.conserved_direction()
    V = scipy.linalg.null_space(d[None, :])
    problem = cp.Problem(cp.Minimize(cp.trace(Q @ X) + cp.trace(R @ Y)), [
        AX @ d == 0,  # L d = 0 (module notes)
        V.T @ (AX + AX.T + B1 @ B1.T) @ V << 0,
        X >> epsilon * np.eye(n),
        cp.bmat([[Y, Z], [Z.T, X]]) >> 0,
    ])

    def verify(info: object) -> RingDesign:
        Xv = np.zeros((n, n))
        for block, X_g, _ in pieces:
            Xv[np.ix_(block, block)] = (X_g.value + X_g.value.T) / 2
        Zv = np.zeros((m, n))
        Zv[rows, cols] = z.value
        K = np.zeros((m, n))
        for block, _, _ in pieces:  # X^-1 keeps the blocks: K = Z X^-1 block by block
            K[:, block] = np.linalg.solve(Xv[np.ix_(block, block)], Zv[:, block].T).T
        Yv = (Y.value + Y.value.T) / 2
        return _verified(plant, weights, epsilon, Xv, Zv, Yv, float(problem.value), "structured",
                         info.solver, K=K)

    r = int(communication_range)
    design = solve_sdp(problem, verify, solver, f"structured H2 SDP of the ring (communication range {r})",
                       hint=" (sparsity invariance found no block-diagonal Lyapunov certificate for this range; "
                            "it is only sufficient: try another range)")
    return StructuredRingDesign(design=design, communication_range=r, pattern=pattern,
                                blocks=blocks)
