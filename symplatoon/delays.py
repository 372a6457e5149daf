"""Time delays: human reaction time, V2V communication delay, actuation delay.

**Delayed models.** A vehicle's kinematics ``ds~_i/dt = v~_{i-1} - v~_i`` carry no delay. Its
acceleration acts on delayed information:

- an HDV (Orosz's form): ``dv~_i/dt(t) = a1 s~_i(t - tau) - a2 v~_i(t - tau) + a3 v~_{i-1}(t - tau)``;
- the independent CAV (CACC) with ``sigma`` on the same three terms;
- a platoon's CAV: its feedback ``-K x`` on the *other* vehicles' states is delayed by
  ``sigma`` (V2V data), on its own two states by ``actuation``. Under the ``"add"`` law its
  HDV part ``a1 s~ - a2 v~ + a3 v~_ahead`` is delayed by ``tau``, like an HDV's: the
  additive law keeps the human-like base law and only adds the connected feedback, so it
  reacts to it as a human would (a modelling choice; with ``tau = sigma`` nothing depends on it).

Each sub-system becomes ``dx/dt = sum_k A_k x(t - tau_k) + sum_k H_k v~_p(t - tau_k)``,
``y = C x`` (:class:`DelayedStateSpace`), split row by row from the same block pattern as
the delay-free model (:func:`~symplatoon.platoon.block_pattern`), so the HDV blocks are
written once. Its frequency response
``C (jw I - sum_k A_k e^{-jw tau_k})^-1 sum_k H_k e^{-jw tau_k}`` is exact (no Pade).

The designs are computed on the delay-free model and evaluated with the delays. With every
delay of a sub-system zero, :func:`delayed_subsystem_model` returns today's
:class:`~symplatoon.transfer.StateSpaceResponse`, so zero delays reproduce every number bit
for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import integer, real
from .errors import ParameterError
from .models.base import Linearization
from .platoon import PlatoonPlant, assemble, vehicle_chain
from .quasipolynomial import DEFAULT_NODES, rightmost_roots
from .setup import Delays, TrafficSetup
from .topology import Platoon, SubsystemKey
from .transfer import SisoResponse, StateSpaceResponse, _check_omega

__all__ = ["Delays", "DelayedStateSpace", "delayed_closed_loop", "delayed_subsystem_model", "feedback_delay", "pade_realisation"]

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
    >>> G = DelayedStateSpace.car_following(range_policy().linearize(15.0), 0.6)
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

    @classmethod
    def car_following(cls, linearization: object, delay: float) -> DelayedStateSpace:
        """One vehicle of linearized law (eq. 5) reacting after ``delay`` (HDV: tau, CACC: sigma).

        Examples
        --------
        >>> from symplatoon.models import ovm
        >>> G = DelayedStateSpace.car_following(ovm().linearize(15.0), 0.0)
        >>> bool(np.allclose(G.frequency_response([0.45]), G.delay_free.frequency_response([0.45]), atol=1e-14))
        True
        """
        A, H, C = vehicle_chain(1, *linearization.alphas)  # type: ignore[attr-defined]
        return cls(_split_rows(np.array(A, dtype=float), np.array(H, dtype=float).reshape(-1, 1), delay),
                   np.array(C, dtype=float).reshape(1, -1))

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

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``C (jw I - sum A_k e^{-jw tau_k})^-1 sum H_k e^{-jw tau_k}``, batched solves over ``omega``."""
        return _delayed_response([(d, A[None], H[None]) for d, A, H in self.terms], self.C, _check_omega(omega))[0]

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
        >>> G = DelayedStateSpace.car_following(lin, 0.6)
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
        """Rightmost roots of ``det(s I - sum A_k e^{-s tau_k})``; see :func:`~symplatoon.quasipolynomial.rightmost_roots`."""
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
        of :func:`control.pade`, realised as a cascade of all-pass sections: ``order * |R_k|``
        extra states per delay. A zero delay adds none, and neither does a delay so small that
        ``tau * sum_k ||A_k||`` is below ``sqrt(eps)`` (1.5e-8): its approximant's poles, about
        ``order / tau``, would swamp the system's scale and the model would keep an error of about
        ``eps / (tau sum_k ||A_k||)``, more than the ``tau sum_k ||A_k||`` of ``e^{-s tau} ~ 1``
        (at ``tau = 1e-20`` the realised model has a root at +4e4).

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
        >>> G = DelayedStateSpace.car_following(range_policy().linearize(15.0), 0.6)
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
            a, b, c, d = pade_realisation(0.0 if negligible else delay, order)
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


