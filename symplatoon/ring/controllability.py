"""Controllability and stabilizability of the ring (PBH), with the uncontrollable directions named.

**PBH.** ``(A, B)`` is controllable iff ``rank [A - lambda I, B] = 2N`` at every eigenvalue
``lambda`` of ``A``; where the rank drops by ``d``, ``d`` independent left eigenvectors
``w' A = lambda w'`` with ``w' B = 0`` span directions no input reaches. The rank is that of the
singular values above ``PBH_RTOL`` times the largest; the eigenvalues of ``A`` are grouped into
clusters (within ``PBH_CLUSTER_RTOL * max(1, ||A||_inf)``: a repeated eigenvalue computes as a cluster)
and each cluster is tested once, at its mean (exactly at ``0`` for the cluster holding the
conserved mode). One SVD per distinct eigenvalue: ``O(N^4)``, a few seconds at N = 100.

**The directions, named** (:attr:`UncontrollableMode.kind`):

- ``"conserved"``: the total spacing ``sum_i s~_i`` at ``lambda = 0``
  (:meth:`~symplatoon.ring.plant.RingPlant.conserved_direction`). It is uncontrollable on every
  ring, whatever the CAVs: the rank of ``[A, B]`` (:attr:`RingControllability.rank_at_zero`) is
  at most ``2N - 1``.
- ``"cancellation"``: HDV ``i`` whose car-following transfer function
  ``(a3 s + a1) / (s^2 + a2 s + a1)`` has its zero ``-a1 / a3`` on a pole, i.e.
  ``a1 - a2 a3 + a3^2 = 0``. Then ``d/dt (v~_i - a3 s~_i) = (a3 - a2) (v~_i - a3 s~_i)``: the
  combination of its own two states evolves alone, whatever the vehicle ahead does
  (``w = [-a3, 1]`` on its rows): the HDV's block ``s~' = v~_ahead - v~``,
  ``v~' = a1 s~ - a2 v~ + a3 v~_ahead`` is controllable from ``v~_ahead`` iff
  ``det [b, A b] = a1 - a2 a3 + a3^2 != 0``. It is the condition under which Zheng, Wang and Li,
  "Smoothing traffic flow via control of autonomous vehicles" (IEEE IoT J, 2020), and Wang, Zheng
  et al., "Controllability analysis and optimal control of mixed traffic flow with human-driven
  and autonomous vehicles" (IEEE T-ITS, 2020; heterogeneous HDVs, one condition per HDV) find one
  CAV makes the ring controllable but for the conserved mode (derived and checked again here,
  both ways). For the OVM it reads ``V'(s*) = beta``, and the lost mode, ``-alpha``, is stable.
- ``"no input"``: a ring without CAVs has no input, and every mode is uncontrollable.
- ``"other"``: what remains of an uncontrollable subspace after those (none was found on the
  rings tested: symmetric placements of several CAVs lose nothing more, since each CAV's velocity
  row is driven by its own input and a rotation of the ring fixes no vehicle).

**Stabilizable**: every uncontrollable mode but the conserved one is strictly stable
(real part below ``-RING_STABILITY_RTOL * max(1, ||A||_inf)``, the tolerance of
:func:`~symplatoon.ring.spectrum.ring_spectrum`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from .plant import RingPlant
from .spectrum import RING_STABILITY_RTOL

__all__ = ["UncontrollableMode", "RingControllability", "ring_controllability", "PBH_RTOL", "PBH_CLUSTER_RTOL"]

#: Singular values of ``[A - lambda I, B]`` below this times the largest count as zero.
PBH_RTOL = 1e-9
#: Eigenvalues closer than this times ``max(1, ||A||_inf)`` are one eigenvalue, computed as a cluster.
PBH_CLUSTER_RTOL = 1e-6
#: A candidate direction (the total spacing, an HDV's cancellation) lies in an uncontrollable
#: subspace when its distance to the subspace is below this (both of unit length).
_IN_SPAN = 1e-6

KINDS = ("conserved", "cancellation", "no input", "other")


@dataclass(frozen=True, eq=False)
class UncontrollableMode:
    """One direction no input reaches: ``w' A = eigenvalue w'`` and ``w' B = 0``.

    Attributes
    ----------
    eigenvalue : complex
        Its mode.
    left_vector : ndarray of complex (2N,)
        ``w``, of unit length, with ``w @ A = eigenvalue * w`` and ``w @ B = 0`` (no conjugation).
    kind : {"conserved", "cancellation", "no input", "other"}
        What it is (module notes).
    name : str
        In words.
    vehicle : int or None
        The HDV of a ``"cancellation"``.

    Examples
    --------
    >>> from symplatoon.ring.plant import RingRoad
    >>> mode = ring_controllability(RingRoad(6, (0,), s_eq=17.0).plant).modes[0]
    >>> mode.kind, mode.eigenvalue, mode.name
    ('conserved', 0j, 'the total spacing sum_i s~_i (conserved on the ring: no law changes it)')
    """

    eigenvalue: complex
    left_vector: NDArray[np.complex128]
    kind: str
    name: str
    vehicle: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``eigenvalue`` as ``[re, im]``, ``kind``, ``name``, ``vehicle``."""
        return {"eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag], "kind": self.kind,
                "name": self.name, "vehicle": self.vehicle}


