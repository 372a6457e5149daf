"""The affine structure of the LCC head-to-tail response in one vehicle's gains ``(mu, k)``.

The law and the vehicle ids are those of :mod:`symplatoon.lcc.analysis`. Let ``A_f`` be the
closed loop with every gain but those of one vehicle ``v`` (state rows ``s``, ``v``), and
``M(jw) = jwI - A_f``. The gains of ``v`` add the rank-one term ``B w'`` with
``w = mu e_s + k e_v``, so by Sherman-Morrison

    G = C M^-1 H + (C M^-1 B)(w' M^-1 H) / (1 - w' M^-1 B)
      = (N0 + mu N1 + k N2) / (1 + mu D1 + k D2),

    N0 = C M^-1 H,  N1 = (C M^-1 B)(e_s' M^-1 H) - N0 e_s' M^-1 B,  D1 = -e_s' M^-1 B,

(``N2``, ``D2`` the same with ``e_v``): two solves per frequency, ``M^-1 [H B]``, give all six
vectors (:class:`AffineResponse`). By the matrix determinant lemma the characteristic
polynomial ``det(sI - A_f - B w') = det(M) (1 - w' M^-1 B)`` is affine in ``(mu, k)`` too:
``p0 + mu (p_s - p0) + k (p_v - p0)`` with ``p_s = det(sI - A_f - B e_s')``.

**With delays** (:class:`~symplatoon.traffic.delays.Delays`, split as in
:func:`~symplatoon.traffic.responses.delayed_closed_loop`) the same holds per frequency: ``M(jw)`` becomes
the characteristic matrix ``jwI - sum_k A_f,k e^{-jw tau_k}`` of the fixed loop, ``H`` becomes
``sum_k H_k e^{-jw tau_k}`` and ``B`` becomes ``B e^{-jw delta}``, ``delta`` the delay of the CAV's
feedback on vehicle ``v`` (:func:`~symplatoon.traffic.responses.feedback_delay`): the gains still form a
rank-one term ``e^{-jw delta} B w'``, so ``G`` keeps the form above and the characteristic
quasi-polynomial is ``det M(s) (1 + mu D1(s) + k D2(s))``, affine in ``(mu, k)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..design.static import StaticGainDesign, _check_plant, state_index
from ..errors import AnalysisError
from ..traffic.delays import Delays, as_delays
from ..traffic.plant import PlatoonPlant
from ..traffic.topology import Platoon

#: Frequencies per batched solve of the delayed characteristic matrix.
_CHUNK = 2048

__all__ = ["AffineResponse"]


@dataclass(frozen=True, eq=False)
class AffineResponse:
    """``G(jw; mu, k) = (N0 + mu N1 + k N2) / (1 + mu D1 + k D2)`` for the gains of one vehicle.

    Built by :meth:`of`. ``A`` is the closed loop with every other gain fixed (``A_f`` of the
    module text), ``s``, ``v`` the state indices of the varied vehicle. With delays, ``terms``
    holds the fixed loop's delayed split ``(delay, A_k, H_k)`` (``A`` and ``H`` are then their
    sums) and ``feedback_delay`` the delay of the varied gains; without, ``terms`` is empty.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.traffic.plant import assemble
    >>> plant = assemble(Platoon(2, 2, "add"), ovm().linearize(15.0))
    >>> response = AffineResponse.of(plant, vary=-2)
    >>> g = response.evaluate([0.3764], 1.0, -1.0)
    >>> round(float(np.abs(g)[0]), 6)
    1.051334
    >>> A_cl = plant.closed_loop_matrix(StaticGainDesign({-2: (1.0, -1.0)})(plant))
    >>> bool(np.allclose(response.characteristic(1.0, -1.0), np.poly(A_cl)))  # det(sI - A_cl), affine in (mu, k)
    True

    With a communication delay of 0.3 s, against the delayed closed loop built directly:

    >>> from symplatoon.traffic.responses import delayed_closed_loop
    >>> delays = Delays(cav=0.3)
    >>> delayed = AffineResponse.of(plant, vary=-2, delays=delays)
    >>> direct = delayed_closed_loop(plant, StaticGainDesign({-2: (1.0, -1.0)})(plant), delays)
    >>> omega = np.array([0.1, 0.5, 2.0])
    >>> bool(np.allclose(delayed.evaluate(omega, 1.0, -1.0), direct.frequency_response(omega), rtol=0, atol=1e-12))
    True
    """

    platoon: Platoon
    vary: int
    A: NDArray[np.float64]
    B: NDArray[np.float64]
    H: NDArray[np.float64]
    C: NDArray[np.float64]
    s: int
    v: int
    terms: tuple[tuple[float, NDArray[np.float64], NDArray[np.float64]], ...] = ()
    feedback_delay: float = 0.0

    @classmethod
    def of(cls, plant: PlatoonPlant, vary: int, fixed: StaticGainDesign | None = None, *,
           delays: Delays | None = None) -> AffineResponse:
        """The structure for varying vehicle ``vary``'s gains, the others as in ``fixed``, with ``delays``.

        A gain ``fixed`` gives to ``vary`` itself is ignored (the grid sets it).
        """
        _check_plant(plant)
        s, v = state_index(plant.platoon, vary, option="vary: vehicle id")
        fixed = (StaticGainDesign() if fixed is None else fixed).without(vary)
        delays = _delays(delays)
        K = fixed(plant)
        A = plant.closed_loop_matrix(K)
        if not delays.any:
            return cls(plant.platoon, vary, A, plant.B.ravel().copy(), plant.H.ravel().copy(), plant.C.ravel().copy(),
                       s, v)
        from ..traffic.responses import delayed_closed_loop, feedback_delay

        loop = delayed_closed_loop(plant, K, delays)
        return cls(plant.platoon, vary, A, plant.B.ravel().copy(), plant.H.ravel().copy(), plant.C.ravel().copy(), s,
                   v, terms=loop.terms, feedback_delay=feedback_delay(plant.platoon, s, delays))

    @property
    def delayed(self) -> bool:
        """Whether a delay acts (then the characteristic function is a quasi-polynomial)."""
        return bool(self.terms)

    def _solutions(self, omega: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """``x_h = M^-1 h`` and ``x_b = M^-1 b`` at ``j omega``, each of shape ``(F, n)``."""
        n = self.A.shape[0]
        if not self.delayed:
            pencil = 1j * omega[:, None, None] * np.eye(n) - self.A
            rhs = np.broadcast_to(np.stack([self.H, self.B], axis=1).astype(complex), (omega.size, n, 2))
            x = np.linalg.solve(pencil, rhs)
            return x[..., 0], x[..., 1]
        from ..linear.quasipolynomial import characteristic_matrix

        x = np.empty((omega.size, n, 2), dtype=complex)
        for start in range(0, omega.size, _CHUNK):
            jw = 1j * omega[start:start + _CHUNK]
            pencil = characteristic_matrix([(d, A) for d, A, _ in self.terms], jw)
            h = sum(np.exp(-jw * d)[:, None] * H.ravel() for d, _, H in self.terms)
            b = np.exp(-jw * self.feedback_delay)[:, None] * self.B
            x[start:start + jw.size] = np.linalg.solve(pencil, np.stack([h, b], axis=2))
        return x[..., 0], x[..., 1]

    def coefficients(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``[N0, N1, N2, D1, D2]`` at ``omega``, shape ``(5, F)``: two solves per frequency."""
        xh, xb = self._solutions(np.asarray(omega, dtype=float).ravel())
        n0, cb = xh @ self.C, xb @ self.C
        return np.stack([n0, cb * xh[:, self.s] - n0 * xb[:, self.s], cb * xh[:, self.v] - n0 * xb[:, self.v],
                         -xb[:, self.s], -xb[:, self.v]])

    def evaluate(self, omega: ArrayLike, mu: float, k: float) -> NDArray[np.complex128]:
        """``G(j omega)`` at one gain pair."""
        n0, n1, n2, d1, d2 = self.coefficients(omega)
        return (n0 + mu * n1 + k * n2) / (1.0 + mu * d1 + k * d2)

    def quadratic_forms(self, omega: ArrayLike, limit: float = 1.0) -> NDArray[np.float64]:
        """``|N|^2 - limit^2 |D|^2`` as a quadratic in ``(mu, k)``: shape ``(6, F)``.

        Rows are the coefficients of ``1, mu, k, mu^2, mu k, k^2``; the form is ``<= 0`` iff
        ``|G(j omega)| <= limit``.
        """
        n0, n1, n2, d1, d2 = self.coefficients(omega)
        return _forms((n0, n1, n2), (np.ones_like(d1), d1, d2), limit)

    def _series(self, order: int) -> tuple[NDArray[np.float64], ...]:
        """Taylor coefficients at 0 of ``C x_h, x_h[s], x_h[v], C x_b, x_b[s], x_b[v]``, each ``(order,)``."""
        outputs = (self.C, _unit(self.C.size, self.s), _unit(self.C.size, self.v))
        if not self.delayed:
            xh = _series(self.A, self.H, order)
            xb = _series(self.A, self.B, order)
            return xh @ self.C, xh[:, self.s], xh[:, self.v], xb @ self.C, xb[:, self.s], xb[:, self.v]
        from ..linear.delayed import DelayedStateSpace

        n = self.C.size
        zero_h, zero_a = np.zeros((n, 1)), np.zeros((n, n))
        by_b = tuple((d, A, zero_h) for d, A, _ in self.terms) + ((self.feedback_delay, zero_a, self.B),)
        return tuple(DelayedStateSpace(terms, out.reshape(1, -1)).taylor(order)
                     for terms in (self.terms, by_b) for out in outputs)

    def taylor(self, order: int = 3) -> NDArray[np.float64]:
        """Taylor coefficients at ``s = 0`` of ``[N0, N1, N2, D1, D2]``, shape ``(5, order)``."""
        try:
            n0, hs, hv, cb, bs, bv = self._series(order)
        except np.linalg.LinAlgError:
            raise AnalysisError(f"the closed loop with the gains other than vehicle {self.vary}'s is singular "
                                "(a pole at s = 0): its low-frequency expansion does not exist") from None

        def product(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.convolve(a, b)[:order]

        return np.stack([n0, product(cb, hs) - product(n0, bs), product(cb, hv) - product(n0, bv), -bs, -bv])

    def low_frequency_form(self) -> NDArray[np.float64]:
        """The ``w^2`` coefficient of ``|N(jw)|^2 - |D(jw)|^2`` as a quadratic in ``(mu, k)`` (6 numbers).

        It has the sign of ``c`` in ``|G|^2 = 1 + c w^2 + ...`` (``|D(0)|^2 > 0``).
        """
        t = self.taylor(3)
        n = [np.array([t[0, i], t[1, i], t[2, i]]) for i in range(3)]
        d = [np.array([1.0 if i == 0 else 0.0, t[3, i], t[4, i]]) for i in range(3)]
        matrix = (np.outer(n[1], n[1]) - np.outer(n[0], n[2]) - np.outer(n[2], n[0])
                  - np.outer(d[1], d[1]) + np.outer(d[0], d[2]) + np.outer(d[2], d[0]))
        return _pack(matrix)

    def characteristic_parts(self) -> NDArray[np.float64]:
        """``[p0, p_s - p0, p_v - p0]``: ``det(sI - A_cl) = p0 + mu (p_s - p0) + k (p_v - p0)``, shape ``(3, n + 1)``.

        Delay-free only (with delays the characteristic function is no polynomial).
        """
        if self.delayed:
            raise AnalysisError("with delays the characteristic function is a quasi-polynomial, not a polynomial: "
                                "decide plant stability by its crossings (symplatoon.lcc.crossings)")
        p0 = np.real(np.poly(self.A))
        ps = np.real(np.poly(self.A + np.outer(self.B, _unit(self.A.shape[0], self.s))))
        pv = np.real(np.poly(self.A + np.outer(self.B, _unit(self.A.shape[0], self.v))))
        return np.stack([p0, ps - p0, pv - p0])

    def characteristic(self, mu: float, k: float) -> NDArray[np.float64]:
        """Coefficients of ``det(sI - A_cl)`` at one gain pair, highest power first."""
        p = self.characteristic_parts()
        return p[0] + mu * p[1] + k * p[2]

    def spectral_abscissa(self, mu: float, k: float) -> float:
        """The rightmost characteristic root's real part at one gain pair (eigenvalues, or the quasi-polynomial's)."""
        update = np.outer(self.B, mu * _unit(self.B.size, self.s) + k * _unit(self.B.size, self.v))
        if not self.delayed:
            from ..linear.state_space import spectral_abscissa

            return spectral_abscissa(self.A + update)
        from ..linear.quasipolynomial import spectral_abscissa_delayed

        return spectral_abscissa_delayed([(d, A) for d, A, _ in self.terms] + [(self.feedback_delay, update)])


def _delays(delays: Any) -> Delays:
    return as_delays(delays, none_is_zero=True)


def _unit(n: int, i: int) -> NDArray[np.float64]:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _series(A: NDArray[np.float64], x: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Taylor coefficients of ``(sI - A)^-1 x`` at 0: ``-A^-(k+1) x``, shape ``(order, n)``."""
    out = np.empty((order, x.size))
    current = x
    for i in range(order):
        current = np.linalg.solve(A, current)
        out[i] = -current
    return out


def _pack(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """Symmetric 3x3 form over ``(1, mu, k)`` -> coefficients of ``1, mu, k, mu^2, mu k, k^2``."""
    m = 0.5 * (matrix + matrix.T)
    return np.array([m[0, 0], 2 * m[0, 1], 2 * m[0, 2], m[1, 1], 2 * m[1, 2], m[2, 2]])


def _forms(n: tuple[Any, ...], d: tuple[Any, ...], limit: float) -> NDArray[np.float64]:
    """Per frequency, the coefficients of ``|n . z|^2 - limit^2 |d . z|^2`` with ``z = (1, mu, k)``."""
    r = limit * limit

    def entry(a: int, b: int) -> NDArray[np.float64]:
        return np.real(np.conj(n[a]) * n[b]) - r * np.real(np.conj(d[a]) * d[b])

    return np.stack([entry(0, 0), 2 * entry(0, 1), 2 * entry(0, 2), entry(1, 1), 2 * entry(1, 2), entry(2, 2)])
