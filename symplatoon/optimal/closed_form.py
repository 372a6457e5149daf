"""The closed-form platoon responses of the criterion-optimal NLP around a reference gain: ``G(jw; K)`` and its Taylor
coefficients (delay-free, :class:`DelayFreeShape`, or with delays, :class:`DelayedShape`), the gap responses of
the spacing constraint, the characteristic polynomial of the Routh constraint.

``B`` has rank one, so a gain change ``dK = K - K0`` is a rank-one update of the characteristic matrix. Delay-free,
``Delta(s) = sI - A + B K``; with delays (:func:`~symplatoon.traffic.responses.delayed_closed_loop`)
``Delta(s) = sI - sum_k A_k e^{-s tau_k} + B (K o phi(s))``, where ``phi_j(s) = e^{-s d_j}`` is the delay of the
CAV's feedback on state ``j`` (:func:`~symplatoon.traffic.responses.feedback_delay`) and the HDV rows sit in the
``A_k``; the input is ``N(s) = sum_k H_k e^{-s tau_k}``. In both cases ``dK`` enters as ``B (dK o phi)``, and
``(dK o phi) v = dK (phi o v)``, so with ``R0 = Delta0^-1`` (the reference gain's) the Sherman-Morrison formula gives

    G(s; K) = (C R0 N + dK (phi o alpha)) / (1 + dK (phi o R0 B)),   alpha = (C R0 N) R0 B - (C R0 B) R0 N,

a ratio of two affine functions of ``dK`` (``phi = 1``, ``N = H`` without delays). The gap of vehicle ``i`` is
``S_i = (e_i' R0 H + dK (e_i' R0 H R0 B - e_i' R0 B R0 H)) / (1 + dK R0 B)`` the same way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..traffic.delays import Delays
from ..traffic.plant import PlatoonPlant
from ..traffic.responses import delayed_closed_loop, feedback_delay

__all__ = ["DelayFreeShape", "DelayedShape", "PadeRouth"]


class DelayFreeShape:
    """Numeric data of one delay-free platoon around its reference gain: what makes ``G(jw; K)`` closed form.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> from symplatoon.traffic.responses import closed_loop
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.mpf(2))
    >>> K0 = setup.gain(plant)
    >>> shape = DelayFreeShape(plant, K0, np.ones(4, dtype=bool), 0.1)
    >>> num, den = shape.response_data(np.array([0.5]))
    >>> bool(np.isclose(num[0, 0] / den[0, 0], closed_loop(plant, K0).frequency_response([0.5])[0]))
    True
    """

    def __init__(self, plant: PlatoonPlant, reference: NDArray[np.float64], mask: NDArray[np.bool_],
                 margin: float) -> None:
        self.plant, self.reference, self.mask = plant, reference.reshape(-1), mask.reshape(-1)
        A0 = plant.closed_loop_matrix(reference)
        n = plant.n_states
        self.A0, self.n = A0, n
        B, H, C = plant.B.reshape(n), plant.H.reshape(n), plant.C.reshape(n)
        self.B, self.H, self.C = B, H, C
        # Taylor series of R0(s) v = -(X + s X^2 + s^2 X^3) v, X = A0^-1
        rB, rH = [], []
        xB, xH = B.copy(), H.copy()
        for _ in range(3):
            xB, xH = np.linalg.solve(A0, xB), np.linalg.solve(A0, xH)
            rB.append(-xB)
            rH.append(-xH)
        a = [C @ r for r in rH]
        b = [C @ r for r in rB]
        self.taylor_num = [np.concatenate(([a[k]], sum(a[i] * rB[k - i] - b[i] * rH[k - i] for i in range(k + 1))))
                           for k in range(3)]
        self.taylor_den = [np.concatenate(([1.0 if k == 0 else 0.0], rB[k])) for k in range(3)]
        # characteristic polynomial det(sI - A0 + B dK) = p0 + sum_j dK_j (poly(A0 - B e_j') - p0), then s = z - margin
        self.charpoly = _shifted_basis(A0, [A0 - np.outer(B, np.eye(n)[j]) for j in range(n)], margin)

    def _solves(self, omega: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
        """``R0(jw) B`` and ``R0(jw) H`` per frequency, (F, n) each."""
        n = self.n
        jw = 1j * omega[:, None, None] * np.eye(n) - self.A0
        X = np.linalg.solve(jw, np.repeat(np.stack([self.B, self.H], axis=1)[None].astype(complex), omega.size, 0))
        return X[:, :, 0], X[:, :, 1]

    def response_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Rows ``[C R0 H, alpha]`` (numerator) and ``[1, R0 B]`` (denominator) per frequency: (2, n + 1, F)."""
        rB, rH = self._solves(omega)
        a, b = rH @ self.C, rB @ self.C
        alpha = a[:, None] * rB - b[:, None] * rH
        num = np.concatenate([a[:, None], alpha], axis=1).T
        den = np.concatenate([np.ones((omega.size, 1)), rB], axis=1).T
        return np.stack([num, den])

    def spacing_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Per vehicle, the numerator and denominator rows of its gap response ``S_i(jw; K)``: (m, 2, n + 1, F).

        ``omega`` may hold 0 (``R0(0) = -A0^-1``).

        Examples
        --------
        >>> from symplatoon.setup import TrafficSetup
        >>> from symplatoon.traffic.topology import Topology
        >>> from symplatoon.linear.state_space import frequency_response
        >>> setup = TrafficSetup()
        >>> plant = setup.plant(Topology.msl(2))
        >>> K0 = setup.gain(plant)
        >>> data = DelayFreeShape(plant, K0, np.ones(4, dtype=bool), 0.1).spacing_data(np.array([0.0, 0.3]))
        >>> direct = frequency_response(plant.closed_loop_matrix(K0), plant.H, np.eye(4)[[2]], [0.0, 0.3])
        >>> bool(np.allclose(data[1, 0, 0] / data[1, 1, 0], direct))
        True
        """
        return _state_rows(*self._solves(omega), np.ones((omega.size, self.n)), self.plant.m, 0)

    def acceleration_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Per vehicle, the numerator and denominator rows of its acceleration response ``j w V_i(jw; K)``
        (``V_i``: its velocity per unit velocity of the vehicle ahead of the platoon): (m, 2, n + 1, F).

        Examples
        --------
        >>> from symplatoon.setup import TrafficSetup
        >>> from symplatoon.traffic.topology import Topology
        >>> from symplatoon.linear.state_space import frequency_response
        >>> setup = TrafficSetup()
        >>> plant = setup.plant(Topology.msl(2))
        >>> K0 = setup.gain(plant)
        >>> data = DelayFreeShape(plant, K0, np.ones(4, dtype=bool), 0.1).acceleration_data(np.array([0.0, 3.0]))
        >>> direct = frequency_response(plant.closed_loop_matrix(K0), plant.H, np.eye(4)[[1]], [0.0, 3.0])
        >>> bool(np.allclose(data[0, 0, 0] / data[0, 1, 0], 1j * np.array([0.0, 3.0]) * direct))
        True
        """
        rows = _state_rows(*self._solves(omega), np.ones((omega.size, self.n)), self.plant.m, 1)
        rows[:, 0] *= 1j * omega
        return rows