@dataclass(frozen=True, eq=False)
class RingControllability:
    """PBH controllability of the ring and its uncontrollable directions (module notes).

    Attributes
    ----------
    rank_at_zero : int or None
        ``rank [A, B]`` (the JSON key ``controllability_rank``): ``2N - 1`` when only the
        conserved mode is lost at 0. None without CAVs (``B`` has no column: there is nothing to
        control, and the number would be that of ``A`` alone).
    n_states : int
        ``2N``.
    eigenvalues : ndarray of complex
        The distinct eigenvalues of ``A`` tested (cluster means; exactly 0 for the conserved one).
    ranks : tuple of int
        ``rank [A - lambda I, B]`` at each.
    modes : tuple of UncontrollableMode
        Every uncontrollable direction, the conserved one first.
    stabilizable : bool
        Every uncontrollable mode but the conserved one strictly stable.
    tolerance : float
        :data:`PBH_RTOL`, the relative rank tolerance used.

    Examples
    --------
    One CAV on mixed-traffic's ring: only the conserved mode is lost. Without a CAV, every mode is,
    and the HDV ring of 12 (unstable from N = 12 on) cannot be stabilized:

    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> result = ring_controllability(RingRoad(8, (7,), hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant)
    >>> result.rank_at_zero, [m.kind for m in result.modes], result.stabilizable
    (15, ['conserved'], True)
    >>> result.controllable_except_conserved
    True
    >>> hdv_only = ring_controllability(RingRoad(12, hdv=ovm(s_min=5, s_max=35), s_eq=20.0).plant)
    >>> hdv_only.rank_at_zero, len(hdv_only.modes), hdv_only.stabilizable
    (None, 24, False)
    """

    rank_at_zero: int | None
    n_states: int
    eigenvalues: NDArray[np.complex128]
    ranks: tuple[int, ...]
    modes: tuple[UncontrollableMode, ...]
    stabilizable: bool
    tolerance: float = PBH_RTOL

    @property
    def controllable_except_conserved(self) -> bool:
        """Whether the conserved total spacing is the only uncontrollable direction."""
        return all(mode.kind == "conserved" for mode in self.modes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``controllability_rank`` (``rank_at_zero``), ``n_states``, ``stabilizable``,
        ``controllable_except_conserved``, ``tolerance`` and ``uncontrollable_modes``."""
        return {"controllability_rank": self.rank_at_zero, "n_states": self.n_states,
                "stabilizable": self.stabilizable, "controllable_except_conserved": self.controllable_except_conserved,
                "tolerance": self.tolerance, "uncontrollable_modes": [mode.to_dict() for mode in self.modes]}


def _clusters(values: NDArray[np.complex128], width: float) -> list[complex]:
    """Means of the groups of ``values`` within ``width`` of one another (single linkage); the zero group's is 0."""
    order = np.argsort(values.real, kind="stable")
    groups: list[list[complex]] = []
    for value in values[order]:
        for group in groups:
            if min(abs(value - member) for member in group) <= width:
                group.append(value)
                break
        else:
            groups.append([value])
    means = [complex(np.mean(group)) for group in groups]
    return [0j if abs(mean) <= width else mean for mean in means]


def _unit(vector: NDArray[Any]) -> NDArray[np.complex128]:
    vector = np.asarray(vector, dtype=complex)
    return vector / np.linalg.norm(vector)


def _candidates(plant: RingPlant, eigenvalue: complex, width: float) -> list[tuple[str, str, int | None, NDArray]]:
    """The named directions that may belong to ``eigenvalue``'s uncontrollable subspace."""
    out = []
    if eigenvalue == 0j:
        out.append(("conserved", "the total spacing sum_i s~_i (conserved on the ring: no law changes it)", None,
                    _unit(plant.conserved_direction())))
    cavs = set(plant.cav_positions)
    for i, lin in enumerate(plant.linearizations):
        a1, a2, a3 = lin.alphas
        if i in cavs or abs(eigenvalue - (a3 - a2)) > width:
            continue
        w = np.zeros(plant.n_states)
        w[2 * i], w[2 * i + 1] = -a3, 1.0
        out.append(("cancellation", f"HDV {i}: v~_{i} - a3 s~_{i} decays alone at a3 - a2 = {a3 - a2:.6g} 1/s (its "
                    f"zero -a1/a3 cancels a pole: a1 - a2 a3 + a3^2 = {a1 - a2 * a3 + a3 ** 2:.3g})", i, _unit(w)))
    return out


def _name(plant: RingPlant, eigenvalue: complex, basis: NDArray[np.complex128], width: float,
          no_input: bool) -> list[UncontrollableMode]:
    """Split the uncontrollable subspace (orthonormal columns of ``basis``, left vectors) into named directions."""
    modes: list[UncontrollableMode] = []
    named = np.zeros((basis.shape[0], 0), dtype=complex)
    for kind, name, vehicle, w in _candidates(plant, eigenvalue, width):
        if named.shape[1] == basis.shape[1]:
            break
        if np.linalg.norm(w - basis @ (basis.conj().T @ w)) <= _IN_SPAN:
            modes.append(UncontrollableMode(eigenvalue, w, "no input" if no_input and kind != "conserved" else kind,
                                            name, vehicle))
            named = np.column_stack([named, w])
    rest = basis.shape[1] - named.shape[1]
    if rest > 0:
        if named.shape[1]:
            q, _ = np.linalg.qr(named)
            basis = basis - q @ (q.conj().T @ basis)
        left, _, _ = np.linalg.svd(basis, full_matrices=False)
        kind = "no input" if no_input else "other"
        name = ("a mode of the HDV-only ring (no CAV: no input reaches any mode)" if no_input
                else f"an uncontrollable direction at {eigenvalue:.6g} (not identified)")
        modes += [UncontrollableMode(eigenvalue, _unit(left[:, j]), kind, name) for j in range(rest)]
    return modes


def ring_controllability(plant: RingPlant) -> RingControllability:
    """PBH test at every eigenvalue of the ring, its uncontrollable directions named (module notes).

    Parameters
    ----------
    plant : RingPlant

    Raises
    ------
    ParameterError
        ``plant`` not a :class:`~symplatoon.ring.plant.RingPlant`.

    Examples
    --------
    OVM drivers at the gap where ``V'(s*) = beta`` (so ``a1 - a2 a3 + a3^2 = 0``): each HDV loses
    the mode ``-alpha``, which is stable, so the ring stays stabilizable:

    >>> import numpy as np
    >>> from scipy.optimize import brentq
    >>> from symplatoon.models import ovm
    >>> from symplatoon.ring.plant import RingRoad
    >>> model = ovm(s_min=5, s_max=35)
    >>> def excess(s):
    ...     a1, a2, a3 = model.linearize(model.equilibrium_velocity(s)).alphas
    ...     return a1 - a2 * a3 + a3 ** 2
    >>> s_star = brentq(excess, 6.0, 15.0, xtol=1e-14)
    >>> result = ring_controllability(RingRoad(5, (0,), hdv=model, s_eq=s_star).plant)
    >>> for mode in result.modes:
    ...     print(mode.kind, mode.vehicle, round(mode.eigenvalue.real, 6))
    conserved None 0.0
    cancellation 1 -0.6
    cancellation 2 -0.6
    cancellation 3 -0.6
    cancellation 4 -0.6
    >>> result.stabilizable
    True
    """
    if not isinstance(plant, RingPlant):
        raise ParameterError(f"plant must be a RingPlant; got {type(plant).__name__}")
    A, B = plant.A, plant.B
    n = plant.n_states
    scale = float(max(1.0, np.abs(A).sum(axis=1).max()))
    width = PBH_CLUSTER_RTOL * scale
    no_input = B.shape[1] == 0
    eigenvalues = _clusters(np.linalg.eigvals(A), width)
    ranks: list[int] = []
    modes: list[UncontrollableMode] = []
    rank_at_zero = None
    for value in eigenvalues:
        M = np.hstack([A - value * np.eye(n), B])
        left, singular, _ = np.linalg.svd(M)
        rank = int(np.count_nonzero(singular > PBH_RTOL * singular[0]))
        ranks.append(rank)
        if value == 0j and not no_input:
            rank_at_zero = rank
        if rank < n:
            # u^H M = 0 for the trailing left singular vectors u: w = conj(u) has w' A = lambda w'
            modes += _name(plant, value, left[:, rank:].conj(), width, no_input)
    modes.sort(key=lambda m: (m.kind != "conserved", -m.eigenvalue.real, m.vehicle if m.vehicle is not None else -1))
    tolerance = RING_STABILITY_RTOL * scale
    stabilizable = all(m.eigenvalue.real < -tolerance for m in modes if m.kind != "conserved")
    return RingControllability(rank_at_zero, n, np.array(eigenvalues), tuple(ranks), tuple(modes), stabilizable)
