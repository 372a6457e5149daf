"""Reproduction of the paper's Sec. IV: Fig. 3, Fig. 4 and their tables.

Placements are shared between topologies (the same CAV positions under CACC, MPF and MSL) and
drawn from ``numpy.random.default_rng([seed, i])`` for the ``i``-th penetration rate, so every
number is reproducible from ``seed``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._files import atomic_write_text, save_figure
from .._validation import PENETRATIONS, integer
from ..traffic.composition import random_placement
from ..setup import TrafficSetup
from ..traffic.topology import TOPOLOGY_COLUMNS, Topology
from .config import SimulationConfig
from .engine import Simulator
from .results import SimulationResult

if TYPE_CHECKING:  # pragma: no cover
    import pandas

__all__ = ["FIG3_TOPOLOGIES", "FIG4_TOPOLOGIES", "figure3_runs", "figure4_runs", "figure4_summary",
           "reproduce_figures"]

#: Fig. 3's rows: CACC, MPF and MSL with M = 6.
FIG3_TOPOLOGIES: tuple[Topology, ...] = (Topology.cacc(), Topology.mpf(6), Topology.msl(6))
#: Fig. 4's curves: CACC, then MPF and MSL with M = 4, 6, 8.
FIG4_TOPOLOGIES: tuple[Topology, ...] = (Topology.cacc(),) + tuple(
    family(m) for family in (Topology.mpf, Topology.msl) for m in (4, 6, 8))


def _placements(n_vehicles: int, rates: Sequence[float], placements: int, seed: int) -> np.ndarray:
    return np.concatenate([random_placement(n_vehicles, p, seed=np.random.default_rng([seed, i]), n_runs=placements)
                           for i, p in enumerate(rates)])


def _labels(frame: pandas.DataFrame) -> list[str]:
    """The topology label of every row of a table carrying :data:`~symplatoon.traffic.topology.TOPOLOGY_COLUMNS`."""
    return [Topology.from_dict(row).label for row in frame[list(TOPOLOGY_COLUMNS)].to_dict("records")]


def figure3_runs(*, seed: int = 0, rates: Sequence[float] = (0.1, 0.2),
                 topologies: Sequence[Topology] = FIG3_TOPOLOGIES, setup: TrafficSetup | None = None,
                 config: SimulationConfig | None = None) -> dict[tuple[Topology, float], SimulationResult]:
    """One recorded run per (topology, rate) of Fig. 3, the same placement for every topology.

    The string has 100 vehicles; ``config`` defaults to the paper's (150 s, recorded).

    Examples
    --------
    A short run at one rate (a shared ``setup`` linearizes the models once):

    >>> runs = figure3_runs(rates=(0.2,), setup=TrafficSetup(), config=SimulationConfig(duration=20.0, record=True))
    >>> [(t.label, p) for t, p in runs]
    [('CACC', 0.2), ('MPF (M = 6)', 0.2), ('MSL (M = 6)', 0.2)]
    >>> runs[(Topology.msl(6), 0.2)].v.shape  # (samples, one run, head + 100 vehicles)
    (201, 1, 101)
    >>> placements = [run.decompositions[0].cav for run in runs.values()]
    >>> [int(cav.sum()) for cav in placements], bool((placements[0] == placements[2]).all())
    ([20, 20, 20], True)
    """
    config = SimulationConfig(record=True) if config is None else config
    cav = _placements(100, rates, 1, seed)
    results = {}
    for topology in topologies:
        simulator = Simulator(topology, setup, config)
        for row, p in zip(cav, rates):
            results[(topology, p)] = simulator.run(row)
    return results


def figure4_runs(*, placements: int = 20, seed: int = 0, rates: Sequence[float] = PENETRATIONS,
                 topologies: Sequence[Topology] = FIG4_TOPOLOGIES, setup: TrafficSetup | None = None,
                 config: SimulationConfig | None = None,
                 progress: Callable[[str], None] | None = None) -> pandas.DataFrame:
    """One row per simulated run of Fig. 4 (the topology in :data:`~symplatoon.traffic.topology.TOPOLOGY_COLUMNS`).

    Every rate gets ``placements`` random placements of 100 vehicles, shared by the topologies.
    ``progress``, if given, is called with one line before each topology.

    Examples
    --------
    >>> runs = figure4_runs(placements=2, rates=(0.2, 0.4), topologies=FIG4_TOPOLOGIES[:2] + FIG4_TOPOLOGIES[4:5],
    ...                     setup=TrafficSetup(), config=SimulationConfig(duration=40.0))
    >>> runs.shape, list(runs.columns)[5:]
    ((12, 13), ['penetration', 'placement', 'sd', 'mad', 'amplification', 'min_gap', 'collision', 'n_vehicles'])
    >>> runs.groupby("topology").size().to_dict(), sorted(set(runs["mps"]))
    ({'CACC': 4, 'MPF': 4, 'MSL': 4}, [1, 4])
    >>> runs.set_index("topology").loc["MSL", "sd"].round(3).tolist()
    [5.68, 5.462, 5.342, 5.6]
    """
    import pandas

    placements = integer("placements", placements, low=1)
    cav = _placements(100, rates, placements, seed)
    p_column = np.repeat(np.asarray(rates, dtype=float), placements)
    frames = []
    for index, topology in enumerate(topologies, start=1):
        if progress is not None:
            progress(f"simulating Fig. 4 ({index}/{len(topologies)}: {topology.label}, {len(cav)} runs)")
        result = Simulator(topology, setup, config).run(cav)
        frame = pandas.DataFrame({**topology.to_dict(), "penetration": p_column,
                                  "placement": np.tile(np.arange(placements), len(rates)),
                                  "sd": result.sd, "mad": result.mad, "amplification": result.amplification,
                                  "min_gap": result.min_gap, "collision": result.collision, "n_vehicles": 100})
        frames.append(frame)
    return pandas.concat(frames, ignore_index=True)


def figure4_summary(runs: pandas.DataFrame) -> pandas.DataFrame:
    """Mean, standard deviation and 10 / 90 % quantiles of SD and MAD per (topology, rate).

    Also the number of ``runs`` and of ``collisions`` per point.

    Examples
    --------
    >>> runs = figure4_runs(placements=2, rates=(0.2, 0.4), topologies=FIG4_TOPOLOGIES[:2] + FIG4_TOPOLOGIES[4:5],
    ...                     setup=TrafficSetup(), config=SimulationConfig(duration=40.0))
    >>> summary = figure4_summary(runs)
    >>> columns = ["topology", "mps", "penetration", "runs", "collisions", "sd_mean"]
    >>> print(summary[columns].round(3).to_string(index=False))
    topology  mps  penetration  runs  collisions  sd_mean
        CACC    1          0.2     2           0    6.620
        CACC    1          0.4     2           0    6.087
         MPF    4          0.2     2           0    6.379
         MPF    4          0.4     2           0    5.890
         MSL    4          0.2     2           0    5.571
         MSL    4          0.4     2           0    5.471
    """
    grouped = runs.groupby([*TOPOLOGY_COLUMNS, "penetration"], sort=False, dropna=False)
    columns = {}
    for metric in ("sd", "mad"):
        columns[f"{metric}_mean"] = grouped[metric].mean()
        columns[f"{metric}_std"] = grouped[metric].std()
        columns[f"{metric}_q10"] = grouped[metric].quantile(0.1)
        columns[f"{metric}_q90"] = grouped[metric].quantile(0.9)
    columns["runs"] = grouped["sd"].size()
    columns["collisions"] = grouped["collision"].sum()
    import pandas

    return pandas.DataFrame(columns).reset_index()


def _text_table(summary: pandas.DataFrame) -> str:
    pivot = summary.assign(label=_labels(summary))
    lines = []
    for metric in ("sd", "mad"):
        table = pivot.pivot(index="penetration", columns="label", values=f"{metric}_mean")
        lines.append(f"{metric.upper()} (mean over placements) by penetration rate")
        lines.append(table.to_string(float_format=lambda x: f"{x:8.2f}"))
        lines.append("")
    return "\n".join(lines)


def reproduce_figures(out_dir: Path, *, placements: int = 20, seed: int = 0,
                      progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write Fig. 3 and Fig. 4 (PNG), their CSV tables and a text summary into ``out_dir``.

    ``progress``, if given, is called with one line per stage (the CLI prints them on stderr).

    Returns the written paths: ``fig3.png``, ``fig3.csv`` (one row per panel), ``fig4.png``,
    ``fig4_runs.csv`` (one row per run), ``fig4.csv`` (mean / std / quantiles per point) and
    ``fig4.txt`` (the SD and MAD means as a text table; it ends with the wall time).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> paths = reproduce_figures(pathlib.Path(tempfile.mkdtemp()), placements=1)
    >>> [p.name for p in paths]
    ['fig3.png', 'fig3.csv', 'fig4.png', 'fig4_runs.csv', 'fig4.csv', 'fig4.txt']
    """
    import matplotlib

    matplotlib.use("Agg")
    import pandas

    from .plots import figure3, figure4

    started = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if progress is not None:
        progress("simulating Fig. 3")
    runs3 = figure3_runs(seed=seed)
    paths = [save_figure(figure3(runs3), out_dir / "fig3.png")]
    table3 = pandas.DataFrame([{**r.summary(), "penetration": p} for (_, p), r in runs3.items()])
    paths.append(atomic_write_text(out_dir / "fig3.csv", table3.to_csv(index=False)))
    runs4 = figure4_runs(placements=placements, seed=seed, progress=progress)
    summary = figure4_summary(runs4)
    paths.append(save_figure(figure4(summary), out_dir / "fig4.png"))
    paths.append(atomic_write_text(out_dir / "fig4_runs.csv", runs4.to_csv(index=False)))
    paths.append(atomic_write_text(out_dir / "fig4.csv", summary.to_csv(index=False)))
    text = _text_table(summary) + f"\n{placements} placements per point, seed {seed}, " \
                                  f"{time.perf_counter() - started:.1f} s\n"
    paths.append(atomic_write_text(out_dir / "fig4.txt", text))
    return paths
