"""Figures of the simulator: velocity fields (paper Fig. 3) and SD / MAD versus penetration (Fig. 4).

matplotlib is imported inside the functions; callers that save files should select a
non-interactive backend (the CLI and :func:`~symplatoon.simulation.reproduce_figures` use Agg).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import matplotlib.figure
    import pandas

    from .engine import SimulationResult

__all__ = ["plot_velocity_field", "figure3", "figure4"]

_STYLE = {"CACC": ("k", "o"), "MPF": ("C0", "s"), "MSL": ("C3", "^")}


def plot_velocity_field(result: SimulationResult, index: int = 0, ax: matplotlib.axes.Axes | None = None,
                        title: str | None = None, vmin: float | None = None,
                        vmax: float | None = None) -> matplotlib.axes.Axes:
    """Heat map of velocity over time (x) and vehicle index (y, head at the bottom).

    Black triangles just right of the map mark the CAVs' positions in the string.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon.simulation import simulate, SimulationConfig
    >>> r = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=20, config=SimulationConfig(duration=30.0, record=True))
    >>> plot_velocity_field(r).get_xlabel()
    'time (s)'
    """
    import matplotlib.pyplot as plt

    if result.v is None or result.t is None:
        raise ParameterError("the result has no trajectories; simulate with SimulationConfig(record=True)")
    ax = plt.subplots(figsize=(6, 3.5))[1] if ax is None else ax
    v = result.v[:, index, :]
    n = v.shape[1] - 1
    image = ax.imshow(v.T, origin="lower", aspect="auto", cmap="jet", interpolation="nearest",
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
           title=title or f"{result.strategy.value}, M = {result.mps}, {cavs.size} CAVs of {n}")
    return ax


def figure3(results: Mapping[tuple[str, float], SimulationResult]) -> matplotlib.figure.Figure:
    """Paper Fig. 3: one velocity field per (strategy, penetration), strategies as rows, rates as columns.

    ``results`` needs recorded trajectories (:func:`~symplatoon.simulation.reproduce.figure3_runs`
    gives them); all panels share one colour scale.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from symplatoon.simulation import SimulationConfig
    >>> from symplatoon.simulation.reproduce import figure3_runs
    >>> from symplatoon.stability import TrafficSetup
    >>> runs = figure3_runs(rates=(0.2,), setup=TrafficSetup(), config=SimulationConfig(duration=20.0, record=True))
    >>> fig = figure3(runs)
    >>> [ax.get_title() for ax in fig.axes[:3]]  # each panel also has a colour bar
    ['CACC with 20% penetration rate (M = 6)', 'MPF with 20% penetration rate (M = 6)',
     'MSL with 20% penetration rate (M = 6)']
    >>> plt.close(fig)
    """
    import matplotlib.pyplot as plt

    strategies = list(dict.fromkeys(key[0] for key in results))
    rates = sorted({key[1] for key in results})
    fig, axes = plt.subplots(len(strategies), len(rates), figsize=(6 * len(rates), 3.2 * len(strategies)),
                             squeeze=False, constrained_layout=True)
    values = [r.v for r in results.values() if r.v is not None]
    low = min(float(np.nanmin(v)) for v in values)
    high = max(float(np.nanmax(v)) for v in values)
    for (strategy, p), result in results.items():
        ax = axes[strategies.index(strategy), rates.index(p)]
        plot_velocity_field(result, ax=ax, vmin=low, vmax=high,
                            title=f"{strategy} with {p:.0%} penetration rate (M = {result.mps})")
    return fig


def figure4(summary: pandas.DataFrame) -> matplotlib.figure.Figure:
    """Paper Fig. 4 from :func:`~symplatoon.simulation.reproduce.figure4_summary`: mean with a 10-90 % band.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from symplatoon.simulation import SimulationConfig
    >>> from symplatoon.simulation.reproduce import figure4_runs, figure4_summary
    >>> from symplatoon.stability import TrafficSetup
    >>> runs = figure4_runs(placements=2, rates=(0.2, 0.4), mps=(4,), setup=TrafficSetup(),
    ...                     config=SimulationConfig(duration=30.0))
    >>> fig = figure4(figure4_summary(runs))
    >>> [ax.get_title() for ax in fig.axes]
    ['SD index comparison', 'MAD index comparison']
    >>> [line.get_label() for line in fig.axes[0].get_lines()]
    ['CACC', 'MPF, M = 4', 'MSL, M = 4']
    >>> plt.close(fig)
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
    for ax, metric, label in zip(axes, ("sd", "mad"), ("SD (m/s)", "MAD (m/s)")):
        for (strategy, mps), group in summary.groupby(["strategy", "mps"], sort=False, dropna=False):
            color, marker = _STYLE.get(str(strategy), ("C2", "x"))
            name = str(strategy) if strategy == "CACC" else f"{strategy}, M = {int(mps)}"
            style: dict[str, Any] = {"color": color, "marker": marker, "label": name}
            if strategy != "CACC":
                style["linestyle"] = {4: ":", 6: "--", 8: "-"}.get(int(mps), "-.")
            group = group.sort_values("penetration")
            ax.plot(group["penetration"], group[f"{metric}_mean"], **style)
            ax.fill_between(group["penetration"], group[f"{metric}_q10"], group[f"{metric}_q90"], color=color, alpha=0.08)
        ax.set(xlabel="CAV penetration rate", ylabel=label, title=f"{metric.upper()} index comparison")
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x:.0%}"))
    axes[0].legend(fontsize=8, ncol=2)
    return fig
