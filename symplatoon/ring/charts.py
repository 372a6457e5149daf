"""Stability charts of the ring: the spectral abscissa over a grid of two quantities.

:func:`ring_stability_chart` varies two quantities of a :class:`~symplatoon.ring.plant.RingRoad`
and its delays over a grid and computes, at every point, the spectral abscissa of
:func:`~symplatoon.ring.spectrum.ring_spectrum` (every mode but the conserved one): by the closed
forms where they apply (identical HDVs: ``O(N)`` per point, with a reaction delay mode by mode
through the quasi-polynomial roots), by the dense or delayed route otherwise. The stability
boundary is the abscissa's zero level.

The quantities (:data:`CHART_QUANTITIES`, plus any parameter of the ring's HDV model, e.g. the OVM's
``"alpha"`` and ``"beta"``):

- ``"n_vehicles"`` (integers); the ring keeps whichever of ``length``, ``s_eq`` or ``v_eq``
  defines it (with ``s_eq`` fixed, a longer ring is a larger one at the same density);
- ``"length"``, ``"s_eq"``, ``"v_eq"``: the one given replaces the ring's own definition;
  ``"vehicle_length"``;
- ``"tau"``, ``"sigma"``, ``"actuation"``: the delays ``Delays.hdv``, ``.cav``, ``.actuation``, s.

A point where the ring has no equilibrium (a gap outside the model's range) is NaN, its
reason kept in :attr:`RingStabilityChart.failures`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validation import integer, real
from ..errors import EquilibriumError, ParameterError
from ..models.vectorized import VectorLinearizer
from ..traffic.delays import Delays, as_delays
from .plant import RingRoad
from .spectrum import RingSpectrum, identical_ring_spectrum, ring_spectrum

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import pandas

__all__ = ["RingStabilityChart", "ring_stability_chart", "CHART_QUANTITIES"]

DEFINITIONS = ("length", "s_eq", "v_eq")
DELAYS = {"tau": "hdv", "sigma": "cav", "actuation": "actuation"}
#: The quantities a chart can vary, besides the HDV model's parameters.
CHART_QUANTITIES = ("n_vehicles", *DEFINITIONS, "vehicle_length", *DELAYS)
LABELS = {"n_vehicles": "number of vehicles N", "length": "ring length L, m", "s_eq": "equilibrium gap s*, m",
          "v_eq": "equilibrium velocity v*, m/s", "vehicle_length": "vehicle length, m",
          "tau": "human reaction time tau, s", "sigma": "communication delay sigma, s",
          "actuation": "actuation delay, s"}


@dataclass(frozen=True, eq=False)
class RingStabilityChart:
    """Spectral abscissa of the ring over a grid (``abscissa[j, i]`` at ``x_values[i]``, ``y_values[j]``).

    Attributes
    ----------
    x, y : str
        The quantities varied (module notes).
    x_values, y_values : tuple of float
        Their grids, in the order given.
    abscissa : ndarray (len(y_values), len(x_values))
        Largest real part of every mode but the conserved one, 1/s (NaN: no equilibrium there).
    stable : ndarray of bool, same shape
        The verdict of :func:`~symplatoon.ring.spectrum.ring_spectrum` (abscissa below its tolerance).
    methods : tuple of str
        The routes used (:data:`~symplatoon.ring.spectrum.SPECTRUM_METHODS`).
    failures : tuple of (float, float, str)
        ``(x, y, reason)`` of every NaN point.
    seconds : float
        Wall time (not compared).

    Examples
    --------
    The OVM ring of 20 at s* = 20 m over alpha and beta (closed form at every point):

    >>> from symplatoon.models import ovm
    >>> ring = RingRoad(20, hdv=ovm(s_min=5, s_max=35), s_eq=20.0)
    >>> chart = ring_stability_chart(ring, "alpha", [0.4, 0.8], "beta", [0.5, 1.5])
    >>> chart.stable.tolist(), chart.methods
    ([[False, False], [True, True]], ('closed form',))
    >>> list(chart.to_frame().columns)
    ['alpha', 'beta', 'spectral_abscissa', 'asymptotically_stable']
    """

    x: str
    x_values: tuple[float, ...]
    y: str
    y_values: tuple[float, ...]
    abscissa: NDArray[np.float64] = field(repr=False)
    stable: NDArray[np.bool_] = field(repr=False)
    methods: tuple[str, ...]
    failures: tuple[tuple[float, float, str], ...] = field(default=(), repr=False)
    seconds: float = field(default=0.0, compare=False)

    def to_frame(self) -> pandas.DataFrame:
        """One row per grid point: the two quantities, ``spectral_abscissa``, ``asymptotically_stable``.

        Examples
        --------
        >>> chart = ring_stability_chart(RingRoad(6, s_eq=17.0), "n_vehicles", [6, 8], "tau", [0.0])
        >>> chart.to_frame()["n_vehicles"].tolist()
        [6.0, 8.0]
        """
        import pandas

        xs, ys = np.meshgrid(self.x_values, self.y_values)
        return pandas.DataFrame({self.x: xs.ravel(), self.y: ys.ravel(), "spectral_abscissa": self.abscissa.ravel(),
                                 "asymptotically_stable": self.stable.ravel()})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the quantities, their grids, ``spectral_abscissa`` (rows over ``y``, None for NaN), ``methods``."""
        rows = [[None if np.isnan(a) else float(a) for a in row] for row in self.abscissa]
        return {"x": self.x, "x_values": list(self.x_values), "y": self.y, "y_values": list(self.y_values),
                "spectral_abscissa": rows, "asymptotically_stable": self.stable.tolist(),
                "methods": list(self.methods), "seconds": self.seconds}

    def plot(self, ax: matplotlib.axes.Axes | None = None) -> matplotlib.axes.Axes:
        """The abscissa as a map (blue: stable, red: unstable, centred on 0) and the boundary (its zero level).

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> from symplatoon.models import ovm
        >>> ring = RingRoad(20, hdv=ovm(s_min=5, s_max=35), s_eq=20.0)
        >>> ax = ring_stability_chart(ring, "alpha", [0.3, 0.6, 0.9], "beta", [0.4, 0.9, 1.4]).plot()
        >>> ax.get_xlabel(), ax.get_ylabel()
        ('alpha', 'beta')
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import TwoSlopeNorm

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
        x, y = np.asarray(self.x_values, dtype=float), np.asarray(self.y_values, dtype=float)
        values = np.ma.masked_invalid(self.abscissa)
        finite = values.compressed()
        top = float(np.max(np.abs(finite))) if finite.size else 1.0
        top = top if top > 0 else 1.0
        mesh = ax.pcolormesh(x, y, values, shading="nearest", cmap="RdBu_r",
                             norm=TwoSlopeNorm(vcenter=0.0, vmin=-top, vmax=top))
        ax.figure.colorbar(mesh, ax=ax, label="spectral abscissa, 1/s")
        if x.size > 1 and y.size > 1 and finite.size and finite.min() < 0.0 < finite.max():
            ax.contour(x, y, values, levels=[0.0], colors="black", linewidths=1.2)
        ax.set(xlabel=LABELS.get(self.x, self.x), ylabel=LABELS.get(self.y, self.y),
               title="ring stability (every mode but the conserved one)")
        return ax


def _values(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, np.ndarray)):
        raise ParameterError(f"{name} values must be a sequence of numbers; got {values!r}")
    if len(values) == 0:
        raise ParameterError(f"{name} values must hold at least one number")
    if name == "n_vehicles":
        return tuple(float(integer("n_vehicles", int(v) if float(v).is_integer() else v, low=2)) for v in values)
    return tuple(real(name, v, low=0.0 if name in DELAYS else None) for v in values)


def _at(ring: RingRoad, delays: Delays, point: dict[str, float]) -> tuple[RingRoad, Delays]:
    """The ring and delays with the quantities of ``point`` set."""
    changes: dict[str, Any] = {}
    parameters: dict[str, float] = {}
    delay_changes: dict[str, float] = {}
    for name, value in point.items():
        if name == "n_vehicles":
            changes[name] = int(value)
        elif name in DEFINITIONS:
            changes.update({d: None for d in DEFINITIONS})
            changes[name] = value
        elif name == "vehicle_length":
            changes[name] = value
        elif name in DELAYS:
            delay_changes[DELAYS[name]] = value
        else:
            parameters[name] = value
    hdv = ring.hdv.with_parameters(**parameters) if parameters else ring.hdv
    return (dataclasses.replace(ring, hdv=hdv, **changes),
            dataclasses.replace(delays, **delay_changes) if delay_changes else delays)


def _velocity(ring: RingRoad) -> float:
    """v* of a ring of identical drivers (as :attr:`~symplatoon.ring.plant.RingRoad.equilibrium` finds it,
    without solving for the gaps, which a new model does symbolically)."""
    if ring.v_eq is not None:
        return ring.v_eq
    gap = ring.s_eq if ring.s_eq is not None else ring.length / ring.n_vehicles - ring.vehicle_length
    return ring.hdv.equilibrium_velocity(gap)


def _spectrum(ring: RingRoad, delays: Delays, point: dict[str, float], K: ArrayLike | None,
              linearizer: VectorLinearizer) -> RingSpectrum:
    """The spectrum at one grid point. A ring of identical HDVs whose model parameters vary is
    linearized by ``linearizer`` (compiled once for the chart; a new model compiles its own)."""
    point_ring, point_delays = _at(ring, delays, point)
    parameters = {name: [value] for name, value in point.items() if name not in CHART_QUANTITIES}
    if parameters and K is None and not point_ring.cav_positions and not point_ring.hdv_parameters:
        lin = linearizer.linearize(_velocity(point_ring), **parameters).at(0)
        return identical_ring_spectrum(lin, point_ring.n_vehicles, point_delays.hdv)
    return ring_spectrum(point_ring if K is None else point_ring.plant, K, point_delays)


def ring_stability_chart(ring: RingRoad, x: str, x_values: ArrayLike, y: str, y_values: ArrayLike, *,
                         delays: Delays | None = None, K: ArrayLike | None = None) -> RingStabilityChart:
    """Spectral abscissa of ``ring`` at every point of the grid ``x_values`` x ``y_values`` (module notes).

    Parameters
    ----------
    ring : RingRoad
        The ring the grid varies; its other quantities stay.
    x, y : str
        Two different quantities: one of :data:`CHART_QUANTITIES` or a parameter of ``ring.hdv``.
    x_values, y_values : sequence of float
        Their grids (``n_vehicles``: integers >= 2; delays >= 0).
    delays : Delays, optional
        The delays the grid does not vary (none by default).
    K : array, optional
        A fixed gain of the CAVs, ``u = -K x`` (its shape must fit every ring of the grid).

    Raises
    ------
    ParameterError
        Unknown or equal quantities, empty or invalid grids, a grid value out of range.

    Examples
    --------
    Flow's density (s* = 230 / 22 - 5 m) over N and the reaction delay: 22 cars are unstable even
    without delay; 6 cars are stable, with a reaction time of 0.3 s too:

    >>> from symplatoon.models import idm
    >>> flow = RingRoad(22, hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), s_eq=230 / 22 - 5)
    >>> chart = ring_stability_chart(flow, "n_vehicles", [6, 22], "tau", [0.0, 0.3])
    >>> chart.stable.tolist(), sorted(chart.methods)
    ([[True, False], [True, False]], ['closed form', 'delayed closed form'])
    >>> ring_stability_chart(flow, "tau", [0.1], "tau", [0.2])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: x and y must be two different quantities; got 'tau' twice
    """
    start = time.perf_counter()
    if not isinstance(ring, RingRoad):
        raise ParameterError(f"ring must be a RingRoad; got {type(ring).__name__}")
    known = (*CHART_QUANTITIES, *ring.hdv.values)
    for axis, name in (("x", x), ("y", y)):
        if name not in known:
            raise ParameterError(f"{axis} must be one of {list(known)}; got {name!r}")
    if x == y:
        raise ParameterError(f"x and y must be two different quantities; got {x!r} twice")
    if x in DEFINITIONS and y in DEFINITIONS:
        raise ParameterError(f"x and y cannot both define the equilibrium (one of {list(DEFINITIONS)}); "
                             f"got {x!r}, {y!r}")
    xs, ys = _values(x, x_values), _values(y, y_values)
    delays = as_delays(delays, none_is_zero=True)
    linearizer = VectorLinearizer(ring.hdv)
    abscissa = np.full((len(ys), len(xs)), np.nan)
    stable = np.zeros((len(ys), len(xs)), dtype=bool)
    methods: dict[str, None] = {}
    failures: list[tuple[float, float, str]] = []
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            try:
                spectrum = _spectrum(ring, delays, {x: xv, y: yv}, K, linearizer)
            except EquilibriumError as exc:
                failures.append((xv, yv, str(exc)))
                continue
            abscissa[j, i] = spectrum.spectral_abscissa
            stable[j, i] = spectrum.asymptotically_stable
            methods.setdefault(spectrum.method)
    return RingStabilityChart(x, xs, y, ys, abscissa, stable, tuple(methods), tuple(failures),
                              time.perf_counter() - start)
