"""Leading cruise control with static gains: the head-to-tail response of one gain setting and its verdicts.

The sub-system is :class:`~symplatoon.traffic.topology.Platoon` ``(i, j, "add")``: ``i`` HDVs ahead of
the CAV, the CAV, ``j`` HDVs behind. Vehicles are named by an **id** relative to the CAV:
``-i..-1`` ahead (``-1`` right ahead of it), ``0`` the CAV, ``1..j`` behind. The CAV keeps the
HDV law and adds (the LCC papers' sign convention)

    u = sum over monitored vehicles v of (mu_v s~_v + k_v v~_v),

which is the gain row ``K = -[.. mu_v, k_v ..]`` of the package's ``u = -K x``
(:class:`~symplatoon.design.static.StaticGainDesign`), so the closed loop, frequency responses and
criterion take it unchanged. The head-to-tail transfer function runs from the velocity of the
vehicle ahead of the sub-system to the velocity of its last vehicle.

**Verdicts**, in the one dialect of the package:

- ``magnitude_bounded``: ``sup_w |G(jw)|`` is at most the tolerance above 1 (0 dB) and the
  ``w -> 0`` side leaves 1 downwards (``|G|^2 = 1 + c w^2 + ...`` with ``c <= 0``). This is the
  LCC papers' "head-to-tail string stable" region, which says nothing of the plant;
- ``plant_stable``: the closed loop is internally stable (with delays: every root of its
  characteristic quasi-polynomial in the open left half plane);
- ``string_stable``: both, as in the criterion (:mod:`symplatoon.criterion.stability`).

The affine structure of ``G`` in one vehicle's gains, on which the gain-region maps rest, is
:mod:`symplatoon.lcc.affine`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..design.static import StaticGainDesign
from ..errors import ParameterError
from ..linear.frequency import FrequencyGrid, interior_maxima, to_db
from ..linear.state_space import SisoResponse, StateSpaceResponse
from ..setup import TrafficSetup
from ..traffic.delays import Delays
from ..traffic.plant import PlatoonPlant
from ..traffic.topology import Platoon

__all__ = ["LCCResult", "LCC_GRID", "analyze_lcc"]

#: The frequency grid of the LCC analyses: 251 frequencies (50 per decade) from 1e-3 to 100 rad/s, each
#: local maximum of a region map refined twice by 16x zooms (finest spacing 8e-5 decades); tolerance 1e-6 dB.
LCC_GRID = FrequencyGrid(omega_min=1e-3, omega_max=100.0, n_omega=251, zoom=16, levels=2, tolerance_db=1e-6)


@dataclass(frozen=True)
class LCCResult:
    """Verdicts of one LCC gain setting.

    Attributes
    ----------
    platoon : Platoon
    gains : tuple of (id, mu, k)
    peak_magnitude, peak_frequency : float
        ``sup_w |G(jw)|`` (linear, at least 1: the ``w -> 0`` limit) and where it sits (0 for the
        limit); :attr:`peak_db` is the same in dB.
    low_frequency_coefficient : float
        ``c`` in ``|G|^2 = 1 + c w^2 + ...``.
    magnitude_bounded, plant_stable : bool
        The magnitude verdict and internal stability (module docs); :attr:`string_stable` is both.
    spectral_abscissa : float
        ``max Re(eig(A - B K))`` (with delays: of the characteristic quasi-polynomial's roots);
        plant stable iff ``< 0``.
    delays : Delays

    Examples
    --------
    >>> result = analyze_lcc(Platoon(2, 2, "add"))
    >>> result.to_dict()["peak_magnitude"] > 1, result.magnitude_bounded, result.string_stable
    (True, False, False)
    >>> round(result.peak_db, 4)  # 20 log10 of the peak magnitude
    1.0376
    """

    platoon: Platoon
    gains: tuple[tuple[int, float, float], ...]
    peak_magnitude: float
    peak_frequency: float
    low_frequency_coefficient: float
    magnitude_bounded: bool
    plant_stable: bool
    spectral_abscissa: float
    delays: Delays = Delays()

    @property
    def string_stable(self) -> bool:
        """Magnitude bounded and plant stable: the criterion's string stability."""
        return self.magnitude_bounded and self.plant_stable

    @property
    def peak_db(self) -> float:
        """:attr:`peak_magnitude` in dB, ``20 log10``."""
        return float(to_db(self.peak_magnitude))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (the keys of ``symplatoon lcc --json``)."""
        return {"ahead": self.platoon.ahead, "behind": self.platoon.behind,
                "gains": [{"id": v, "mu": mu, "k": k} for v, mu, k in self.gains],
                "peak_magnitude": self.peak_magnitude, "peak_db": self.peak_db, "peak_frequency": self.peak_frequency,
                "low_frequency_coefficient": self.low_frequency_coefficient,
                "magnitude_bounded": self.magnitude_bounded, "plant_stable": self.plant_stable,
                "string_stable": self.string_stable, "spectral_abscissa": self.spectral_abscissa,
                "delays": self.delays.to_dict()}


def _lcc_plant(platoon: Any, setup: Any) -> tuple[PlatoonPlant, TrafficSetup]:
    """The plant of an LCC sub-system under ``setup`` (``TrafficSetup()`` for None), both checked.

    The setup gives the HDV model at its equilibrium and the delays; heterogeneous drivers are refused.
    """
    if not isinstance(platoon, Platoon):
        raise ParameterError(f"platoon must be a Platoon (e.g. Platoon(2, 2, 'add')); got {type(platoon).__name__}")
    setup = TrafficSetup() if setup is None else setup
    if not isinstance(setup, TrafficSetup):
        raise ParameterError(f"setup must be a TrafficSetup; got {type(setup).__name__}")
    if setup.drivers is not None and not setup.drivers.nominal:
        raise ParameterError("the LCC analyses take one HDV model (setup.hdv); got a setup with heterogeneous "
                             "drivers")
    return setup.plant(platoon), setup


def analyze_lcc(platoon: Platoon, setup: TrafficSetup | None = None, *, design: StaticGainDesign | None = None,
                frequency_grid: FrequencyGrid | None = None) -> LCCResult:
    """Peak of the head-to-tail ``|G(jw)|`` and the verdicts of one LCC gain setting.

    ``G`` is evaluated from the closed loop's state space (a Hessenberg solve per frequency) on
    the grid's frequencies, then each interior local maximum is polished by a bounded scalar
    search (``scipy.optimize.minimize_scalar``) between its two neighbors. The verdicts are
    given for unstable plants too (``plant_stable`` says whether ``G(jw)`` is a response at all).

    Parameters
    ----------
    platoon : Platoon
        ``Platoon(i, j, "add")``.
    setup : TrafficSetup, optional
        The HDV model at its equilibrium (``setup.hdv`` at ``setup.v_eq``, also the CAV's base law)
        and the delays (``setup.delays``: reaction time of the HDVs and of the CAV's HDV part,
        communication delay of the CAV's feedback on the other vehicles, actuation delay on its
        own states). With a positive delay, ``G`` is the exact delayed response
        (:func:`~symplatoon.traffic.responses.delayed_closed_loop`) and plant stability is that
        of the characteristic quasi-polynomial. The setup's CAV model, design and flow size play
        no part (the LCC gains are ``design``). Default: ``TrafficSetup()``.
    design : StaticGainDesign, optional
        The LCC gains; none by default.
    frequency_grid : FrequencyGrid, optional
        The grid and the tolerance; :data:`LCC_GRID` by default (the zoom is not used here).

    Examples
    --------
    OVM at v* = 15 m/s, two HDVs ahead and two behind: without gains the CAV is a sixth HDV-like
    vehicle, so the peak is ``|G_HDV|^5``; monitoring vehicle -2 with ``mu = 1, k = -1`` lowers it:

    >>> from symplatoon.models import ovm
    >>> setup = TrafficSetup(hdv=ovm(s_min=5, s_max=35))
    >>> free = analyze_lcc(Platoon(2, 2, "add"), setup)
    >>> round(free.peak_magnitude, 6), round(free.peak_frequency, 4), free.plant_stable
    (1.126883, 0.4512, True)
    >>> monitored = analyze_lcc(Platoon(2, 2, "add"), setup, design=StaticGainDesign({-2: (1.0, -1.0)}))
    >>> round(monitored.peak_magnitude, 6), round(monitored.peak_frequency, 4)
    (1.051334, 0.3764)

    A reaction time of 0.2 s raises the peak:

    >>> delayed = analyze_lcc(Platoon(2, 2, "add"), TrafficSetup(hdv=ovm(s_min=5, s_max=35), delays=Delays(hdv=0.2)),
    ...                       design=StaticGainDesign({-2: (1.0, -1.0)}))
    >>> round(delayed.peak_magnitude, 4), round(delayed.peak_frequency, 4), delayed.plant_stable
    (1.133, 0.5786, True)
    """
    plant, setup = _lcc_plant(platoon, setup)
    design = StaticGainDesign() if design is None else design
    if not isinstance(design, StaticGainDesign):
        raise ParameterError(f"design must be a StaticGainDesign; got {type(design).__name__}")
    frequency_grid = _grid(frequency_grid)
    delays = setup.delays
    loop: SisoResponse
    if delays.any:
        from ..traffic.responses import delayed_closed_loop

        loop = delayed_closed_loop(plant, design(plant), delays)
    else:
        loop = StateSpaceResponse(A=plant.closed_loop_matrix(design(plant)), H=plant.H, C=plant.C)
    peak, where = _peak(loop, frequency_grid.omega)
    coefficient = _low_frequency(loop)
    bounded = bool(coefficient <= 0.0 and peak <= frequency_grid.magnitude_limit)
    return LCCResult(platoon=plant.platoon, gains=design.gains, peak_magnitude=float(peak),
                     peak_frequency=float(where), low_frequency_coefficient=coefficient,
                     magnitude_bounded=bounded, plant_stable=bool(loop.is_internally_stable),
                     spectral_abscissa=float(loop.spectral_abscissa), delays=delays)


def _grid(frequency_grid: Any) -> FrequencyGrid:
    """``frequency_grid`` checked, :data:`LCC_GRID` for None."""
    if frequency_grid is None:
        return LCC_GRID
    if not isinstance(frequency_grid, FrequencyGrid):
        raise ParameterError(f"frequency_grid must be a FrequencyGrid; got {type(frequency_grid).__name__}")
    return frequency_grid


def _peak(loop: SisoResponse, grid: np.ndarray) -> tuple[float, float]:
    """``sup |G|`` over ``grid`` (each interior local maximum polished), at least the ``w -> 0`` limit 1."""
    import scipy.optimize

    magnitude = np.abs(loop.frequency_response(grid))
    peak, where = 1.0, 0.0
    for i in np.flatnonzero(interior_maxima(magnitude)):
        found = scipy.optimize.minimize_scalar(
            lambda x: -float(np.abs(loop.frequency_response([10.0 ** x]))[0]),
            bounds=(math.log10(grid[i - 1]), math.log10(grid[i + 1])), method="bounded",
            options={"xatol": 1e-10})
        value, frequency = max((-found.fun, 10.0 ** found.x), (magnitude[i], grid[i]))
        if value > peak:
            peak, where = value, frequency
    if magnitude[-1] > peak:
        peak, where = float(magnitude[-1]), float(grid[-1])
    return peak, where


def _low_frequency(loop: SisoResponse) -> float:
    try:
        return float(loop.low_frequency_coefficient)
    except np.linalg.LinAlgError:
        return math.inf  # A - B K singular: a pole at s = 0, no unit DC gain
