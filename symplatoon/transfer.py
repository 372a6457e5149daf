"""Transfer functions of the traffic sub-systems and their accurate frequency responses.

Two representations are kept apart on purpose:

- the **state space** ``(A_cl, H, C)`` is the reference: frequency responses are computed
  from it by one linear solve per frequency (batched), never through an
  eigendecomposition, because the MPF closed loop keeps repeated, defective HDV
  eigenvalues for which modal formulas give wrong magnitudes;
- the **rational function** ``num(s)/den(s)`` is for display, export and the symbolic
  path; it is checked against the state space in the tests.

Frequencies are in rad/s; magnitudes in dB are ``20 log10 |G|``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from .errors import AnalysisError, ParameterError
from .models.base import Linearization
from .platoon import assemble_symbolic, vehicle_chain
from .topology import Platoon, Topology

if TYPE_CHECKING:  # pragma: no cover
    import control

    from .platoon import PlatoonPlant

__all__ = [
    "RationalTransferFunction",
    "SisoResponse",
    "StateSpaceResponse",
    "car_following_state_space",
    "car_following_transfer_function",
    "closed_loop",
    "frequency_response",
    "low_frequency_coefficient",
    "spectral_abscissa",
    "symbolic_closed_loop",
    "COEFFICIENT_RTOL",
]

#: Frequencies per batched solve (bounds the temporary (chunk, n, n) array).
_CHUNK = 4096
#: Leading polynomial coefficients at most this times the largest one are rounding noise (trimmed).
COEFFICIENT_RTOL = 1e-12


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


def _trim_leading(coefficients: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    """Drop the leading entries with ``|c| <= COEFFICIENT_RTOL * scale`` (all of them gives ``[0]``)."""
    significant = np.flatnonzero(np.abs(coefficients) > COEFFICIENT_RTOL * scale)
    return coefficients[significant[0]:] if significant.size else np.zeros(1)


def _check_omega(omega: ArrayLike) -> NDArray[np.float64]:
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    if omega.ndim != 1 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ParameterError("omega must be a 1-D array of finite, non-negative frequencies (rad/s)")
    return omega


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
    return _hessenberg_response(*_hessenberg_form(A, H, C), _check_omega(omega))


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
    substitution as each row is finalised, and the result is ``z' (L^-1 P b0)``. Only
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


def low_frequency_coefficient(taylor: ArrayLike) -> float:
    """``c`` in ``|G(jw)|^2 = g0^2 + c w^2 + O(w^4)`` from the Taylor coefficients ``g0, g1, g2``.

    ``c = g1^2 - 2 g0 g2``. For a unit-DC-gain sub-system, ``log|G(jw)| ~ c w^2 / 2``,
    so the sign of ``c`` decides whether ``|G|`` leaves 1 from above or below.

    Examples
    --------
    >>> low_frequency_coefficient([1.0, -0.5, 0.25])
    -0.25
    """
    g0, g1, g2 = (float(np.real(x)) for x in np.asarray(taylor)[:3])
    return g1 * g1 - 2.0 * g0 * g2


@dataclass(frozen=True, eq=False)
class RationalTransferFunction:
    """``G(s) = num(s) / den(s)``, coefficients highest power first, ``den`` monic.

    Leading coefficients of magnitude at most ``COEFFICIENT_RTOL * max|c|`` (``1e-12`` times
    the largest coefficient of the same polynomial) are dropped, so rounding noise such as a
    ``1e-15 s^3`` term does not raise the degree. Interior and trailing coefficients are kept
    whatever their size (a small constant term is a slow pole or zero, not noise).

    Examples
    --------
    >>> G = RationalTransferFunction([0.9, 0.3], [1.0, 1.5, 0.3])
    >>> G.dc_gain
    1.0
    >>> RationalTransferFunction([-1e-15, 0.8, 1.5], [1.0, 3.2, 4.5, 3.1]).num.tolist()
    [0.8, 1.5]
    """

    num: NDArray[np.float64]
    den: NDArray[np.float64]

    def __post_init__(self) -> None:
        num = np.atleast_1d(np.asarray(self.num, dtype=float))
        den = np.atleast_1d(np.asarray(self.den, dtype=float))
        if num.ndim != 1 or den.ndim != 1 or not np.all(np.isfinite(den)) or not np.all(np.isfinite(num)) \
                or not np.any(den):
            raise ParameterError("transfer function coefficients must be finite 1-D sequences with a non-zero "
                                 f"denominator; got num {num.tolist()}, den {den.tolist()}")
        num = _trim_leading(num, float(np.max(np.abs(num)))) if num.size else np.zeros(1)
        den = _trim_leading(den, float(np.max(np.abs(den))))
        object.__setattr__(self, "num", num / den[0])
        object.__setattr__(self, "den", den / den[0])

    def __call__(self, s: ArrayLike) -> NDArray[np.complex128]:
        """Evaluate at complex ``s``."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``G(j w)``."""
        return self(1j * _check_omega(omega))

    def magnitude_db(self, omega: ArrayLike) -> NDArray[np.float64]:
        """``20 log10 |G(j w)|``."""
        return 20.0 * np.log10(np.abs(self.frequency_response(omega)))

    @property
    def dc_gain(self) -> float:
        """``G(0)``."""
        return float(self.num[-1] / self.den[-1])

    @property
    def poles(self) -> NDArray[np.complex128]:
        """Roots of the denominator."""
        return np.roots(self.den)

    def taylor(self, order: int = 3) -> NDArray[np.float64]:
        """Coefficients ``g0, g1, ...`` of ``G(s) = sum g_k s^k`` around ``s = 0``."""
        num, den = self.num[::-1], self.den[::-1]  # ascending powers
        g = np.zeros(order)
        for k in range(order):
            acc = num[k] if k < num.size else 0.0
            acc -= sum(den[j] * g[k - j] for j in range(1, min(k, den.size - 1) + 1))
            g[k] = acc / den[0]
        return g

    @property
    def low_frequency_coefficient(self) -> float:
        """See :func:`low_frequency_coefficient`."""
        return low_frequency_coefficient(self.taylor())

    def to_control(self) -> control.TransferFunction:
        """python-control ``TransferFunction``."""
        import control

        return control.tf(self.num, self.den)

    def to_sympy(self, s: sp.Symbol | None = None) -> sp.Expr:
        """A sympy rational function in ``s``."""
        s = s if s is not None else sp.Symbol("s")
        return sp.Poly(self.num.tolist(), s).as_expr() / sp.Poly(self.den.tolist(), s).as_expr()


