"""Figures of the linear analysis (Fig. 2). matplotlib is imported inside the functions only."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validation import PENETRATIONS
from ..errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import matplotlib.figure

    from .stability import StringStabilityAnalysis, StringStabilityResult

__all__ = ["figure_format", "plot_magnitude", "shade_stability_regions", "fig2_panel"]

#: Fig. 2's bands: a pale blue-gray for the string-stable region (``|G| <= 1``, the paper's dark
#: gray, lightened so that dark curves stay readable on it) and a near-white for the unstable one.
STABLE_COLOR = "#c9d6e3"
UNSTABLE_COLOR = "#f4f4f4"
#: Fig. 2's curve colors, one per rate: matplotlib's ``plasma`` from dark purple to orange (its
#: yellow end is left out: it would vanish on the pale bands).
CURVE_CMAP = "plasma"
CURVE_RANGE = (0.0, 0.82)


def figure_format(path: str | os.PathLike[str], option: str = "path") -> str:
    """The matplotlib format a figure file's extension names (lower case), or :class:`ParameterError`.

    Check a figure's name before the work that draws it: matplotlib writes the format the
    extension names (``.png``, ``.pdf``, ``.svg``, ...), and refuses others only when it saves.
    A name without an extension or with one matplotlib does not write is refused here, naming
    ``option``, the extensions it writes and the one given; so is ``.pgf`` without the TeX
    system it needs.

    Examples
    --------
    >>> figure_format("splits.PDF", "--figure")
    'pdf'
    >>> figure_format("splits.txt", "--figure")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    symplatoon.errors.ParameterError: --figure splits.txt: expected a figure extension matplotlib writes (.png, .pdf, .svg, ...); got '.txt'
    """
    import shutil

    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    suffix = Path(os.fspath(path)).suffix
    first = ("png", "pdf", "svg")
    known = sorted(FigureCanvasAgg.get_supported_filetypes(), key=lambda f: (first.index(f) if f in first else 3, f))
    extensions = ", ".join(f".{f}" for f in known)
    if suffix.lower()[1:] not in known:
        given = f"{suffix!r}" if suffix else "no extension"
        raise ParameterError(f"{option} {os.fspath(path)}: expected a figure extension matplotlib writes "
                             f"({extensions}); got {given}")
    if suffix.lower() == ".pgf" and shutil.which(matplotlib.rcParams["pgf.texsystem"]) is None:
        raise ParameterError(f"{option} {os.fspath(path)}: .pgf needs {matplotlib.rcParams['pgf.texsystem']}, "
                             "which is not installed; expected another extension (.png, .pdf, .svg, ...)")
    return suffix.lower()[1:]


def shade_stability_regions(ax: matplotlib.axes.Axes, low: float, high: float) -> None:
    """Shade ``y <= 0 dB`` as stable (``STABLE_COLOR``, a pale blue-gray) and ``y > 0 dB`` as unstable, as in Fig. 2.

    Also sets the y limits to ``(low, high)``.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> fig, ax = plt.subplots()
    >>> shade_stability_regions(ax, -40.0, 150.0)
    >>> [float(y) for y in ax.get_ylim()], len(ax.patches)
    ([-40.0, 150.0], 2)
    >>> plt.close(fig)
    """
    ax.axhspan(low, 0.0, color=STABLE_COLOR, lw=0, zorder=0)
    ax.axhspan(0.0, high, color=UNSTABLE_COLOR, lw=0, zorder=0)
    ax.set_ylim(low, high)


def plot_magnitude(result: StringStabilityResult, ax: matplotlib.axes.Axes | None = None,
                   label: str | None = None, shade: bool = True, **line_kwargs: Any) -> matplotlib.axes.Axes:
    """Aggregate magnitude (dB) of one flow against frequency on a log axis.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon import Topology, string_stability
    >>> ax = plot_magnitude(string_stability(Topology.msl(4), 0.3))
    >>> ax.get_xscale()
    'log'
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    mask = result.omega > 0
    ax.semilogx(result.omega[mask], result.magnitude_db[mask],
                label=label or f"{result.topology.label}, p = {result.p:.0%}", **line_kwargs)
    if shade:
        top = max(10.0, float(np.nanmax(result.magnitude_db)) * 1.1)
        shade_stability_regions(ax, -max(10.0, 0.5 * top), top)
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("magnitude (dB)")
    return ax


def fig2_panel(analyses: Sequence[StringStabilityAnalysis], mps: int | None = None,
               rates: Sequence[float] = PENETRATIONS,
               omega_range: tuple[float, float] = (1e-3, 10.0),
               db_range: tuple[float, float] = (-40.0, 150.0)) -> matplotlib.figure.Figure:
    """One Fig. 2 panel: aggregate Bode magnitudes for each topology at each rate, one axis per analysis.

    Parameters
    ----------
    analyses : sequence of StringStabilityAnalysis
        Typically CACC, MPF and MSL, each covering ``mps``.
    mps : int, optional
        Maximum platoon size of the panel (each analysis's own when None).
    rates : sequence of float
        Penetration rates, one curve each (color-coded).
    omega_range, db_range : (float, float)
        Axis limits.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from symplatoon import StringStabilityAnalysis, Topology
    >>> fig = fig2_panel([StringStabilityAnalysis(Topology.cacc()), StringStabilityAnalysis(Topology.msl(6))], 4,
    ...                  rates=(0.2, 0.3))
    >>> [ax.get_title() for ax in fig.axes]
    ['CACC', 'MSL (M = 4)']
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(analyses), figsize=(4.2 * len(analyses), 3.6), sharey=True,
                             squeeze=False, layout="constrained")
    colors = plt.get_cmap(CURVE_CMAP)(np.linspace(*CURVE_RANGE, len(rates)))
    for ax, analysis in zip(axes[0], analyses):
        shade_stability_regions(ax, *db_range)
        for color, p in zip(colors, rates):
            result = analysis.at(p, mps)
            keep = (result.omega >= omega_range[0]) & (result.omega <= omega_range[1])
            style = "-" if result.string_stable else "--"
            ax.semilogx(result.omega[keep], result.magnitude_db[keep], style, color=color, lw=1.6)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlim(*omega_range)
        ax.set_title(analysis.resolve(mps).label)
        ax.set_xlabel("frequency (rad/s)")
        ax.grid(True, which="major", color="0.7", lw=0.5, alpha=0.6)
    axes[0][0].set_ylabel("aggregate magnitude (dB)")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=color, lw=1.6, label=f"{p:.0%}") for color, p in zip(colors, rates)]
    fig.legend(handles=handles, title="penetration", fontsize=7, title_fontsize=8, loc="outside right center")
    fig.suptitle(f"String stability of mixed traffic, N = {analyses[0].setup.n_vehicles} "
                 "(blue band: stable region, |G| <= 1; dashed curve: string unstable flow)", fontsize=10)
    return fig
