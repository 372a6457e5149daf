"""Velocity fields (Fig. 3, ``simulate --out``'s velocity.png) and Fig. 4: titles, labels, color scales."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from symplatoon.errors import ParameterError  # noqa: E402
from symplatoon.simulation import SimulationConfig, simulate  # noqa: E402
from symplatoon.simulation.plots import VELOCITY_CMAP, figure3, figure4, velocity_limits  # noqa: E402
from symplatoon.simulation.reproduce import figure3_runs, figure4_runs, figure4_summary  # noqa: E402
from symplatoon.setup import TrafficSetup  # noqa: E402
from symplatoon.traffic.topology import Topology  # noqa: E402


@pytest.fixture(scope="module")
def setup():
    return TrafficSetup()


@pytest.fixture(scope="module")
def runs3(setup):
    return figure3_runs(rates=(0.1, 0.2), setup=setup, config=SimulationConfig(duration=40.0, record=True))


@pytest.fixture(scope="module")
def fig3(runs3):
    fig = figure3(runs3)
    yield fig
    plt.close(fig)


def _maps(fig):
    return [ax for ax in fig.axes if ax.images]


def test_figure3_titles_give_m_for_platoons_only(fig3):
    titles = [ax.get_title() for ax in _maps(fig3)]
    assert titles == ["CACC, 10% penetration rate", "CACC, 20% penetration rate",
                      "MPF (M = 6), 10% penetration rate", "MPF (M = 6), 20% penetration rate",
                      "MSL (M = 6), 10% penetration rate", "MSL (M = 6), 20% penetration rate"]


def test_figure3_shares_one_scale_centered_on_the_equilibrium(fig3, runs3):
    low, high = velocity_limits(runs3.values())
    v_eq = next(iter(runs3.values())).v_eq
    assert (low + high) / 2 == pytest.approx(v_eq)
    spread = max(np.nanmax(np.abs(r.v - v_eq)) for r in runs3.values())
    assert high - v_eq == pytest.approx(spread)
    for ax in _maps(fig3):
        assert ax.images[0].get_clim() == (low, high)
        assert ax.images[0].get_cmap().name == VELOCITY_CMAP


def test_single_velocity_field_uses_the_figure3_scale_logic(runs3):
    """velocity.png (``result.plot()``, as ``simulate --out`` draws it) and a one-panel Fig. 3 agree."""
    result = runs3[(Topology.msl(6), 0.2)]
    ax = result.plot()
    alone = figure3({(Topology.msl(6), 0.2): result})
    try:
        image, panel = ax.images[0], _maps(alone)[0].images[0]
        assert image.get_clim() == panel.get_clim() == velocity_limits([result])
        assert image.get_cmap().name == panel.get_cmap().name == VELOCITY_CMAP
    finally:
        plt.close(ax.figure)
        plt.close(alone)


def test_single_velocity_field_keeps_its_labels_inside_the_figure(runs3):
    ax = runs3[(Topology.cacc(), 0.1)].plot()
    try:
        fig = ax.figure
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        frame = fig.bbox
        for label in (ax.xaxis.label, ax.yaxis.label, ax.title):
            box = label.get_window_extent(renderer)
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, \
                label.get_text()
        assert ax.get_title() == "CACC, 10 CAVs of 100"  # no M for CACC
    finally:
        plt.close(ax.figure)


def test_velocity_limits_ignores_nan_and_needs_trajectories():
    result = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=10, config=SimulationConfig(duration=20.0, record=True))
    low, high = velocity_limits([result])
    result.v[-1, 0, 3] = np.nan
    assert velocity_limits([result]) == (low, high)
    bare = simulate(Topology.msl(6), 0.2, seed=0, n_vehicles=10, config=SimulationConfig(duration=20.0))
    with pytest.raises(ParameterError, match="record=True"):
        velocity_limits([bare])


@pytest.fixture(scope="module")
def fig4(setup):
    topologies = (Topology.cacc(), Topology.mpf(4), Topology.mpf(6), Topology.msl(4), Topology.msl(6))
    runs = figure4_runs(placements=3, rates=(0.2, 0.4), topologies=topologies, setup=setup,
                        config=SimulationConfig(duration=30.0))
    summary = figure4_summary(runs)
    fig = figure4(summary)
    yield fig, summary
    plt.close(fig)


def test_figure4_states_its_bands_and_units(fig4):
    fig, summary = fig4
    sd, mad = fig.axes
    assert sd.get_ylabel() == "SD (m/s × √samples, eq. 31)"
    assert mad.get_ylabel() == "MAD (m/s × samples, eq. 32)"
    legend = [text.get_text() for text in sd.get_legend().get_texts()]
    assert legend == ["CACC", "MPF (M = 4)", "MPF (M = 6)", "MSL (M = 4)", "MSL (M = 6)",
                      "band: 10-90 % quantiles of 3 placements"]
    # and the bands are those quantiles: the CACC band of the SD panel spans q10..q90
    cacc = summary[summary["mps"] == 1]  # the CACC rows: no platoon
    band = sd.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == pytest.approx(cacc["sd_q10"].min()) and band.max() == pytest.approx(cacc["sd_q90"].max())
