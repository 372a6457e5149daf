"""Flat index tables of a batch of decompositions: who runs which law, and the platoon gains.

The engine keeps, per block of ``B`` realizations of ``N`` vehicles, one state buffer whose
first ``B N`` entries are the gaps ``s`` (row-major ``(B, N)``) and whose next ``B (N + 1)``
entries are the velocities ``v`` (``(B, N + 1)``, head in column 0). A platoon CAV's control
``u = -K x`` with ``x = [s - s*, v - v*]`` of its members (front to back) is then

    u_c = sum_{e in c} w_e * buffer[col_e] + offset_c      (w = -K, offset = K [s*, v*])

evaluated for all platoons at once with one gather and one ``bincount``.

:func:`row_tables` re-expresses the same tables per realization for the fused numba loop,
which keeps each row's state as ``z = [s_1..s_N, v_0..v_N]`` (the buffer layout of one row).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..traffic.composition import Decomposition, Role

__all__ = ["BatchLayout", "RowTables", "build_layout", "initial_positions", "row_tables"]


@dataclass(frozen=True, eq=False)
class BatchLayout:
    """Index tables of one block (all flat indices refer to the arrays described in the module docs)."""

    n_rows: int
    n_vehicles: int
    s_eq: NDArray[np.float64]  #: (B, N) every vehicle's own equilibrium gap
    cacc_gap: NDArray[np.intp]  #: independent CAVs, indices into the (B, N) gap array
    cacc_velocity: NDArray[np.intp]  #: the same vehicles, indices into the (B, N + 1) velocity array
    platoon_gap: NDArray[np.intp]  #: platoon CAVs, indices into the (B, N) arrays
    platoon_rows: NDArray[np.intp]  #: platoon of every gain entry
    platoon_cols: NDArray[np.intp]  #: state-buffer index of every gain entry
    platoon_weights: NDArray[np.float64]  #: -K entries
    platoon_offset: NDArray[np.float64]  #: K [s*, v*] per platoon
    platoon_own: NDArray[np.bool_]  #: gain entries on the CAV's own two states (delayed by ``actuation``)
    additive: bool  #: the control adds to the HDV law (``cav_law='add'``) instead of replacing it

    @property
    def n_platoons(self) -> int:
        """Platoon CAVs in the block."""
        return int(self.platoon_gap.size)


def build_layout(decompositions: Sequence[Decomposition], gains: NDArray[np.float64], s_hdv: float,
                 s_cav: float, v_eq: float) -> BatchLayout:
    """Tables for ``decompositions`` (same N and topology); ``gains[i, j, :2m]`` is ``K`` of the platoon
    with ``i`` HDVs ahead of its CAV and ``j`` behind (``m = i + j + 1``)."""
    rows = len(decompositions)
    n = decompositions[0].n_vehicles
    roles = np.stack([d.roles for d in decompositions])
    s_eq = np.where(roles == Role.CAV, s_cav, s_hdv)
    cacc = np.flatnonzero(roles == Role.CAV)
    base = np.arange(rows) * n
    first = np.concatenate([d.platoon_first + b for d, b in zip(decompositions, base)]).astype(np.intp) - 1
    cav = np.concatenate([d.platoon_cav + b for d, b in zip(decompositions, base)]).astype(np.intp) - 1
    ahead = np.concatenate([d.platoon_ahead for d in decompositions]).astype(np.intp)
    behind = np.concatenate([d.platoon_behind for d in decompositions]).astype(np.intp)
    size = ahead + behind + 1
    member_platoon = np.repeat(np.arange(size.size), size)
    position = np.arange(member_platoon.size) - np.repeat(np.cumsum(size) - size, size)
    member_gap = first[member_platoon] + position  # index into the (B, N) arrays
    member_velocity = rows * n + member_gap + member_gap // n + 1  # index into the buffer's v part
    shape = (ahead[member_platoon], behind[member_platoon])
    k_gap = gains[shape + (2 * position,)]
    k_velocity = gains[shape + (2 * position + 1,)]
    offset = (np.bincount(member_platoon, weights=k_gap * s_eq.ravel()[member_gap], minlength=size.size)
              + np.bincount(member_platoon, weights=k_velocity * v_eq, minlength=size.size))
    additive = decompositions[0].topology.additive
    own = member_gap == cav[member_platoon]
    return BatchLayout(
        n_rows=rows, n_vehicles=n, s_eq=s_eq, cacc_gap=cacc, cacc_velocity=cacc + cacc // n + 1,
        platoon_gap=cav, platoon_rows=np.concatenate([member_platoon, member_platoon]),
        platoon_cols=np.concatenate([member_gap, member_velocity]),
        platoon_weights=-np.concatenate([k_gap, k_velocity]), platoon_offset=offset,
        platoon_own=np.concatenate([own, own]), additive=additive)


def initial_positions(layout: BatchLayout) -> NDArray[np.float64]:
    """``y_i = x_i + i L`` at t = 0 (head at 0), so ``y_{i-1} - y_i`` is the equilibrium gap."""
    y = np.zeros((layout.n_rows, layout.n_vehicles + 1))
    y[:, 1:] = -np.cumsum(layout.s_eq, axis=1)
    return y


#: Codes of :attr:`RowTables.kind`.
HDV, CACC, PLATOON = 0, 1, 2


@dataclass(frozen=True, eq=False)
class RowTables:
    """The tables of a :class:`BatchLayout` per realization (for the numba backend).

    Platoon ``c``'s control is ``sum_{e = start[c]}^{start[c+1]-1} weight[e] * z[b, index[e]]
    + offset[c]``, its gap entries first then its velocity entries, front to back: the order
    in which ``bincount`` accumulates them, so both backends round alike.
    """

    kind: NDArray[np.int8]  #: (B, N) HDV, CACC or PLATOON
    platoon: NDArray[np.intp]  #: (B, N) platoon of a PLATOON vehicle (-1 otherwise)
    start: NDArray[np.intp]  #: (P + 1,) entry ranges of the platoons
    index: NDArray[np.intp]  #: (E,) index into the row state z
    weight: NDArray[np.float64]  #: (E,) -K entries
    offset: NDArray[np.float64]  #: (P,) K [s*, v*]
    own: NDArray[np.bool_]  #: (E,) entries on the CAV's own states (delayed by ``actuation``)
    y0: NDArray[np.float64]  #: (B, N + 1) initial y_i = x_i + i L


def row_tables(layout: BatchLayout) -> RowTables:
    """Per-row form of ``layout`` (see :class:`RowTables`)."""
    rows, n = layout.n_rows, layout.n_vehicles
    kind = np.full(rows * n, HDV, dtype=np.int8)
    kind[layout.cacc_gap] = CACC
    kind[layout.platoon_gap] = PLATOON
    platoon = np.full(rows * n, -1, dtype=np.intp)
    platoon[layout.platoon_gap] = np.arange(layout.n_platoons)
    order = np.argsort(layout.platoon_rows, kind="stable")
    cols = layout.platoon_cols[order]
    velocity = cols >= rows * n
    gap_row, gap_col = np.divmod(cols, n)
    vel_row, vel_col = np.divmod(cols - rows * n, n + 1)
    index = np.where(velocity, n + vel_col, gap_col)
    if cols.size:
        member_row = np.where(velocity, vel_row, gap_row)
        owner = (layout.platoon_gap // n)[layout.platoon_rows[order]]
        if not np.array_equal(member_row, owner):  # pragma: no cover - a platoon never spans two rows
            raise AssertionError("platoon members must lie in their CAV's realization")
    start = np.concatenate([[0], np.cumsum(np.bincount(layout.platoon_rows, minlength=layout.n_platoons))])
    return RowTables(kind=kind.reshape(rows, n), platoon=platoon.reshape(rows, n), start=start.astype(np.intp),
                     index=index.astype(np.intp), weight=np.array(layout.platoon_weights[order], dtype=float),
                     offset=np.array(layout.platoon_offset, dtype=float), own=np.array(layout.platoon_own[order]), y0=initial_positions(layout))
