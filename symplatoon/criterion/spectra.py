"""Sub-system spectra of a mixed flow and the one string-stability verdict rule.

Both the mean-field criterion of eq. 15-16 (:mod:`symplatoon.criterion.stability`) and the exact
analysis of one realization (:mod:`symplatoon.criterion.realization`) aggregate
``sum_k w_k 20 log10 |G_k(jw)|`` over the sub-system kinds k (independent HDV ``"hdv"``,
independent CAV ``"cav"``, mixed platoons :class:`~symplatoon.traffic.topology.Platoon`); they differ only in the weights
``w_k`` (``N p_k`` there, the counts of the realization here). This module evaluates that sum
for many weight vectors at once and applies the verdict:

- first, every sub-system of positive weight must be **internally stable** (spectral abscissa
  of its closed-loop ``A`` strictly negative, see :func:`~symplatoon.linear.state_space.spectral_abscissa`);
  otherwise ``G_k(jw)`` is not the response to a disturbance, the flow is unstable whatever
  the magnitudes say, and the evaluation names the culprits (``unstable_subsystems``) and
  reports no peak, coefficient or magnitude (NaN);
- then string stable iff ``sum_k w_k c_k <= 0`` (``|G_k(jw)|^2 = 1 + c_k w^2 + ...``: the magnitude
  leaves 0 dB downwards at w -> 0) **and** the peak over the grid, refined around an interior
  maximum, is at most ``tolerance_db`` (:class:`~symplatoon.linear.frequency.FrequencyGrid`, whose
  defaults are the criterion's);
- the reported peak includes the w -> 0 limit (0 dB at frequency 0).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._validation import PAPER_GRID, real
from ..errors import AnalysisError, ParameterError
from ..linear.chain import ChainBatch
from ..linear.delayed import DelayedStateSpace
from ..linear.frequency import FrequencyGrid
from ..linear.state_space import StateSpaceResponse
from ..setup import TrafficSetup
from ..traffic.topology import Platoon, SubsystemKey
from ._zoom import DB_PER_NEPER, refine_one, refine_rows
from .subsystems import delayed_subsystem_model

if TYPE_CHECKING:  # pragma: no cover
    from .expectation import ExpectedSubsystem

__all__ = ["SubsystemKey", "Segment", "subsystem_model", "subsystem_label", "describe_unstable",
           "Evaluation", "SubsystemSpectra", "DB_PER_NEPER", "PAPER_GRID"]



def subsystem_model(setup: TrafficSetup, key: SubsystemKey) -> StateSpaceResponse | DelayedStateSpace | ExpectedSubsystem:
    """Closed-loop state space of one sub-system kind (states ``[s~, v~]`` per vehicle, front to back).

    ``"hdv"`` and ``"cav"`` are the single-vehicle models of eq. 20 and eq. 23; a
    :class:`~symplatoon.traffic.topology.Platoon` uses the setup's design. With positive delays in the
    setup, the delayed model (:func:`~symplatoon.criterion.subsystems.delayed_subsystem_model`), whose
    internal stability is that of its characteristic quasi-polynomial. With heterogeneous
    drivers on the setup (``setup.drivers``, unless every driver is the nominal model), the HDV
    and the platoons are :class:`~symplatoon.criterion.expectation.ExpectedSubsystem` (expectation over
    the drivers).

    Examples
    --------
    >>> from symplatoon.traffic.topology import Topology
    >>> [subsystem_model(TrafficSetup(), key).A.shape for key in Topology.msl(3).subsystems()]
    [(2, 2), (2, 2), (4, 4), (6, 6)]
    """
    if setup.drivers is not None and not setup.drivers.nominal and key != "cav":
        from .expectation import ExpectedSubsystem

        return ExpectedSubsystem(setup, key)
    if setup.delays.any:
        return delayed_subsystem_model(setup, key)
    if key == "hdv" or key == "cav":
        return setup.vehicle(key)
    if isinstance(key, Platoon):
        return setup.closed_loop(key)
    raise ParameterError(f"sub-system must be 'hdv', 'cav' or a Platoon; got {key!r}")


@dataclass(frozen=True)
class Segment:
    """One sub-system at its place in a string (its first vehicle, 1-based): per-vehicle analyses.

    Examples
    --------
    >>> str(Segment(5, Platoon(0, 3, "add"))), subsystem_label(Segment(2, "hdv"))
    ('0C3+@5', 'the independent HDV at vehicle 2')
    """

    first: int
    key: SubsystemKey

    def __str__(self) -> str:
        return f"{self.key}@{self.first}"


def subsystem_label(key: SubsystemKey | Segment) -> str:
    """How a sub-system kind is named in messages.

    Examples
    --------
    >>> subsystem_label("hdv"), subsystem_label("cav"), subsystem_label(Platoon(0, 2, "add"))
    ('the independent HDV', 'the independent CAV (CACC)', 'the platoon 0C2+ (0 HDVs ahead of the CAV, 2 behind, law add)')
    """
    if isinstance(key, Segment):
        return f"{subsystem_label(key.key)} at vehicle {key.first}"
    if key == "hdv":
        return "the independent HDV"
    if key == "cav":
        return "the independent CAV (CACC)"
    return f"the platoon {key} ({key.ahead} HDVs ahead of the CAV, {key.behind} behind, law {key.cav_law})"


def describe_unstable(unstable: Mapping[SubsystemKey, float]) -> str:
    """The reason a flow holding the sub-systems ``unstable`` (key -> spectral abscissa) is unstable.

    Empty when ``unstable`` is empty. Used by every verdict of the package (mean field,
    realizations, critical rates), so the wording is the same everywhere.

    Examples
    --------
    >>> describe_unstable({"hdv": 1.4508})
    'the independent HDV is not internally stable (spectral abscissa +1.45)'
    >>> describe_unstable({})
    ''
    """
    return "; ".join(f"{subsystem_label(key)} is not internally stable (spectral abscissa {a:+.3g})"
                     for key, a in unstable.items())


@dataclass(frozen=True)
class Evaluation:
    """Aggregate magnitudes of R weight vectors (one row each).

    Attributes
    ----------
    magnitude_db : ndarray, shape (R, F)
        On the grid.
    local_omega, local_db : ndarray, shape (R, levels * (2 zoom + 1))
        Refinement points and magnitudes (NaN where a row needed none), ``(R, 66)`` with the
        default :class:`~symplatoon.linear.frequency.FrequencyGrid`.
    peak_db, peak_frequency, low_frequency_coefficient : ndarray, shape (R,)
        NaN, like the row's magnitudes, where the row weighs a sub-system that is not
        internally stable.
    string_stable : ndarray of bool, shape (R,)
        The verdicts (module docs).
    unstable_subsystems : tuple of dict, length R
        Per row, the sub-systems of positive weight that are not internally stable, mapped to
        their spectral abscissae (empty for most flows).

    Examples
    --------
    Three flows at once: 1000 OVM HDVs, 300 HDVs with 100 MSL platoons of size 4, and 250
    such platoons:

    >>> import numpy as np
    >>> from symplatoon.traffic.topology import Topology
    >>> spectra = SubsystemSpectra(TrafficSetup(), Topology.msl(4).subsystems())
    >>> msl4 = Platoon(0, 3, "add")
    >>> ev = spectra.evaluate(spectra.weight_matrix([{"hdv": 1000.0}, {"hdv": 300.0, msl4: 100.0}, {msl4: 250.0}]))
    >>> ev.magnitude_db.shape, ev.string_stable.tolist()
    ((3, 2000), [False, False, True])
    >>> np.round(ev.peak_db, 3).tolist(), np.round(ev.peak_frequency, 3).tolist()
    ([207.516, 3.084, 0.0], [0.451, 0.174, 0.0])
    >>> np.isnan(ev.local_omega).all(axis=1).tolist()  # the stable row needed no refinement
    [False, False, True]
    >>> ev.unstable_subsystems  # every sub-system is internally stable here
    ({}, {}, {})
    """

    magnitude_db: NDArray[np.float64] = field(repr=False)
    local_omega: NDArray[np.float64] = field(repr=False)
    local_db: NDArray[np.float64] = field(repr=False)
    peak_db: NDArray[np.float64]
    peak_frequency: NDArray[np.float64]
    low_frequency_coefficient: NDArray[np.float64]
    string_stable: NDArray[np.bool_]
    unstable_subsystems: tuple[dict[SubsystemKey, float], ...]


class SubsystemSpectra:
    """``ln|G_k(jw)|`` of the given sub-system kinds on the criterion's grid, computed once.

    Parameters
    ----------
    setup : TrafficSetup
    keys : iterable of SubsystemKey
        ``"hdv"``, ``"cav"`` and :class:`~symplatoon.traffic.topology.Platoon` shapes, e.g. the union of
        :meth:`~symplatoon.traffic.topology.Topology.subsystems` of every topology to be analyzed (each is designed once).
    frequency_grid : FrequencyGrid, optional
        The grid, the refinement of the peak and the tolerance (``FrequencyGrid()``, the
        criterion's defaults, when omitted).
    models : mapping, optional
        Ready sub-system models keyed by any label (e.g. :class:`Segment` for the
        per-vehicle realization analysis) instead of ``subsystem_model(setup, key)``; ``keys``
        is then ignored.

    Attributes
    ----------
    abscissae : dict
        Spectral abscissa of every sub-system kind (internally stable iff ``< 0``).

    Examples
    --------
    >>> from symplatoon.traffic.topology import Topology
    >>> spectra = SubsystemSpectra(TrafficSetup(), Topology.msl(4).subsystems())
    >>> ev = spectra.evaluate(spectra.weight_matrix([{"hdv": 1000.0}]))  # 1000 OVM HDVs
    >>> bool(ev.string_stable[0]), round(float(ev.peak_frequency[0]), 2)
    (False, 0.45)
    >>> round(spectra.abscissae["hdv"], 6)  # the OVM HDV itself is internally stable
    -0.75
    """

    def __init__(self, setup: TrafficSetup, keys: Iterable[SubsystemKey],
                 frequency_grid: FrequencyGrid | None = None, *, models: Mapping[Any, Any] | None = None) -> None:
        if not isinstance(setup, TrafficSetup):
            raise ParameterError(f"setup must be a TrafficSetup; got {type(setup).__name__}")
        self.setup = setup
        self.frequency_grid = FrequencyGrid() if frequency_grid is None else frequency_grid
        if not isinstance(self.frequency_grid, FrequencyGrid):
            raise ParameterError(f"frequency_grid must be a FrequencyGrid; got {type(self.frequency_grid).__name__}")
        if models is not None:
            self.keys: list[SubsystemKey] = list(models)
            self.models = dict(models)
        else:
            self.keys = list(dict.fromkeys(keys))
            platoons = [key for key in self.keys if isinstance(key, Platoon)]
            if len(platoons) > 1:  # one family design for all of them (cached on the setup)
                try:
                    setup.gains(platoons)
                except AnalysisError:
                    pass  # subsystem_model reports the failing platoon
            self.models = {key: subsystem_model(setup, key) for key in self.keys}
        self.abscissae: dict[SubsystemKey, float] = {k: self.models[k].spectral_abscissa for k in self.keys}
        self._is_chain = [getattr(self.models[k], "chain_form", None) is not None for k in self.keys]
        self._internally_stable = np.array([self.abscissae[k] < 0.0 for k in self.keys])
        self._all_stable = bool(self._internally_stable.all())
        self.omega = self.frequency_grid.omega
        self.unstable_fractions: dict[SubsystemKey, float] = {
            k: m.unstable_fraction for k, m in self.models.items() if hasattr(m, "unstable_fraction")}
        self.logs, self.log_se = self.log_moments(self.omega)
        self.coefficients = np.array([self.models[k].low_frequency_coefficient if ok else 0.0
                                      for k, ok in zip(self.keys, self._internally_stable)])
        self.coefficient_se = np.array([getattr(self.models[k], "coefficient_se", 0.0) if ok else 0.0
                                        for k, ok in zip(self.keys, self._internally_stable)])
        #: Whether some kind is a Monte Carlo expectation (its magnitudes carry a standard error).
        self.sampled = bool(self.log_se.any() or self.coefficient_se.any())

    def log_magnitudes(self, omega: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ln|G_k(j omega)|`` (its expectation over drivers, if any), shape ``(K,) + omega.shape``.

        0 for a kind that is not internally stable.
        """
        return self.log_moments(omega)[0]

    def _zoom_grid(self, width: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``log10`` of the grid and ``linspace(0, 1, width)``, computed once."""
        cached = self.__dict__.get("_zoom")
        if cached is None or cached[1].size != width:
            cached = self.__dict__["_zoom"] = (np.log10(self.omega), np.linspace(0.0, 1.0, width))
        return cached

    def _chain_batch(self, active: tuple[int, ...]) -> ChainBatch | None:
        """One batch of the kinds ``active`` (indices of internally stable chains), built once per subset."""
        batches = self.__dict__.setdefault("_batches", {})
        if active not in batches:
            batches[active] = ChainBatch([self.models[self.keys[i]].chain_form for i in active]) if active else None
        return batches[active]

    def log_moments(self, omega: NDArray[np.float64],
                    active: NDArray[np.bool_] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`log_magnitudes` and their Monte Carlo standard errors (0 where exact), same shapes.

        The kinds that are chains (:mod:`symplatoon.linear.chain`: every platoon and single
        vehicle, with or without delays) are evaluated in one batch, O(n) per frequency.
        ``active`` (a mask over :attr:`keys`) limits the work to those kinds; the others get 0.
        """
        flat = np.asarray(omega, dtype=float).ravel()
        wanted = self._internally_stable if active is None else self._internally_stable & np.asarray(active, dtype=bool)
        shape = (len(self.keys),) + np.shape(omega)
        means, errors = np.zeros((len(self.keys), flat.size)), np.zeros((len(self.keys), flat.size))
        chained, batch, select, others = self._plan(wanted)
        if chained:
            values = batch.frequency_response(flat)
            means[chained] = np.log(np.abs(values if select is None else values[select]))
        for i in others:
            model = self.models[self.keys[i]]
            if hasattr(model, "log_moments"):
                means[i], errors[i] = model.log_moments(flat)
            else:
                means[i] = np.log(np.abs(model.frequency_response(flat)))
        return means.reshape(shape), errors.reshape(shape)

    def _plan(self, wanted: NDArray[np.bool_]) -> tuple[list[int], ChainBatch | None, list[int] | None, list[int]]:
        """How :meth:`log_moments` evaluates the kinds ``wanted``, decided once per mask.

        The chains among them (their indices), the batch that evaluates them and which of its
        rows they are (None: all of it), and the other kinds.
        """
        plans = self.__dict__.setdefault("_plans", {})
        key = wanted.tobytes()
        if key not in plans:
            chained = tuple(i for i in np.flatnonzero(wanted) if self._is_chain[i])
            every = tuple(i for i in np.flatnonzero(self._internally_stable) if self._is_chain[i])
            others = [int(i) for i in np.flatnonzero(wanted) if not self._is_chain[i]]
            if chained and chained != every and self._chain_batch(every).is_uniform:
                # a uniform batch costs about the same for all kinds: no batch of its own for this subset
                plan = ([int(i) for i in chained], self._chain_batch(every), [every.index(i) for i in chained], others)
            elif chained:
                plan = ([int(i) for i in chained], self._chain_batch(chained), None, others)
            else:
                plan = ([], None, None, others)
            plans[key] = plan
        return plans[key]

    def unstable_in(self, weights: NDArray[np.float64]) -> tuple[dict[SubsystemKey, float], ...]:
        """Per row of ``weights``: the sub-systems of non-zero weight that are not internally stable."""
        if self._all_stable:
            return ({},) * (np.shape(weights)[0] if np.ndim(weights) == 2 else 1)
        weights = np.atleast_2d(np.asarray(weights, dtype=float))
        return tuple({k: self.abscissae[k] for k, w, ok in zip(self.keys, row, self._internally_stable)
                      if w != 0.0 and not ok} for row in weights)

    def weight_matrix(self, tables: Sequence[Mapping[SubsystemKey, float]]) -> NDArray[np.float64]:
        """Rows of weights in the order of :attr:`keys` (missing kinds weigh 0, unknown ones must)."""
        index = self.__dict__.get("_index")
        if index is None:
            index = self.__dict__["_index"] = {k: i for i, k in enumerate(self.keys)}
        matrix = np.zeros((len(tables), len(self.keys)))
        unknown = set()
        for row, table in enumerate(tables):
            for k, w in table.items():
                i = index.get(k)
                if i is not None:
                    matrix[row, i] = float(w)
                elif w:
                    unknown.add(k)
        if unknown:
            raise ParameterError(f"sub-systems: expected some of {[str(k) for k in self.keys]}; "
                                 f"got {sorted(map(str, unknown))}")
        return matrix

    def evaluate(self, weights: NDArray[np.float64], refine: bool | str = True, band: float = 0.0) -> Evaluation:
        """Magnitudes ``DB_PER_NEPER * weights @ logs``, peaks, coefficients and verdicts.

        ``band`` shifts the magnitudes and the coefficient by that many Monte Carlo standard
        errors of the weighted sum (``sqrt(sum_k w_k^2 se_k^2)``, the kinds being sampled
        independently): ``-2`` and ``+2`` give the optimistic and the pessimistic edge of the
        confidence band. Without sampled kinds, or with ``band = 0``, it changes nothing.

        ``refine``: True refines every interior grid peak, False none; ``"undecided"`` only
        the rows whose verdict the refinement can still change (internally stable, coefficient
        ``<= 0`` and grid peak within the tolerance: the refinement only ever raises a peak), so
        the verdicts are those of ``refine=True`` while the other rows keep their grid peaks.
        The refinement points of a row depend only on its grid peak's index (and on the zoom's
        path from there), so their log-magnitudes are kept for the flows that come back to them
        (nearby rates, the steps of a bisection): the values are the same as computed afresh.

        Examples
        --------
        >>> from symplatoon.traffic.topology import Topology
        >>> spectra = SubsystemSpectra(TrafficSetup(), Topology.msl(4).subsystems())
        >>> w = spectra.weight_matrix([{"hdv": 1000.0}, {"hdv": 5.0}])
        >>> full, fast = spectra.evaluate(w), spectra.evaluate(w, refine="undecided")
        >>> full.string_stable.tolist() == fast.string_stable.tolist(), bool(full.peak_db[0] > fast.peak_db[0])
        (True, True)
        """
        if refine not in (True, False, "undecided"):
            raise ParameterError(f"refine must be True, False or 'undecided'; got {refine!r}")
        weights = np.atleast_2d(np.asarray(weights, dtype=float))
        band = real("band", band) if self.sampled else 0.0
        magnitude = DB_PER_NEPER * weights @ self.logs
        if band:
            magnitude = magnitude + band * DB_PER_NEPER * np.sqrt(weights**2 @ self.log_se**2)
        n_rows = weights.shape[0]
        if n_rows == 1 and self.frequency_grid.levels == 2 and weights.shape[1] == len(self.keys):
            return self._evaluate_one(weights, magnitude, refine, band)
        rows_all = np.arange(n_rows)
        index = np.argmax(magnitude, axis=1)
        grid_peak = magnitude[rows_all, index]
        coefficient = weights @ self.coefficients
        if band:
            coefficient = coefficient + band * np.sqrt(weights**2 @ self.coefficient_se**2)
        unstable = self.unstable_in(weights)
        broken = np.zeros(n_rows, dtype=bool) if self._all_stable else np.array([bool(u) for u in unstable])
        tolerance = self.frequency_grid.tolerance_db
        zoom, levels = self.frequency_grid.zoom, self.frequency_grid.levels
        width = 2 * zoom + 1  # points per zoom level
        local_w = np.full((n_rows, levels * width), np.nan)
        local_db = np.full((n_rows, levels * width), np.nan)
        interior = (index > 0) & (index < self.omega.size - 1)
        if refine == "undecided":
            interior &= ~broken & (coefficient <= 0.0) & (grid_peak <= tolerance)
        refined = bool(refine) and bool(interior.any())
        if refined:
            refine_rows(self, weights, magnitude, index, np.flatnonzero(interior), band, local_w, local_db)
        peak, frequency = grid_peak, self.omega[index]  # both fresh arrays (advanced indexing)
        if refined:
            filled = np.where(np.isnan(local_db), -np.inf, local_db)
            best_local = np.argmax(filled, axis=1)
            local_peak = filled[rows_all, best_local]
            better = local_peak > peak
            peak[better] = local_peak[better]
            frequency[better] = local_w[rows_all, best_local][better]
        at_dc = peak < 0.0  # the supremum is the w -> 0 limit
        peak[at_dc], frequency[at_dc] = 0.0, 0.0
        if not self._all_stable and broken.any():
            for array in (magnitude, local_w, local_db, peak, frequency, coefficient):
                array[broken] = np.nan
        string_stable = (coefficient <= 0.0) & (peak <= tolerance)
        if not self._all_stable:
            string_stable &= ~broken
        return Evaluation(magnitude, local_w, local_db, peak, frequency, coefficient, string_stable, unstable)

    def _evaluate_one(self, weights: NDArray[np.float64], magnitude: NDArray[np.float64], refine: bool | str,
                      band: float) -> Evaluation:
        """:meth:`evaluate` of one row (``at``'s case) at the default depth: the same steps on plain floats."""
        row = magnitude[0]
        index = int(row.argmax())
        grid_peak = float(row[index])
        coefficient = weights @ self.coefficients
        if band:
            coefficient = coefficient + band * np.sqrt(weights**2 @ self.coefficient_se**2)
        unstable = self.unstable_in(weights)
        broken = bool(unstable[0])
        tolerance = self.frequency_grid.tolerance_db
        width = 2 * self.frequency_grid.zoom + 1
        local_w, local_db = np.full((1, 2 * width), np.nan), np.full((1, 2 * width), np.nan)
        interior = 0 < index < self.omega.size - 1
        if refine == "undecided":
            interior = interior and not broken and float(coefficient[0]) <= 0.0 and grid_peak <= tolerance
        peak, frequency = grid_peak, float(self.omega[index])
        if refine and interior:
            refine_one(self, weights, row, index, band, local_w[0], local_db[0])
            filled = np.where(np.isnan(local_db[0]), -np.inf, local_db[0])
            best = int(filled.argmax())
            if filled[best] > peak:
                peak, frequency = float(filled[best]), float(local_w[0, best])
        if peak < 0.0:  # the supremum is the w -> 0 limit
            peak, frequency = 0.0, 0.0
        if broken:
            for array in (magnitude, local_w, local_db, coefficient):
                array[0] = np.nan
            peak = frequency = np.nan
        stable = not broken and float(coefficient[0]) <= 0.0 and peak <= tolerance
        return Evaluation(magnitude, local_w, local_db, np.array([peak]), np.array([frequency]), coefficient,
                          np.array([stable]), unstable)
