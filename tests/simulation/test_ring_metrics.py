"""The ring's metrics: accumulated while stepping against recomputed from the trajectories, closed forms, settling."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.errors import ParameterError
from symplatoon.models import idm, ovm
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig
from symplatoon.simulation.ring import simulate_ring
from symplatoon.simulation.ring_controllers import FollowerStopper
from symplatoon.simulation.ring_metrics import (
    ring_trajectory_metrics,
    settling_time,
    vehicle_specific_power,
)

FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)


def test_vehicle_specific_power_of_jimenez_palacios():
    # VSP = v (1.1 a + 9.81 grade + 0.132) + 0.000302 v^3 W/kg (flat road): 20 m/s at 1 m/s^2
    assert float(vehicle_specific_power(20.0, 1.0)) == pytest.approx(20.0 * 1.232 + 0.000302 * 8000.0, rel=1e-15)


def test_the_steady_ring_costs_the_rolling_and_drag_terms_per_km():
    road = RingRoad(5, hdv=ovm(), s_eq=17.0)
    result = simulate_ring(road, config=SimulationConfig(duration=20.0, backend="numpy"))
    v = road.equilibrium.v_eq
    assert result.energy_per_km[0] == pytest.approx((0.132 * v + 0.000302 * v**3) / v * 1000.0, rel=1e-9)


def test_the_accumulated_metrics_are_the_trajectories():
    road = RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0)
    result = simulate_ring(road, FollowerStopper(desired_velocity=3.0, t_on=150.0), initial_perturbation=[1.0, 2.0],
                           config=SimulationConfig(duration=250.0, record=True, backend="numpy"))
    m = ring_trajectory_metrics(result.t, result.s, result.v)
    assert np.allclose(m["sd"], result.sd, rtol=1e-11, atol=1e-13)
    assert np.allclose(m["mean_velocity"], result.mean_velocity, rtol=1e-13)
    assert np.array_equal(m["min_gap"], result.min_gap)
    assert np.allclose(m["energy_per_km"], result.energy_per_km, rtol=1e-9)
    assert result.sd[:, 1500].min() > 0.5 and result.sd[:, -1].max() < 1e-3  # the run has both waves and calm


def test_settling_is_the_last_crossing_of_the_threshold():
    road = RingRoad(8, hdv=ovm(s_min=5, s_max=35), s_eq=20.0)  # a stable ring
    result = simulate_ring(road, initial_perturbation=[1.0, 3.0], config=SimulationConfig(duration=60.0,
                                                                                          backend="numpy"))
    for threshold in (0.1, 0.01):
        settled = result.settling_time(threshold)
        for sd, t_s in zip(result.sd, settled):
            k = int(round(t_s / 0.1))
            assert sd[k:].max() < threshold and (k == 0 or sd[k - 1] >= threshold)
    assert (result.settling_time(0.01) > result.settling_time(0.1)).all()
    assert np.isnan(settling_time(result.times, result.sd, 1e-12)).all()  # not below 1e-12 by 60 s
    with pytest.raises(ParameterError, match="threshold must be > 0"):
        settling_time(result.times, result.sd, 0.0)
    with pytest.raises(ParameterError, match="samples along its last axis"):
        settling_time(result.times[:-1], result.sd, 0.1)


def test_summary_reads_the_run():
    road = RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0)
    result = simulate_ring(road, FollowerStopper(desired_velocity=3.0, t_on=100.0), initial_perturbation=1.0,
                           config=SimulationConfig(duration=200.0, backend="numpy"))
    row = result.summary(threshold=0.05)
    assert row["cav_controller"] == "follower-stopper" and row["t_on"] == 100.0 and row["cav_positions"] == [0]
    assert row["sd_initial"] == result.sd[0, 0] and row["sd_at_t_on"] == result.sd[0, 1000]
    assert row["sd_final"] == result.sd[0, -1] and row["sd_max"] == result.sd[0].max()
    assert row["settling_time"] == result.settling_time(0.05)[0] and row["settling_threshold"] == 0.05
    assert row["v_eq"] == road.equilibrium.v_eq and row["length"] == 230.0 and row["backend"] == "numpy"
    with pytest.raises(ParameterError, match="index must be < 1"):
        result.summary(1)
