"""The sweeps behind :class:`~symplatoon.linear.chain.ChainBatch`: the blocks ahead of and behind the full row.

A batch's systems are sorted per phase so that the ones still active at a step lead (the
block-by-block sweeps, :func:`ahead_blocks` and :func:`behind_blocks`), or, for a **uniform**
phase (every block alike and coupled through the previous velocity only, :func:`uniform_phase`),
the phase's sums are one matrix product with the powers of the shared block's transfer
function (:func:`uniform_ahead`, :func:`uniform_behind`). An :data:`Entry` is a real ``(rows, 1)``
coefficient without delays, a complex ``(rows, F)`` array with them, or None for 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Union

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from .chain import ChainBatch

#: Relative size of a 2x2 determinant below which its solve is redone densely (:mod:`symplatoon.linear.chain`).
CANCELLATION = 1e-6

#: An entry over (systems, frequencies): a real (B, 1) array when frequency-independent, complex (B, F)
#: otherwise, None when 0.
Entry = Union[NDArray[np.float64], NDArray[np.complex128], None]


def column(values: NDArray[np.float64]) -> Entry:
    """``values`` as a (rows, 1) factor, None when all zero."""
    return values[:, None] if values.any() else None


class Phase:
    """Per-step coefficient arrays ``(K, B, steps, ...)`` of one phase, the systems sorted so the active ones lead."""

    def __init__(self, name: str, count: NDArray[np.int64], arrays: dict[str, NDArray[np.float64]]) -> None:
        self.name = name  # "ahead" or "behind"
        self.count = count  # active systems per step
        self.arrays = arrays
        self._present: dict[str, NDArray[np.bool_]] | None = None

    @property
    def present(self) -> dict[str, NDArray[np.bool_]]:
        """Which entries are nonzero among the active systems (the first ``count[t]``) of each step ``t``:
        ``(steps, ...)`` per array; built on first use (the block-by-block sweeps only)."""
        if self._present is None:
            count, present = self.count, {}
            for name, a in self.arrays.items():
                seen = np.logical_or.accumulate(np.any(a != 0.0, axis=0), axis=0)  # (B, steps, ...): among the first b
                present[name] = seen[count - 1, np.arange(count.size)] if count.size else seen[0, :0]
            self._present = present
        return self._present



def uniform_phase(phase: Phase, C: NDArray[np.float64], order: NDArray[np.int64],
             first_driven_by_H: bool) -> dict | None:
    """The shared block of a phase whose blocks are all alike, coupled through the previous velocity only, else None.

    Then every block ``j`` of the phase is ``x_j = u g^j`` times the phase's input (``v_p`` ahead of
    the full row's block, ``v_c`` behind it), with ``u = (sI - D)^-1 l``, ``l`` the velocity
    column of the sub-diagonal block and ``g = u_v``. Ahead (``first_driven_by_H``), the first
    block is driven by ``H = l`` (the head follows the vehicle ahead of the chain like every
    other) and no other block has an input; behind, no block has one.
    Returns ``D`` ``(K, 2, 2)``, ``l`` ``(K, 2)``, the number of blocks ``J`` and, in the
    original order of the systems, the full row's and C's entries ``(K, B, J, 2)`` and ``(B, J, 2)``.
    """
    K, B, J = phase.arrays["diagonal"].shape[:3]
    if J == 0:
        return None
    active = np.arange(B)[:, None] < phase.count[None, :]  # (B, J)
    D = phase.arrays["diagonal"][:, active]  # (K, N, 2, 2)
    lower = phase.arrays["lower"]
    H = phase.arrays["H"]
    if first_driven_by_H:
        l = H[:, 0, 0]  # (K, 2): the first system's input on its first block
        ok = np.all(H[:, active[:, 0], 0] == l[:, None]) and not np.any(H[:, active & (np.arange(J) > 0)])
        couplings = lower[:, active & (np.arange(J) > 0)]
    else:
        l = lower[:, 0, 0, :, 1]
        ok = not np.any(H[:, active])
        couplings = lower[:, active]
    ok = ok and np.all(D == D[:, :1]) and not np.any(couplings[..., 0]) and np.all(couplings[..., 1] == l[:, None])
    if not ok:
        return None
    dense = np.zeros((K, B, J, 2))
    dense[:, order] = phase.arrays["dense"]
    C_original = np.zeros((B, J, 2))
    C_original[order] = C
    # one matrix per delay: the rows [k_s; k_v] (and [c_s; c_v] for the first), the blocks that are nonzero
    products = []
    C_parts: list[tuple[int, int]] = []
    for k in range(K):
        rows, parts = [], []
        for a in (0, 1):
            if dense[k, :, :, a].any():
                parts.append((a, len(rows)))
                rows.append(dense[k, :, :, a])
        if k == 0:
            for a in (0, 1):
                if C_original[:, :, a].any():
                    C_parts.append((a, len(rows)))
                    rows.append(C_original[:, :, a])
        if rows:
            products.append((np.ascontiguousarray(np.concatenate(rows)), parts))
        else:
            products.append((np.zeros((0, J)), parts))
    count = np.zeros(B, dtype=np.int64)
    count[order] = active.sum(axis=1)  # blocks of the phase per system, in the original order
    D0 = D[:, 0]
    return {"D": [[D0[:, None, a, b] if D0[:, a, b].any() else None for b in (0, 1)] for a in (0, 1)],
            "l": [l[:, None, a] if l[:, a].any() else None for a in (0, 1)], "J": J, "B": B,
            "products": products, "C_parts": C_parts, "systems": np.flatnonzero(count > 0),
            "last": np.maximum(count - 1, 0), "with": (count > 0)[:, None], "without": count == 0,
            "some_without": bool(np.any(count == 0))}


def entries(batch: ChainBatch, phase: Phase, t: int, phases: NDArray[np.complex128] | None) -> dict[str, list]:
    """Step ``t``'s entries of ``phase``: nested lists ``[u][v]`` (or ``[u]``) of Entry, None where zero."""
    if phases is None and (phase.name, t) in batch.static_entries:
        return batch.static_entries[phase.name, t]
    count = phase.count[t]
    out: dict[str, list] = {}
    for name, array in phase.arrays.items():
        present = phase.present[name][t]
        X = array[:, :count, t]
        if X.ndim == 4:
            out[name] = [[entry(X[:, :, u, v], phases) if present[u, v] else None for v in (0, 1)] for u in (0, 1)]
        else:
            out[name] = [entry(X[:, :, u], phases) if present[u] else None for u in (0, 1)]
    if phases is None:
        batch.static_entries[phase.name, t] = out
    return out


