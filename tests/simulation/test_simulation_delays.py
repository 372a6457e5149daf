"""The simulator's delay buffers: zero delays, the delayed discrete-time linear prediction, both backends."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon import ParameterError, TrafficSetup
from symplatoon.traffic.composition import decompose, random_placement
from symplatoon.traffic.delays import Delays
from symplatoon.simulation import (
    METRIC_NAMES,
    EmergencyBraking,
    SimulationConfig,
    Simulator,
    Sinusoid,
    harmonic_amplitude,
    predicted_amplification,
)
from symplatoon.simulation._history import Tap
from symplatoon.simulation.linear import discrete_string_response, linear_euler_trajectories
from symplatoon.traffic.topology import Topology

numba = pytest.importorskip("numba")

EXACT = Delays(hdv=0.3, cav=0.2, actuation=0.1)  # multiples of dt = 0.1 s: pure sample shifts
BETWEEN = Delays(hdv=0.35, cav=0.15, actuation=0.05)  # halfway between samples: interpolated
TOPOLOGIES = {"CACC": Topology.cacc(), "MPF": Topology.mpf(4), "MSL": Topology.msl(4),
              "LCC-1-2-add": Topology.lcc(1, 2, "add"), "LCC-2-1-replace": Topology.lcc(2, 1, "replace")}
EPS = 1e-5  # head amplitude, m/s: nonlinearity and rounding both below 1e-5 of it (1e-4 and 1e-6 are worse)


def metrics(result):
    return {name: getattr(result, name) for name in (*METRIC_NAMES, "peak_deviation", "status", "stop_time")}


def assert_identical(a, b):
    for name, value in metrics(a).items():
        assert np.array_equal(value, getattr(b, name), equal_nan=True), name


# -- zero delays --------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("backend, integrator", [("numpy", "euler"), ("numpy", "rk4"), ("numba", "euler")])
def test_the_buffers_read_at_zero_delay_reproduce_the_delay_free_path_bit_for_bit(backend, integrator):
    """The delay machinery forced on with every tap at zero gives the delay-free results exactly."""
    placements = random_placement(40, 0.3, seed=5, n_runs=3)
    config = SimulationConfig(duration=40.0, backend=backend, integrator=integrator)
    for topology in (Topology.mpf(4), Topology.msl(4), Topology.cacc()):
        plain = Simulator(topology, TrafficSetup(delays=Delays()), config)
        assert plain._taps is None  # all delays zero: the delay-free code runs
        forced = Simulator(topology, config=config)
        stages = (0.0, 0.5, 1.0) if integrator == "rk4" else (0.0,)
        forced._taps = tuple({name: Tap(0, 0.0, 1.0 if stage else 0.0) for name in ("hdv", "cav", "actuation")}
                             for stage in stages)
        forced._depth = 2
        assert_identical(plain.run(placements), forced.run(placements))


def test_default_setup_and_explicit_zero_delays_agree_in_both_sampling_modes():
    placements = random_placement(30, 0.2, seed=1, n_runs=2)
    results = [Simulator(Topology.msl(4), setup, SimulationConfig(duration=30.0, delay_sampling=mode)).run(placements)
               for setup in (None, TrafficSetup(delays=Delays(0.0, 0.0, 0.0))) for mode in ("interpolate", "exact")]
    for other in results[1:]:
        assert_identical(results[0], other)


# -- the delayed discrete-time linear prediction ------------------------------------------------
def small_perturbation(name, delays, backend):
    topology = TOPOLOGIES[name]
    decomposition = decompose(random_placement(20, 0.3, seed=2), topology)
    setup = TrafficSetup(delays=delays)
    config = SimulationConfig(duration=60.0, backend=backend, record=backend == "numpy")
    result = Simulator(topology, setup, config).run([decomposition], Sinusoid(15.0, EPS, 0.3))
    head = Sinusoid(15.0, EPS, 0.3).velocity(config.times) - 15.0
    gaps, velocities = linear_euler_trajectories(decomposition, head, config.dt, setup)
    return result, gaps, velocities


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("name", sorted(TOPOLOGIES))
def test_small_perturbation_matches_the_delayed_discrete_linear_recursion_to_1e_5(name, backend):
    result, gaps, velocities = small_perturbation(name, EXACT, backend)
    assert result.status[0] == 0
    peaks = np.abs(velocities).max(axis=0)
    assert np.abs(result.peak_deviation[0] - peaks).max() <= 1e-5 * EPS
    if backend == "numpy":
        assert np.abs(result.v[:, 0, :] - 15.0 - velocities).max() <= 1e-5 * EPS
        simulated_gaps = result.x[:, 0, :-1] - result.x[:, 0, 1:] - 5.0 - 17.0  # OVM and CACC: s* = 17 m
        assert np.abs(simulated_gaps - gaps).max() <= 1e-5 * EPS * 10  # positions ~1e3 m: ulps of 1e-13 m


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("name", ["MSL", "MPF"])
def test_delays_between_samples_match_the_interpolated_linear_recursion(name, backend):
    result, _, velocities = small_perturbation(name, BETWEEN, backend)
    assert np.abs(result.peak_deviation[0] - np.abs(velocities).max(axis=0)).max() <= 1e-5 * EPS


@pytest.mark.slow
def test_the_linear_recursion_agrees_with_its_z_transform():
    """Time-domain recursion and z-domain product (z^-m factors): two routes to the same discrete system."""
    setup = TrafficSetup(delays=BETWEEN)
    omega, dt = 0.3, 0.1
    d = decompose(random_placement(12, 0.3, seed=4), Topology.msl(4))
    t = np.arange(4001) * dt
    _, velocities = linear_euler_trajectories(d, np.sin(omega * t), dt, setup)
    amplitude = harmonic_amplitude(t, velocities, omega, t_start=t[-1] - 8 * np.pi / omega)
    predicted = abs(discrete_string_response(d, [omega], dt, setup)[0])
    assert amplitude[-1] / amplitude[0] == pytest.approx(predicted, rel=1e-6)


@pytest.mark.slow
def test_fine_steps_approach_the_exact_delayed_frequency_response():
    """dt = 0.01 s: the simulated amplification is the exact product of the delayed |G(jw)| (delays.py) to 2 %."""
    omega, duration = 0.3, 200.0
    setup = TrafficSetup(delays=EXACT)
    decompositions = [decompose(np.zeros(30, bool), Topology.msl(4)),
                      decompose(random_placement(30, 0.3, seed=3), Topology.msl(4))]
    config = SimulationConfig(duration=duration, dt=0.01, record=True, record_every=10)
    result = Simulator(Topology.msl(4), setup, config).run(decompositions, Sinusoid(15.0, 0.01, omega))
    amplitude = harmonic_amplitude(result.t, result.v - 15.0, omega, t_start=duration - 8 * np.pi / omega)
    for d, simulated in zip(decompositions, amplitude[:, -1] / amplitude[:, 0]):
        exact = predicted_amplification(d, omega, setup=setup)
        assert simulated == pytest.approx(exact, rel=0.02)
        assert exact != pytest.approx(predicted_amplification(d, omega), rel=0.02)  # the delays matter here


@pytest.mark.slow
def test_rk4_with_delays_approaches_the_continuous_response():
    omega, duration = 0.3, 200.0
    setup = TrafficSetup(delays=BETWEEN)
    d = decompose(random_placement(30, 0.3, seed=3), Topology.mpf(4))
    config = SimulationConfig(duration=duration, integrator="rk4", record=True)
    result = Simulator(Topology.mpf(4), setup, config).run([d], Sinusoid(15.0, 0.01, omega))
    amplitude = harmonic_amplitude(result.t, result.v - 15.0, omega, t_start=duration - 8 * np.pi / omega)
    assert amplitude[0, -1] / amplitude[0, 0] == pytest.approx(predicted_amplification(d, omega, setup=setup),
                                                               rel=0.02)


# -- backends, stops and bad input --------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("delays", [EXACT, BETWEEN, Delays(hdv=0.6)], ids=["exact", "between", "tau-only"])
def test_backends_agree_with_delays_including_stops(delays):
    placements = random_placement(40, 0.3, seed=0, n_runs=4)
    braking = EmergencyBraking(15.0, deceleration=4.0, start=5.0, hold=10.0)
    for topology in (Topology.cacc(), Topology.mpf(4), Topology.msl(4)):
        reference, fast = (Simulator(topology, TrafficSetup(delays=delays),
                                     SimulationConfig(duration=40.0, backend=backend)).run(placements, braking)
                           for backend in ("numpy", "numba"))
        for name in (*METRIC_NAMES, "peak_deviation"):
            assert np.allclose(getattr(fast, name), getattr(reference, name), rtol=1e-9, atol=0.0, equal_nan=True)
        assert np.array_equal(fast.status, reference.status) and np.array_equal(fast.stop_vehicle,
                                                                                reference.stop_vehicle)


def test_a_stopped_realization_leaves_the_history_of_the_others_intact():
    placements = np.vstack([random_placement(40, p, seed=0) for p in (0.0, 0.3, 0.6, 1.0)])
    braking = EmergencyBraking(15.0, deceleration=1.5, start=5.0, hold=4.0)
    sim = Simulator(Topology.msl(4), TrafficSetup(delays=Delays(hdv=0.6, cav=0.2)),
                    SimulationConfig(duration=40.0, backend="numpy"))
    batch = sim.run(placements, braking)
    assert batch.failed.tolist() == [False, True, True, False]  # the middle two collide mid-run
    for i in np.flatnonzero(~batch.failed):
        alone = sim.run(placements[i], braking)
        assert alone.sd[0] == batch.sd[i] and alone.amplification[0] == batch.amplification[i]


@pytest.mark.parametrize("delays, config, message", [
    (Delays(hdv=0.45), SimulationConfig(delay_sampling="exact"),
     r"setup.delays.hdv = 0.45 s, dt = 0.1 s, remainder 0.05 s"),
    (Delays(cav=0.3), SimulationConfig(dt=0.2, delay_sampling="exact"), r"setup.delays.cav = 0.3 s, dt = 0.2 s"),
    (Delays(hdv=0.3), SimulationConfig(integrator="rk4", delay_sampling="exact"), "RK4's half-step stages"),
])
def test_exact_sampling_refuses_what_it_cannot_read(delays, config, message):
    with pytest.raises(ParameterError, match=message):
        Simulator(Topology.msl(4), TrafficSetup(delays=delays), config)


def test_exact_sampling_accepts_multiples_of_dt_and_bad_modes_raise():
    Simulator(Topology.msl(4), TrafficSetup(delays=Delays(hdv=0.3, cav=0.7)), SimulationConfig(delay_sampling="exact"))
    with pytest.raises(ParameterError, match="delay_sampling must be 'interpolate' or 'exact'; got 'linear'"):
        SimulationConfig(delay_sampling="linear")
