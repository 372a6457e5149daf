"""The delayed ring: its quasi-polynomial terms, dense and mode by mode.

**The delay model** is :mod:`symplatoon.traffic.delays`'s, on the ring: the kinematics
``ds~_i/dt = v~_{i-1} - v~_i`` carry no delay; an HDV's acceleration
``a1 s~_i - a2 v~_i + a3 v~_{i-1}`` acts on states ``tau`` old (``Delays.hdv``); a CAV's feedback
``-K x`` acts on the other vehicles' states ``sigma`` old (``Delays.cav``, V2V data) and on its own
two states ``(s~_c, v~_c)`` ``actuation`` old; under the ``"add"`` law its HDV part is delayed by
``tau``, like an HDV's. The ring is then ``dx/dt = sum_k A_k x(t - tau_k)``
(:func:`ring_delay_terms`), one matrix per distinct delay, whose rightmost characteristic roots
:func:`~symplatoon.linear.quasipolynomial.rightmost_roots` finds.

**The conserved mode.** Only the undelayed term holds the kinematic rows, and their sum vanishes
(``d' A_0 = 0`` for the total spacing ``d = [1, 0, 1, 0, ...]``); the delayed terms have no gap row
(``d' A_k = 0``). So ``d' Delta(s) = s d'``: ``s = 0`` is a root of every delayed ring, and every
other root is one of the terms reduced to the invariant subspace ``sum_i s~_i = 0``,
``E A_k T`` (:func:`reduced_delay_terms`, with :class:`~symplatoon.ring.plant.ReducedRing`'s ``E``
and ``T``).

**Identical HDVs, mode by mode.** On a ring of ``N`` identical HDVs the ansatz
``x_i = z^i x`` with ``z = exp(i 2 pi k / N)`` (vehicle ``i`` follows ``i - 1``, so
``v~_{i-1} = conj(z) v~_i``) splits the ring into ``N`` two-state modes
``lambda^2 + exp(-lambda tau) [(a2 - a3 conj(z)) lambda + a1 (1 - conj(z))] = 0``. Their
coefficients are complex, and the quasi-polynomial machinery is real: mode ``k`` and mode
``N - k`` (whose ``z`` is the conjugate) form one real four-state system, ``[[Re M, -Im M],
[Im M, Re M]]`` for every term ``M`` (:func:`mode_delay_terms`), whose roots are those of both.
Mode ``0`` is ``lambda (lambda + (a2 - a3) exp(-lambda tau)) = 0``: the conserved ``0`` and the
scalar ``v' = -(a2 - a3) v(t - tau)``; mode ``N / 2`` (``N`` even, ``z = -1``) is real.
:func:`delayed_mode_roots` solves the ``N // 2 + 1`` small systems, ``O(N)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..linear.quasipolynomial import DEFAULT_NODES, rightmost_roots
from ..models.base import Linearization
from ..traffic.delays import Delays, as_delays
from .plant import RingPlant

__all__ = ["ring_delay_terms", "reduced_delay_terms", "mode_delay_terms", "delayed_mode_roots"]

Terms = tuple[tuple[float, NDArray[np.float64]], ...]


def _gain(plant: RingPlant, K: ArrayLike | None) -> NDArray[np.float64] | None:
    """``K`` checked against the plant (``closed_loop_matrix`` owns the checks), or None."""
    if K is None:
        return None
    plant.closed_loop_matrix(K)
    return np.asarray(K, dtype=float)


def ring_delay_terms(plant: RingPlant, K: ArrayLike | None = None, delays: Delays | None = None) -> Terms:
    """``(delay, A_k)`` pairs of ``dx/dt = sum_k A_k x(t - tau_k)`` in full coordinates (module notes).

    The terms of equal delays are summed; ``sum_k A_k`` is ``A - B K`` (``A`` without ``K``).
    The undelayed term comes first and is always present (it holds the kinematics).

    Parameters
    ----------
    plant : RingPlant
    K : array (n_cav, 2N), optional
        The CAVs' gain, ``u = -K x``; the open ring when omitted.
    delays : Delays, optional
        No delay when omitted.

    Raises
    ------
    ParameterError
        ``K`` of the wrong shape or not finite; ``delays`` not a :class:`~symplatoon.traffic.delays.Delays`.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(4, (1,), s_eq=17.0).plant
    >>> K = np.ones((1, 8))
    >>> terms = ring_delay_terms(plant, K, Delays(hdv=0.6, cav=0.2, actuation=0.1))
    >>> [d for d, _ in terms]
    [0.0, 0.1, 0.2, 0.6]
    >>> bool(np.allclose(sum(A for _, A in terms), plant.closed_loop_matrix(K)))
    True
    >>> terms[1][1][3].tolist()   # the CAV's own states, s~_1 and v~_1, after the actuation delay
    [0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0]
    """
    if not isinstance(plant, RingPlant):
        raise ParameterError(f"plant must be a RingPlant; got {type(plant).__name__}")
    gain = _gain(plant, K)
    delays = as_delays(delays, none_is_zero=True)
    kinematics = np.zeros_like(plant.A)
    kinematics[0::2] = plant.A[0::2]
    laws = np.zeros_like(plant.A)
    laws[1::2] = plant.A[1::2]  # HDV rows, and a CAV's HDV part under "add" (zero under "replace")
    parts: list[tuple[float, NDArray[np.float64]]] = [(0.0, kinematics), (delays.hdv, laws)]
    if gain is not None:
        feedback = -plant.B @ gain
        own = np.zeros_like(feedback)
        for i in plant.cav_positions:
            own[2 * i + 1, 2 * i:2 * i + 2] = feedback[2 * i + 1, 2 * i:2 * i + 2]
        parts += [(delays.actuation, own), (delays.cav, feedback - own)]
    merged: dict[float, NDArray[np.float64]] = {}
    for delay, matrix in parts:
        merged[delay] = merged[delay] + matrix if delay in merged else matrix.copy()
    return tuple((delay, merged[delay]) for delay in sorted(merged) if delay == 0.0 or np.any(merged[delay]))


def reduced_delay_terms(plant: RingPlant, K: ArrayLike | None = None, delays: Delays | None = None) -> Terms:
    """The terms of :func:`ring_delay_terms` on the subspace ``sum_i s~_i = 0``: ``(delay, E A_k T)``.

    Their characteristic roots are every root of the delayed ring but the conserved ``0``
    (module notes).

    Examples
    --------
    Without delays the one term is the reduced ring's ``A_r - B_r K T``:

    >>> import numpy as np
    >>> from symplatoon.ring.plant import RingRoad
    >>> plant = RingRoad(5, (0,), s_eq=17.0).plant
    >>> K = np.full((1, 10), 0.1)
    >>> [(d, A.shape) for d, A in reduced_delay_terms(plant, K)]
    [(0.0, (9, 9))]
    >>> reduced = plant.reduced()
    >>> bool(np.allclose(reduced_delay_terms(plant, K)[0][1], reduced.A - reduced.B @ reduced.reduced_gain(K)))
    True
    """
    terms = ring_delay_terms(plant, K, delays)
    reduced = plant.reduced()
    return tuple((delay, reduced.E @ A @ reduced.T) for delay, A in terms)


def _mode_count(n_vehicles: int, k: int) -> tuple[int, int]:
    n = integer("n_vehicles", n_vehicles, low=2)
    return n, integer("mode k", k, low=0, high=n // 2)


def mode_delay_terms(linearization: Linearization, n_vehicles: int, k: int, tau: float) -> Terms:
    """Real quasi-polynomial terms of modes ``k`` and ``N - k`` of a ring of identical HDVs (module notes).

    ``k = 0``: the scalar ``v' = -(a2 - a3) v(t - tau)`` (the conserved ``0`` left out);
    ``k = N / 2``: the real two-state mode ``z = -1``; otherwise four states, the real form of
    mode ``k`` (``s' = (conj(z) - 1) v``, ``v' = a1 s(t - tau) - (a2 - a3 conj(z)) v(t - tau)``),
    whose roots are those of mode ``k`` and of its conjugate, mode ``N - k``.

    Parameters
    ----------
    linearization : Linearization
        Every HDV's.
    n_vehicles : int
        N >= 2.
    k : int
        ``0 <= k <= N // 2``.
    tau : float
        Reaction delay, s (>= 0).

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> lin = ovm().linearize(15.0)
    >>> [A.shape for _, A in mode_delay_terms(lin, 6, 1, 0.3)], [d for d, _ in mode_delay_terms(lin, 6, 0, 0.3)]
    ([(4, 4), (4, 4)], [0.3])
    >>> bool(np.isclose(mode_delay_terms(lin, 6, 0, 0.3)[0][1][0, 0], -(lin.alpha2 - lin.alpha3)))
    True
    """
    if not isinstance(linearization, Linearization):
        raise ParameterError(f"linearization must be a Linearization; got {type(linearization).__name__}")
    n, k = _mode_count(n_vehicles, k)
    tau = real("tau", tau, low=0.0)
    a1, a2, a3 = linearization.alphas
    if k == 0:
        return ((tau, np.array([[-(a2 - a3)]])),)
    cz = np.exp(-2j * np.pi * k / n)
    kinematics = np.array([[0.0, cz - 1.0], [0.0, 0.0]])
    law = np.array([[0.0, 0.0], [a1, -(a2 - a3 * cz)]])
    if 2 * k == n:
        pairs = [(0.0, kinematics.real), (tau, law.real)]
    else:
        pairs = [(delay, np.block([[M.real, -M.imag], [M.imag, M.real]]))
                 for delay, M in ((0.0, kinematics), (tau, law))]
    if tau == 0.0:
        return ((0.0, pairs[0][1] + pairs[1][1]),)
    return tuple(pairs)


def delayed_mode_roots(linearization: Linearization, n_vehicles: int, tau: float, *,
                       nodes: int = DEFAULT_NODES, count: int = 6) -> NDArray[np.complex128]:
    """Rightmost roots of a ring of identical HDVs with reaction delay ``tau``, mode by mode, ``O(N)``.

    Every real system of :func:`mode_delay_terms` (``k = 0 .. N // 2``) is solved by
    :func:`~symplatoon.linear.quasipolynomial.rightmost_roots` (its ``count`` rightmost roots in the
    upper half plane); each complex root is returned with its conjugate. The conserved ``0`` is
    left out. Sorted by real part, rightmost first. With ``tau = 0`` these are all ``2N - 1``
    eigenvalues of the reduced ring.

    Examples
    --------
    Mode 0's scalar ``v' = -(a2 - a3) v(t - tau)`` loses stability at ``tau = pi / (2 (a2 - a3))``,
    where its roots cross at ``+- i (a2 - a3)``:

    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> lin = ovm().linearize(15.0)                      # a2 - a3 = 0.6
    >>> roots = delayed_mode_roots(lin, 2, np.pi / (2 * 0.6))
    >>> bool(np.min(np.abs(roots - 0.6j)) < 1e-9)
    True
    """
    n = integer("n_vehicles", n_vehicles, low=2)
    found = []
    for k in range(n // 2 + 1):
        roots = rightmost_roots(mode_delay_terms(linearization, n, k, tau), nodes=nodes, count=count)
        found.append(roots)
    return _with_conjugates(np.concatenate(found))


def _with_conjugates(roots: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Upper-half-plane roots and the conjugates of the complex ones, rightmost first."""
    roots = np.asarray(roots, dtype=complex)
    complex_ = np.abs(roots.imag) > 1e-12 * np.maximum(1.0, np.abs(roots))
    out = np.concatenate([roots, np.conj(roots[complex_])])
    return out[np.lexsort((-out.imag, -out.real))]
