"""Stability charts with delays: the critical penetration rate against a delay.

:func:`critical_rate_chart` computes, for every topology and every delay on a grid, the strict
critical penetration rate (:meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration`:
101-rate scan, bisection to ``resolution``) with the delay chosen by ``which`` (``"hdv"``: the
human reaction time tau; ``"cav"``: the V2V delay sigma) set to each grid value, the other delays
staying those of the setup. The design is computed once, on the delay-free model
(:meth:`~symplatoon.setup.TrafficSetup.precomputed`), and only evaluated with the delays. At each
delay the sub-system spectra are computed once for all topologies, and one analysis per
topology family serves every maximum platoon size of that family (a one-sided topology covers
the smaller ones: ``MSL(8)``'s analysis answers ``M = 4`` and ``M = 6`` too).

Where no ``p <= 1`` is string stable the rate is None, with the criterion's reason kept. Where
a delay makes the independent HDV itself lose internal stability (the OVM HDV at v* = 15 m/s
near tau = 0.8 s), only flows without independent HDVs can be stable: the rate is then that of
the flow with every vehicle a CAV, 1.0, and the reason names the HDV.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import real
from ..errors import ParameterError
from ..setup import TrafficSetup
from ..linear.frequency import FrequencyGrid
from .spectra import SubsystemSpectra, subsystem_model
from .stability import CriticalPenetration, StringStabilityAnalysis
from ..traffic.topology import Topology

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import pandas

__all__ = ["CriticalRateChart", "critical_rate_chart"]

WHICH = ("hdv", "cav")


@dataclass(frozen=True)
class CriticalRateChart:
    """Strict critical penetration rate of every (topology, delay) pair.

    Attributes
    ----------
    topologies : tuple of Topology
        In the order given (duplicates dropped).
    taus : tuple of float
        The delay grid, s, increasing.
    which : {"hdv", "cav"}
        The delay that varies (tau or sigma).
    results : tuple of tuple of CriticalPenetration
        ``results[i][j]`` is topology ``i`` at delay ``taus[j]`` (its ``critical`` is None when
        no ``p <= 1`` is stable; its ``reason`` says why, or what was noticed).
    hdv_abscissa : tuple of float
        Rightmost root (spectral abscissa) of the independent HDV at each delay: positive where
        the HDV is not internally stable, and no flow with independent HDVs can be.
    seconds : float
        Wall time of the computation (not compared).

    Examples
    --------
    >>> chart = critical_rate_chart([Topology.mpf(4), Topology.msl(4)], [0.0, 0.4])
    >>> [[round(r, 4) for r in row] for row in chart.rates]
    [[0.3427, 0.3427], [0.2254, 0.3266]]
    >>> chart.rate(Topology.msl(4), 0.4) == chart.results[1][1].critical
    True
    >>> chart.advantage_lost_at(4) is None  # MSL(4) still below MPF(4) at 0.4 s
    True
    >>> list(chart.to_frame().columns[:4])
    ['topology', 'mps', 'label', 'tau']
    """

    topologies: tuple[Topology, ...]
    taus: tuple[float, ...]
    which: str
    results: tuple[tuple[CriticalPenetration, ...], ...] = field(repr=False)
    hdv_abscissa: tuple[float, ...] = field(repr=False)
    seconds: float = field(default=0.0, compare=False)

    @property
    def rates(self) -> tuple[tuple[float | None, ...], ...]:
        """``rates[i][j]``: the strict critical rate of topology ``i`` at ``taus[j]`` (None: none stable)."""
        return tuple(tuple(r.critical for r in row) for row in self.results)

    def _row(self, topology: Topology) -> int:
        if topology not in self.topologies:
            raise ParameterError(f"topology {topology!r} is not in this chart; it has "
                                 f"{[t.label for t in self.topologies]}")
        return self.topologies.index(topology)

    def result(self, topology: Topology, tau: float) -> CriticalPenetration:
        """The full :class:`~symplatoon.criterion.stability.CriticalPenetration` at one grid point.

        Examples
        --------
        >>> chart = critical_rate_chart([Topology.cacc()], [0.0])
        >>> chart.result(Topology.cacc(), 0.0).grid_critical
        0.5
        """
        tau = real("tau", tau, low=0.0)
        if tau not in self.taus:
            raise ParameterError(f"tau = {tau:g} s is not on the chart's grid {list(self.taus)}")
        return self.results[self._row(topology)][self.taus.index(tau)]

    def rate(self, topology: Topology, tau: float) -> float | None:
        """The strict critical rate at one grid point (None: no ``p <= 1`` is stable).

        Examples
        --------
        >>> round(critical_rate_chart([Topology.cacc()], [0.0]).rate(Topology.cacc(), 0.0), 4)
        0.4742
        """
        return self.result(topology, tau).critical

    def advantage_lost_at(self, mps: int, *, behind: Topology | None = None,
                          ahead: Topology | None = None) -> float | None:
        """Smallest delay on the grid where MSL(M)'s critical rate is no longer below MPF(M)'s.

        "No longer below" means ``rate(behind) >= rate(ahead)``; a rate that is None (nothing
        stable) counts as above every number, so two None rates tie. None when MSL stays below
        MPF on the whole grid. The comparison pair can be changed with ``behind`` and ``ahead``.
        Where the independent HDV is not internally stable both flows need p = 1 and tie: see
        :attr:`hdv_abscissa`.

        Raises
        ------
        ParameterError
            When a topology of the pair is not in the chart.

        Examples
        --------
        >>> chart = critical_rate_chart([Topology.mpf(6), Topology.msl(6)], [0.0, 0.2, 0.4])
        >>> chart.advantage_lost_at(6)
        0.4
        """
        behind = Topology.msl(mps) if behind is None else behind
        ahead = Topology.mpf(mps) if ahead is None else ahead
        low, high = self.results[self._row(behind)], self.results[self._row(ahead)]
        for tau, b, a in zip(self.taus, low, high):
            rb = np.inf if b.critical is None else b.critical
            ra = np.inf if a.critical is None else a.critical
            if rb >= ra:
                return tau
        return None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``which``, ``taus``, ``hdv_abscissa``, ``seconds`` and one row per (topology, delay)."""
        rows = [{**topology.to_dict(), "label": topology.label, "tau": tau, "critical_penetration": r.critical,
                 "grid_critical_penetration": r.grid_critical, "reason": r.reason,
                 "unstable_subsystems": {str(k): a for k, a in r.unstable_subsystems.items()}}
                for topology, row in zip(self.topologies, self.results) for tau, r in zip(self.taus, row)]
        return {"which": self.which, "taus": list(self.taus), "hdv_abscissa": list(self.hdv_abscissa),
                "seconds": self.seconds, "rows": rows}

    def to_frame(self) -> pandas.DataFrame:
        """One row per (topology, delay): ``topology``, ``mps``, ``label``, ``tau``, the rates and the reason.

        Examples
        --------
        >>> frame = critical_rate_chart([Topology.cacc()], [0.0, 0.3]).to_frame()
        >>> frame["tau"].tolist(), frame["label"].unique().tolist()
        ([0.0, 0.3], ['CACC'])
        """
        import pandas

        columns = ["topology", "mps", "label", "tau", "critical_penetration", "grid_critical_penetration",
                   "reason", "ahead", "behind", "cav_law"]
        rows = self.to_dict()["rows"]
        return pandas.DataFrame([{c: row[c] for c in columns} for row in rows], columns=columns)

    def plot(self, ax: matplotlib.axes.Axes | None = None) -> matplotlib.axes.Axes:
        """Critical rate against the delay, one line per topology (color: family, line style: M).

        Delays where the independent HDV is not internally stable are shaded.

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> ax = critical_rate_chart([Topology.mpf(4), Topology.cacc()], [0.0, 0.5]).plot()
        >>> [line.get_label() for line in ax.get_lines()]
        ['MPF (M = 4)', 'CACC']
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
        colors = {"MPF": "tab:blue", "MSL": "tab:red", "CACC": "black", "LCC": "tab:green"}
        sizes = sorted({t.mps for t in self.topologies if t.mps > 1})
        styles = ["-", "--", ":", "-."]
        taus = np.asarray(self.taus)
        for topology, row in zip(self.topologies, self.results):
            rate = [np.nan if r.critical is None else r.critical for r in row]
            style = "-." if topology.mps == 1 else styles[sizes.index(topology.mps) % len(styles)]
            ax.plot(taus, rate, style, color=colors.get(topology.name, None), marker="o", ms=2.5, lw=1.3,
                    label=topology.label)
        unstable = np.asarray(self.hdv_abscissa) >= 0.0
        if unstable.any():
            start = taus[int(np.argmax(unstable))]
            ax.axvspan(start, taus[-1], color="0.85", zorder=0,
                       label="HDV not internally stable")
        what = "human reaction time tau" if self.which == "hdv" else "communication delay sigma"
        ax.set(xlabel=f"{what}, s", ylabel="critical penetration rate (strict)", ylim=(0.0, 1.02))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        return ax


def critical_rate_chart(topologies: Sequence[Topology], taus: Sequence[float], setup: TrafficSetup | None = None,
                        which: str = "hdv", *, frequency_grid: FrequencyGrid | None = None,
                        resolution: float = 1e-4, scan: int = 101) -> CriticalRateChart:
    """Strict critical penetration rate of every topology at every delay of ``taus`` (module docs).

    Parameters
    ----------
    topologies : sequence of Topology
    taus : sequence of float
        Delays, s (>= 0, finite; sorted and deduplicated).
    setup : TrafficSetup, optional
        The paper's setup by default; its other delays are kept.
    which : {"hdv", "cav"}
        The delay to vary.
    frequency_grid : FrequencyGrid, optional
        The criterion's grid and tolerance (its defaults when omitted).
    resolution : float
        Bisection resolution of the critical rate.
    scan : int
        Rates scanned before the bisection (the default is that of
        :meth:`~symplatoon.criterion.stability.StringStabilityAnalysis.critical_penetration`; fewer is
        faster, and gives the same rate where the verdict switches once per scan step).

    Raises
    ------
    ParameterError
        Empty or invalid ``topologies`` or ``taus`` (negative, NaN, not a number), unknown ``which``.

    Examples
    --------
    >>> from symplatoon.criterion.stability import critical_penetration
    >>> chart = critical_rate_chart([Topology.msl(4)], [0.0])
    >>> chart.rate(Topology.msl(4), 0.0) == critical_penetration(Topology.msl(4)).critical
    True
    >>> critical_rate_chart([Topology.msl(4)], [-0.1])
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: tau must be >= 0; got -0.1
    """
    start = time.perf_counter()
    if which not in WHICH:
        raise ParameterError(f"which must be one of {list(WHICH)}; got {which!r}")
    if isinstance(topologies, Topology) or not isinstance(topologies, Sequence) or not topologies:
        raise ParameterError(f"topologies must be a non-empty sequence of Topology objects; got {topologies!r}")
    for topology in topologies:
        if not isinstance(topology, Topology):
            raise ParameterError(f"topologies must hold Topology objects; got {topology!r}")
    topologies = tuple(dict.fromkeys(topologies))
    if isinstance(taus, (str, bytes)) or not isinstance(taus, Sequence) and not isinstance(taus, np.ndarray):
        raise ParameterError(f"taus must be a sequence of delays in s; got {taus!r}")
    grid = tuple(sorted({real("tau", tau, low=0.0) for tau in taus}))
    if not grid:
        raise ParameterError("taus must hold at least one delay")
    resolution = real("resolution", resolution, low=0.0, low_open=True, high=0.5)
    setup = TrafficSetup() if setup is None else setup
    if not isinstance(setup, TrafficSetup):
        raise ParameterError(f"setup must be a TrafficSetup; got {type(setup).__name__}")

    # One representative per family: the largest topology that resizes to the others.
    families: list[Topology] = []
    owner: dict[Topology, Topology] = {}
    for topology in sorted(topologies, key=lambda t: -t.mps):
        for family in families:
            if _covers(family, topology):
                owner[topology] = family
                break
        else:
            families.append(topology)
            owner[topology] = topology
    with_platoons = [family for family in families if family.platoons]
    if with_platoons:
        setup = setup.precomputed(with_platoons)  # the design, delay-free, once
    keys = list(dict.fromkeys(key for family in families for key in family.subsystems()))

    columns: list[list[CriticalPenetration]] = []
    abscissa: list[float] = []
    for tau in grid:
        delayed = dataclasses.replace(setup, delays=dataclasses.replace(setup.delays, **{which: tau}))
        spectra = SubsystemSpectra(delayed, keys, frequency_grid)
        analyses = {family: StringStabilityAnalysis(family, spectra=spectra) for family in families}
        columns.append([analyses[owner[t]].critical_penetration(None if owner[t] == t else t.mps,
                                                                resolution=resolution, scan=scan)
                        for t in topologies])
        abscissa.append(float(subsystem_model(delayed, "hdv").spectral_abscissa))
    results = tuple(tuple(column[i] for column in columns) for i in range(len(topologies)))
    return CriticalRateChart(topologies, grid, which, results, tuple(abscissa), time.perf_counter() - start)


def _covers(family: Topology, topology: Topology) -> bool:
    """Whether ``family``'s analysis answers ``topology`` (same kind, not smaller)."""
    if family.mps < topology.mps or topology.mps == 1 or family.mps == 1:
        return family == topology
    try:
        return family.resized(topology.mps) == topology
    except ParameterError:
        return False