def ahead_blocks(batch: ChainBatch, s: NDArray[np.complex128], phases: NDArray[np.complex128] | None,
           bad: NDArray[np.bool_]) -> tuple[list[Entry], Entry, Entry]:
    """Phase 1, block by block: ``x_{c-1}`` (two components), the full row's and C's sums over the blocks ahead."""
    B, F = bad.shape
    ahead = batch.ahead
    x: list[Entry] = [None, None]
    x_last = _Rows(B, F)  # each system's last block ahead, x_{c-1}
    w, y = _Rows(B, F), _Rows(B, F)  # the full row's dot product with the blocks ahead; C's
    for t, count in enumerate(ahead.count):
        e = entries(batch, ahead, t, phases)
        if t:
            x = [None if v is None else v[:count] for v in x]
        L = e["lower"]
        rhs = [add(e["H"][u], add(mul(L[u][0], x[0]), mul(L[u][1], x[1]))) for u in (0, 1)]
        x = solve(s, e["diagonal"], rhs, bad, batch.ahead_order[:count])
        k = e["dense"]
        w.add(count, add(mul(k[0], x[0]), mul(k[1], x[1])))
        c = batch.C_columns["ahead"][t]
        y.add(count, add(mul(c[0], x[0]), mul(c[1], x[1])))
        done = ahead.count[t + 1] if t + 1 < ahead.count.size else 0
        for v in (0, 1):
            if x[v] is not None:
                x_last.set(v, slice(done, count), x[v][done:count])
    order = batch.ahead_order
    return [x_last.get(0, order), x_last.get(1, order)], w.get(0, order), y.get(0, order)

