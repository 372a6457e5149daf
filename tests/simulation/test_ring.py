"""The ring simulator's engine: geometry, equilibria, starts, collisions, batches and the settings it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.errors import EquilibriumError, ParameterError
from symplatoon.models import idm, ovm
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig, Status
from symplatoon.simulation.ring import RingSimulator, simulate_ring
from symplatoon.simulation.ring_controllers import (
    FollowerStopper,
    PISaturation,
    RingGainController,
)
from symplatoon.traffic.delays import Delays

#: mixed-traffic's ring (OVM alpha 0.6, beta 0.9, s_st 5, s_go 35; s* = 20 m): string unstable, ring stable at N = 8.
MIXED = ovm(s_min=5, s_max=35)
#: Flow's ring: 22 IDM drivers on 230 m.
FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)


def test_the_equilibrium_is_kept_and_every_vehicle_advances_at_v_eq():
    road = RingRoad(8, hdv=MIXED, s_eq=20.0)
    result = simulate_ring(road, config=SimulationConfig(duration=50.0, record=True, backend="numpy"))
    v_eq = road.equilibrium.v_eq
    assert v_eq == pytest.approx(15.0, rel=1e-12)  # V(20) of this OVM: v_max / 2
    assert np.abs(result.sd[0]).max() < 1e-10
    assert np.abs(result.s[:, 0] - 20.0).max() < 1e-9
    start = -np.arange(8) * 25.0  # vehicle i starts (s* + ell) i behind vehicle 0
    assert np.allclose(result.final_positions[0], start + 50.0 * v_eq, rtol=0, atol=1e-9)


def test_gaps_sum_to_the_ring_and_positions_lie_on_the_circle():
    road = RingRoad(22, hdv=FLOW_IDM, length=230.0)
    result = simulate_ring(road, initial_perturbation=2.0, config=SimulationConfig(duration=300.0, record=True))
    s, x = result.s[:, 0], result.x[:, 0]
    assert np.abs(s.sum(axis=1) - (230.0 - 22 * 5.0)).max() < 1e-9  # the conserved total spacing
    assert x.min() >= 0.0 and x.max() < 230.0
    gaps = np.mod(np.roll(x, 1, axis=1) - x, 230.0) - 5.0  # vehicle i - 1 ahead of i, N - 1 ahead of 0
    assert np.abs(gaps - s).max() < 1e-9
    assert result.sd[0, -1] > 2.0  # waves have formed: the test moves the vehicles around the ring


@pytest.mark.slow
def test_heterogeneous_drivers_keep_their_own_gaps_at_the_common_velocity():
    smax = np.array([32.0, 34.0, 36.0, 33.0])
    road = RingRoad(4, hdv=ovm(), length=4 * 5.0 + 76.0, hdv_parameters={"s_max": smax})
    eq = road.equilibrium
    # OVM V(s) = v_max / 2 (1 - cos(pi (s - s_min) / (s_max - s_min))), inverted in closed form (s_min 2, v_max 30)
    expected = 2.0 + (smax - 2.0) / np.pi * np.arccos(1.0 - 2.0 * eq.v_eq / 30.0)
    assert np.allclose(eq.spacings, expected, rtol=1e-10) and sum(eq.spacings) == pytest.approx(76.0, rel=1e-12)
    result = simulate_ring(road, config=SimulationConfig(duration=100.0, record=True, backend="numpy"))
    assert np.abs(result.s[:, 0] - np.asarray(expected)).max() < 1e-8  # each driver's law at its own equilibrium
    assert np.abs(result.v[:, 0] - eq.v_eq).max() < 1e-8


def test_initial_conditions_perturbation_state_and_batches():
    road = RingRoad(4, length=4 * 5.0 + 4 * 17.0)  # s* = 17 m (OVM: v* = 15 m/s)
    sim = RingSimulator(road, config=SimulationConfig(duration=1.0, backend="numpy"))
    x0 = np.zeros(8)
    x0[0], x0[2], x0[5] = 1.0, -1.0, 0.5  # gap 0 +1 m, gap 1 -1 m, vehicle 2 +0.5 m/s
    y, v = sim.initial_conditions([0.0, 3.0], x0)
    assert y.shape == v.shape == (2, 4)
    assert np.allclose(y[0], [0.0, -21.0, -43.0, -65.0])  # gaps 16, 17, 17 behind vehicle 0; gap 0 = 18
    assert np.allclose(v - road.equilibrium.v_eq, [[0.0, 0.0, 0.5, 0.0], [3.0, 0.0, 0.5, 0.0]])
    result = sim.run([0.0, 3.0], initial_state=x0)
    assert result.n_runs == 2 and result.sd.shape == (2, 11)
    with pytest.raises(ParameterError, match="must sum to 0"):
        sim.initial_conditions(initial_state=np.r_[1.0, np.zeros(7)])
    with pytest.raises(ParameterError, match="initial gap of vehicle 1 in run 0 must be > 0"):
        sim.initial_conditions(initial_state=[17.0, 0, -17.0, 0, 0, 0, 0, 0])
    with pytest.raises(ParameterError, match="initial velocity of vehicle 0"):
        sim.initial_conditions(-20.0)
    with pytest.raises(ParameterError, match="do not broadcast"):
        sim.initial_conditions([0.0, 1.0, 2.0], np.zeros((2, 8)))
    with pytest.raises(ParameterError, match=r"shape \(2N,\) = \(8,\)"):
        sim.initial_conditions(initial_state=np.zeros(6))


def test_a_collision_stops_the_run_at_the_kinematic_time():
    # Two CAVs under K = 0 keep their velocities: vehicle 0, 3 m/s faster, closes its 17 m gap on vehicle 1
    # (its leader on a ring of two) at 3 m/s: s_0(t_k) = 17 - 0.3 k under semi-implicit Euler, <= 0 first at k = 57.
    road = RingRoad(2, (0, 1), length=2 * 5.0 + 2 * 17.0)
    result = simulate_ring(road, RingGainController(np.zeros((2, 4))), initial_perturbation=3.0,
                           config=SimulationConfig(duration=20.0, backend="numpy"))
    assert result.status.tolist() == [Status.COLLISION] and result.collision.tolist() == [True]
    assert result.stop_vehicle.tolist() == [0]
    assert result.stop_time[0] == pytest.approx(5.7, abs=1e-9)
    assert result.min_gap[0] == pytest.approx(17.0 - 57 * 0.3, abs=1e-9)
    assert np.isnan(result.sd[0, 58:]).all() and np.isfinite(result.sd[0, :58]).all()
    summary = result.summary()
    assert summary["status"] == "collision" and summary["stop_vehicle"] == 0 and summary["settling_time"] is None


def test_blocks_and_threads_give_the_batch_row_for_row():
    road = RingRoad(8, (2,), hdv=MIXED, s_eq=20.0)
    controller = FollowerStopper(desired_velocity=14.0, t_on=5.0)
    kicks = [0.5, 1.0, 1.5, 2.0, 2.5]
    one = simulate_ring(road, controller, initial_perturbation=kicks,
                        config=SimulationConfig(duration=40.0, backend="numpy"))
    split = simulate_ring(road, controller, initial_perturbation=kicks,
                          config=SimulationConfig(duration=40.0, backend="numpy", block_elements=16, threads=2))
    alone = [simulate_ring(road, controller, initial_perturbation=k, config=SimulationConfig(duration=40.0,
                                                                                            backend="numpy"))
             for k in (kicks[0], kicks[-1])]
    for name in ("sd", "mean_velocity", "min_gap", "energy_per_km", "final_positions", "final_velocities"):
        assert np.array_equal(getattr(one, name), getattr(split, name)), name
        assert np.array_equal(getattr(one, name)[[0, -1]], np.concatenate([getattr(r, name) for r in alone])), name
    assert len(set(np.round(one.min_gap, 9))) == 5  # the rows differ: a mix-up would show


@pytest.mark.slow
def test_rk4_and_euler_tend_to_the_same_trajectory():
    road = RingRoad(8, hdv=MIXED, s_eq=20.0)
    coarse = simulate_ring(road, initial_perturbation=1.0,
                           config=SimulationConfig(duration=20.0, dt=0.1, integrator="rk4", backend="numpy"))
    fine = simulate_ring(road, initial_perturbation=1.0, config=SimulationConfig(duration=20.0, dt=0.001,
                                                                                backend="numpy"))
    assert np.abs(coarse.final_velocities - fine.final_velocities).max() < 2e-3  # Euler's O(dt) at 1e-3
    assert np.abs(coarse.final_positions - fine.final_positions).max() < 2e-3


def test_refused_settings():
    road = RingRoad(8, (2,), hdv=MIXED, s_eq=20.0)
    with pytest.raises(ParameterError, match="road must be a RingRoad"):
        RingSimulator("ring")
    with pytest.raises(ParameterError, match=r"config.vehicle_length = 4.5 m differs from the road's"):
        RingSimulator(road, config=SimulationConfig(vehicle_length=4.5))
    with pytest.raises(ParameterError, match="human reaction time only"):
        RingSimulator(road, delays=Delays(cav=0.2))
    with pytest.raises(ParameterError, match="shorter than the run's duration"):
        RingSimulator(road, delays=Delays(hdv=200.0))
    with pytest.raises(ParameterError, match="t_on must be shorter than the run's duration = 150 s; got 150 s"):
        RingSimulator(road, FollowerStopper(t_on=150.0))
    with pytest.raises(ParameterError, match="controller must be a RingGainController"):
        RingSimulator(road, "gain")
    with pytest.raises(ParameterError, match="needs CAVs on the ring"):
        RingSimulator(RingRoad(8, hdv=MIXED, s_eq=20.0), PISaturation())
    with pytest.raises(ParameterError, match="must use cav_law='replace'"):
        RingSimulator(RingRoad(8, (2,), hdv=MIXED, s_eq=20.0, cav_law="add"), FollowerStopper())
    with pytest.raises(ParameterError, match=r"gain K must have shape \(1, 16\)"):
        RingSimulator(road, RingGainController(np.zeros((2, 16))))
    with pytest.raises(ParameterError, match="dt must be <= 0.618 s"):
        RingSimulator(road, config=SimulationConfig(dt=0.7))  # the human ring: no controller, the CAV drives as its driver
    with pytest.raises(EquilibriumError):
        RingSimulator(RingRoad(3, hdv=ovm(), length=3 * 5.0 + 3 * 40.0))  # OVM gaps end at s_max = 32 m


def test_the_step_limit_is_the_integrators_on_the_linearized_ring():
    from symplatoon.simulation._step import spectral_radius

    road = RingRoad(8, hdv=MIXED, s_eq=20.0)
    with pytest.raises(ParameterError) as caught:
        RingSimulator(road, config=SimulationConfig(dt=1.0))
    limit = float(str(caught.value).split("<= ")[1].split(" s")[0])
    A = road.plant.A
    assert spectral_radius(A, 0.99 * limit, "euler") <= 1.0 + 1e-9 < spectral_radius(A, 1.02 * limit, "euler")
    RingSimulator(road, config=SimulationConfig(dt=0.99 * limit, backend="numpy"))  # accepted
    unstable = RingRoad(22, hdv=FLOW_IDM, length=230.0)  # not stable at any step: nothing to refuse
    RingSimulator(unstable, config=SimulationConfig(dt=1.0, duration=10.0, backend="numpy"))
