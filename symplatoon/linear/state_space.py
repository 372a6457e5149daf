"""State-space SISO responses and their accurate frequency responses (batched solves, Hessenberg sweeps).

Frequencies are in rad/s; magnitudes in dB are ``20 log10 |G|``. Frequency responses are computed
from the state space by one linear solve per frequency (batched), never through an
eigendecomposition: the MPF closed loop keeps repeated, defective HDV eigenvalues for which modal
formulas give wrong magnitudes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ParameterError
from .chain import ChainBatch, ChainForm, chain_form
from .frequency import check_omega, to_db
from .rational import RationalTransferFunction, _trim_leading, low_frequency_coefficient

if TYPE_CHECKING:  # pragma: no cover
    import control


__all__ = ['SisoResponse', 'StateSpaceResponse', 'frequency_response', 'spectral_abscissa', 'RESPONSE_METHODS']

#: The routes of :meth:`StateSpaceResponse.frequency_response`: ``"auto"`` is ``"chain"`` when the system is a chain.
RESPONSE_METHODS = ("auto", "chain", "hessenberg")


#: Frequencies per batched solve (bounds the temporary (chunk, n, n) array).
_CHUNK = 4096


def spectral_abscissa(A: ArrayLike) -> float:
    """``max Re(lambda)`` over the eigenvalues of the square matrix ``A``.

    ``dx/dt = A x`` is internally (asymptotically) stable iff this is **strictly negative**;
    the package uses no margin, so a marginal mode (abscissa 0, e.g. an integrator) counts as
    unstable. Eigenvalues of defective blocks (the MPF platoons' repeated HDV poles) come out
    with an error of order ``eps^(1/k)`` for a Jordan block of size ``k``: -0.75 is computed as
    about -0.66 for an MPF platoon of 20 vehicles, so the sign stays right for the platoon
    sizes used here.

    Examples
    --------
    >>> round(spectral_abscissa([[0.0, -1.0], [0.9, -1.5]]), 12)
    -0.75
    >>> spectral_abscissa([[0.0, -1.0], [-2.25, -0.1]]) > 0  # dF/ds < 0: a real pole at +1.45
    True
    >>> spectral_abscissa([[0.0, float("nan")], [1.0, 0.0]])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: matrix A must be finite to have a spectral abscissa; got 1 NaN or infinite entries of 4
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if not np.all(np.isfinite(A)):
        raise ParameterError(f"matrix A must be finite to have a spectral abscissa; got {int(np.sum(~np.isfinite(A)))} "
                             f"NaN or infinite entries of {A.size}")
    return float(np.max(np.linalg.eigvals(A).real))


def frequency_response(A: NDArray[np.float64], H: NDArray[np.float64], C: NDArray[np.float64],
                       omega: ArrayLike) -> NDArray[np.complex128]:
    """``C (j w I - A)^-1 H`` for every ``w`` (SISO), through a Hessenberg form.

    ``A = Q T Q'`` with ``T`` upper Hessenberg (orthogonal, backward stable, once); then
    ``(j w I - T) y = Q' H`` is solved for all frequencies at once by Gaussian elimination
    with partial pivoting between adjacent rows (the structure that keeps the
    Hessenberg pattern), the approach of SLICOT's TB05AD. No eigendecomposition is used,
    so defective eigenvalues (MPF platoons) do not spoil the result.

    Examples
    --------
    >>> import numpy as np
    >>> g = frequency_response(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), [0.0, 1.0])
    >>> np.round(g, 12).tolist()
    [(1+0j), (0.5-0.5j)]
    """
    return _hessenberg_response(*_hessenberg_form(A, H, C), check_omega(omega))


def _hessenberg_form(A: NDArray[np.float64], H: NDArray[np.float64],
                     C: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.float64]]:
    """``(T, Q'H, CQ)`` with ``A = Q T Q'``, ``T`` upper Hessenberg."""
    import scipy.linalg

    n = A.shape[0]
    T, Q = scipy.linalg.hessenberg(A, calc_q=True)
    return T, (Q.T @ H.reshape(n)).astype(complex), C.reshape(n) @ Q


