"""Delayed state spaces: ``dx/dt = sum_k A_k x(t - tau_k) + sum_k H_k u(t - tau_k)``, ``y = C x``.

:class:`DelayedStateSpace` gives the exact frequency response
``C (jw I - sum_k A_k e^{-jw tau_k})^-1 sum_k H_k e^{-jw tau_k}`` (no Pade), the ``w -> 0``
Taylor coefficients, the rightmost roots of the characteristic quasi-polynomial
(:mod:`symplatoon.linear.quasipolynomial`) and, on request, a Pade realization. It knows nothing
of traffic: the delayed vehicle models are built in :mod:`symplatoon.traffic.responses` and
:mod:`symplatoon.criterion.subsystems` (the delay model is described in
:mod:`symplatoon.traffic.delays`). With every delay zero it is its delay-free
:class:`~symplatoon.linear.state_space.StateSpaceResponse`, bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError
from .chain import ChainBatch, ChainForm, chain_form
from .quasipolynomial import DEFAULT_NODES, rightmost_roots
from .state_space import SisoResponse, StateSpaceResponse, check_omega

__all__ = ['DelayedStateSpace', 'pade_realization', 'DELAYED_METHODS']

#: The routes of :meth:`DelayedStateSpace.frequency_response`: ``"auto"`` is ``"chain"`` when the system is a chain.
DELAYED_METHODS = ("auto", "chain", "solve")


#: Frequencies per batched solve.
_CHUNK = 2048


#: Below ``tau * sum ||A_k||`` of this, a Pade model drops the delay (see :meth:`DelayedStateSpace.pade`).
_SQRT_EPS = float(np.sqrt(np.finfo(float).eps))


Term = tuple[float, NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True, eq=False)
class DelayedStateSpace(SisoResponse):
    """``dx/dt = sum_k A_k x(t - tau_k) + H_k v(t - tau_k)``, ``y = C x`` (SISO, retarded).

    Attributes
    ----------
    terms : tuple of (delay, A_k, H_k)
        Distinct delays in increasing order; ``A_k`` is (n, n), ``H_k`` is (n, 1).
    C : ndarray, shape (1, n)

    Examples
    --------
    Orosz's range-policy HDV with a reaction time of 0.6 s (the delay literature's case):

    >>> from symplatoon.models import range_policy
    >>> from symplatoon.traffic.responses import delayed_car_following
    >>> G = delayed_car_following(range_policy().linearize(15.0), 0.6)
    >>> [delay for delay, _, _ in G.terms]
    [0.0, 0.6]
    >>> omega = np.linspace(0.3, 0.5, 2001)
    >>> magnitude = np.abs(G.frequency_response(omega))
    >>> round(float(magnitude.max()), 5), round(float(omega[magnitude.argmax()]), 4)
    (1.09506, 0.4153)
    >>> G.is_internally_stable, round(G.dc_gain, 12)
    (True, 1.0)
    """

    terms: tuple[Term, ...]
    C: NDArray[np.float64]

    def __post_init__(self) -> None:
        C = np.atleast_2d(np.asarray(self.C, dtype=float))
        n = C.shape[1]
        merged: dict[float, list[NDArray[np.float64]]] = {}
        for delay, A, H in self.terms:
            delay = real("delay", delay, low=0.0)
            A = np.asarray(A, dtype=float)
            H = np.asarray(H, dtype=float).reshape(-1, 1)
            if A.shape != (n, n) or H.shape != (n, 1):
                raise ParameterError(f"delay term at {delay:g} s: expected A of shape {(n, n)} and H of {n} rows; "
                                     f"got {A.shape} and {H.shape}")
            if delay in merged:
                merged[delay] = [merged[delay][0] + A, merged[delay][1] + H]
            else:
                merged[delay] = [A, H]
        if 0.0 not in merged:
            merged[0.0] = [np.zeros((n, n)), np.zeros((n, 1))]
        terms = tuple((d, *merged[d]) for d in sorted(merged))
        object.__setattr__(self, "terms", terms)
        object.__setattr__(self, "C", C)

    @property
    def n_states(self) -> int:
        """Dimension of ``x``."""
        return self.C.shape[1]

    @property
    def max_delay(self) -> float:
        """The largest delay of the terms."""
        return self.terms[-1][0]

    @property
    def delay_free(self) -> StateSpaceResponse:
        """The same system with every delay set to zero: ``(sum A_k, sum H_k, C)``."""
        return StateSpaceResponse(A=sum(A for _, A, _ in self.terms), H=sum(H for _, _, H in self.terms), C=self.C)

    @cached_property
    def chain_form(self) -> ChainForm | None:
        """The pattern of :mod:`symplatoon.linear.chain` when the terms form a chain of 2x2 blocks, else None."""
        return chain_form(self.terms, self.C)

    @cached_property
    def _chain(self) -> ChainBatch | None:
        return None if self.chain_form is None else ChainBatch([self.chain_form])

    def frequency_response(self, omega: ArrayLike, method: str = "auto") -> NDArray[np.complex128]:
        """``C (jw I - sum A_k e^{-jw tau_k})^-1 sum H_k e^{-jw tau_k}``.

        ``method``: ``"chain"`` (O(n) per frequency, :mod:`symplatoon.linear.chain`), ``"solve"``
        (batched dense LU solves over ``omega``, any terms: the independent check) or ``"auto"``:
        the chain when the terms form one (every delayed vehicle platoon does).

        Examples
        --------
        >>> from symplatoon.models import range_policy
        >>> from symplatoon.traffic.responses import delayed_car_following
        >>> G = delayed_car_following(range_policy().linearize(15.0), 0.6)
        >>> chain, dense = G.frequency_response([0.4153], "chain"), G.frequency_response([0.4153], "solve")
        >>> G.chain_form is not None, bool(abs(chain[0] - dense[0]) < 1e-15)
        (True, True)
        """
        omega = check_omega(omega)
        if method not in DELAYED_METHODS:
            raise ParameterError(f"method must be one of {DELAYED_METHODS}; got {method!r}")
        if method == "solve" or (method == "auto" and self._chain is None):
            return _delayed_response([(d, A[None], H[None]) for d, A, H in self.terms], self.C, omega)[0]
        if self._chain is None:
            raise ParameterError("method 'chain': the terms are not a chain of 2x2 blocks with at most one full row")
        return self._chain.frequency_response(omega)[0]

    def taylor(self, order: int = 3) -> NDArray[np.float64]:
        """Coefficients ``g_k`` of ``G(s) = sum g_k s^k`` at ``s = 0``, the delays included.

        With ``Delta(s) = sum_k M_k s^k`` and ``N(s) = sum_k N_k s^k`` (``e^{-s tau}`` expanded,
        ``M_0 = -sum A_k``, ``M_1 = I + sum tau_k A_k``, ``M_k = -sum A_k (-tau_k)^k / k!``,
        ``N_k = sum H_k (-tau_k)^k / k!``), ``Delta y = N`` gives
        ``M_0 y_k = N_k - sum_{i>=1} M_i y_{k-i}`` and ``g_k = C y_k``.

        Examples
        --------
        The delayed HDV, ``G = (a3 s + a1) / (s^2 e^{s tau} + a2 s + a1)``, has
        ``|G(jw)|^2 = 1 + (a3^2 - a2^2 + 2 a1) / a1^2 w^2 + ...`` whatever tau:

        >>> from symplatoon.models import range_policy
        >>> lin = range_policy().linearize(15.0)
        >>> a1, a2, a3 = lin.alphas
        >>> from symplatoon.traffic.responses import delayed_car_following
        >>> G = delayed_car_following(lin, 0.6)
        >>> bool(abs(G.low_frequency_coefficient - (a3**2 - a2**2 + 2 * a1) / a1**2) < 1e-12)
        True
        """
        import math

        n = self.n_states
        M = []
        N = []
        for k in range(order):
            Mk = -sum(A * (-d) ** k for d, A, _ in self.terms) / math.factorial(k)
            if k == 1:
                Mk = Mk + np.eye(n)
            M.append(Mk)
            N.append(sum(H * (-d) ** k for d, _, H in self.terms) / math.factorial(k))
        ys: list[NDArray[np.float64]] = []
        g = np.empty(order)
        for k in range(order):
            rhs = N[k] - sum((M[i] @ ys[k - i] for i in range(1, k + 1)), np.zeros((n, 1)))
            ys.append(np.linalg.solve(M[0], rhs))
            g[k] = float((self.C @ ys[k])[0, 0])
        return g

    def rightmost_roots(self, nodes: int = DEFAULT_NODES) -> NDArray[np.complex128]:
        """Rightmost roots of ``det(s I - sum A_k e^{-s tau_k})``; see :func:`~symplatoon.linear.quasipolynomial.rightmost_roots`."""
        return rightmost_roots([(d, A) for d, A, _ in self.terms], nodes)

    @cached_property
    def spectral_abscissa(self) -> float:
        """``max Re(s)`` over the characteristic roots (internally stable iff ``< 0``)."""
        return float(self.rightmost_roots()[0].real)

    def pade(self, order: int) -> StateSpaceResponse:
        """The finite-dimensional model with every delay replaced by its ``(order, order)`` Pade approximant.

        Only on request (the analysis uses the exact delays). ``sum_k A_k x(t - tau_k) + H_k v(t - tau_k)``
        is ``sum_k (A_k x + H_k v)(t - tau_k)``, and only the nonzero rows ``R_k`` of ``[A_k H_k]``
        are delayed signals, so each gets one copy of the approximant ``e^{-s tau_k} ~ c (sI - a)^-1 b + d``
        of :func:`control.pade`, realized as a cascade of all-pass sections: ``order * |R_k|``
        extra states per delay. A zero delay adds none, and neither does a delay so small that
        ``tau * sum_k ||A_k||`` is below ``sqrt(eps)`` (1.5e-8): its approximant's poles, about
        ``order / tau``, would swamp the system's scale and the model would keep an error of about
        ``eps / (tau sum_k ||A_k||)``, more than the ``tau sum_k ||A_k||`` of ``e^{-s tau} ~ 1``
        (at ``tau = 1e-20`` the realized model has a root at +4e4).

        Parameters
        ----------
        order : int
            Degree of numerator and denominator of each approximant, 1..12 (beyond, the roots
            of the denominator lose accuracy and the approximation gains nothing in double precision).

        Examples
        --------
        Orosz's delayed HDV (tau = 0.6 s): up to 5 rad/s (``omega tau <= 3``) the error falls
        from 1e-2 at order 2 to 1e-12 at order 8 (the approximants are all-pass, their phase
        error grows with ``omega tau``):

        >>> from symplatoon.models import range_policy
        >>> from symplatoon.traffic.responses import delayed_car_following
        >>> G = delayed_car_following(range_policy().linearize(15.0), 0.6)
        >>> omega = np.logspace(-3, np.log10(5.0), 400)
        >>> error = {n: np.abs(G.pade(n).frequency_response(omega) - G.frequency_response(omega)).max() for n in (2, 4, 8)}
        >>> float(f"{error[2]:.0e}"), float(f"{error[4]:.0e}"), bool(error[8] < 1e-11)
        (0.01, 3e-05, True)
        >>> G.pade(8).A.shape
        (10, 10)
        """
        order = integer("order", order, low=1, high=12, why="higher degrees gain nothing in double precision")
        n = self.n_states
        extra = []
        A0 = np.zeros((n, n))
        H0 = np.zeros((n, 1))
        scale = sum(np.linalg.norm(A, 2) for _, A, _ in self.terms)
        for delay, A, H in self.terms:
            negligible = delay * scale < _SQRT_EPS
            a, b, c, d = pade_realization(0.0 if negligible else delay, order)
            A0 = A0 + d * A
            H0 = H0 + d * H
            rows = np.flatnonzero(np.any(A != 0.0, axis=1) | (H[:, 0] != 0.0))
            if a.size == 0 or rows.size == 0:
                continue
            r = rows.size
            lift = np.zeros((n, r))
            lift[rows, np.arange(r)] = 1.0
            extra.append((np.kron(np.eye(r), a), np.kron(np.eye(r), b) @ A[rows], np.kron(np.eye(r), b) @ H[rows],
                          lift @ np.kron(np.eye(r), c)))
        size = n + sum(block[0].shape[0] for block in extra)
        A_total = np.zeros((size, size))
        H_total = np.zeros((size, 1))
        A_total[:n, :n], H_total[:n] = A0, H0
        start = n
        for a_block, from_x, from_v, to_x in extra:
            stop = start + a_block.shape[0]
            A_total[start:stop, start:stop] = a_block
            A_total[start:stop, :n] = from_x
            H_total[start:stop] = from_v
            A_total[:n, start:stop] = to_x
            start = stop
        C_total = np.zeros((1, size))
        C_total[:, :n] = self.C
        return StateSpaceResponse(A=A_total, H=H_total, C=C_total)


def _delayed_response(terms: Sequence[tuple[float, NDArray[np.float64], NDArray[np.float64]]], C: NDArray[np.float64],
                     omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``C_b (jw I - sum A_bk e^{-jw tau_k})^-1 sum H_bk e^{-jw tau_k}`` of a stack of B systems sharing the delays.

    ``terms`` are ``(tau_k, A_k, H_k)`` with ``A_k`` of shape ``(B, n, n)`` and ``H_k`` ``(B, n, 1)``;
    ``C`` is ``(B, n)``; ``omega`` a checked 1-D array. Returns ``(B, F)``: one batched
    :func:`numpy.linalg.solve` per block of systems and frequencies (each matrix gets the
    solve it gets alone), as :meth:`DelayedStateSpace.frequency_response` does for one system.

    Examples
    --------
    >>> A = np.array([[[-1.0]], [[-2.0]]])
    >>> np.round(_delayed_response([(0.0, A, np.ones((2, 1, 1)))], np.ones((2, 1)), np.array([0.0, 1.0])), 12).tolist()
    [[(1+0j), (0.5-0.5j)], [(0.5+0j), (0.4-0.2j)]]
    """
    C = np.asarray(C, dtype=float)
    systems, n = C.shape[0], C.shape[-1]
    C = C.reshape(systems, n)
    out = np.empty((systems, omega.size), dtype=complex)
    block = max(1, _CHUNK // max(omega.size, 1))  # systems per solve
    for first in range(0, systems, block):
        rows = slice(first, first + block)
        for start in range(0, omega.size, _CHUNK):
            jw = 1j * omega[start:start + _CHUNK]
            matrix = jw[:, None, None] * np.eye(n)
            rhs = np.zeros((jw.size, n, 1), dtype=complex)
            for delay, A, H in terms:
                phase = np.exp(-jw * delay)[:, None, None] if delay else 1.0
                matrix = matrix - phase * A[rows, None]
                rhs = rhs + phase * H[rows, None]
            out[rows, start:start + jw.size] = (np.linalg.solve(matrix, rhs)[..., 0] @ C[rows, :, None])[..., 0]
    return out


def _split_rows(A: NDArray[np.float64], H: NDArray[np.float64], law_delay: float,
                velocity_rows: Sequence[int] | None = None) -> list[Term]:
    """Kinematic rows (even) undelayed, the law's velocity rows (odd) delayed by ``law_delay``."""
    n = A.shape[0]
    rows = np.zeros(n, dtype=bool)
    rows[list(range(1, n, 2)) if velocity_rows is None else list(velocity_rows)] = True
    mask = rows[:, None]
    return [(0.0, np.where(mask, 0.0, A), np.where(mask, 0.0, H)),
            (law_delay, np.where(mask, A, 0.0), np.where(mask, H, 0.0))]


def pade_realization(delay: float, order: int) -> tuple[NDArray[np.float64], ...]:
    """``(a, b, c, d)`` with ``c (sI - a)^-1 b + d`` the ``(order, order)`` Pade approximant of ``e^{-s delay}``.

    The diagonal approximant is all-pass, ``den(-s) / den(s)`` (:func:`control.pade` gives
    ``den``), so it is the product of sections ``(-s - r) / (s - r)`` over the roots ``r`` of
    ``den``; a real root is one state, a complex pair two in real rotation form. Realized as
    their cascade, which stays well conditioned where the companion form of ``den`` (its
    coefficients span ``(order / delay)^order``) loses every digit. Empty ``a`` and ``d = 1``
    for a zero delay.

    Examples
    --------
    >>> a, b, c, d = pade_realization(0.5, 1)           # (1 - s/4) / (1 + s/4) = -1 + 8 / (s + 4)
    >>> a.tolist(), b.tolist(), c.tolist(), d
    ([[-4.0]], [[1.0]], [[8.0]], -1.0)
    >>> a, b, c, d = pade_realization(0.5, 4)
    >>> bool(abs((c @ np.linalg.solve(0.3j * np.eye(4) - a, b))[0, 0] + d - np.exp(-0.15j)) < 1e-9)
    True
    """
    import control

    if delay == 0.0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
    roots = np.roots(np.asarray(control.pade(1.0, order)[1], dtype=float)) / delay
    a = np.zeros((0, 0))
    b = np.zeros((0, 1))
    c = np.zeros((1, 0))
    d = 1.0
    for r in roots[roots.imag >= 0.0]:
        sigma, omega = r.real, r.imag
        if omega <= 1e-12 * abs(r):  # (-s - r) / (s - r) = -1 + (-2 r) / (s - r)
            sa, sb, sc, sd = np.array([[sigma]]), np.array([[1.0]]), np.array([[-2.0 * sigma]]), -1.0
        else:  # the pair: 1 + 4 sigma s / ((s - sigma)^2 + omega^2)
            beta = np.sqrt(4.0 * abs(sigma))
            sa = np.array([[sigma, omega], [-omega, sigma]])
            sb = np.array([[beta], [0.0]])
            sc = np.array([[4.0 * sigma / beta, -4.0 * sigma ** 2 / (beta * omega)]])
            sd = 1.0
        size = a.shape[0]
        grown = np.zeros((size + sa.shape[0], size + sa.shape[0]))
        grown[:size, :size] = a
        grown[size:, :size] = sb @ c
        grown[size:, size:] = sa
        a, b, c, d = grown, np.vstack([b, sb * d]), np.hstack([sd * c, sc]), sd * d
    return a, b, c, d
