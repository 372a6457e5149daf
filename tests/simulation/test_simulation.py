"""The engine: equilibrium, metrics, determinism, safety reporting, input validation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from symplatoon import DS, CarFollowingModel, ParameterError, S, TrafficSetup, V, idm
from symplatoon.simulation import (
    CustomProfile,
    EmergencyBraking,
    PaperPerturbation,
    SimulationConfig,
    Simulator,
    Sinusoid,
    Status,
    simulate,
    trajectory_metrics,
)
from symplatoon.traffic.composition import decompose, random_placement
from symplatoon.traffic.topology import Topology

SHORT = SimulationConfig(duration=40.0, record=True)


@pytest.mark.parametrize("strategy", ["CACC", "MPF", "MSL"])
def test_equilibrium_is_kept_with_a_constant_head(strategy):
    cfg = SimulationConfig(duration=20.0, record=True)
    result = Simulator(Topology.parse(strategy, 4), config=cfg).run(random_placement(30, 0.3, seed=0),
                                                   CustomProfile(lambda t: np.full_like(t, 15.0)))
    assert np.allclose(result.v, 15.0, atol=1e-9)
    gaps = result.x[:, 0, :-1] - result.x[:, 0, 1:] - 5.0
    assert np.allclose(gaps, 17.0, atol=1e-8)  # OVM and CACC share s* = 17 m at 15 m/s
    assert result.sd[0] == pytest.approx(0.0, abs=1e-7) and result.status[0] == Status.OK


def test_each_vehicle_starts_at_its_own_equilibrium_gap():
    setup = TrafficSetup(hdv=idm(), v_eq=15.0)
    cav = np.zeros(10, bool)
    cav[[2, 3]] = True  # an independent CACC vehicle at index 4 (behind the CAV at 3)
    result = Simulator(Topology.mpf(3), setup, SimulationConfig(duration=1.0, record=True)).run(cav)
    gaps = result.x[0, 0, :-1] - result.x[0, 0, 1:] - 5.0
    assert gaps[3] == pytest.approx(setup.cav_linearization.s_eq)
    assert gaps[0] == pytest.approx(setup.hdv_linearization.s_eq)
    assert result.x[0, 0, 0] == 0.0 and result.v.shape == (11, 1, 11)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_accumulated_metrics_equal_trajectory_metrics(integrator):
    cfg = SimulationConfig(duration=60.0, record=True, integrator=integrator)
    result = Simulator(Topology.msl(6), config=cfg).run(random_placement(40, 0.2, seed=5, n_runs=3))
    from_history = trajectory_metrics(result.x, result.v, 15.0)
    for name in ("sd", "mad", "sd_normalized", "mad_normalized", "amplification", "min_gap", "min_time_headway",
                 "peak_deviation"):
        assert np.allclose(getattr(result, name), from_history[name], rtol=1e-9, atol=1e-9), name


def test_sd_and_mad_follow_eq31_eq32_literally():
    result = Simulator(Topology.mpf(4), config=SHORT).run(random_placement(25, 0.2, seed=1))
    v = result.v[:, 0, 1:]
    dev = v - v.mean(axis=1, keepdims=True)
    n = v.shape[1]
    assert result.sd[0] == pytest.approx(np.sqrt((dev**2).sum() / (n - 1)), rel=1e-10)
    assert result.mad[0] == pytest.approx(np.abs(dev).sum() / n, rel=1e-10)
    assert result.sd_normalized[0] == pytest.approx(result.sd[0] / np.sqrt(v.shape[0]), rel=1e-12)


@pytest.mark.slow
def test_determinism_and_batch_independence():
    a = simulate(Topology.mpf(6), 0.2, seed=9, n_runs=4, n_vehicles=30, config=SHORT)
    b = simulate(Topology.mpf(6), 0.2, seed=9, n_runs=4, n_vehicles=30, config=SHORT)
    assert np.array_equal(a.v, b.v) and np.array_equal(a.sd, b.sd) and np.array_equal(a.mad, b.mad)
    single = Simulator(Topology.mpf(6), config=SHORT).run(a.decompositions[2])
    assert np.array_equal(single.v[:, 0], a.v[:, 2]) and single.sd[0] == a.sd[2]
    threaded = Simulator(Topology.mpf(6), config=SimulationConfig(duration=40.0, threads=2, block_elements=30,
                                                           backend="numpy")).run(list(a.decompositions))
    assert np.array_equal(threaded.sd, a.sd)


def test_collision_is_reported_and_other_realizations_continue():
    cfg = SimulationConfig(duration=40.0, record=True)
    cav = random_placement(20, 0.2, seed=0, n_runs=2)
    braking = EmergencyBraking(15.0, deceleration=8.0, start=5.0, hold=30.0)
    result = Simulator(Topology.cacc(), config=cfg).run(cav, braking)
    assert result.collision.all()
    assert (result.stop_vehicle >= 1).all() and (result.stop_time > 5.0).all()
    k = int(round(result.stop_time[0] / cfg.dt))
    gaps = result.x[k, 0, :-1] - result.x[k, 0, 1:] - 5.0
    assert gaps[result.stop_vehicle[0] - 1] <= 0.0  # the reported vehicle has hit its predecessor then
    assert np.isnan(result.v[k + 1:, 0]).all()  # and the realization stopped there
    summary = result.summary(0)
    assert summary["collision"] is True and summary["status"] == "collision"

    gentle = Simulator(Topology.cacc(), config=cfg).run(cav, PaperPerturbation())
    assert not gentle.failed.any()


def test_non_finite_state_is_reported():
    # an HDV law that is undefined below a 16 m gap: NaN, reported, not hidden
    model = CarFollowingModel("fragile", 0.6 * (sp.sqrt(S - 16) * 15 - V) + 0.9 * DS, {},
                              spacing_range=(16, 100))
    setup = TrafficSetup(hdv=model, v_eq=15.0)
    result = Simulator(Topology.cacc(), setup, SimulationConfig(duration=30.0)).run(np.zeros((2, 5), bool))
    assert (result.status == Status.NON_FINITE).all()
    assert (result.stop_vehicle >= 1).all() and np.isfinite(result.stop_time).all()


def test_saturation_bounds_hold():
    cfg = SimulationConfig(duration=30.0, record=True, acceleration_bounds=(-1.0, 1.0))
    result = Simulator(Topology.msl(4), config=cfg).run(random_placement(20, 0.2, seed=2),
                                                 EmergencyBraking(15.0, 3.0, start=2.0, final_velocity=10.0))
    accel = np.diff(result.v[:, 0, 1:], axis=0) / cfg.dt
    assert accel.min() >= -1.0 - 1e-9 and accel.max() <= 1.0 + 1e-9


def test_profiles():
    t = np.arange(0.0, 20.0, 0.5)
    paper = PaperPerturbation().velocity(t)
    assert paper.min() == pytest.approx(12.0) and paper[-1] == 15.0
    assert Sinusoid(15.0, 0.2, 1.0).velocity(t).max() <= 15.2
    assert EmergencyBraking(15.0, 5.0, start=1.0, recovery=0.0).velocity(t)[-1] == 0.0


@pytest.mark.parametrize("make", [
    lambda: SimulationConfig(dt=0.0),
    lambda: SimulationConfig(dt=-0.1),
    lambda: SimulationConfig(integrator="leapfrog"),
    lambda: SimulationConfig(acceleration_bounds=(1.0, 2.0)),
    lambda: Simulator(Topology.mpf(1)),
    lambda: Simulator("XYZ", 4),
    lambda: Simulator(Topology.msl(4)).run(np.zeros((2, 3, 4), bool)),
    lambda: Simulator(Topology.msl(4)).run(decompose([0, 1], Topology.mpf(4))),
    lambda: Simulator(Topology.msl(4)).run([0, 1], Sinusoid(14.0, 1.0, 0.3)),  # does not start at v*
    lambda: Simulator(Topology.msl(4)).run([0, 1], CustomProfile(lambda t: 15.0 + t)),  # leaves [0, v_max] of OVM
    lambda: Simulator(Topology.msl(4)).run([0, 1], CustomProfile(lambda t: np.where(t > 5, np.nan, 15.0))),
    lambda: Simulator(Topology.msl(4)).run([0, 1], object()),
])
def test_bad_input_raises_parameter_error(make):
    with pytest.raises(ParameterError):
        make()