class DelayedShape:
    """Numeric data of one platoon with delays around its reference gain (module docs): ``G(jw; K)`` closed form.

    Parameters
    ----------
    plant : PlatoonPlant
        Its HDV blocks may be another driver's (a point of a parameter box); ``reference`` is the nominal gain.
    reference : ndarray
        ``K0``, ``(1, 2m)``.
    mask : ndarray of bool
        The gain entries that are decision variables.
    delays : Delays

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.msl(2))
    >>> K0 = setup.gain(plant)
    >>> delays = Delays(hdv=0.3, cav=0.1)
    >>> num, den = DelayedShape(plant, K0, np.ones(4, dtype=bool), delays).response_data(np.array([0.5]))
    >>> exact = delayed_closed_loop(plant, K0, delays).frequency_response([0.5])[0]
    >>> bool(np.isclose(num[0, 0] / den[0, 0], exact, rtol=1e-12))
    True
    """

    def __init__(self, plant: PlatoonPlant, reference: NDArray[np.float64], mask: NDArray[np.bool_],
                 delays: Delays) -> None:
        self.plant, self.reference, self.mask = plant, reference.reshape(-1), mask.reshape(-1)
        n = plant.n_states
        self.n = n
        model = delayed_closed_loop(plant, self.reference.reshape(1, -1), delays)
        self.terms = [(d, A, H.reshape(n)) for d, A, H in model.terms]
        self.B, self.C = plant.B.reshape(n), plant.C.reshape(n)
        self.feedback_delays = np.array([feedback_delay(plant.platoon, j, delays) for j in range(n)])
        self.taylor_num, self.taylor_den = self._taylor(3)

    def _taylor(self, order: int) -> tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]]:
        """Taylor coefficients at ``s = 0`` of the numerator and denominator rows (``e^{-s d}`` expanded)."""
        n = self.n
        M = [-sum(A * (-d) ** k for d, A, _ in self.terms) / math.factorial(k) + (np.eye(n) if k == 1 else 0.0)
             for k in range(order)]
        N = [sum(H * (-d) ** k for d, _, H in self.terms) / math.factorial(k) for k in range(order)]
        rB: list[NDArray[np.float64]] = []
        rN: list[NDArray[np.float64]] = []
        for k in range(order):
            rB.append(np.linalg.solve(M[0], (self.B if k == 0 else 0.0)
                                      - sum((M[i] @ rB[k - i] for i in range(1, k + 1)), np.zeros(n))))
            rN.append(np.linalg.solve(M[0], N[k] - sum((M[i] @ rN[k - i] for i in range(1, k + 1)), np.zeros(n))))
        a = [float(self.C @ r) for r in rN]
        b = [float(self.C @ r) for r in rB]
        alpha = [sum(a[i] * rB[k - i] - b[i] * rN[k - i] for i in range(k + 1)) for k in range(order)]
        phi = [(-self.feedback_delays) ** k / math.factorial(k) for k in range(order)]
        num = [np.concatenate(([a[k]], sum(phi[i] * alpha[k - i] for i in range(k + 1)))) for k in range(order)]
        den = [np.concatenate(([1.0 if k == 0 else 0.0], sum(phi[i] * rB[k - i] for i in range(k + 1))))
               for k in range(order)]
        return num, den

    def _solves(self, omega: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray[np.complex128],
                                                          NDArray[np.complex128]]:
        """``R0(jw) B``, ``R0(jw) N(jw)`` (F, n each) and the feedback phases ``phi(jw)`` (F, n)."""
        n = self.n
        phases = {d: np.exp(-1j * omega * d) for d, _, _ in self.terms}
        delta = 1j * omega[:, None, None] * np.eye(n) - sum(A[None] * phases[d][:, None, None]
                                                           for d, A, _ in self.terms)
        inputs = sum(H[None] * phases[d][:, None] for d, _, H in self.terms)
        X = np.linalg.solve(delta, np.stack([np.broadcast_to(self.B, (omega.size, n)).astype(complex), inputs],
                                            axis=2))
        return X[:, :, 0], X[:, :, 1], np.exp(-1j * omega[:, None] * self.feedback_delays[None, :])

    def response_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Rows ``[C R0 N, phi o alpha]`` (numerator) and ``[1, phi o R0 B]`` (denominator) per frequency:
        (2, n + 1, F)."""
        rB, rN, phi = self._solves(omega)
        a, b = rN @ self.C, rB @ self.C
        alpha = a[:, None] * rB - b[:, None] * rN
        num = np.concatenate([a[:, None], phi * alpha], axis=1).T
        den = np.concatenate([np.ones((omega.size, 1)), phi * rB], axis=1).T
        return np.stack([num, den])

    def spacing_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Per vehicle, the numerator and denominator rows of its gap response ``S_i(jw; K)`` with the delays:
        (m, 2, n + 1, F), as :meth:`DelayFreeShape.spacing_data` (``omega`` may hold 0).

        Examples
        --------
        >>> import dataclasses
        >>> from symplatoon.setup import TrafficSetup
        >>> from symplatoon.traffic.topology import Topology
        >>> setup = TrafficSetup()
        >>> plant = setup.plant(Topology.msl(3))
        >>> K0, delays = setup.gain(plant), Delays(hdv=0.3)
        >>> data = DelayedShape(plant, K0, np.ones(6, dtype=bool), delays).spacing_data(np.array([0.0, 2.0]))
        >>> gap = dataclasses.replace(delayed_closed_loop(plant, K0, delays), C=np.eye(6)[[4]])
        >>> bool(np.allclose(data[2, 0, 0] / data[2, 1, 0], gap.frequency_response([0.0, 2.0], method="solve")))
        True
        """
        rB, rN, phi = self._solves(omega)
        return _state_rows(rB, rN, phi, self.plant.m, 0)

    def acceleration_data(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Per vehicle, the numerator and denominator rows of its acceleration response ``j w V_i(jw; K)`` with the
        delays: (m, 2, n + 1, F), as :meth:`DelayFreeShape.acceleration_data`.

        Examples
        --------
        >>> import dataclasses
        >>> from symplatoon.setup import TrafficSetup
        >>> from symplatoon.traffic.topology import Topology
        >>> setup = TrafficSetup()
        >>> plant = setup.plant(Topology.msl(3))
        >>> K0, delays = setup.gain(plant), Delays(hdv=0.3)
        >>> data = DelayedShape(plant, K0, np.ones(6, dtype=bool), delays).acceleration_data(np.array([0.0, 2.0]))
        >>> velocity = dataclasses.replace(delayed_closed_loop(plant, K0, delays), C=np.eye(6)[[3]])
        >>> exact = 1j * np.array([0.0, 2.0]) * velocity.frequency_response([0.0, 2.0], method="solve")
        >>> bool(np.allclose(data[1, 0, 0] / data[1, 1, 0], exact))
        True
        """
        rB, rN, phi = self._solves(omega)
        rows = _state_rows(rB, rN, phi, self.plant.m, 1)
        rows[:, 0] *= 1j * omega
        return rows


def _state_rows(rB: NDArray[np.complex128], rN: NDArray[np.complex128], phi: NDArray[np.complex128], m: int,
                offset: int) -> NDArray[np.complex128]:
    """Per vehicle ``i``, the Sherman-Morrison numerator and denominator rows of state ``2 i + offset`` (0: its gap,
    1: its velocity): ``[e' R0 N, phi o (e' R0 N R0 B - e' R0 B R0 N)]`` over ``[1, phi o R0 B]``, (m, 2, n + 1, F)."""
    den = np.concatenate([np.ones((rB.shape[0], 1)), phi * rB], axis=1).T
    rows = []
    for i in range(m):
        state, push = rN[:, 2 * i + offset], rB[:, 2 * i + offset]
        num = np.concatenate([state[:, None], phi * (state[:, None] * rB - push[:, None] * rN)], axis=1).T
        rows.append(np.stack([num, den]))
    return np.stack(rows)


class PadeRouth:
    """The characteristic polynomial of a delayed platoon with its delays replaced by ``(2, 2)`` Pade approximants
    (:meth:`DelayedStateSpace.pade <symplatoon.linear.delayed.DelayedStateSpace.pade>`), affine in the gain, shifted
    by ``margin``: what the NLP's Routh column steers the delayed closed loop with.

    Affine only when every feedback column of the CAV has the same delay (``affine``): the gain then enters the
    realization through one column (the CAV's input, or its one delayed copy), a rank-one update as without delays.
    The steering is approximate; the gate is the exact rightmost root (:mod:`symplatoon.optimal.uncertainty`).

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> from symplatoon.traffic.topology import Topology
    >>> setup = TrafficSetup()
    >>> plant = setup.plant(Topology.msl(2))
    >>> routh = PadeRouth(plant, setup.gain(plant), Delays(hdv=0.3), 0.1)
    >>> routh.affine, routh.charpoly.shape  # 4 states and two per delayed law row (2 rows)
    (True, (5, 9))
    >>> PadeRouth(plant, setup.gain(plant), Delays(hdv=0.3, cav=0.1), 0.1).affine  # own states undelayed, others not
    False
    """

    #: Degree of each Pade approximant.
    ORDER = 2

    def __init__(self, plant: PlatoonPlant, reference: NDArray[np.float64], delays: Delays, margin: float) -> None:
        n = plant.n_states
        K0 = reference.reshape(1, -1)
        self.affine = len({feedback_delay(plant.platoon, j, delays) for j in range(n)}) == 1
        self.charpoly = np.zeros((0, 0))
        if self.affine:
            realized = [delayed_closed_loop(plant, K0 + np.eye(n)[[j]], delays).pade(self.ORDER).A for j in range(n)]
            self.charpoly = _shifted_basis(delayed_closed_loop(plant, K0, delays).pade(self.ORDER).A, realized, margin)


def _shifted_basis(A0: NDArray[np.float64], moved: Sequence[NDArray[np.float64]], margin: float) -> NDArray[np.float64]:
    """Rows ``p0, p_1 - p0, ..., p_n - p0`` of the characteristic polynomials ``det(sI - A)`` of ``A0`` and of each
    ``moved[j]`` (the closed loop with gain entry ``j`` raised by one), in ``z = s + margin`` (highest first)."""
    p0 = np.real(np.poly(A0))
    basis = [p0] + [np.real(np.poly(A)) - p0 for A in moved]
    size = p0.size - 1
    shift = [np.poly1d([1.0, -margin]) ** (size - i) for i in range(size + 1)]
    return np.array([_compose(c, shift) for c in basis])


def _compose(coefficients: NDArray[np.float64], shift: Sequence[np.poly1d]) -> NDArray[np.float64]:
    """Coefficients of ``p(z - margin)`` from those of ``p(s)`` (highest first); ``shift[i] = (z - margin)^(n - i)``."""
    n = coefficients.size - 1
    total = np.poly1d([0.0])
    for c, power in zip(coefficients, shift):
        total = total + c * power
    out = np.zeros(n + 1)
    out[n + 1 - total.coeffs.size:] = total.coeffs
    return out