def car_following_transfer_function(linearization: Linearization) -> RationalTransferFunction:
    """``(alpha3 s + alpha1) / (s^2 + alpha2 s + alpha1)``: eq. 20 for HDVs, eq. 23 for CACC.

    Examples
    --------
    >>> from symplatoon.models import cacc
    >>> G = car_following_transfer_function(cacc().linearize(15.0))
    >>> np.round(G.den * 0.35, 12).tolist()  # s^2 + (kd + kp th)/0.35 s + kp/0.35
    [0.35, 0.7, 0.45]
    """
    a1, a2, a3 = linearization.alphas
    return RationalTransferFunction([a3, a1], [1.0, a2, a1])


class SisoResponse:
    """The shared parent of the sub-system models: what follows from ``frequency_response``,
    ``taylor`` and ``spectral_abscissa``, written once.

    A subclass (:class:`StateSpaceResponse`; :class:`symplatoon.delays.DelayedStateSpace` with
    delays) provides those three; the criterion only uses this interface.

    Examples
    --------
    >>> from symplatoon.models import ovm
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
        return 20.0 * np.log10(np.abs(self.frequency_response(omega)))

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

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``C (j w I - A)^-1 H`` (Hessenberg form computed once; no eigendecomposition)."""
        return _hessenberg_response(*self._hessenberg, _check_omega(omega))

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
        >>> from symplatoon.platoon import assemble
        >>> from symplatoon.design import LQRDesign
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


