"""Sub-system spectra of a mixed flow and the one string-stability verdict rule.

Both the mean-field criterion of eq. 15-16 (:mod:`symplatoon.stability`) and the exact
analysis of one realisation (:mod:`symplatoon.traffic`) aggregate
``sum_k w_k 20 log10 |G_k(jw)|`` over the sub-system kinds k (independent HDV ``"hdv"``,
independent CAV ``"cav"``, mixed platoons of size ``m``); they differ only in the weights
``w_k`` (``N p_k`` there, the counts of the realisation here). This module evaluates that sum
for many weight vectors at once and applies the verdict:

- first, every sub-system of positive weight must be **internally stable** (spectral abscissa
  of its closed-loop ``A`` strictly negative, see :func:`~symplatoon.transfer.spectral_abscissa`);
  otherwise ``G_k(jw)`` is not the response to a disturbance, the flow is unstable whatever
  the magnitudes say, and the evaluation names the culprits (``unstable_subsystems``) and
  reports no peak, coefficient or magnitude (NaN);
- then stable iff ``sum_k w_k c_k <= 0`` (``|G_k(jw)|^2 = 1 + c_k w^2 + ...``: the magnitude
  leaves 0 dB downwards at w -> 0) **and** the peak over the grid, refined around an interior
  maximum, is at most ``tolerance_db``;
- the reported peak includes the w -> 0 limit (0 dB at frequency 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Union

import numpy as np
from numpy.typing import NDArray

from ._validation import integer
from .transfer import StateSpaceResponse, car_following_state_space

if TYPE_CHECKING:  # pragma: no cover
    from .stability import Strategy, TrafficSetup

__all__ = ["SubsystemKey", "subsystem_models", "subsystem_label", "describe_unstable", "Evaluation",
           "SubsystemSpectra", "DB_PER_NEPER"]

#: A sub-system kind: ``"hdv"``, ``"cav"`` or a platoon size ``m``.
SubsystemKey = Union[str, int]
#: ``20 / ln 10``: dB per neper, so that ``20 log10 |G| = DB_PER_NEPER * ln |G|``.
DB_PER_NEPER = 20.0 / math.log(10.0)
#: Points per zoom level of the peak refinement (two levels).
_ZOOM = 33


def subsystem_models(setup: TrafficSetup, strategy: Strategy | str, mps: int) -> dict[SubsystemKey, StateSpaceResponse]:
    """Closed-loop state spaces of every sub-system kind (states ``[s~, v~]`` per vehicle, front to back).

    ``"hdv"`` and ``"cav"`` are the single-vehicle models of eq. 20 and eq. 23; the platoon
    sizes ``2..M`` (MPF or MSL only) use the setup's design.

    Examples
    --------
    >>> from symplatoon.stability import TrafficSetup
    >>> sorted(subsystem_models(TrafficSetup(), "MSL", 3), key=str)
    [2, 3, 'cav', 'hdv']
    """
    from .stability import Strategy

    strategy = Strategy.parse(strategy)
    mps = integer("maximum platoon size M", mps, low=2)
    models: dict[SubsystemKey, StateSpaceResponse] = {
        "hdv": car_following_state_space(setup.hdv_linearization),
        "cav": car_following_state_space(setup.cav_linearization),
    }
    if strategy.topology is not None:
        models.update({m: setup.closed_loop(strategy.topology, m) for m in range(2, mps + 1)})
    return models


def subsystem_label(key: SubsystemKey, strategy: Strategy | str) -> str:
    """How a sub-system kind is named in messages.

    Examples
    --------
    >>> subsystem_label("hdv", "MSL"), subsystem_label("cav", "MSL"), subsystem_label(3, "MSL")
    ('the independent HDV', 'the independent CAV (CACC)', 'the MSL platoon of size 3')
    """
    from .stability import Strategy

    if key == "hdv":
        return "the independent HDV"
    if key == "cav":
        return "the independent CAV (CACC)"
    return f"the {Strategy.parse(strategy).value} platoon of size {key}"


def describe_unstable(unstable: Mapping[SubsystemKey, float], strategy: Strategy | str) -> str:
    """The reason a flow holding the sub-systems ``unstable`` (key -> spectral abscissa) is unstable.

    Empty when ``unstable`` is empty. Used by every verdict of the package (mean field,
    realisations, critical rates), so the wording is the same everywhere.

    Examples
    --------
    >>> describe_unstable({"hdv": 1.4508}, "MSL")
    'the independent HDV is not internally stable (spectral abscissa +1.45)'
    >>> describe_unstable({}, "MSL")
    ''
    """
    return "; ".join(f"{subsystem_label(key, strategy)} is not internally stable (spectral abscissa {a:+.3g})"
                     for key, a in unstable.items())


@dataclass(frozen=True)
class Evaluation:
    """Aggregate magnitudes of R weight vectors (one row each).

    Attributes
    ----------
    magnitude_db : ndarray, shape (R, F)
        On the grid.
    local_omega, local_db : ndarray, shape (R, 2 * 33)
        Refinement points and magnitudes (NaN where a row needed none).
    peak_db, peak_frequency, low_frequency_coefficient : ndarray, shape (R,)
        NaN, like the row's magnitudes, where the row weighs a sub-system that is not
        internally stable.
    stable : ndarray of bool, shape (R,)
    unstable_subsystems : tuple of dict, length R
        Per row, the sub-systems of positive weight that are not internally stable, mapped to
        their spectral abscissae (empty for most flows).

    Examples
    --------
    Three flows at once: 1000 OVM HDVs, 300 HDVs with 100 MSL platoons of size 4, and 250
    such platoons:

    >>> import numpy as np
    >>> from symplatoon.stability import TrafficSetup
    >>> spectra = SubsystemSpectra(TrafficSetup(), "MSL", 4)
    >>> ev = spectra.evaluate(spectra.weight_matrix([{"hdv": 1000.0}, {"hdv": 300.0, 4: 100.0}, {4: 250.0}]))
    >>> ev.magnitude_db.shape, ev.stable.tolist()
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
    stable: NDArray[np.bool_]
    unstable_subsystems: tuple[dict[SubsystemKey, float], ...]