def behind_blocks(batch: ChainBatch, s: NDArray[np.complex128], phases: NDArray[np.complex128] | None,
            bad: NDArray[np.bool_]) -> tuple[list[Entry], list[Entry], Entry, Entry]:
    """Phase 2, block by block: the blocks behind as responses to ``x_c`` (``G``) and to ``H`` (``p``), summed
    by the full row (``k G``, ``k p``) and by C (``c G``, ``c p``)."""
    B, F = bad.shape
    behind = batch.behind
    G: list[list[Entry]] = [[None, None], [None, None]]  # G[v][u]: component u of the response to x_c[v]
    p: list[Entry] = [None, None]
    kG, cG = [_Rows(B, F), _Rows(B, F)], [_Rows(B, F), _Rows(B, F)]
    kp, cp = _Rows(B, F), _Rows(B, F)
    for t, count in enumerate(behind.count):
        e = entries(batch, behind, t, phases)
        L = e["lower"]
        for v in (0, 1):
            if t == 0:
                drive = [L[0][v], L[1][v]]
            elif G[v][0] is None and G[v][1] is None:
                continue
            else:
                g = [None if a is None else a[:count] for a in G[v]]
                drive = [add(mul(L[u][0], g[0]), mul(L[u][1], g[1])) for u in (0, 1)]
            G[v] = [None, None] if drive[0] is None and drive[1] is None else solve(
                s, e["diagonal"], drive, bad, batch.behind_order[:count])
        if t and (p[0] is not None or p[1] is not None):
            p = [None if a is None else a[:count] for a in p]
        forcing = [add(e["H"][u], add(mul(L[u][0], p[0]), mul(L[u][1], p[1]))) for u in (0, 1)]
        p = [None, None] if forcing[0] is None and forcing[1] is None else solve(
            s, e["diagonal"], forcing, bad, batch.behind_order[:count])
        k, c = e["dense"], batch.C_columns["behind"][t]
        for v in (0, 1):
            kG[v].add(count, add(mul(k[0], G[v][0]), mul(k[1], G[v][1])))
            cG[v].add(count, add(mul(c[0], G[v][0]), mul(c[1], G[v][1])))
        kp.add(count, add(mul(k[0], p[0]), mul(k[1], p[1])))
        cp.add(count, add(mul(c[0], p[0]), mul(c[1], p[1])))
    order = batch.behind_order
    return ([kG[0].get(0, order), kG[1].get(0, order)], [cG[0].get(0, order), cG[1].get(0, order)],
            kp.get(0, order), cp.get(0, order))

# -- uniform chains: x_j = u g^j, the sums over the blocks one matrix product ---------------------
def shared_powers(s: NDArray[np.complex128], phases: NDArray[np.complex128] | None, uniform: dict,
            bad: NDArray[np.bool_]) -> tuple[list[Entry], NDArray[np.complex128]]:
    """``u = (sI - D)^-1 l`` of the shared block and the powers ``g^t``, ``t < J``, of ``g = u_v``: ``(J, F)``."""
    D = [[None if X is None else entry(X, phases) for X in row] for row in uniform["D"]]
    drive = [None if X is None else entry(X, phases) for X in uniform["l"]]
    u = solve(s, D, drive, bad, uniform["systems"])
    J = uniform["J"]
    powers = np.empty((J, s.size), dtype=complex)
    powers[0] = 1.0
    if J > 1:
        if u[1] is None:
            powers[1:] = 0.0
        else:
            powers[1:] = np.cumprod(np.broadcast_to(u[1], (J - 1, s.size)), axis=0)
    return u, powers

def sums(u: list[Entry], powers: NDArray[np.complex128], uniform: dict,
          phases: NDArray[np.complex128] | None) -> tuple[Entry, Entry]:
    """The full row's ``sum_k e^{-s tau_k} sum_t (k_t u) g^t`` and C's ``sum_t (c_t u) g^t``, one product per delay."""
    B = uniform["B"]
    full: Entry = None
    output: Entry = None
    for k, (matrix, parts) in enumerate(uniform["products"]):
        # rows: [k_s; k_v] of delay k (and [c_s; c_v] with k = 0); the real matrix on the interleaved
        # real and imaginary parts of the powers: two real products, 5 times faster than numpy's mixed one
        values = (matrix @ powers.view(np.float64).reshape(powers.shape[0], -1)).view(np.complex128)
        term: Entry = None
        for a, index in parts:  # a: the component of u, index: the block of rows
            if u[a] is not None:
                term = add(term, u[a] * values[index * B:(index + 1) * B])
        if term is not None and phases is not None:
            term = term * phases[k]
        full = add(full, term)
        if k == 0 and uniform["C_parts"]:
            for a, index in uniform["C_parts"]:
                if u[a] is not None:
                    output = add(output, u[a] * values[index * B:(index + 1) * B])
    return full, output

def uniform_ahead(batch: ChainBatch, s: NDArray[np.complex128], phases: NDArray[np.complex128] | None,
                   bad: NDArray[np.bool_]) -> tuple[list[Entry], Entry, Entry]:
    """Phase 1 of a uniform chain: ``x_i = u g^i`` (the head driven like a follower)."""
    uniform = batch.uniform["ahead"]
    u, powers = shared_powers(s, phases, uniform, bad)
    w, y = sums(u, powers, uniform, phases)
    last = powers[uniform["last"]]
    if uniform["some_without"]:
        last = last * uniform["with"]
    return [mul(u[0], last), mul(u[1], last)], w, y

