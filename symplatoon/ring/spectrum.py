"""The ring's spectrum without its conserved mode, and its verdict.

:func:`ring_spectrum` returns every mode of the open ring (no gain) or of the closed loop
``A - B K``, *except the conserved one*: the total spacing ``sum_i s~_i`` never changes on a ring
(:mod:`symplatoon.ring.plant`), so ``A`` always has the eigenvalue ``0`` and no law moves it. It is
named in :attr:`RingSpectrum.conserved_mode` and left out of the verdict: the ring is
**asymptotically stable** when every other mode decays, i.e. its spectral abscissa is below
``-tolerance``. This is not string stability (an open-road notion: see
:attr:`~symplatoon.models.base.Linearization.is_string_stable`).

The routes (:attr:`RingSpectrum.method`):

- ``"closed form"``: a ring of identical HDVs (no CAV, every driver the same, no gain, no delay)
  splits into ``N`` modes ``z = exp(i 2 pi k / N)``,
  ``lambda^2 + (a2 - a3 conj(z)) lambda + a1 (1 - conj(z)) = 0`` (:func:`mode_eigenvalues`),
  ``O(N)``; mode ``k = 0`` holds the conserved ``0`` and ``-(a2 - a3)``;
- ``"dense"``: the eigenvalues of the reduced ring ``A_r = E A T`` (or ``A_r - B_r K T``)
  (:class:`~symplatoon.ring.plant.ReducedRing`), ``O(N^3)``;
- ``"delayed closed form"``: identical HDVs with a reaction delay, mode by mode
  (:func:`~symplatoon.ring.delayed.delayed_mode_roots`), ``O(N)``;
- ``"delayed"``: any ring with delays, the rightmost roots of the reduced quasi-polynomial
  (:func:`~symplatoon.ring.delayed.reduced_delay_terms`), ``O((N nodes)^3)``: practical to N of a
  few dozen.

With delays the characteristic equation has infinitely many roots: :attr:`RingSpectrum.eigenvalues`
then holds the rightmost ones found, each complex one with its conjugate.

**The long ring.** For identical HDVs the slowest mode ``k = 1`` has, as ``N -> infinity``,
``Re lambda_1 = -(2 pi / N)^2 a1 (a2^2 - a3^2 - 2 a1) / (2 (a2 - a3)^3) + O(N^-4)`` (expanding the
mode equation in ``1 - conj(z)``): the ring of such drivers is stable for every ``N`` iff
``a2^2 - a3^2 - 2 a1 >= 0`` (:attr:`~symplatoon.models.base.Linearization.hdv_stability_margin`),
the classical condition of mixed-traffic, which is also the open road's string-stability condition.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import ParameterError
from ..linear.quasipolynomial import DEFAULT_NODES, rightmost_roots
from ..models.base import Linearization
from ..traffic.delays import Delays, as_delays
from .delayed import _with_conjugates, delayed_mode_roots, ring_delay_terms
from .plant import RingPlant, RingRoad

__all__ = ["RingSpectrum", "ring_spectrum", "identical_ring_spectrum", "mode_eigenvalues", "RING_STABILITY_RTOL",
           "SPECTRUM_METHODS"]

#: Relative tolerance of the verdict: stable when the abscissa is below ``-RING_STABILITY_RTOL * scale``,
#: ``scale = max(1, ||A - B K||_inf)`` (with delays, of ``sum_k |A_k|``). It keeps a mode that is
#: zero in exact arithmetic (a ``"replace"`` CAV's velocity without feedback, ``dv/dt = 0``) from
#: being called stable or unstable on its rounding error, about ``eps * scale``.
RING_STABILITY_RTOL = 1e-9

#: The routes of :func:`ring_spectrum`.
SPECTRUM_METHODS = ("closed form", "dense", "delayed closed form", "delayed")


@dataclass(frozen=True, eq=False)
class RingSpectrum:
    """The ring's modes but the conserved one, and the verdict.

    Attributes
    ----------
    eigenvalues : ndarray of complex
        Sorted by real part, rightmost first: all ``2N - 1`` modes but the conserved one without
        delays; the rightmost characteristic roots found with delays.
    spectral_abscissa : float
        The largest real part among them, 1/s.
    asymptotically_stable : bool
        ``spectral_abscissa < -tolerance``: every mode but the conserved one decays.
    tolerance : float
        ``RING_STABILITY_RTOL * scale`` (see :data:`RING_STABILITY_RTOL`).
    method : str
        One of :data:`SPECTRUM_METHODS` (module notes).
    n_vehicles : int
        N.
    conserved_mode : float
        ``0.0``: the eigenvalue of the total spacing ``sum_i s~_i``, which no law changes; left out
        of :attr:`eigenvalues` and of the verdict.

    Examples
    --------
    Flow's ring (22 IDM drivers on 230 m) is unstable, by its closed form and by the dense route:

    >>> from symplatoon.models import idm
    >>> flow = RingRoad(22, hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> spectrum = ring_spectrum(flow.plant)
    >>> spectrum.method, round(spectrum.spectral_abscissa, 5), spectrum.asymptotically_stable
    ('closed form', 0.02346, False)
    >>> abs(ring_spectrum(flow.plant, method="dense").spectral_abscissa - spectrum.spectral_abscissa) < 1e-12
    True
    >>> spectrum.eigenvalues.size, spectrum.conserved_mode
    (43, 0.0)
    """

    eigenvalues: NDArray[np.complex128]
    spectral_abscissa: float
    asymptotically_stable: bool
    tolerance: float
    method: str
    n_vehicles: int
    conserved_mode: float = 0.0

    @property
    def verdict(self) -> str:
        """``"asymptotically stable"``, ``"unstable"`` (abscissa above ``tolerance``) or ``"marginal"``."""
        if self.asymptotically_stable:
            return "asymptotically stable"
        return "unstable" if self.spectral_abscissa > self.tolerance else "marginal"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``spectral_abscissa``, ``asymptotically_stable``, ``verdict``, ``tolerance``,
        ``method``, ``n_vehicles``, ``conserved_mode`` and the rightmost eigenvalue as ``[re, im]``."""
        top = complex(self.eigenvalues[0])
        return {"spectral_abscissa": self.spectral_abscissa, "asymptotically_stable": self.asymptotically_stable,
                "verdict": self.verdict, "tolerance": self.tolerance, "method": self.method,
                "n_vehicles": self.n_vehicles, "conserved_mode": self.conserved_mode,
                "rightmost": [top.real, top.imag]}


def mode_eigenvalues(linearization: Linearization, n_vehicles: int) -> NDArray[np.complex128]:
    """Both roots of every mode of a ring of ``N`` identical HDVs (delay-free), shape ``(N, 2)``.

    Row ``k`` solves ``lambda^2 + (a2 - a3 conj(z)) lambda + a1 (1 - conj(z)) = 0`` with
    ``z = exp(i 2 pi k / N)`` (a ring's mode: ``x_i = z^i x_0``, vehicle ``i`` follows ``i - 1``).
    Row ``0`` is ``[-(a2 - a3), 0]``: its second root is the conserved total spacing. Each pair
    comes from the cancellation-free form ``q = -(b + sign sqrt(b^2 - 4c)) / 2``, roots ``q``
    and ``c / q``.

    Examples
    --------
    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> lin = ovm().linearize(15.0)
    >>> roots = mode_eigenvalues(lin, 8)
    >>> roots.shape, roots[0].real.round(12).tolist()
    ((8, 2), [-0.6, 0.0])
    >>> plant = RingRoad(8, s_eq=lin.s_eq).plant             # the dense ring agrees
    >>> dense = np.linalg.eigvals(plant.A)
    >>> float(np.abs(roots.ravel()[:, None] - dense[None, :]).min(axis=1).max()) < 1e-10
    True
    """
    if not isinstance(linearization, Linearization):
        raise ParameterError(f"linearization must be a Linearization; got {type(linearization).__name__}")
    n = integer("n_vehicles", n_vehicles, low=2)
    a1, a2, a3 = linearization.alphas
    cz = np.exp(-2j * np.pi * np.arange(n) / n)
    cz[0] = 1.0
    b = a2 - a3 * cz
    c = a1 * (1.0 - cz)
    root = np.sqrt(b * b - 4.0 * c)
    root = np.where((np.conj(b) * root).real >= 0.0, root, -root)  # b and the root add, no cancellation
    q = -(b + root) / 2.0
    with np.errstate(divide="ignore", invalid="ignore"):
        other = np.where(q != 0.0, c / np.where(q != 0.0, q, 1.0), 0.0)  # q = 0 only when b = c = 0
    other[0] = 0.0  # the conserved mode, exactly (c / q is -0.0 there)
    return np.stack([q, other], axis=1)


def _scale(matrix: NDArray[np.float64]) -> float:
    return float(max(1.0, np.abs(matrix).sum(axis=1).max()))


def _identical(linearizations: tuple[Linearization, ...]) -> bool:
    first = linearizations[0].alphas
    return all(lin.alphas == first for lin in linearizations)


def _result(values: NDArray[np.complex128], scale: float, method: str, n: int) -> RingSpectrum:
    values = np.asarray(values, dtype=complex)
    values = values[np.lexsort((-values.imag, -values.real))]
    abscissa = float(values[0].real)
    tolerance = RING_STABILITY_RTOL * scale
    return RingSpectrum(values, abscissa, bool(abscissa < -tolerance), tolerance, method, n)


def identical_ring_spectrum(linearization: Linearization, n_vehicles: int, tau: float = 0.0, *,
                            nodes: int = DEFAULT_NODES) -> RingSpectrum:
    """The spectrum of a ring of ``N`` identical HDVs of this linearization, mode by mode, ``O(N)``.

    Without delay the closed form (:func:`mode_eigenvalues`, method ``"closed form"``); with a
    reaction delay ``tau`` the rightmost roots of every mode pair
    (:func:`~symplatoon.ring.delayed.delayed_mode_roots`, method ``"delayed closed form"``). What
    :func:`ring_spectrum` returns for such a ring; the tolerance is scaled by the ring's
    ``||A||_inf = max(2, |a1| + |a2| + |a3|)``.

    Examples
    --------
    >>> from symplatoon.models import idm
    >>> lin = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2).linearize(3.4541)
    >>> spectrum = identical_ring_spectrum(lin, 22)
    >>> spectrum.method, round(spectrum.spectral_abscissa, 4), spectrum.verdict
    ('closed form', 0.0235, 'unstable')
    >>> identical_ring_spectrum(lin, 22, tau=0.3).method
    'delayed closed form'
    """
    if not isinstance(linearization, Linearization):
        raise ParameterError(f"linearization must be a Linearization; got {type(linearization).__name__}")
    n = integer("n_vehicles", n_vehicles, low=2)
    tau = real("tau", tau, low=0.0)
    scale = max(2.0, abs(linearization.alpha1) + abs(linearization.alpha2) + abs(linearization.alpha3))
    if tau > 0.0:
        return _result(delayed_mode_roots(linearization, n, tau, nodes=nodes), scale, "delayed closed form", n)
    roots = mode_eigenvalues(linearization, n)
    return _result(np.concatenate([roots[0, :1], roots[1:].ravel()]), scale, "closed form", n)


def ring_spectrum(plant: RingPlant | RingRoad, K: ArrayLike | None = None, delays: Delays | None = None, *,
                  method: Literal["auto", "closed form", "dense"] = "auto",
                  nodes: int = DEFAULT_NODES) -> RingSpectrum:
    """Every mode of the ring but the conserved one, and whether they all decay (module notes).

    Parameters
    ----------
    plant : RingPlant or RingRoad
        The linear ring, or the ring itself (then the closed forms need no matrix: ``O(N)``).
    K : array (n_cav, 2N), optional
        The CAVs' gain, ``u = -K x`` (the open ring when omitted).
    delays : Delays, optional
        Reaction, communication and actuation delays (:mod:`symplatoon.ring.delayed`); none when omitted.
    method : {"auto", "closed form", "dense"}
        ``"auto"``: the closed form (delay-free or delayed) when it applies (no CAV, identical
        drivers, no gain), the dense or delayed route otherwise. ``"closed form"`` insists (and
        raises when it does not apply); ``"dense"`` takes the matrix route whatever the ring.
    nodes : int
        Chebyshev nodes of the quasi-polynomial discretization (with delays).

    Raises
    ------
    ParameterError
        A plant that is not a ring, a bad gain or delays, an unknown method, or ``"closed form"``
        for a ring it does not describe.

    Examples
    --------
    Mixed-traffic's ring (OVM, s* = 20 m): without a CAV it is unstable; a ``"replace"`` CAV
    without feedback keeps its velocity, a mode at 0 (marginal); an LQR gain of the reduced ring
    (its Riccati equation has a solution there, not on the full ring) makes it stable:

    >>> import numpy as np
    >>> from symplatoon.models import ovm
    >>> paper = ovm(s_min=5, s_max=35)
    >>> ring_spectrum(RingRoad(20, hdv=paper, s_eq=20.0)).verdict
    'unstable'
    >>> mixed = RingRoad(20, (19,), hdv=paper, s_eq=20.0).plant
    >>> ring_spectrum(mixed).verdict
    'marginal'
    >>> from scipy.linalg import solve_continuous_are
    >>> reduced = mixed.reduced()
    >>> P = solve_continuous_are(reduced.A, reduced.B, np.eye(39), np.eye(1))
    >>> K = reduced.full_gain(reduced.B.T @ P)
    >>> ring_spectrum(mixed, K).verdict
    'asymptotically stable'

    A reaction delay of 0.3 s, mode by mode and by the dense quasi-polynomial:

    >>> from symplatoon.traffic.delays import Delays
    >>> ring = RingRoad(6, hdv=paper, s_eq=25.0)
    >>> by_mode = ring_spectrum(ring, delays=Delays(hdv=0.3))
    >>> dense = ring_spectrum(ring.plant, delays=Delays(hdv=0.3), method="dense")
    >>> by_mode.method, dense.method, bool(abs(by_mode.spectral_abscissa - dense.spectral_abscissa) < 1e-9)
    ('delayed closed form', 'delayed', True)
    """
    if method not in ("auto", "closed form", "dense"):
        raise ParameterError(f"method must be one of ['auto', 'closed form', 'dense']; got {method!r}")
    delays = as_delays(delays, none_is_zero=True)
    if isinstance(plant, RingRoad):
        ring: RingRoad | None = plant
        linearizations = plant.linearizations
        n_cav = len(plant.cav_positions)
    elif isinstance(plant, RingPlant):
        ring = None
        linearizations = plant.linearizations
        n_cav = plant.B.shape[1]
    else:
        raise ParameterError(f"plant must be a RingPlant or a RingRoad; got {type(plant).__name__}")
    n = len(linearizations)
    closed_form = K is None and n_cav == 0 and _identical(linearizations)
    if method == "closed form" and not closed_form:
        raise ParameterError("method 'closed form' needs a ring of identical HDVs without a gain; got "
                             f"{n_cav} CAV(s), {'a' if K is not None else 'no'} gain and "
                             f"{'identical' if _identical(linearizations) else 'heterogeneous'} drivers")
    if closed_form and method != "dense":
        return identical_ring_spectrum(linearizations[0], n, delays.hdv, nodes=nodes)
    matrices = plant.plant if ring is not None else plant
    reduced = matrices.reduced()
    full_terms = ring_delay_terms(matrices, K, delays) if delays.any else ()
    if len(full_terms) <= 1:  # no delay acts: the reduced (closed-loop) matrix
        if K is None:
            return _result(np.linalg.eigvals(reduced.A), _scale(matrices.A), "dense", n)
        closed = matrices.closed_loop_matrix(K)
        return _result(np.linalg.eigvals(reduced.A - reduced.B @ reduced.reduced_gain(K)), _scale(closed), "dense", n)
    terms = tuple((delay, reduced.E @ A @ reduced.T) for delay, A in full_terms)
    roots = rightmost_roots(terms, nodes=nodes)
    return _result(_with_conjugates(roots), _scale(sum(np.abs(A) for _, A in full_terms)), "delayed", n)
