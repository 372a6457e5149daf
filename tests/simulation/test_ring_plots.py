"""The ring's space-time picture: one colored line per vehicle, broken where it wraps, the CAVs and the switch marked."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from symplatoon.errors import ParameterError  # noqa: E402
from symplatoon.models import idm  # noqa: E402
from symplatoon.ring.plant import RingRoad  # noqa: E402
from symplatoon.simulation import SimulationConfig  # noqa: E402
from symplatoon.simulation.ring import simulate_ring  # noqa: E402
from symplatoon.simulation.ring_controllers import FollowerStopper  # noqa: E402


@pytest.fixture(scope="module")
def run():
    road = RingRoad(22, (0, 11), hdv=idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2), length=230.0)
    return simulate_ring(road, FollowerStopper(desired_velocity=3.0, t_on=100.0), initial_perturbation=2.0,
                         config=SimulationConfig(duration=200.0, record=True, backend="numpy"))


def test_every_vehicle_is_a_line_broken_at_the_wrap(run):
    ax = plot_ring = run.plot()
    lines = next(c for c in ax.collections if isinstance(c, LineCollection))
    segments = np.asarray(lines.get_segments())
    x = run.x[:, 0]
    wraps = int((np.abs(np.diff(x, axis=0)) >= 115.0).sum())
    assert wraps > 22  # every vehicle went round at least once
    assert segments.shape == (22 * 2000 - wraps, 2, 2)
    assert np.abs(np.diff(segments[:, :, 1], axis=1)).max() < 115.0  # no line across the picture
    assert np.allclose(np.diff(segments[:, :, 0], axis=1), 0.1)  # one step each
    assert lines.get_clim() == (float(np.nanmin(run.v)), float(np.nanmax(run.v)))
    assert len(ax.get_lines()) == 2 + 1  # the two CAVs and the switch-on line
    assert ax.get_lines()[-1].get_xdata()[0] == 100.0
    plt.close(plot_ring.figure)


def test_a_run_without_trajectories_has_no_picture():
    result = simulate_ring(RingRoad(4, s_eq=17.0), config=SimulationConfig(duration=1.0, backend="numpy"))
    with pytest.raises(ParameterError, match="record=True"):
        result.plot()
