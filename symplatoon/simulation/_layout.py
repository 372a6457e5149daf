"""Flat index tables of a batch of decompositions: who runs which law, and the platoon gains.

The engine keeps, per block of ``B`` realisations of ``N`` vehicles, one state buffer whose
first ``B N`` entries are the gaps ``s`` (row-major ``(B, N)``) and whose next ``B (N + 1)``
entries are the velocities ``v`` (``(B, N + 1)``, head in column 0). A platoon CAV's control
``u = -K x`` with ``x = [s - s*, v - v*]`` of its members (front to back) is then

    u_c = sum_{e in c} w_e * buffer[col_e] + offset_c      (w = -K, offset = K [s*, v*])

evaluated for all platoons at once with one gather and one ``bincount``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..traffic import Decomposition, Role

__all__ = ["BatchLayout", "build_layout"]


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
    additive: bool  #: MSL: the control adds to the HDV law; MPF: it replaces it

    @property
    def n_platoons(self) -> int:
        """Platoon CAVs in the block."""
        return int(self.platoon_gap.size)


def build_layout(decompositions: Sequence[Decomposition], gains: NDArray[np.float64], s_hdv: float,
                 s_cav: float, v_eq: float) -> BatchLayout:
    """Tables for ``decompositions`` (same N, strategy and M); ``gains[m, :2m]`` is ``K`` of size ``m``."""
    rows = len(decompositions)
    n = decompositions[0].n_vehicles
    roles = np.stack([d.roles for d in decompositions])
    s_eq = np.where(roles == Role.CAV, s_cav, s_hdv)
    cacc = np.flatnonzero(roles == Role.CAV)
    base = np.arange(rows) * n
    first = np.concatenate([d.platoon_first + b for d, b in zip(decompositions, base)]).astype(np.intp) - 1
    cav = np.concatenate([d.platoon_cav + b for d, b in zip(decompositions, base)]).astype(np.intp) - 1
    size = np.concatenate([d.platoon_size for d in decompositions]).astype(np.intp)
    member_platoon = np.repeat(np.arange(size.size), size)
    position = np.arange(member_platoon.size) - np.repeat(np.cumsum(size) - size, size)
    member_gap = first[member_platoon] + position  # index into the (B, N) arrays
    member_velocity = rows * n + member_gap + member_gap // n + 1  # index into the buffer's v part
    k_gap = gains[size[member_platoon], 2 * position]
    k_velocity = gains[size[member_platoon], 2 * position + 1]
    offset = (np.bincount(member_platoon, weights=k_gap * s_eq.ravel()[member_gap], minlength=size.size)
              + np.bincount(member_platoon, weights=k_velocity * v_eq, minlength=size.size))
    additive = bool(decompositions[0].strategy.value == "MSL")
    return BatchLayout(
        n_rows=rows, n_vehicles=n, s_eq=s_eq, cacc_gap=cacc, cacc_velocity=cacc + cacc // n + 1,
        platoon_gap=cav, platoon_rows=np.concatenate([member_platoon, member_platoon]),
        platoon_cols=np.concatenate([member_gap, member_velocity]),
        platoon_weights=-np.concatenate([k_gap, k_velocity]), platoon_offset=offset, additive=additive)