def delayed_subsystem_model(setup: TrafficSetup, key: SubsystemKey, *, members: Sequence[Linearization] | None = None,
                            gain: NDArray[np.float64] | None = None) -> StateSpaceResponse | DelayedStateSpace:
    """The closed loop of one sub-system kind with the setup's delays (module docs).

    Returns today's :class:`~symplatoon.transfer.StateSpaceResponse` when none of the delays
    that act on this sub-system is positive. ``members`` gives the HDVs of ``"hdv"`` (one) or
    of a platoon (``size - 1``, front to back) their own linearizations, as in
    :func:`~symplatoon.platoon.assemble` (heterogeneous drivers); ``gain`` replaces the
    platoon's design. With ``members``, an internally unstable platoon is returned, not refused.

    Examples
    --------
    >>> from symplatoon.setup import TrafficSetup
    >>> setup = TrafficSetup(delays=Delays(hdv=0.5))
    >>> type(delayed_subsystem_model(setup, "hdv")).__name__, type(delayed_subsystem_model(setup, "cav")).__name__
    ('DelayedStateSpace', 'StateSpaceResponse')
    >>> model = delayed_subsystem_model(setup, Platoon(0, 2, "add"))
    >>> [delay for delay, _, _ in model.terms], round(model.dc_gain, 12)
    ([0.0, 0.5], 1.0)

    The same platoon whose two HDVs are slower drivers (the gain stays the nominal design):

    >>> from symplatoon.models import ovm
    >>> slow = ovm(alpha=0.5).linearize(15.0)
    >>> mixed = delayed_subsystem_model(setup, Platoon(0, 2, "add"), members=[slow, slow])
    >>> round(float(mixed.terms[1][1][5, 4]), 6), mixed.is_internally_stable
    (0.785398, True)
    """
    from .transfer import car_following_state_space

    delays = setup.delays
    if key == "hdv":
        lin = setup.hdv_linearization if members is None else _single(members)
        if not delays.hdv:
            return car_following_state_space(lin)
        return DelayedStateSpace.car_following(lin, delays.hdv)
    if key == "cav":
        if members is not None or gain is not None:
            raise ParameterError("members, gain: the independent CAV has neither HDVs nor a platoon gain")
        if not delays.cav:
            return car_following_state_space(setup.cav_linearization)
        return DelayedStateSpace.car_following(setup.cav_linearization, delays.cav)
    if isinstance(key, Platoon):
        if members is None and gain is None and not delays.any:
            return setup.closed_loop(key)
        plant = setup.plant(key) if members is None else assemble(key, setup.hdv_linearization, members)
        if gain is None:  # the design on the nominal plant
            gain = setup.gain(plant if members is None else setup.plant(key))
        K = np.asarray(gain, dtype=float).reshape(1, -1)
        if not delays.any:
            return StateSpaceResponse(A=plant.closed_loop_matrix(K), H=plant.H, C=plant.C)
        return delayed_closed_loop(plant, K, delays)
    raise ParameterError(f"sub-system must be 'hdv', 'cav' or a Platoon; got {key!r}")


def pade_realisation(delay: float, order: int) -> tuple[NDArray[np.float64], ...]:
    """``(a, b, c, d)`` with ``c (sI - a)^-1 b + d`` the ``(order, order)`` Pade approximant of ``e^{-s delay}``.

    The diagonal approximant is all-pass, ``den(-s) / den(s)`` (:func:`control.pade` gives
    ``den``), so it is the product of sections ``(-s - r) / (s - r)`` over the roots ``r`` of
    ``den``; a real root is one state, a complex pair two in real rotation form. Realised as
    their cascade, which stays well conditioned where the companion form of ``den`` (its
    coefficients span ``(order / delay)^order``) loses every digit. Empty ``a`` and ``d = 1``
    for a zero delay.

    Examples
    --------
    >>> a, b, c, d = pade_realisation(0.5, 1)           # (1 - s/4) / (1 + s/4) = -1 + 8 / (s + 4)
    >>> a.tolist(), b.tolist(), c.tolist(), d
    ([[-4.0]], [[1.0]], [[8.0]], -1.0)
    >>> a, b, c, d = pade_realisation(0.5, 4)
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


def feedback_delay(platoon: Platoon, state: int, delays: Delays) -> float:
    """The delay of a platoon CAV's feedback on state ``state``: ``actuation`` on its own two, ``sigma`` on the others.

    Examples
    --------
    >>> feedback_delay(Platoon(1, 1, "add"), 2, Delays(cav=0.2, actuation=0.05)), feedback_delay(Platoon(1, 1, "add"), 0, Delays(cav=0.2))
    (0.05, 0.2)
    """
    return delays.actuation if _own_states(platoon)[state] else delays.cav


def _own_states(platoon: Platoon) -> NDArray[np.bool_]:
    own = np.zeros(2 * platoon.size, dtype=bool)
    own[2 * platoon.cav_index:2 * platoon.cav_index + 2] = True
    return own


def delayed_closed_loop(plant: PlatoonPlant, K: ArrayLike, delays: Delays) -> DelayedStateSpace:
    """The closed loop of ``plant`` under ``u = -K x`` with ``delays`` (module docs), whatever ``K`` was designed on.

    The HDV law rows of ``plant.A`` (and the CAV's under ``"add"``) are delayed by ``tau``, the
    feedback ``-B K`` by :func:`feedback_delay` column by column.

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> from symplatoon.platoon import assemble
    >>> plant = assemble(Platoon(1, 1, "add"), ovm().linearize(15.0))
    >>> K = np.array([[0.0, 0.0, 0.0, 0.5, 0.0, 0.0]])
    >>> model = delayed_closed_loop(plant, K, Delays(hdv=0.3, cav=0.1))
    >>> [delay for delay, _, _ in model.terms]
    [0.0, 0.1, 0.3]
    >>> bool(np.array_equal(model.delay_free.A, plant.closed_loop_matrix(K)))
    True
    """
    K = np.asarray(K, dtype=float).reshape(1, -1)
    terms = _split_rows(plant.A, plant.H, delays.hdv)
    feedback = -plant.B @ K  # only the CAV's velocity row
    own = _own_states(plant.platoon)
    zero_h = np.zeros((plant.n_states, 1))
    terms.append((delays.actuation, np.where(own[None, :], feedback, 0.0), zero_h))
    terms.append((delays.cav, np.where(own[None, :], 0.0, feedback), zero_h))
    return DelayedStateSpace(tuple(terms), plant.C)


def _single(members: Sequence[Linearization]) -> Linearization:
    if len(members) != 1 or not isinstance(members[0], Linearization):
        raise ParameterError(f"members: the independent HDV takes 1 Linearization; got {len(members)} values")
    return members[0]
