"""Where should the CAV sit in its platoon? Critical rates of every look-ahead / look-behind split.

For a maximum platoon size ``M`` the CAV may monitor ``a`` HDVs ahead and ``b = M - 1 - a``
behind, under either law (``"replace"``: ``dv/dt = u``; ``"add"``: ``dv/dt = HDV law + u``).
:func:`split_study` computes the strict and the 10 %-grid critical penetration rates of all
``2M`` topologies, sharing one set of sub-system spectra (every platoon shape is designed and
evaluated once). The endpoints are the paper's MPF (``a = M - 1``, replace) and MSL
(``a = 0``, add).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._progress import progress_bar
from .._validation import max_platoon_size
from ..setup import TrafficSetup
from ..linear.frequency import FrequencyGrid
from .spectra import PAPER_GRID, SubsystemSpectra, describe_unstable
from .stability import CriticalPenetration, StringStabilityAnalysis
from ..traffic.topology import CAV_LAWS, Topology

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.figure
    import pandas

__all__ = ["SplitStudy", "split_study", "plot_splits"]


@dataclass(frozen=True)
class SplitStudy:
    """Critical penetration rates of every split ``a + b = M - 1`` under both CAV laws.

    Attributes
    ----------
    mps : int
    rows : tuple of CriticalPenetration
        ``2M`` rows: the ``"replace"`` law first, then ``"add"``; within a law from
        all-ahead (``a = M - 1``) to all-behind (``a = 0``).

    Examples
    --------
    >>> study = split_study(3)
    >>> [(r.topology.ahead, r.topology.cav_law, round(r.critical, 4)) for r in study.rows]
    [(2, 'replace', 0.3573), (1, 'replace', 0.1877), (0, 'replace', 0.1352), (2, 'add', 0.5348), (1, 'add', 0.3777), (0, 'add', 0.2799)]
    >>> study.best.topology.label, study.to_dict()[2]["best"], study.reason
    ('LCC (0 ahead, 2 behind, replace)', True, '')

    With a reaction time of 0.8 s the OVM HDV itself is not internally stable, so only the flow
    of CAVs alone (p = 1) is string stable, whatever the split: no split is best, and the
    reason says why:

    >>> from symplatoon.traffic.delays import Delays
    >>> delayed = split_study(2, TrafficSetup(delays=Delays(hdv=0.8)))
    >>> [row.critical for row in delayed.rows], delayed.best
    ([1.0, 1.0, 1.0, 1.0], None)
    >>> delayed.reason
    'no split is string stable below p = 1 (p = 1 is the flow of CAVs alone, whatever the split): in every split the independent HDV is not internally stable (spectral abscissa +0.0728)'
    """

    mps: int
    rows: tuple[CriticalPenetration, ...]

    @property
    def best(self) -> CriticalPenetration | None:
        """The split with the lowest strict critical rate (ties: the first), None when no split is string stable
        below p = 1 (see :attr:`reason`)."""
        stable = [row for row in self.rows if row.critical is not None and row.critical < 1.0]
        return min(stable, key=lambda row: row.critical) if stable else None  # type: ignore[arg-type, return-value]

    @property
    def reason(self) -> str:
        """Why no split is best (empty when one is): the sub-systems not internally stable in every split."""
        if self.best is not None:
            return ""
        common = set.intersection(*(set(row.unstable_subsystems) for row in self.rows))
        unstable = describe_unstable({key: self.rows[0].unstable_subsystems[key]
                                      for key in self.rows[0].unstable_subsystems if key in common})
        if all(row.critical is None for row in self.rows):
            head = "no split is string stable at any p in [0, 1]"
        else:
            head = "no split is string stable below p = 1 (p = 1 is the flow of CAVs alone, whatever the split)"
        return f"{head}: in every split {unstable}" if unstable else f"{head}; see the reason of each split"

    def to_dict(self) -> list[dict[str, Any]]:
        """One JSON object per split: the topology keys, both critical rates and ``best`` (every split whose strict
        rate ties with :attr:`best`'s is marked; none when no split is best)."""
        best = self.best
        return [{**row.topology.to_dict(), "critical_penetration": row.critical,
                 "grid_critical_penetration": row.grid_critical,
                 "best": best is not None and row.critical == best.critical, "reason": row.reason}
                for row in self.rows]

    def to_frame(self) -> pandas.DataFrame:
        """:meth:`to_dict` as a table."""
        import pandas

        return pandas.DataFrame(self.to_dict())


def split_study(mps: int, setup: TrafficSetup | None = None, *, frequency_grid: FrequencyGrid | None = None,
                grid: Sequence[float] = PAPER_GRID, resolution: float = 1e-4, progress: bool = False) -> SplitStudy:
    """Critical rates of the ``2M`` topologies with ``a + b = M - 1`` (see :class:`SplitStudy`).

    Parameters
    ----------
    mps : int
        The maximum platoon size M.
    setup : TrafficSetup, optional
        Models, delays, drivers (default: the paper's).
    frequency_grid : FrequencyGrid, optional
        The criterion's grid and tolerance (its defaults when omitted).
    grid : sequence of float
        The coarse grid of the grid critical rate (default: the paper's 10 %).
    resolution : float
        Bisection resolution of the strict critical rate.
    progress : bool
        Draw a bar of the splits on stderr (rate and time left): a critical-rate search each,
        most of the time (at M = 8, 30 s of 33 s). The sub-systems are designed before it
        starts, so a design that fails (gains made for another setup) fails before any bar.

    Examples
    --------
    >>> rows = split_study(4).rows
    >>> rows[0].topology.name, round(rows[0].critical, 4), rows[-1].topology.name, round(rows[-1].critical, 4)
    ('MPF', 0.3427, 'MSL', 0.2254)
    """
    mps = max_platoon_size(mps)
    topologies = [split for law in CAV_LAWS for split in Topology(mps - 1, 0, law).splits()]  # type: ignore[arg-type]
    keys = [key for topology in topologies for key in topology.subsystems()]
    spectra = SubsystemSpectra(TrafficSetup() if setup is None else setup, keys, frequency_grid)
    rows = []
    with progress_bar(len(topologies), f"splits of M = {mps}", enabled=progress, unit="split") as tick:
        for topology in topologies:  # most of the time: a critical-rate search per split
            rows.append(StringStabilityAnalysis(topology, spectra=spectra).critical_penetration(grid=grid,
                                                                                              resolution=resolution))
            tick(1)
    return SplitStudy(mps, tuple(rows))


def plot_splits(studies: Sequence[SplitStudy]) -> matplotlib.figure.Figure:
    """Strict critical rate against the number of HDVs ahead of the CAV, one curve per M, one axis per law.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> fig = plot_splits([split_study(2), split_study(3)])
    >>> [ax.get_title() for ax in fig.axes]
    ['CAV law "replace" (dv/dt = u)', 'CAV law "add" (dv/dt = HDV law + u)']
    """
    import matplotlib.pyplot as plt

    titles = {"replace": 'CAV law "replace" (dv/dt = u)', "add": 'CAV law "add" (dv/dt = HDV law + u)'}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True, layout="constrained")
    colors = plt.get_cmap("viridis")(range(0, 256, max(1, 256 // max(1, len(studies)))))
    for color, study in zip(colors, studies):
        for ax, law in zip(axes, CAV_LAWS):
            rows = [row for row in study.rows if row.topology.cav_law == law]
            ahead = [row.topology.ahead for row in rows]
            rate = [float("nan") if row.critical is None else row.critical for row in rows]
            ax.plot(ahead, rate, "o-", color=color, lw=1.2, ms=3, label=f"M = {study.mps}")
    for ax, law in zip(axes, CAV_LAWS):
        ax.set(title=titles[law], xlabel="HDVs monitored ahead of the CAV, a (b = M - 1 - a behind)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("critical penetration rate (strict)")
    axes[1].legend(fontsize=7, ncol=2)
    fig.suptitle("Where the CAV looks: a = M - 1 is MPF (replace), a = 0 is MSL (add)", fontsize=10)
    return fig