def _hessenberg_response(T: NDArray[np.float64], b0: NDArray[np.complex128], c: NDArray[np.float64],
                         omega: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``c (j w I - T)^-1 b0`` for upper Hessenberg ``T``, all frequencies at once.

    ``T`` may be a stack ``(..., n, n)`` of systems (``b0``, ``c`` then ``(..., n)``; result
    ``(..., F)``): the sweep runs on blocks of systems and frequencies at once, every entry
    through the same operations as a single system's (the heterogeneous drivers' nodes).
    """
    n = T.shape[-1]
    batch = T.shape[:-2]
    T, b0, c = T.reshape(-1, n, n), b0.reshape(-1, n), c.reshape(-1, n)
    out = np.empty((T.shape[0], omega.size), dtype=complex)
    block = max(1, _CHUNK // max(omega.size, 1))  # systems per sweep
    for first in range(0, T.shape[0], block):
        rows = slice(first, first + block)
        for start in range(0, omega.size, _CHUNK):
            out[rows, start:start + _CHUNK] = _hessenberg_sweep(T[rows], b0[rows], c[rows],
                                                                1j * omega[start:start + _CHUNK])
    return out.reshape(batch + (omega.size,))


def _hessenberg_sweep(T: NDArray[np.float64], b0: NDArray[np.complex128], c: NDArray[np.float64],
                      jw: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """The sweep of :func:`_hessenberg_response` for systems ``(B, n, n)`` and frequencies ``(F,)``: ``(B, F)``.

    One forward sweep: Gaussian elimination with adjacent-row pivoting produces the rows
    of ``U`` in order (``P (jwI - T) = L U``); ``z' = c U^-1`` is accumulated by forward
    substitution as each row is finalized, and the result is ``z' (L^-1 P b0)``. Only
    O(n) rows of length B F are alive at a time, so the sweep stays in cache.
    """
    n = T.shape[-1]
    # pivot row k, columns k..n-1 (row 0 of jwI - T to start with), and its right-hand side; (columns, B, F)
    pivot = np.repeat(-T[:, 0, :].T[:, :, None].astype(complex), jw.size, axis=2)
    pivot[0] += jw
    pivot_b = np.repeat(b0[:, :1], jw.size, axis=1)
    partial = np.zeros((n,) + pivot_b.shape, dtype=complex)  # sum_{i<k} z_i U[i, j], columns j >= k
    total = np.zeros(pivot_b.shape, dtype=complex)
    for k in range(n):
        if k < n - 1:
            incoming = np.repeat(-T[:, k + 1, k:].T[:, :, None].astype(complex), jw.size, axis=2)
            incoming[1] += jw
            swap = np.abs(incoming[0]) > np.abs(pivot[0])
            top = np.where(swap, incoming, pivot)
            bottom = np.where(swap, pivot, incoming)
            top_b = np.where(swap, b0[:, k + 1, None], pivot_b)
            bottom_b = np.where(swap, pivot_b, b0[:, k + 1, None])
            factor = bottom[0] / top[0]
            pivot = bottom[1:] - factor * top[1:]
            pivot_b = bottom_b - factor * top_b
        else:
            top, top_b = pivot, pivot_b
        z = (c[:, k, None] - partial[0]) / top[0]  # forward substitution of z' U = c
        partial = partial[1:] + z * top[1:]
        total += z * top_b
    return total


class SisoResponse:
    """The shared parent of the sub-system models: what follows from ``frequency_response``,
    ``taylor`` and ``spectral_abscissa``, written once.

    A subclass (:class:`StateSpaceResponse`; :class:`symplatoon.linear.delayed.DelayedStateSpace` with
    delays) provides those three; the criterion only uses this interface.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.responses import car_following_state_space, closed_loop
    >>> G = car_following_state_space(ovm().linearize(15.0))
    >>> isinstance(G, SisoResponse), round(G.dc_gain, 12), G.is_internally_stable
    (True, 1.0, True)
    """

    spectral_abscissa: float

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:  # pragma: no cover - abstract
        """``G(j omega)``."""
        raise NotImplementedError

    def taylor(self, order: int = 3) -> NDArray[np.float64]:  # pragma: no cover - abstract
        """Coefficients ``g_k`` of ``G(s) = sum g_k s^k`` at ``s = 0``."""
        raise NotImplementedError

    def magnitude_db(self, omega: ArrayLike) -> NDArray[np.float64]:
        """``20 log10 |G(j w)|``."""
        return to_db(np.abs(self.frequency_response(omega)))

    @property
    def dc_gain(self) -> float:
        """``G(0)``."""
        return float(self.taylor(1)[0])

    @property
    def low_frequency_coefficient(self) -> float:
        """``c`` in ``|G(jw)|^2 = g0^2 + c w^2 + ...``; see :func:`low_frequency_coefficient`."""
        return low_frequency_coefficient(self.taylor())

    @property
    def is_internally_stable(self) -> bool:
        """Whether every characteristic root has a strictly negative real part.

        Only then is ``G(jw)`` the steady-state response to a sinusoidal disturbance; the
        string-stability verdicts require it of every sub-system they weigh.
        """
        return self.spectral_abscissa < 0.0


@dataclass(frozen=True, eq=False)
class StateSpaceResponse(SisoResponse):
    """A closed-loop SISO sub-system ``(A_cl, H, C)`` with accurate evaluation helpers.

    Attributes
    ----------
    A, H, C : ndarray
        Closed-loop matrix ``A - B K``, disturbance input and output.

    Examples
    --------
    One OVM vehicle (eq. 20): unit DC gain, but a magnitude above 1 at low frequency, so a
    string of such vehicles amplifies disturbances:

    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.responses import car_following_state_space, closed_loop
    >>> G = car_following_state_space(ovm().linearize(15.0))
    >>> round(G.dc_gain, 12), np.round(G.magnitude_db([0.1, 0.45, 10.0]), 4).tolist()
    (1.0, [0.0211, 0.2075, -20.884])
    >>> round(G.low_frequency_coefficient, 6)
    0.500927
    >>> np.round(G.transfer_function().den, 6).tolist()
    [1.0, 1.5, 0.942478]
    """

    A: NDArray[np.float64]
    H: NDArray[np.float64]
    C: NDArray[np.float64]

    @cached_property
    def spectral_abscissa(self) -> float:
        """``max Re(eig(A))``; see :func:`spectral_abscissa`."""
        return spectral_abscissa(self.A)

    @cached_property
    def _hessenberg(self) -> tuple[NDArray[np.float64], NDArray[np.complex128], NDArray[np.float64]]:
        return _hessenberg_form(self.A, self.H, self.C)

    @cached_property
    def chain_form(self) -> ChainForm | None:
        """The pattern of :mod:`symplatoon.linear.chain` when ``A`` is a chain of 2x2 blocks, else None."""
        return chain_form([(0.0, self.A, self.H)], self.C)

    @cached_property
    def _chain(self) -> ChainBatch | None:
        return None if self.chain_form is None else ChainBatch([self.chain_form])

    def frequency_response(self, omega: ArrayLike, method: str = "auto") -> NDArray[np.complex128]:
        """``C (j w I - A)^-1 H``, never through an eigendecomposition.

        ``method``: ``"chain"`` (forward substitution through a chain of 2x2 blocks with one
        full row, O(n) per frequency, :mod:`symplatoon.linear.chain`), ``"hessenberg"`` (the
        Hessenberg sweep of :func:`frequency_response`, O(n^2), any ``A``: the independent
        check), or ``"auto"``: the chain when ``A`` is one (every vehicle platoon is).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> from symplatoon.traffic.responses import car_following_state_space
        >>> G = car_following_state_space(ovm().linearize(15.0))
        >>> chain, sweep = G.frequency_response([0.45], "chain"), G.frequency_response([0.45], "hessenberg")
        >>> G.chain_form is not None, bool(abs(chain[0] - sweep[0]) < 1e-15)
        (True, True)
        """
        omega = check_omega(omega)
        if method not in RESPONSE_METHODS:
            raise ParameterError(f"method must be one of {RESPONSE_METHODS}; got {method!r}")
        if method == "hessenberg" or (method == "auto" and self._chain is None):
            return _hessenberg_response(*self._hessenberg, omega)
        if self._chain is None:
            raise ParameterError("method 'chain': A is not a chain of 2x2 blocks with at most one full row")
        return self._chain.frequency_response(omega)[0]

    def taylor(self, order: int = 3) -> NDArray[np.float64]:
        """``g_k = -C A^-(k+1) H``, the Taylor coefficients of ``G`` at ``s = 0``."""
        x = self.H.reshape(-1, 1)
        g = np.empty(order)
        for k in range(order):
            x = np.linalg.solve(self.A, x)
            g[k] = -float((self.C @ x)[0, 0])
        return g

    def transfer_function(self) -> RationalTransferFunction:
        """Rational form: ``den = det(sI - A)``, ``num = det(sI - A + H C) - det(sI - A)``.

        The numerator uses the matrix determinant lemma
        ``det(sI - A + H C) = det(sI - A) (1 + C (sI - A)^-1 H)``. The subtraction cancels the
        leading coefficients up to rounding of the operands' size, so leading numerator
        coefficients at most ``COEFFICIENT_RTOL`` times the largest coefficient of either
        determinant are dropped first; :class:`RationalTransferFunction` then applies its own
        rule (relative to the numerator's largest coefficient). Well conditioned only for small
        platoons (for m >= 12 the noise of the subtraction exceeds that threshold): the state
        space stays the reference.

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> from symplatoon.traffic.responses import closed_loop
        >>> from symplatoon.traffic.plant import assemble
        >>> from symplatoon.design.lqr import LQRDesign
        >>> from symplatoon.traffic.topology import Topology
        >>> plant = assemble(Topology.msl(4), ovm().linearize(15.0))
        >>> G = closed_loop(plant, LQRDesign()(plant)).transfer_function()
        >>> G.num.size, G.den.size  # relative degree m = 4: no rounding-noise leading terms
        (5, 9)
        >>> round(float(G.num[0]), 12)  # alpha3^m, the HDVs' velocity-difference gains in series
        0.6561
        """
        den = np.real(np.poly(self.A))
        shifted = np.real(np.poly(self.A - self.H @ self.C))
        scale = max(float(np.max(np.abs(den))), float(np.max(np.abs(shifted))))
        return RationalTransferFunction(_trim_leading(shifted - den, scale), den)

    def to_control(self) -> control.StateSpace:
        """python-control ``StateSpace``."""
        import control

        return control.ss(self.A, self.H, self.C, np.zeros((1, 1)))
