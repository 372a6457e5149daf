"""Constraint rows on a growing frequency grid, compiled piece by piece.

The spacing and effort rows of :class:`~symplatoon.optimal.nlp.CriterionProblem` are one column per group (a vehicle
of a platoon in a scenario) over the spacing grid, stacked group after group. The search grows that grid one
frequency at a time (a missed peak joins it); compiling the rows and their Jacobian anew each time is most of the cost
of a grown problem. Here a problem keeps its rows as :class:`RowPiece` s, one per set of frequencies, and a grown
problem compiles the new frequency's rows alone (:func:`grown_pieces`: the newer pieces merge pairwise, so they stay
few); :func:`assemble_rows` puts the pieces' values and Jacobians back in the grid's order (each group's frequencies
sorted), the order a fresh build has.

Each piece's Jacobian is CasADi's forward mode (``allow_reverse`` off): a row's forward-mode derivative is the same
number whatever else is differentiated with it, so the assembled Jacobian equals the fresh build's, whose block is
taller than the decision vector is long (forward mode too), to the bit. A short piece in CasADi's default mode would
be differentiated in reverse mode, which sums in another order.

Examples
--------
>>> import casadi, numpy as np
>>> x, z = casadi.SX.sym("x", 2), casadi.SX.sym("z", 3)
>>> def rows(x, omega):  # two groups, one row per frequency each
...     return [casadi.DM(omega) * x[0] ** 2, casadi.DM(omega) * x[1]]
>>> whole = row_piece(np.array([1.0, 2.0, 3.0]), lambda w: rows(x, w), x, z)
>>> first = row_piece(np.array([1.0, 3.0]), lambda w: rows(x, w), x, z)
>>> grown = (first, row_piece(np.array([2.0]), lambda w: rows(x, w), x, z))
>>> values, jacobian = assemble_rows(grown, np.array([1.0, 2.0, 3.0]), 2, 3)
>>> point = [0.5, -2.0, 0.0]
>>> bool(np.array_equal(values(point[:2]), whole.values(point[:2])))
True
>>> np.asarray(jacobian(point)).tolist() == np.asarray(whole.jacobian(point)).tolist()
True
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["RowPiece", "assemble_rows", "grown_pieces", "new_frequencies", "row_piece"]


@dataclasses.dataclass(frozen=True)
class RowPiece:
    """The rows of a set of frequencies: ``groups`` columns of ``omega.size`` rows each, stacked, as functions of the
    decision vector ``x`` (``values``) and their Jacobian with respect to ``z = (x, t)`` (``jacobian``)."""

    omega: NDArray[np.float64]
    groups: int
    values: Any
    jacobian: Any

    @property
    def size(self) -> int:
        """Rows of the piece."""
        return self.groups * self.omega.size


def row_piece(omega: NDArray[np.float64], columns: Callable[[NDArray[np.float64]], Sequence[Any]], x: Any,
              z: Any) -> RowPiece:
    """The :class:`RowPiece` of ``columns(omega)`` (one CasADi column per group, ``omega.size`` rows each, in the
    SX symbols ``x``; ``z`` is ``x`` and the epigraph variable), its Jacobian in forward mode."""
    import casadi

    parts = list(columns(omega))
    block = casadi.vertcat(*parts) if parts else casadi.SX(0, 1)
    return RowPiece(omega=np.asarray(omega, dtype=float), groups=len(parts),
                    values=casadi.Function("rows", [x], [block]),
                    jacobian=casadi.Function("rows_jacobian", [z], [casadi.jacobian(block, z, {"allow_reverse": False})]))


def new_frequencies(before: NDArray[np.float64], after: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The frequencies of ``after`` that ``before`` lacks (sorted, with multiplicity), or None when ``after`` drops
    one of ``before``'s."""
    missing = Counter(after.tolist())
    missing.subtract(before.tolist())
    if any(count < 0 for count in missing.values()):
        return None
    return np.sort(np.asarray(list(missing.elements()), dtype=float))


def grown_pieces(pieces: Sequence[RowPiece], added: NDArray[np.float64],
                 build: Callable[[NDArray[np.float64]], RowPiece]) -> tuple[RowPiece, ...]:
    """``pieces`` and the piece ``build(added)``; the pieces after the first merge pairwise while the newer is at
    least as long as the one before (one piece compiled of both): a grid grown by k frequencies keeps about
    log2(k) + 1 pieces and compiles each frequency about log2(k) times.

    Examples
    --------
    >>> build = lambda omega: RowPiece(omega, 0, None, None)
    >>> pieces = (build(np.array([0.0, 1.0, 2.0])),)
    >>> for w in (0.5, 1.5, 2.5, 3.5):
    ...     pieces = grown_pieces(pieces, np.array([w]), build)
    ...     print([p.omega.tolist() for p in pieces])
    [[0.0, 1.0, 2.0], [0.5]]
    [[0.0, 1.0, 2.0], [0.5, 1.5]]
    [[0.0, 1.0, 2.0], [0.5, 1.5], [2.5]]
    [[0.0, 1.0, 2.0], [0.5, 1.5, 2.5, 3.5]]
    """
    out = [*pieces, build(added)]
    while len(out) > 2 and out[-1].omega.size >= out[-2].omega.size:
        newer, older = out.pop(), out.pop()
        out.append(build(np.sort(np.concatenate([older.omega, newer.omega]))))
    return tuple(out)


def _order(pieces: Sequence[RowPiece], omega: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices into the pieces' stacked rows that put them group after group, each group's frequencies as
    ``omega`` sorts them."""
    frequencies = np.concatenate([p.omega for p in pieces])
    where = [(k, j) for k, p in enumerate(pieces) for j in range(p.omega.size)]
    offsets = np.cumsum([0] + [p.size for p in pieces])
    sorted_index = np.argsort(frequencies, kind="stable")
    if not np.array_equal(frequencies[sorted_index], omega):
        raise ValueError("the pieces' frequencies are not the grid's")  # an internal invariant
    groups = pieces[0].groups
    return np.array([offsets[k] + g * pieces[k].omega.size + j for g in range(groups)
                     for k, j in (where[i] for i in sorted_index)], dtype=np.intp)


def assemble_rows(pieces: Sequence[RowPiece], omega: NDArray[np.float64], n_x: int, n_z: int) -> tuple[Any, Any]:
    """CasADi functions ``x -> rows`` and ``z -> d rows / dz`` of the whole grid ``omega`` from its ``pieces``
    (each with the same groups), in the order a single piece of ``omega`` has; one piece is returned as it is."""
    import casadi

    if len(pieces) == 1:
        return pieces[0].values, pieces[0].jacobian
    order = _order(pieces, omega).tolist()
    x, z = casadi.MX.sym("x", n_x), casadi.MX.sym("z", n_z)
    values = casadi.vertcat(*[p.values(x) for p in pieces])[order, :]
    jacobian = casadi.vertcat(*[p.jacobian(z) for p in pieces])[order, :]
    return casadi.Function("rows", [x], [values]), casadi.Function("rows_jacobian", [z], [jacobian])
