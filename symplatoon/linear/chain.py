"""Frequency responses of chains of 2x2 blocks in O(n) per frequency, batched over frequencies and systems.

A SISO system ``C (M(s))^-1 h(s)`` with ``M(s) = s I - sum_k A_k e^{-s tau_k}`` and
``h(s) = sum_k H_k e^{-s tau_k}`` is a **chain** when its states come in pairs (blocks) and
every ``A_k`` is block lower bidiagonal (block ``i`` depends on blocks ``i`` and ``i - 1``)
except for one row ``r``, which may be full. A vehicle string is one: each vehicle ``[s~, v~]``
follows the one ahead, and the state feedback ``u = -K x`` of the one input (a CAV's velocity
row) fills row ``r``. Its response then costs O(n) per frequency instead of the O(n^2) of a
Hessenberg sweep:

- the blocks ahead of row ``r``'s block ``c`` are solved by forward substitution
  (2x2 solves by Cramer's rule, which is accurate for 2x2 systems);
- the blocks behind are solved as a response to ``x_c``, ``x_j = G_j x_c + p_j``;
- block ``c`` then closes the loop: the entries of row ``r`` on the blocks behind (the look-behind
  gains) become the rank-one correction ``(M_rb G) x_c`` of that row (the Sherman-Morrison
  formula as a Schur complement). The row's own and look-ahead entries stay inside the
  triangular solve, so ``M(0)`` of a CAV that replaces its law (its row zero but for its own
  gains) is not singular by construction.

A 2x2 solve whose determinant cancels (``|det| <= CANCELLATION * (|d00 d11| + |d01 d10|)``,
e.g. an undamped block at its own resonance, which the rest of the chain may still damp)
would lose digits there; such (system, frequency) pairs are recomputed by a dense LU solve of
``M(jw)`` (partial pivoting, backward stable). The Hessenberg sweep of
:mod:`symplatoon.linear.state_space` stays the independent check (the tests hold both to 1e-10).
Every system of a batch gets the elementwise operations it gets alone, so batching does not
change a result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from ._chain_phases import (
    CANCELLATION,
    Entry,
    Phase,
    add,
    ahead_blocks,
    behind_blocks,
    column,
    entry,
    mul,
    or_zero,
    solve,
    uniform_ahead,
    uniform_behind,
    uniform_phase,
)

__all__ = ["CANCELLATION", "ChainForm", "ChainBatch", "chain_form"]

#: (system, frequency) pairs per sweep, uniform chains and the block-by-block sweep: small enough for the
#: (systems, frequencies) temporaries to stay in cache (and below the allocator's threshold for fresh pages),
#: large enough to spread the Python overhead of the sweep's steps (measured on MSL(8), MPF(8) and MSL(50));
#: a uniform chunk's complex temporaries stay below 128 KB, glibc's threshold for fresh pages.
_CHUNK = (6144, 16384)



@dataclass(frozen=True, eq=False)
class ChainForm:
    """The nonzero pattern of a chain system (module docs), one array per delay.

    Attributes
    ----------
    delays : tuple of float
        Distinct delays ``tau_k``, increasing (``0.0`` first).
    diagonal, lower : ndarray, shape (K, nb, 2, 2)
        The diagonal blocks ``A_k[i, i]`` and the sub-diagonal blocks ``A_k[i, i - 1]``
        (block 0's is zero) of the ``nb = n / 2`` blocks, row ``r`` excluded (zero there).
    row : int
        The full row ``r`` (``n - 1`` when every row keeps the pattern).
    dense : ndarray, shape (K, n)
        Row ``r`` of every ``A_k``.
    H : ndarray, shape (K, n)
        The input ``H_k``.
    C : ndarray, shape (n,)
        The output.

    Examples
    --------
    >>> A = np.array([[0.0, -1.0, 0.0, 0.0], [0.9, -1.5, 0.0, 0.0], [0.0, 1.0, 0.0, -1.0], [-0.1, -0.2, 0.3, -0.4]])
    >>> form = chain_form([(0.0, A, [1.0, 0.9, 0.0, 0.0])], [0.0, 0.0, 0.0, 1.0])
    >>> form.row, form.blocks, form.dense.tolist()
    (3, 2, [[-0.1, -0.2, 0.3, -0.4]])
    """

    delays: tuple[float, ...]
    diagonal: NDArray[np.float64]
    lower: NDArray[np.float64]
    row: int
    dense: NDArray[np.float64]
    H: NDArray[np.float64]
    C: NDArray[np.float64]

    @property
    def blocks(self) -> int:
        """The number of 2x2 blocks (vehicles), ``nb = n / 2``."""
        return self.C.size // 2

    def matrices(self) -> list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]:
        """The terms ``(tau_k, A_k, H_k)`` rebuilt from the pattern (the form holds every nonzero entry).

        Examples
        --------
        >>> A = np.array([[-1.0, 0.5], [0.0, -2.0]])
        >>> form = chain_form([(0.0, A, [1.0, 0.0])], [0.0, 1.0])
        >>> [(d, a.tolist(), h.ravel().tolist()) for d, a, h in form.matrices()]
        [(0.0, [[-1.0, 0.5], [0.0, -2.0]], [1.0, 0.0])]
        """
        n, nb = self.C.size, self.blocks
        out = []
        for k, delay in enumerate(self.delays):
            A = np.zeros((n, n))
            for i in range(nb):
                A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = self.diagonal[k, i]
                if i:
                    A[2 * i:2 * i + 2, 2 * i - 2:2 * i] = self.lower[k, i]
            A[self.row] = self.dense[k]
            out.append((delay, A, self.H[k].reshape(n, 1)))
        return out


def chain_form(terms: Sequence[tuple[float, ArrayLike, ArrayLike]], C: ArrayLike) -> ChainForm | None:
    """The :class:`ChainForm` of ``C (sI - sum A_k e^{-s tau_k})^-1 sum H_k e^{-s tau_k}``, or None if it is no chain.

    ``terms`` are ``(tau_k, A_k, H_k)`` with distinct delays; a system is a chain when its
    dimension is even and at most one row of the union of the ``A_k``'s nonzero patterns leaves
    the block lower bidiagonal pattern (module docs).

    Examples
    --------
    >>> A = np.array([[0.0, -1.0], [0.9, -1.5]])          # one OVM vehicle
    >>> chain_form([(0.0, A, [1.0, 0.9])], [0.0, 1.0]).row
    1
    >>> chain_form([(0.0, np.ones((4, 4)), np.ones(4))], np.ones(4)) is None  # two full rows above the pattern
    True
    """
    C = np.asarray(C, dtype=float).reshape(-1)
    n = C.size
    pairs = sorted(((float(d), np.asarray(A, dtype=float), np.asarray(H, dtype=float).reshape(-1))
                    for d, A, H in terms), key=lambda t: t[0])
    if n == 0 or n % 2 or any(A.shape != (n, n) or H.size != n for _, A, H in pairs):
        return None
    if len({d for d, _, _ in pairs}) != len(pairs):
        raise ParameterError(f"terms must have distinct delays; got {[d for d, _, _ in pairs]}")
    if not pairs or pairs[0][0] != 0.0:
        pairs.insert(0, (0.0, np.zeros((n, n)), np.zeros(n)))
    A = np.stack([a for _, a, _ in pairs])
    outside = np.any((A != 0.0) & _outside_pattern(n)[None], axis=(0, 2))
    rows = np.flatnonzero(outside)
    if rows.size > 1:
        return None
    row = int(rows[0]) if rows.size else n - 1
    nb = n // 2
    blocks = A.reshape(len(pairs), nb, 2, nb, 2).transpose(0, 1, 3, 2, 4)  # (K, i, j, 2, 2)
    index = np.arange(nb)
    diagonal = blocks[:, index, index].copy()
    lower = np.zeros_like(diagonal)
    lower[:, 1:] = blocks[:, index[1:], index[:-1]]
    dense = A[:, row].copy()
    diagonal[:, row // 2, row % 2] = 0.0
    lower[:, row // 2, row % 2] = 0.0
    return ChainForm(delays=tuple(d for d, _, _ in pairs), diagonal=diagonal, lower=lower, row=row, dense=dense,
                     H=np.stack([h for _, _, h in pairs]), C=C)


@lru_cache(maxsize=64)
def _outside_pattern(n: int) -> NDArray[np.bool_]:
    """The entries of an ``n x n`` matrix outside the block lower bidiagonal pattern (2x2 blocks)."""
    block = np.arange(n) // 2
    offset = block[None, :] - block[:, None]
    return ~((offset == 0) | (offset == -1))


class ChainBatch:
    """Frequency responses of many :class:`ChainForm` systems at once, O(n) per system and frequency.

    The forms may differ in size, in the place of their full row and in their delays. Build
    the batch once and call :meth:`frequency_response` on any frequencies.

    Parameters
    ----------
    forms : sequence of ChainForm

    Examples
    --------
    One OVM vehicle and a CAV-led pair under a state feedback, against the dense solve:

    >>> A1 = np.array([[0.0, -1.0], [0.9, -1.5]])
    >>> A2 = np.array([[0.0, -1.0, 0.0, 0.0], [-0.3, -0.8, 0.1, 0.2], [0.0, 1.0, 0.0, -1.0], [0.0, 0.9, 0.9, -1.5]])
    >>> batch = ChainBatch([chain_form([(0.0, A1, [1.0, 0.9])], [0.0, 1.0]),
    ...                     chain_form([(0.0, A2, [1.0, 0.0, 0.0, 0.0])], [0.0, 0.0, 0.0, 1.0])])
    >>> omega = np.array([0.0, 0.5, 3.0])
    >>> G = batch.frequency_response(omega)
    >>> dense = [np.linalg.solve(1j * w * np.eye(2) - A1, [1.0, 0.9])[1] for w in omega]
    >>> G.shape, bool(np.allclose(G[0], dense, rtol=1e-13, atol=0.0))
    ((2, 3), True)
    """

    def __init__(self, forms: Sequence[ChainForm]) -> None:
        forms = list(forms)
        if not forms or not all(isinstance(f, ChainForm) for f in forms):
            raise ParameterError(f"forms must be a non-empty sequence of ChainForm; got {forms!r}")
        self.forms = forms
        self.delays = tuple(sorted({d for f in forms for d in f.delays}))
        self.static = self.delays == (0.0,)
        B, K = len(forms), len(self.delays)
        where = [[self.delays.index(d) for d in f.delays] for f in forms]
        same = [w == list(range(K)) for w in where]  # the form has the batch's delays, in order

        def spread(b: int, array: NDArray[np.float64]) -> NDArray[np.float64]:
            if same[b]:
                return array
            full = np.zeros((K,) + array.shape[1:])
            full[where[b]] = array
            return full

        cav = np.array([f.row // 2 for f in forms])
        nb = np.array([f.blocks for f in forms])
        # phase 1: the blocks ahead of the full row's block, systems by decreasing count
        self.ahead_order = np.argsort(-cav, kind="stable")
        steps = int(cav.max())
        arrays = {name: np.zeros((K, B, steps) + shape) for name, shape in
                  (("diagonal", (2, 2)), ("lower", (2, 2)), ("dense", (2,)), ("H", (2,)))}
        C_ahead = np.zeros((B, steps, 2))
        for slot, b in enumerate(self.ahead_order):
            f, c = forms[b], cav[b]
            arrays["diagonal"][:, slot, :c] = spread(b, f.diagonal[:, :c])
            arrays["lower"][:, slot, :c] = spread(b, f.lower[:, :c])
            arrays["dense"][:, slot, :c] = spread(b, f.dense[:, :2 * c].reshape(len(f.delays), c, 2))
            arrays["H"][:, slot, :c] = spread(b, f.H[:, :2 * c].reshape(len(f.delays), c, 2))
            C_ahead[slot, :c] = f.C[:2 * c].reshape(c, 2)
        self.ahead = Phase("ahead", np.array([np.count_nonzero(cav > t) for t in range(steps)], dtype=np.int64), arrays)
        self.C_ahead = C_ahead
        # phase 2: the blocks behind it, systems by decreasing count
        behind = nb - cav - 1
        self.behind_order = np.argsort(-behind, kind="stable")
        steps = int(behind.max())
        arrays = {name: np.zeros((K, B, steps) + shape) for name, shape in
                  (("diagonal", (2, 2)), ("lower", (2, 2)), ("dense", (2,)), ("H", (2,)))}
        C_behind = np.zeros((B, steps, 2))
        for slot, b in enumerate(self.behind_order):
            f, c, m = forms[b], cav[b], nb[b]
            arrays["diagonal"][:, slot, :m - c - 1] = spread(b, f.diagonal[:, c + 1:])
            arrays["lower"][:, slot, :m - c - 1] = spread(b, f.lower[:, c + 1:])
            shape = (len(f.delays), m - c - 1, 2)
            arrays["dense"][:, slot, :m - c - 1] = spread(b, f.dense[:, 2 * c + 2:].reshape(shape))
            arrays["H"][:, slot, :m - c - 1] = spread(b, f.H[:, 2 * c + 2:].reshape(shape))
            C_behind[slot, :m - c - 1] = f.C[2 * c + 2:].reshape(m - c - 1, 2)
        self.behind = Phase("behind", np.array([np.count_nonzero(behind > t) for t in range(steps)], dtype=np.int64),
                                    arrays)
        self.C_behind = C_behind
        # block c itself, in the original order
        q = np.array([f.row % 2 for f in forms])
        self.block = {
            "diagonal": np.stack([spread(b, f.diagonal[:, cav[b]]) for b, f in enumerate(forms)], axis=1),
            "lower": np.stack([spread(b, f.lower[:, cav[b]]) for b, f in enumerate(forms)], axis=1),
            "dense": np.stack([spread(b, f.dense[:, 2 * cav[b]:2 * cav[b] + 2]) for b, f in enumerate(forms)], axis=1),
            "H": np.stack([spread(b, f.H[:, 2 * cav[b]:2 * cav[b] + 2]) for b, f in enumerate(forms)], axis=1),
        }
        self.C_block = np.stack([f.C[2 * cav[b]:2 * cav[b] + 2] for b, f in enumerate(forms)])
        self.full_row = [(q == u)[:, None] for u in (0, 1)]  # the systems whose block-c row u is the full row
        self.common_row = int(q[0]) if np.all(q == q[0]) else None
        self.C_block_columns = [column(self.C_block[:, v]) for v in (0, 1)]
        self._block_static: tuple[list, list, list, list] | None = None
        self._all = np.arange(B)
        self.C_columns = {name: [[column(C[:phase.count[t], t, u]) for u in (0, 1)] for t in range(phase.count.size)]
                          for name, C, phase in (("ahead", C_ahead, self.ahead), ("behind", C_behind, self.behind))}
        self.static_entries: dict[tuple[str, int], dict[str, list]] = {}
        self.uniform = {"ahead": uniform_phase(self.ahead, C_ahead, self.ahead_order, first_driven_by_H=True),
                        "behind": uniform_phase(self.behind, C_behind, self.behind_order, first_driven_by_H=False)}
        self.cav = cav
        #: Whether both phases take the uniform fast path (or are empty): the sweep's cost then hardly grows
        #: with the number of vehicles.
        self.is_uniform = all(self.uniform[phase] is not None or getattr(self, phase).count.size == 0
                              for phase in ("ahead", "behind"))

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``G_b(j omega)`` of every system, shape ``(B, F)``, for 1-D non-negative ``omega`` (rad/s)."""
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        if omega.ndim != 1 or not np.isfinite(omega).all() or (omega < 0).any():
            raise ParameterError("omega must be a 1-D array of finite, non-negative frequencies (rad/s)")
        step = max(64, _CHUNK[0 if self.is_uniform else 1] // len(self.forms))
        if omega.size <= step:  # one chunk (the refinement's points): its values are the result
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                values, bad = self._sweep(1j * omega)
            if bad.any():
                for b, f in np.argwhere(bad):
                    values[b, f] = _dense_response(self.forms[b], omega[f])
            return values if values.dtype == np.complex128 else values.astype(complex)
        out = np.empty((len(self.forms), omega.size), dtype=complex)
        for start in range(0, omega.size, step):
            chunk = omega[start:start + step]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # flagged pairs are redone below
                values, bad = self._sweep(1j * chunk)
            if bad.any():
                for b, f in np.argwhere(bad):
                    values[b, f] = _dense_response(self.forms[b], chunk[f])
            out[:, start:start + chunk.size] = values
        return out

    # -- the sweep ---------------------------------------------------------------------------
    def _sweep(self, s: NDArray[np.complex128]) -> tuple[NDArray[np.complex128], NDArray[np.bool_]]:
        """Values and the (system, frequency) pairs to redo densely, for ``s = j omega`` of one chunk."""
        B, F = len(self.forms), s.size
        phases = None if self.static else np.exp(-np.outer(self.delays, s))
        bad = np.zeros((B, F), dtype=bool)
        if self.ahead.count.size == 0:  # every full row is in the first block
            x_c_ahead, w, y = [None, None], None, None
        elif self.uniform["ahead"] is not None:
            x_c_ahead, w, y = uniform_ahead(self, s, phases, bad)
        else:
            x_c_ahead, w, y = ahead_blocks(self, s, phases, bad)
        if self.behind.count.size == 0:  # every full row is in the last block
            kG, cG, kp, cp = [None, None], [None, None], None, None
        elif self.uniform["behind"] is not None:
            kG, cG, kp, cp = uniform_behind(self, s, phases, bad)
        else:
            kG, cG, kp, cp = behind_blocks(self, s, phases, bad)
        # block c, in the original order: the full row closes the loop through the blocks behind
        D, dense, H, lower = self._block_entries(phases)
        coefficients: list[list[Entry]] = [[None, None], [None, None]]
        rhs: list[Entry] = [None, None]
        if self.common_row is not None:  # every system's full row is row q of its block
            q = self.common_row
            coefficients[q] = [add(dense[v], kG[v]) for v in (0, 1)]
            coefficients[1 - q] = D[1 - q]
            rhs[q] = add(add(H[q], w), kp)
            rhs[1 - q] = add(H[1 - q], add(mul(lower[1 - q][0], x_c_ahead[0]), mul(lower[1 - q][1], x_c_ahead[1])))
        else:
            full = self.full_row
            for u in (0, 1):
                for v in (0, 1):
                    coefficients[u][v] = np.where(full[u], or_zero(add(dense[v], kG[v])), or_zero(D[u][v]))
                regular = add(H[u], add(mul(lower[u][0], x_c_ahead[0]), mul(lower[u][1], x_c_ahead[1])))
                rhs[u] = np.where(full[u], or_zero(add(add(H[u], w), kp)), or_zero(regular))
        weights = [add(self.C_block_columns[v], cG[v]) for v in (0, 1)]  # of x_c in the output
        x_c = solve(s, coefficients, rhs, bad, self._all, want=(weights[0] is not None, weights[1] is not None))
        out = add(y, cp)
        for v in (0, 1):
            out = add(out, mul(weights[v], x_c[v]))
        if out is None or out.shape != (B, F):
            out = np.zeros((B, F), dtype=complex) + (0.0 if out is None else out)
        return out, bad | ~np.isfinite(out)

    def _block_entries(self, phases: NDArray[np.complex128] | None) -> tuple[list, list, list, list]:
        """Block c's entries (diagonal, full row, input, sub-diagonal), None where zero; once without delays."""
        if phases is None and self._block_static is not None:
            return self._block_static

        def nonzero(X: NDArray[np.float64]) -> Entry:
            return entry(X, phases) if X.any() else None

        block = self.block
        entries = ([[nonzero(block["diagonal"][:, :, u, v]) for v in (0, 1)] for u in (0, 1)],
                   [nonzero(block["dense"][:, :, v]) for v in (0, 1)], [nonzero(block["H"][:, :, u]) for u in (0, 1)],
                   [[nonzero(block["lower"][:, :, u, v]) for v in (0, 1)] for u in (0, 1)])
        if phases is None:
            self._block_static = entries
        return entries


def _dense_response(form: ChainForm, omega: float) -> complex:
    """``C M(jw)^-1 h(jw)`` of one system by LU with partial pivoting (the fallback of a cancelling 2x2 solve)."""
    s = 1j * omega
    n = form.C.size
    matrix = s * np.eye(n, dtype=complex)
    rhs = np.zeros(n, dtype=complex)
    for delay, A, H in form.matrices():
        phase = np.exp(-s * delay) if delay else 1.0
        matrix -= phase * A
        rhs += phase * H[:, 0]
    return complex(form.C @ np.linalg.solve(matrix, rhs))