def uniform_behind(batch: ChainBatch, s: NDArray[np.complex128], phases: NDArray[np.complex128] | None,
                    bad: NDArray[np.bool_]) -> tuple[list[Entry], list[Entry], Entry, Entry]:
    """Phase 2 of a uniform chain: ``x_{c+1+t} = u g^t v_c`` (no response to ``s_c``, no input behind)."""
    uniform = batch.uniform["behind"]
    u, powers = shared_powers(s, phases, uniform, bad)
    kG, cG = sums(u, powers, uniform, phases)
    return [None, kG], [None, cG], None, None



def entry(X: NDArray[np.float64], phases: NDArray[np.complex128] | None) -> Entry:
    """``sum_k X_k e^{-s tau_k}`` of ``X`` (K, rows): (rows, 1) real without delays, (rows, F) complex with."""
    if phases is None:
        return X[0][:, None]
    total = X[0][:, None] * phases[0]
    for k in range(1, phases.shape[0]):
        total = total + X[k][:, None] * phases[k]
    return total


class _Rows:
    """A (rows, F) complex accumulator over a phase's sorted systems (zeros until written)."""

    def __init__(self, rows: int, size: int) -> None:
        self.shape = (rows, size)
        self.values: list[NDArray[np.complex128] | None] = [None, None]

    def _array(self, slot: int) -> NDArray[np.complex128]:
        if self.values[slot] is None:
            self.values[slot] = np.zeros(self.shape, dtype=complex)
        return self.values[slot]  # type: ignore[return-value]

    def add(self, count: int, term: Entry) -> None:
        """Add ``term`` to the first ``count`` rows."""
        if term is not None:
            self._array(0)[:count] += term

    def set(self, slot: int, rows: slice, values: NDArray[np.complex128]) -> None:
        """Write ``values`` into ``rows`` of slot ``slot`` (the two components of a block)."""
        self._array(slot)[rows] = values

    def get(self, slot: int, order: NDArray[np.int64]) -> NDArray[np.complex128] | None:
        """Slot ``slot`` in the original order of the systems (``order[i]`` is sorted row ``i``'s system), None if 0."""
        if self.values[slot] is None:
            return None
        values = np.zeros(self.shape, dtype=complex)
        values[order] = self.values[slot]
        return values


def add(a: Entry, b: Entry) -> Entry:
    """``a + b``, None standing for 0."""
    if a is None:
        return b
    if b is None:
        return a
    return a + b



def or_zero(a: Entry) -> Entry | float:
    """``a``, or 0 where it is None (for :func:`numpy.where`)."""
    return 0.0 if a is None else a


def mul(a: Entry, b: Entry) -> Entry:
    """``a * b``, None standing for 0."""
    if a is None or b is None:
        return None
    return a * b


def solve(s: NDArray[np.complex128], D: list[list[Entry]], rhs: list[Entry], bad: NDArray[np.bool_],
           systems: NDArray[np.int64], want: tuple[bool, bool] = (True, True)) -> list[Entry]:
    """``(s I - D)^-1 rhs`` of 2x2 blocks by Cramer's rule; flags in ``bad`` (rows ``systems``) cancelling determinants.

    ``want`` says which components are needed (the others are returned as None).
    ``det = d00 d11 - d01 d10`` cancels when ``|det| <= CANCELLATION (|d00 d11| + |d01 d10|)``, which
    (up to terms of order ``CANCELLATION^2``) is ``|det| <= 2 CANCELLATION |d01 d10|``: checked so,
    and only when ``d01 d10`` is present (a triangular block's determinant is a product).
    """
    d00 = s if D[0][0] is None else s - D[0][0]
    d11 = s if D[1][1] is None else s - D[1][1]
    d01 = None if D[0][1] is None else -D[0][1]
    d10 = None if D[1][0] is None else -D[1][0]
    cross = mul(d01, d10)
    det = d00 * d11 if cross is None else d00 * d11 - cross
    if cross is not None:
        cancels = np.abs(det) <= (2.0 * CANCELLATION) * np.abs(cross)
        if cancels.any():
            bad[systems] |= cancels
    r0, r1 = rhs
    x0 = add(mul(d11, r0), None if d01 is None or r1 is None else -(d01 * r1)) if want[0] else None
    x1 = add(mul(d00, r1), None if d10 is None or r0 is None else -(d10 * r0)) if want[1] else None
    if want[0] and want[1]:
        inverse = 1.0 / det
        return [mul(x0, inverse), mul(x1, inverse)]
    return [None if x0 is None else x0 / det, None if x1 is None else x1 / det]