def closed_loop(plant: PlatoonPlant, K: ArrayLike) -> StateSpaceResponse:
    """The platoon under ``u = -K x``: ``G_m(s) = C (sI - (A - B K))^-1 H`` (eq. 29, sign fixed).

    The paper prints ``A + BK`` with ``K = R^-1 B'P``; with that K the stabilizing
    closed loop is ``A - BK``, which is what is used here and everywhere in the package.

    Raises
    ------
    AnalysisError
        If ``A - B K`` is not Hurwitz (spectral abscissa ``>= 0``, no margin): the frequency
        response of an unstable loop is not its response to a disturbance, and every analysis
        of the package would misread it. (To inspect such a loop anyway, build
        ``StateSpaceResponse(plant.closed_loop_matrix(K), plant.H, plant.C)`` yourself.)

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> from symplatoon.design import LQRDesign
    >>> from symplatoon.topology import Topology
    >>> plant = assemble(Topology.msl(3), ovm().linearize(15.0))
    >>> round(closed_loop(plant, LQRDesign()(plant)).dc_gain, 12)
    1.0
    >>> closed_loop(assemble(Topology.mpf(2), ovm().linearize(15.0)), [[0.0, 0.0, 0.0, 0.0]])
    Traceback (most recent call last):
    ...
    symplatoon.errors.AnalysisError: gain K does not stabilize the platoon 1C0 (size 2): A - B K has spectral abscissa +0 (must be < 0)
    """
    loop = StateSpaceResponse(A=plant.closed_loop_matrix(K), H=plant.H, C=plant.C)
    if not loop.is_internally_stable:
        raise AnalysisError(f"gain K does not stabilize the platoon {plant.platoon} (size {plant.m}): "
                            f"A - B K has spectral abscissa {loop.spectral_abscissa:+.3g} (must be < 0)")
    return loop


def car_following_state_space(linearization: Linearization) -> StateSpaceResponse:
    """One vehicle of linearized law (eq. 5) as a state space ``[s~, v~]``; its G is eq. 20 / eq. 23.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> G = car_following_state_space(ovm().linearize(15.0))
    >>> G.A.tolist(), round(G.dc_gain, 12)
    ([[0.0, -1.0], [0.9424777960769379, -1.5]], 1.0)
    """
    A, H, C = vehicle_chain(1, *linearization.alphas)
    return StateSpaceResponse(A=np.array(A, dtype=float), H=np.array(H, dtype=float).reshape(2, 1),
                              C=np.array(C, dtype=float).reshape(1, 2))


def symbolic_closed_loop(platoon: Platoon | Topology, simplify: bool = True) -> tuple[sp.Expr, tuple[sp.Symbol, ...]]:
    """``G(s)`` of a platoon shape with ``alpha1..3`` and the gain entries ``k_1..k_2m`` as sympy symbols.

    Returns the rational expression and the gain symbols. Practical for ``m <= 3``. With
    ``simplify=True`` numerator and denominator are expanded and their polynomial gcd is
    cancelled (``sympy.cancel``: deterministic, about 1 s for m = 3). ``sympy.factor`` is not
    applied: its multivariate factorisation picks random evaluation points and was seen to take
    from 0.05 s to minutes on the same input; call it yourself if you want factors.

    Examples
    --------
    >>> G, k = symbolic_closed_loop(Topology.msl(2))
    >>> sp.simplify(G.subs(sp.Symbol("s"), 0))
    1
    """
    A, B, H, C = assemble_symbolic(platoon)
    m = A.shape[0] // 2
    s = sp.Symbol("s")
    gains = sp.symbols(f"k_1:{2 * m + 1}", real=True)
    K = sp.Matrix([list(gains)])
    pencil = s * sp.eye(2 * m) - (A - B * K)
    numerator = (C * pencil.adjugate() * H)[0, 0]
    denominator = pencil.det(method="berkowitz")
    G = numerator / denominator
    if simplify:
        G = sp.cancel(sp.expand(numerator) / sp.expand(denominator))
    return G, tuple(gains)

