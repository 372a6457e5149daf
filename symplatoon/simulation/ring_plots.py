"""The space-time picture of a ring run: every vehicle's position on the circle over time, colored by velocity.

A stop-and-go wave shows as the band where the lines bunch up and turn blue (slow), travelling
backwards against the traffic; the CAVs' lines are drawn thin and black over the colors, the
controller's activation time dashed. matplotlib is imported inside the function; callers that
save files select a non-interactive backend (the CLI uses Agg).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ParameterError
from .plots import VELOCITY_CMAP

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes

    from .ring_results import RingSimulationResult

__all__ = ["plot_ring_spacetime"]

#: At most this many line segments are drawn (longer records are thinned in time).
MAX_SEGMENTS = 400_000


def plot_ring_spacetime(result: RingSimulationResult, index: int = 0, ax: matplotlib.axes.Axes | None = None,
                        title: str | None = None, vmin: float | None = None,
                        vmax: float | None = None) -> matplotlib.axes.Axes:
    """Position on the ring (y, ``[0, L)``) against time (x) of every vehicle, colored by its velocity.

    A line is broken where its vehicle passes ``L`` (and wraps to 0). The color scale is
    :data:`~symplatoon.simulation.plots.VELOCITY_CMAP` between ``vmin`` and ``vmax``, by default the
    smallest and largest velocity recorded (``v* -/+ 1`` m/s when none leaves v*). Without ``ax``
    the figure is new, with the constrained layout.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon.models import idm
    >>> from symplatoon.ring.plant import RingRoad
    >>> from symplatoon.simulation import SimulationConfig
    >>> from symplatoon.simulation.ring import simulate_ring
    >>> from symplatoon.simulation.ring_controllers import FollowerStopper
    >>> road = RingRoad(22, (0,), hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    >>> r = simulate_ring(road, FollowerStopper(desired_velocity=3.0, t_on=60.0), initial_perturbation=2.0,
    ...                   config=SimulationConfig(duration=120.0, record=True))
    >>> ax = plot_ring_spacetime(r)
    >>> ax.get_xlabel(), tuple(map(float, ax.get_ylim())), ax.get_title()
    ('time (s)', (0.0, 230.0), '22 vehicles on 230 m, 1 CAV (follower-stopper from t = 60 s)')
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if result.x is None or result.v is None or result.t is None:
        raise ParameterError("the result has no trajectories; simulate with SimulationConfig(record=True)")
    length = float(result.road.equilibrium.length)
    t, x, v = result.t, result.x[:, index, :], result.v[:, index, :]
    n = x.shape[1]
    stride = max(1, int(np.ceil(n * t.size / MAX_SEGMENTS)))
    t, x, v = t[::stride], x[::stride], v[::stride]
    finite = v[np.isfinite(v)]
    if vmin is None or vmax is None:
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (np.nan, np.nan)
        if not finite.size or high - low <= 0.0:
            low, high = result.road.equilibrium.v_eq - 1.0, result.road.equilibrium.v_eq + 1.0
        vmin, vmax = (low if vmin is None else vmin), (high if vmax is None else vmax)
    ax = plt.subplots(figsize=(7, 3.8), layout="constrained")[1] if ax is None else ax
    starts = np.stack([t[:-1, None].repeat(n, 1), x[:-1]], axis=-1)
    ends = np.stack([t[1:, None].repeat(n, 1), x[1:]], axis=-1)
    keep = (np.abs(x[1:] - x[:-1]) < 0.5 * length) & np.isfinite(x[1:]) & np.isfinite(x[:-1])
    segments = np.stack([starts, ends], axis=-2)[keep]
    lines = LineCollection(segments, cmap=VELOCITY_CMAP, linewidths=1.0)
    lines.set_array(0.5 * (v[:-1] + v[1:])[keep])
    lines.set_clim(vmin, vmax)
    ax.add_collection(lines)
    ax.figure.colorbar(lines, ax=ax, label="velocity (m/s)")
    cavs = list(result.road.cav_positions)
    for i in cavs:
        track = x[:, i].copy()
        track[1:][np.abs(np.diff(track)) >= 0.5 * length] = np.nan  # break the line at the wrap
        ax.plot(t, track, color="k", linewidth=0.6)
    controller = result.controller
    if controller is not None and controller.t_on > 0.0:
        ax.axvline(controller.t_on, color="k", linestyle="--", linewidth=0.8)
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_ylim(0.0, length)
    cav_text = "" if not cavs else f", {len(cavs)} CAV{'s' if len(cavs) > 1 else ''}"
    if cavs and controller is not None:
        cav_text += f" ({controller.name}" + (f" from t = {controller.t_on:g} s)" if controller.t_on > 0 else ")")
    ax.set(xlabel="time (s)", ylabel="position on the ring (m)",
           title=title or f"{n} vehicles on {length:g} m{cav_text}")
    return ax
