"""Figures of the criterion-optimal design (:func:`plot_aggregate`); matplotlib is imported when a figure is
drawn.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..design.lqr import LQRDesign
from .search import OptimizedGains

__all__ = ["plot_aggregate"]


def plot_aggregate(result: OptimizedGains) -> Any:
    """Aggregate magnitude of the optimized gains against LQR at both critical rates (a matplotlib figure).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon.optimal.options import OptimizationOptions
    >>> from symplatoon.optimal.search import optimize_gains
    >>> from symplatoon.traffic.topology import Topology
    >>> from symplatoon.linear.frequency import FrequencyGrid
    >>> grid = FrequencyGrid(omega_min=1e-3, omega_max=10.0, n_omega=16)
    >>> result = optimize_gains(Topology.msl(2), options=OptimizationOptions(frequency_grid=grid, max_solves=1))
    >>> figure = plot_aggregate(result)
    >>> [line.get_label() for line in figure.axes[0].get_lines()][:2]
    ['optimized gains', 'LQR']
    """
    import matplotlib.pyplot as plt

    from ..criterion.stability import StringStabilityAnalysis

    designs = {"optimized gains": result.design(), "LQR": LQRDesign()}
    rates = [p for p in (result.critical_penetration, result.lqr_critical_penetration) if p is not None]
    figure, axes = plt.subplots(1, len(rates), figsize=(5.5 * len(rates), 3.8), squeeze=False)
    for ax, p in zip(axes[0], rates):
        for label, design in designs.items():
            analysis = StringStabilityAnalysis(result.topology, dataclasses.replace(result.setup, design=design))
            at = analysis.at(p)
            ax.semilogx(at.omega, at.magnitude_db, label=label)
        ax.axhline(0.0, color="gray", lw=0.8)
        ax.set_title(f"{result.topology.label}, p = {p:.4f}")
        ax.set_xlabel("frequency, rad/s")
        ax.set_ylabel("aggregate magnitude, dB")
        ax.grid(alpha=0.3)
        ax.legend()
    figure.tight_layout()
    return figure
