"""Figures of the simulator: velocity fields (paper Fig. 3) and SD / MAD versus penetration (Fig. 4).

matplotlib is imported inside the functions; callers that save files should select a
non-interactive backend (the CLI and :func:`~symplatoon.simulation.reproduce_figures` use Agg).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError
from ..traffic.topology import TOPOLOGY_COLUMNS, Topology

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import matplotlib.figure
    import pandas

    from .results import SimulationResult

__all__ = ["plot_velocity_field", "velocity_limits", "figure3", "figure4", "VELOCITY_CMAP"]

_STYLE = {"CACC": ("k", "o"), "MPF": ("C0", "s"), "MSL": ("C3", "^")}
#: Fig. 4 line style by maximum platoon size (CACC, size 1, solid).
_LINESTYLE = {1: "-", 4: ":", 6: "--", 8: "-"}
#: Color map of every velocity field (Fig. 3 and ``simulate --out``'s ``velocity.png``).
VELOCITY_CMAP = "jet"
#: Half-width of the color scale when no velocity leaves the equilibrium, m/s.
_FLAT_HALF_WIDTH = 1.0


def velocity_limits(results: Iterable[SimulationResult]) -> tuple[float, float]:
    """Color limits shared by velocity fields: ``v* -/+`` the largest ``|v - v*|`` recorded.

    Symmetric about the equilibrium velocity, so ``v*`` always gets the middle color of
    :data:`VELOCITY_CMAP` and one run looks the same alone (``simulate --out``) as in Fig. 3.
    NaN samples (after a stop) are ignored; results without trajectories are skipped.

    Examples
    --------
    >>> from symplatoon.simulation import simulate, SimulationConfig
    >>> r = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=20, config=SimulationConfig(duration=30.0, record=True))
    >>> low, high = velocity_limits([r])
    >>> round(low, 6), round(high, 6)  # the head's 3 m/s dip around v* = 15 m/s
    (12.0, 18.0)
    """
    centers, spread = [], 0.0
    for result in results:
        if result.v is None:
            continue
        deviation = np.abs(np.asarray(result.v, dtype=float) - result.v_eq)
        finite = deviation[np.isfinite(deviation)]
        centers.append(float(result.v_eq))
        spread = max(spread, float(finite.max()) if finite.size else 0.0)
    if not centers:
        raise ParameterError("velocity_limits needs results with trajectories; simulate with "
                             "SimulationConfig(record=True)")
    spread = spread if spread > 0.0 else _FLAT_HALF_WIDTH
    return min(centers) - spread, max(centers) + spread


def plot_velocity_field(result: SimulationResult, index: int = 0, ax: matplotlib.axes.Axes | None = None,
                        title: str | None = None, vmin: float | None = None,
                        vmax: float | None = None) -> matplotlib.axes.Axes:
    """Heat map of velocity over time (x) and vehicle index (y, head at the bottom).

    Black triangles just right of the map mark the CAVs' positions in the string. The color
    scale is :data:`VELOCITY_CMAP` between ``vmin`` and ``vmax``, by default
    :func:`velocity_limits` of this result (the logic of Fig. 3). Without ``ax`` the figure
    is new and uses the constrained layout, so no label is clipped when it is saved.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon import Topology
    >>> from symplatoon.simulation import simulate, SimulationConfig
    >>> r = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=20, config=SimulationConfig(duration=30.0, record=True))
    >>> ax = plot_velocity_field(r)
    >>> ax.get_xlabel(), ax.get_title()
    ('time (s)', 'MSL (M = 6), 4 CAVs of 20')
    >>> ax.images[0].get_clim() == velocity_limits([r]), ax.figure.get_layout_engine() is not None
    (True, True)
    """
    import matplotlib.pyplot as plt

    if result.v is None or result.t is None:
        raise ParameterError("the result has no trajectories; simulate with SimulationConfig(record=True)")
    ax = plt.subplots(figsize=(6, 3.5), layout="constrained")[1] if ax is None else ax
    if vmin is None or vmax is None:
        low, high = velocity_limits([result])
        vmin, vmax = (low if vmin is None else vmin), (high if vmax is None else vmax)
    v = result.v[:, index, :]
    n = v.shape[1] - 1
    image = ax.imshow(v.T, origin="lower", aspect="auto", cmap=VELOCITY_CMAP, interpolation="nearest",
                      extent=(float(result.t[0]), float(result.t[-1]), -0.5, n + 0.5), vmin=vmin, vmax=vmax)
    ax.figure.colorbar(image, ax=ax, label="velocity (m/s)")
    cavs = np.flatnonzero(result.decompositions[index].cav) + 1
    t_end = float(result.t[-1])
    ax.plot(np.full(cavs.size, t_end + 0.012 * (t_end - float(result.t[0]))), cavs, "<", color="k", ms=3,
            clip_on=False, label="CAV")
    ax.set_xlim(float(result.t[0]), t_end)
    if cavs.size:
        ax.legend(loc="lower right", fontsize=7, markerscale=1.5, framealpha=0.8)
    ax.set(xlabel="time (s)", ylabel="vehicle index",
           title=title or f"{result.topology.label}, {cavs.size} CAVs of {n}")
    return ax


def figure3(results: Mapping[tuple[Topology, float], SimulationResult]) -> matplotlib.figure.Figure:
    """Paper Fig. 3: one velocity field per (topology, penetration), topologies as rows, rates as columns.

    ``results`` needs recorded trajectories (:func:`~symplatoon.simulation.reproduce.figure3_runs`
    gives them); all panels share one color scale, :func:`velocity_limits` of all the results,
    drawn once as a color bar beside the grid.
    Titles name the topology by its label (M for the platoon topologies only: CACC has no platoons).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from symplatoon.simulation import SimulationConfig
    >>> from symplatoon.simulation.reproduce import figure3_runs
    >>> from symplatoon.criterion.stability import TrafficSetup
    >>> runs = figure3_runs(rates=(0.2,), setup=TrafficSetup(), config=SimulationConfig(duration=20.0, record=True))
    >>> fig = figure3(runs)
    >>> [ax.get_title() for ax in fig.axes[:3]]
    ['CACC, 20% penetration rate', 'MPF (M = 6), 20% penetration rate', 'MSL (M = 6), 20% penetration rate']
    >>> len(fig.axes)  # the three panels and their one color bar
    4
    >>> fig.axes[0].images[0].get_clim() == velocity_limits(runs.values())
    True
    >>> plt.close(fig)
    """
    import matplotlib.pyplot as plt

    topologies = list(dict.fromkeys(key[0] for key in results))
    rates = sorted({key[1] for key in results})
    fig, axes = plt.subplots(len(topologies), len(rates), figsize=(6 * len(rates), 3.2 * len(topologies)),
                             squeeze=False, constrained_layout=True)
    low, high = velocity_limits(results.values())
    for (topology, p), result in results.items():
        ax = axes[topologies.index(topology), rates.index(p)]
        plot_velocity_field(result, ax=ax, vmin=low, vmax=high, title=f"{topology.label}, {p:.0%} penetration rate")
        ax.images[0].colorbar.remove()  # the panels share one scale: one bar for the grid
        if not ax.get_subplotspec().is_last_row():
            ax.set_xlabel("")  # the rows and columns share their axes' meaning: label the outer ones
        if not ax.get_subplotspec().is_first_col():
            ax.set_ylabel("")
    fig.colorbar(axes[0, 0].images[0], ax=axes, label="velocity (m/s)", shrink=0.6, aspect=30)
    return fig


#: Axis labels of Fig. 4. Eq. 31-32 sum over every time sample (they are not time averages), so
#: the numbers are velocities times the number of samples (MAD) or its square root (SD).
_FIGURE4_LABELS = {"sd": "SD (m/s × √samples, eq. 31)", "mad": "MAD (m/s × samples, eq. 32)"}


def figure4(summary: pandas.DataFrame) -> matplotlib.figure.Figure:
    """Paper Fig. 4 from :func:`~symplatoon.simulation.reproduce.figure4_summary`: mean with a 10-90 % band.

    Lines are the means over the placements of each point; the shaded band spans the 10 % to
    90 % quantiles over the same placements (the legend says how many). SD and MAD are eq.
    31-32 as printed: sums over all time samples, hence the units of the axis labels.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from symplatoon.simulation import SimulationConfig
    >>> from symplatoon.simulation.reproduce import figure4_runs, figure4_summary
    >>> from symplatoon.criterion.stability import TrafficSetup
    >>> from symplatoon import Topology
    >>> runs = figure4_runs(placements=2, rates=(0.2, 0.4), setup=TrafficSetup(), config=SimulationConfig(duration=30.0),
    ...                     topologies=(Topology.cacc(), Topology.mpf(4), Topology.msl(4)))
    >>> fig = figure4(figure4_summary(runs))
    >>> [ax.get_title() for ax in fig.axes]
    ['SD index comparison', 'MAD index comparison']
    >>> [line.get_label() for line in fig.axes[0].get_lines()]
    ['CACC', 'MPF (M = 4)', 'MSL (M = 4)']
    >>> [text.get_text() for text in fig.axes[0].get_legend().get_texts()][-1]
    'band: 10-90 % quantiles of 2 placements'
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['SD (m/s × √samples, eq. 31)', 'MAD (m/s × samples, eq. 32)']
    >>> plt.close(fig)
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    for ax, metric in zip(axes, ("sd", "mad")):
        label = _FIGURE4_LABELS[metric]
        for key, group in summary.groupby(list(TOPOLOGY_COLUMNS), sort=False):
            topology = Topology.from_dict(dict(zip(TOPOLOGY_COLUMNS, key)))
            color, marker = _STYLE.get(topology.name, ("C2", "x"))
            style: dict[str, Any] = {"color": color, "marker": marker, "label": topology.label,
                                     "linestyle": _LINESTYLE.get(topology.mps, "-.")}
            group = group.sort_values("penetration")
            ax.plot(group["penetration"], group[f"{metric}_mean"], **style)
            ax.fill_between(group["penetration"], group[f"{metric}_q10"], group[f"{metric}_q90"], color=color, alpha=0.08)
        ax.set(xlabel="CAV penetration rate", ylabel=label, title=f"{metric.upper()} index comparison")
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x:.0%}"))
    handles = axes[0].get_legend_handles_labels()[0]
    band = Patch(color="0.5", alpha=0.25, label=f"band: 10-90 % quantiles of {_placements(summary)}")
    axes[0].legend(handles=[*handles, band], fontsize=8, ncol=2)
    return fig


def _placements(summary: pandas.DataFrame) -> str:
    """``"20 placements"`` (or ``"18-20 placements"``) from the ``runs`` column of the summary."""
    if "runs" not in summary or summary["runs"].isna().all():
        return "the placements"
    low, high = int(summary["runs"].min()), int(summary["runs"].max())
    return f"{low} placements" if low == high else f"{low}-{high} placements"
