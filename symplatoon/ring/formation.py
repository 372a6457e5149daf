"""Where to put k CAVs on a ring of N: the uniform placement, the platoon, and the best by search.

Every placement is judged by the H2 optimum of its ring (:func:`~symplatoon.ring.h2.ring_h2` on the
reduced Riccati route), as in Wang, Zheng et al. (IEEE T-ITS 2021; soc-ucsd/mixed-traffic,
``cooperative_formation_multiple_AVs/src/OptimalFormation_Calculation.m``, which enumerates the
placements with the first AV fixed).

**Search.** On a ring of identical drivers a rotation of a placement has the same objective (the
ring is the same up to relabelling), so the exhaustive search runs over the placements that hold
the last position ``N - 1``, ``C(N-1, k-1)`` of them, rotations of one another removed; with
per-vehicle drivers it runs over all ``C(N, k)``. Beyond ``exhaustive_limit`` placements (or with
``search="greedy"``) it is a heuristic: greedy (add the CAVs one at a time, each where it lowers
the objective most), then first-improvement moves of one CAV to a free position, started from the
best of the greedy, the uniform and the platoon placements, until no move improves. Its best is
then an upper bound of the optimum, never worse than the uniform and the platoon placements.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from itertools import combinations
from typing import Literal

from .._validation import integer
from ..errors import AnalysisError, ParameterError
from .h2 import RingWeights, _weights, ring_h2
from .plant import RingRoad

__all__ = ["RingPlacement", "FormationStudy", "formation_study", "uniform_cav_positions", "platoon_cav_positions"]

_SEARCHES = ("auto", "exhaustive", "greedy")


@dataclass(frozen=True)
class RingPlacement:
    """CAV positions and the H2 optimum of the ring with CAVs there (``inf``: not stabilizable).

    Examples
    --------
    >>> RingPlacement((3, 7), 0.43476).positions
    (3, 7)
    """

    positions: tuple[int, ...]
    objective: float


@dataclass(frozen=True, eq=False)
class FormationStudy:
    """The result of :func:`formation_study`.

    Attributes
    ----------
    n_vehicles, n_cav : int
    uniform, platoon, best : RingPlacement
    search : str
        How :attr:`best` was found (``"exhaustive modulo rotation"``, ``"exhaustive"`` or
        ``"greedy + moves"``).
    placements : tuple of RingPlacement
        Every placement evaluated, best first.
    weights : RingWeights

    Examples
    --------
    >>> from symplatoon.models import ovm
    >>> study = formation_study(RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0), 2)
    >>> print(study.table())
    formation  positions  objective
    uniform    3, 7        0.434760
    platoon    6, 7        0.451177
    best       3, 7        0.434760
    N = 8, 2 CAVs: exhaustive modulo rotation over 4 placements
    """

    n_vehicles: int
    n_cav: int
    uniform: RingPlacement
    platoon: RingPlacement
    best: RingPlacement
    search: str
    placements: tuple[RingPlacement, ...]
    weights: RingWeights

    def table(self) -> str:
        """The three placements and their objectives, as text."""
        rows = [("formation", "positions", "objective")]
        rows += [(name, ", ".join(map(str, p.positions)), f"{p.objective:9.6f}")
                 for name, p in (("uniform", self.uniform), ("platoon", self.platoon), ("best", self.best))]
        widths = [max(len(row[i]) for row in rows) for i in range(3)]
        lines = ["  ".join(cell.ljust(w) if i < 2 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths)))
                 for row in rows]
        lines.append(f"N = {self.n_vehicles}, {self.n_cav} CAVs: {self.search} over {len(self.placements)} placements")
        return "\n".join(line.rstrip() for line in lines)


def uniform_cav_positions(n_vehicles: int, n_cav: int) -> tuple[int, ...]:
    """``k`` CAVs spread evenly, the last at ``N - 1`` (mixed-traffic's uniform placement up to a rotation).

    Examples
    --------
    >>> uniform_cav_positions(8, 2), uniform_cav_positions(10, 3)
    ((3, 7), (2, 6, 9))
    """
    n, k = _sizes(n_vehicles, n_cav)
    return tuple(sorted((n - 1 - round(j * n / k)) % n for j in range(k)))


def platoon_cav_positions(n_vehicles: int, n_cav: int) -> tuple[int, ...]:
    """``k`` adjacent CAVs ending at ``N - 1``.

    Examples
    --------
    >>> platoon_cav_positions(8, 2)
    (6, 7)
    """
    n, k = _sizes(n_vehicles, n_cav)
    return tuple(range(n - k, n))


def _sizes(n_vehicles: object, n_cav: object) -> tuple[int, int]:
    n = integer("n_vehicles", n_vehicles, low=2)
    k = integer("n_cav", n_cav, low=1, high=n)
    return n, k


def _canonical(positions: Iterable[int], n: int) -> tuple[int, ...]:
    """The rotation holding ``N - 1`` that sorts last: one per rotation class (the platoon's is itself).

    Examples
    --------
    >>> _canonical((0, 7), 8), _canonical((0, 4), 8)
    ((6, 7), (3, 7))
    """
    positions = tuple(positions)
    return max(tuple(sorted((p + n - 1 - q) % n for p in positions)) for q in positions)


def formation_study(ring: RingRoad, n_cav: int, weights: RingWeights = RingWeights(), *,
                    search: Literal["auto", "exhaustive", "greedy"] = "auto",
                    exhaustive_limit: int = 2000) -> FormationStudy:
    """Compare the uniform placement, the platoon and the best placement of ``n_cav`` CAVs (module notes).

    Parameters
    ----------
    ring : RingRoad
        The road, its drivers and its equilibrium; its own ``cav_positions`` are not used.
    n_cav : int
        ``1 <= k <= N``.
    weights : RingWeights
    search : {"auto", "exhaustive", "greedy"}
        ``"auto"``: exhaustive when it has at most ``exhaustive_limit`` placements.
    exhaustive_limit : int

    Returns
    -------
    FormationStudy

    Raises
    ------
    ParameterError
        Bad input.

    Examples
    --------
    mixed-traffic's ring at alpha = beta = 1.5: there the platoon is best, the uniform placement worst:

    >>> from symplatoon.models import ovm
    >>> study = formation_study(RingRoad(12, hdv=ovm(alpha=1.5, beta=1.5, s_min=5, s_max=35), s_eq=20.0), 2)
    >>> study.best.positions == study.platoon.positions, study.placements[-1].positions
    (True, (5, 11))
    """
    if not isinstance(ring, RingRoad):
        raise ParameterError(f"ring must be a RingRoad; got {type(ring).__name__}")
    weights = _weights(weights)
    n, k = _sizes(ring.n_vehicles, n_cav)
    if search not in _SEARCHES:
        raise ParameterError(f"search must be one of {list(_SEARCHES)}; got {search!r}")
    limit = integer("exhaustive_limit", exhaustive_limit, low=1)
    identical = not ring.hdv_parameters
    cache: dict[tuple[int, ...], float] = {}

    def objective(positions: Iterable[int]) -> float:
        key = _canonical(positions, n) if identical else tuple(sorted(positions))
        if key not in cache:
            try:
                cache[key] = ring_h2(ring.with_cav_positions(key).plant, weights).objective
            except AnalysisError:
                cache[key] = math.inf
        return cache[key]

    uniform, platoon = uniform_cav_positions(n, k), platoon_cav_positions(n, k)
    count = math.comb(n - 1, k - 1) if identical else math.comb(n, k)
    if search == "exhaustive" or (search == "auto" and count <= limit):
        candidates = ((*rest, n - 1) for rest in combinations(range(n - 1), k - 1)) if identical \
            else combinations(range(n), k)
        for positions in candidates:
            objective(positions)
        how = "exhaustive modulo rotation" if identical else "exhaustive"
    else:
        _greedy_and_moves(objective, n, k, (uniform, platoon))
        how = "greedy + moves"
    placements = tuple(sorted((RingPlacement(p, J) for p, J in cache.items() if len(p) == k),
                              key=lambda p: (p.objective, p.positions)))
    return FormationStudy(n_vehicles=n, n_cav=k, uniform=RingPlacement(uniform, objective(uniform)),
                          platoon=RingPlacement(platoon, objective(platoon)), best=placements[0], search=how,
                          placements=placements, weights=weights)


def _greedy_and_moves(objective: Callable[[Iterable[int]], float], n: int, k: int,
                      seeds: tuple[tuple[int, ...], ...]) -> tuple[int, ...]:
    """Greedy placement, then one-CAV moves from the best seed until none improves (module notes)."""
    chosen: list[int] = []
    for _ in range(k):
        free = [p for p in range(n) if p not in chosen]
        chosen.append(min(free, key=lambda p: (objective([*chosen, p]), p)))
    current = min([tuple(sorted(chosen)), *seeds], key=lambda p: (objective(p), p))
    improved = True
    while improved:
        improved = False
        for i in range(k):
            for p in range(n):
                if p in current:
                    continue
                trial = tuple(sorted((*current[:i], p, *current[i + 1:])))
                if objective(trial) < objective(current):
                    current, improved = trial, True
                    break
            if improved:
                break
    return current