class SubsystemSpectra:
    """``ln|G_k(jw)|`` of every sub-system kind on the setup's grid, computed once.

    Attributes
    ----------
    abscissae : dict
        Spectral abscissa of every sub-system kind (internally stable iff ``< 0``).

    Examples
    --------
    >>> from symplatoon.stability import TrafficSetup
    >>> spectra = SubsystemSpectra(TrafficSetup(), "MSL", 4)
    >>> ev = spectra.evaluate(spectra.weight_matrix([{"hdv": 1000.0}]))  # 1000 OVM HDVs
    >>> bool(ev.stable[0]), round(float(ev.peak_frequency[0]), 2)
    (False, 0.45)
    >>> round(spectra.abscissae["hdv"], 6)  # the OVM HDV itself is internally stable
    -0.75
    """

    def __init__(self, setup: TrafficSetup, strategy: Strategy | str, mps: int) -> None:
        from .stability import Strategy

        self.setup = setup
        self.strategy = Strategy.parse(strategy)
        self.models = subsystem_models(setup, self.strategy, mps)
        self.keys: list[SubsystemKey] = list(self.models)
        self.abscissae: dict[SubsystemKey, float] = {k: self.models[k].spectral_abscissa for k in self.keys}
        self._internally_stable = np.array([self.abscissae[k] < 0.0 for k in self.keys])
        self.omega = setup.omega
        self.logs = self.log_magnitudes(self.omega)
        self.coefficients = np.array([self.models[k].low_frequency_coefficient if ok else 0.0
                                      for k, ok in zip(self.keys, self._internally_stable)])

    def log_magnitudes(self, omega: NDArray[np.float64]) -> NDArray[np.float64]:
        """``ln|G_k(j omega)|``, shape ``(K,) + omega.shape`` (0 for a kind that is not internally stable)."""
        flat = np.asarray(omega, dtype=float).ravel()
        logs = np.stack([np.log(np.abs(self.models[k].frequency_response(flat))) if ok else np.zeros(flat.size)
                         for k, ok in zip(self.keys, self._internally_stable)])
        return logs.reshape((len(self.keys),) + np.shape(omega))

    def unstable_in(self, weights: NDArray[np.float64]) -> tuple[dict[SubsystemKey, float], ...]:
        """Per row of ``weights``: the sub-systems of non-zero weight that are not internally stable."""
        weights = np.atleast_2d(np.asarray(weights, dtype=float))
        return tuple({k: self.abscissae[k] for k, w, ok in zip(self.keys, row, self._internally_stable)
                      if w != 0.0 and not ok} for row in weights)

    def weight_matrix(self, tables: Sequence[Mapping[SubsystemKey, float]]) -> NDArray[np.float64]:
        """Rows of weights in the order of :attr:`keys` (missing kinds weigh 0, unknown ones must)."""
        unknown = {k for table in tables for k, w in table.items() if w} - set(self.keys)
        if unknown:
            raise KeyError(f"no sub-system {sorted(map(str, unknown))}; known: {[str(k) for k in self.keys]}")
        return np.array([[float(table.get(k, 0.0)) for k in self.keys] for table in tables], dtype=float)

    def evaluate(self, weights: NDArray[np.float64], refine: bool = True) -> Evaluation:
        """Magnitudes ``DB_PER_NEPER * weights @ logs``, peaks, coefficients and verdicts."""
        weights = np.atleast_2d(np.asarray(weights, dtype=float))
        magnitude = DB_PER_NEPER * weights @ self.logs
        rows_all = np.arange(weights.shape[0])
        index = np.argmax(magnitude, axis=1)
        grid_peak = magnitude[rows_all, index]
        local_w = np.full((weights.shape[0], 2 * _ZOOM), np.nan)
        local_db = np.full_like(local_w, np.nan)
        interior = (index > 0) & (index < self.omega.size - 1)
        if refine and interior.any():
            rows = np.flatnonzero(interior)
            logw = np.log10(self.omega)
            low, high = logw[index[rows] - 1], logw[index[rows] + 1]
            for level in range(2):
                points = 10.0 ** (low[:, None] + (high - low)[:, None] * np.linspace(0.0, 1.0, _ZOOM))
                values = DB_PER_NEPER * np.einsum("rk,krl->rl", weights[rows], self.log_magnitudes(points))
                local_w[rows, level * _ZOOM:(level + 1) * _ZOOM] = points
                local_db[rows, level * _ZOOM:(level + 1) * _ZOOM] = values
                best = np.log10(points[np.arange(rows.size), np.argmax(values, axis=1)])
                step = (high - low) / (_ZOOM - 1)
                low, high = best - step, best + step
        peak, frequency = grid_peak.copy(), self.omega[index].copy()
        if refine and interior.any():
            filled = np.where(np.isnan(local_db), -np.inf, local_db)
            best_local = np.argmax(filled, axis=1)
            local_peak = filled[rows_all, best_local]
            better = local_peak > peak
            peak[better] = local_peak[better]
            frequency[better] = local_w[rows_all, best_local][better]
        at_dc = peak < 0.0  # the supremum is the w -> 0 limit
        peak[at_dc], frequency[at_dc] = 0.0, 0.0
        coefficient = weights @ self.coefficients
        unstable = self.unstable_in(weights)
        broken = np.array([bool(u) for u in unstable])
        for array in (magnitude, local_w, local_db, peak, frequency, coefficient):
            array[broken] = np.nan
        stable = ~broken & (coefficient <= 0.0) & (peak <= self.setup.tolerance_db)
        return Evaluation(magnitude, local_w, local_db, peak, frequency, coefficient, stable, unstable)
