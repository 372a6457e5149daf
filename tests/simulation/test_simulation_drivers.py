"""The simulator with per-vehicle HDV parameters: nominal bit for bit, linear predictions, both backends, errors."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon import EquilibriumError, ParameterError, TrafficSetup
from symplatoon.traffic.composition import decompose, random_placement
from symplatoon.models.drivers import DriverPopulation, Uniform
from symplatoon.models import ovm
from symplatoon.criterion.realization import string_frequency_response, string_stability_of
from symplatoon.traffic.delays import Delays
from symplatoon.simulation import (
    METRIC_NAMES,
    EmergencyBraking,
    SimulationConfig,
    Simulator,
    Sinusoid,
    draw_hdv_parameters,
    harmonic_amplitude,
    simulate,
)
from symplatoon.simulation.linear import discrete_string_response, linear_euler_trajectories
from symplatoon.traffic.topology import Topology

numba = pytest.importorskip("numba")

N = 24
#: DeeP-LCC's eight drivers (s_go is the OVM's s_max), cycled over the string.
DEEP = {"alpha": np.resize([0.45, 0.75, 0.60, 0.70, 0.50, 0.60, 0.40, 0.80], N),
        "beta": np.resize([0.60, 0.95, 0.90, 0.95, 0.75, 0.90, 0.80, 1.00], N),
        "s_max": np.resize([38.0, 31, 35, 33, 37, 35, 39, 34], N)}
#: soc-ucsd/mixed-traffic's box.
BOX = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0), "s_max": Uniform(30.0, 40.0)})
SOC = draw_hdv_parameters(BOX, N, seed=7)
EPS = 1e-5  # head amplitude, m/s (as tests/test_simulation_delays.py)


def metrics(result):
    return {name: getattr(result, name) for name in (*METRIC_NAMES, "peak_deviation", "status", "stop_time")}


def assert_identical(a, b):
    for name, value in metrics(a).items():
        assert np.array_equal(value, getattr(b, name), equal_nan=True), name


def own_gaps(parameters, cav, v=15.0):
    """Every follower's equilibrium gap, OVM's closed form V(s*) = v (nominal at the CAVs: 17 m)."""
    values = {**ovm().values, **parameters}
    s_min, s_max, v_max = (np.broadcast_to(values[k], cav.shape) for k in ("s_min", "s_max", "v_max"))
    s_eq = s_min + (s_max - s_min) / np.pi * np.arccos(1.0 - 2.0 * v / v_max)
    return np.where(cav, 17.0, s_eq)


# -- nominal values ---------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_none_and_nominal_arrays_give_the_homogeneous_results_bit_for_bit(backend):
    placements = random_placement(N, 0.3, seed=5, n_runs=3)
    for topology, delays in ((Topology.mpf(4), Delays()), (Topology.msl(4), Delays(hdv=0.2, cav=0.1))):
        sim = Simulator(topology, TrafficSetup(delays=delays), SimulationConfig(duration=30.0, backend=backend))
        plain = sim.run(placements)
        nominal = {"alpha": np.full(N, 0.6), "beta": np.full((3, N), 0.9)}
        assert_identical(plain, sim.run(placements, hdv_parameters=None))
        assert_identical(plain, sim.run(placements, hdv_parameters=nominal))
        at_cavs = np.where(placements, 0.3, 0.6)  # another alpha at the CAV positions only: ignored
        assert_identical(plain, sim.run(placements, hdv_parameters={"alpha": at_cavs}))


# -- the discrete-time linear prediction ------------------------------------------------------------
CASES = {"hdv-only": (Topology.cacc(), np.zeros(N, bool)), "CACC": (Topology.cacc(), random_placement(N, 0.3, seed=2)),
         "MPF": (Topology.mpf(4), random_placement(N, 0.3, seed=2)),
         "MSL": (Topology.msl(4), random_placement(N, 0.3, seed=2))}


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("drivers", ["deep", "soc"])
@pytest.mark.parametrize("name, delays", [("hdv-only", Delays()), ("CACC", Delays()), ("MPF", Delays()),
                                          ("MSL", Delays()), ("MPF", Delays(hdv=0.3, cav=0.2, actuation=0.1)),
                                          ("MSL", Delays(hdv=0.35, cav=0.15, actuation=0.05))],
                         ids=["hdv-only", "CACC", "MPF", "MSL", "MPF-delayed", "MSL-delayed-between"])
def test_small_perturbation_matches_the_per_vehicle_linear_recursion_to_1e_5(name, delays, drivers, backend):
    topology, cav = CASES[name]
    parameters = DEEP if drivers == "deep" else SOC
    d = decompose(cav, topology)
    setup = TrafficSetup(delays=delays)
    config = SimulationConfig(duration=60.0, backend=backend, record=backend == "numpy")
    result = Simulator(topology, setup, config).run([d], Sinusoid(15.0, EPS, 0.3), hdv_parameters=parameters)
    head = Sinusoid(15.0, EPS, 0.3).velocity(config.times) - 15.0
    gaps, velocities = linear_euler_trajectories(d, head, config.dt, setup, hdv_parameters=parameters)
    assert result.status[0] == 0
    assert np.abs(result.peak_deviation[0] - np.abs(velocities).max(axis=0)).max() <= 1e-5 * EPS
    homogeneous = linear_euler_trajectories(d, head, config.dt, setup)[1]
    assert np.abs(np.abs(homogeneous).max(axis=0) - np.abs(velocities).max(axis=0)).max() > 100 * EPS * 1e-5
    if backend == "numpy":
        assert np.abs(result.v[:, 0, :] - 15.0 - velocities).max() <= 1e-5 * EPS
        simulated_gaps = result.x[:, 0, :-1] - result.x[:, 0, 1:] - 5.0 - own_gaps(parameters, cav)
        assert np.abs(simulated_gaps - gaps).max() <= 1e-5 * EPS * 10  # positions ~1e3 m: ulps of 1e-13 m


@pytest.mark.slow
def test_the_per_vehicle_recursion_agrees_with_its_z_transform_with_and_without_delays():
    omega, dt = 0.3, 0.1
    d = decompose(random_placement(12, 0.3, seed=4), Topology.msl(4))
    deep = {name: values[:12] for name, values in DEEP.items()}
    t = np.arange(2401) * dt
    for delays in (Delays(), Delays(hdv=0.35, cav=0.15, actuation=0.05)):
        setup = TrafficSetup(delays=delays)
        _, velocities = linear_euler_trajectories(d, np.sin(omega * t), dt, setup, hdv_parameters=deep)
        amplitude = harmonic_amplitude(t, velocities, omega, t_start=t[-1] - 8 * np.pi / omega)
        predicted = abs(discrete_string_response(d, [omega], dt, setup, hdv_parameters=deep)[0])
        assert amplitude[-1] / amplitude[0] == pytest.approx(predicted, rel=1e-6)


@pytest.mark.slow
def test_fine_steps_approach_the_continuous_per_vehicle_amplification_of_string_stability_of():
    """dt = 0.01 s, driven at the peak frequency of the exact realization analysis: its peak to 2 %."""
    d = decompose(random_placement(30, 0.1, seed=3), Topology.mpf(4))
    parameters = draw_hdv_parameters(BOX, 30, seed=1)
    exact = string_stability_of(d, TrafficSetup(), hdv_parameters=parameters)
    assert exact.peak_db > 1.0  # an amplifying string (1.07 dB at 0.277 rad/s): the check is not about 0 dB
    omega, duration = exact.peak_frequency, 200.0
    config = SimulationConfig(duration=duration, dt=0.01, record=True, record_every=10)
    result = Simulator(Topology.mpf(4), config=config).run([d], Sinusoid(15.0, 0.01, omega), hdv_parameters=parameters)
    amplitude = harmonic_amplitude(result.t, result.v - 15.0, omega, t_start=duration - 8 * np.pi / omega)
    simulated = amplitude[0, -1] / amplitude[0, 0]
    assert simulated == pytest.approx(10 ** (exact.peak_db / 20), rel=0.01)  # measured 0.6 % below: dt = 0.01 s
    discrete = abs(discrete_string_response(d, [omega], 0.01, hdv_parameters=parameters)[0])
    assert simulated == pytest.approx(discrete, rel=1e-5)  # ... which the discrete prediction accounts for
    product = abs(string_frequency_response(d, [omega], hdv_parameters=parameters)[0])
    assert 20 * np.log10(product) == pytest.approx(exact.peak_db, abs=1e-6)


# -- batches, stops, backends -----------------------------------------------------------------------
@pytest.mark.slow
def test_per_realization_rows_blocks_and_stops():
    placements = np.vstack([random_placement(N, p, seed=0) for p in (0.0, 0.3, 0.6, 1.0)])
    braking = EmergencyBraking(15.0, deceleration=1.5, start=5.0, hold=4.0)
    rows = np.vstack([DEEP["alpha"], SOC["alpha"], DEEP["alpha"][::-1], SOC["alpha"][::-1]])
    config = SimulationConfig(duration=40.0, backend="numpy")
    one_block = Simulator(Topology.msl(4), TrafficSetup(delays=Delays(hdv=0.6)), config)
    batch = one_block.run(placements, braking, hdv_parameters={"alpha": rows})
    assert batch.failed.tolist() == [False, True, True, False]  # two collide: the block is rebuilt mid-run
    small = Simulator(Topology.msl(4), TrafficSetup(delays=Delays(hdv=0.6)),
                      SimulationConfig(duration=40.0, backend="numpy", block_elements=N, threads=2))
    assert_identical(batch, small.run(placements, braking, hdv_parameters={"alpha": rows}))
    for i in np.flatnonzero(~batch.failed):
        alone = one_block.run(placements[i], braking, hdv_parameters={"alpha": rows[i]})
        assert alone.sd[0] == batch.sd[i] and alone.amplification[0] == batch.amplification[i]


@pytest.mark.slow
@pytest.mark.parametrize("delays", [Delays(), Delays(hdv=0.35, cav=0.15)], ids=["undelayed", "delayed"])
def test_backends_agree_with_per_vehicle_parameters_including_stops(delays):
    placements = random_placement(40, 0.3, seed=0, n_runs=4)
    parameters = draw_hdv_parameters(BOX, 40, seed=0, n_runs=4)
    braking = EmergencyBraking(15.0, deceleration=4.0, start=5.0, hold=10.0)
    for topology in (Topology.cacc(), Topology.mpf(4), Topology.msl(4)):
        reference, fast = (Simulator(topology, TrafficSetup(delays=delays), SimulationConfig(duration=40.0, backend=b))
                           .run(placements, braking, hdv_parameters=parameters) for b in ("numpy", "numba"))
        for name in (*METRIC_NAMES, "peak_deviation"):  # vehicles the wave has not reached: rounding noise
            atol = 1e-12 if name == "peak_deviation" else 0.0
            assert np.allclose(getattr(fast, name), getattr(reference, name), rtol=1e-9, atol=atol, equal_nan=True)
        assert np.array_equal(fast.status, reference.status)
        assert np.array_equal(fast.stop_vehicle, reference.stop_vehicle)


def test_simulate_passes_the_parameters_and_the_draw_has_its_own_stream():
    a = simulate(Topology.msl(4), 0.3, seed=3, n_vehicles=N, config=SimulationConfig(duration=20.0),
                 hdv_parameters=draw_hdv_parameters(BOX, N, seed=3))
    b = Simulator(Topology.msl(4), config=SimulationConfig(duration=20.0)).run(
        random_placement(N, 0.3, seed=3), hdv_parameters=draw_hdv_parameters(BOX, N, seed=3))
    assert_identical(a, b)
    cav = random_placement(N, 0.3, seed=3, n_runs=50)
    same_stream = BOX.draw(N, seed=3, n_runs=50)["alpha"]  # random_placement's keys, rescaled: CAVs get the low ones
    own_stream = draw_hdv_parameters(BOX, N, seed=3, n_runs=50)["alpha"]
    assert same_stream[cav].mean() < 0.56 < own_stream[cav].mean()


# -- bad input --------------------------------------------------------------------------------------
@pytest.mark.parametrize("parameters, error, message", [
    ({"gamma": np.ones(N)}, ParameterError, r"hdv_parameters: model OVM has no parameter gamma; expected one of"),
    ({"alpha": np.ones(5)}, ParameterError, r"hdv_parameters\['alpha'\] must have shape \(N,\) = \(24,\) or "
                                            r"\(B, N\) = \(2, 24\); got \(5,\)"),
    ({"alpha": np.r_[np.full(N - 1, 0.6), np.nan]}, ParameterError,
     r"hdv_parameters\['alpha'\] must be finite; got nan at vehicle 24 of realization 0"),
    ({"alpha": np.full(N, 0.6), "v_max": np.r_[np.full(N - 1, 30.0), 12.0]}, EquilibriumError,
     r"hdv_parameters: vehicle 24 of realization 0 \(v_max=12\) of model OVM has no equilibrium at v = 15 m/s"),
    ({"beta": np.r_[np.full(N - 2, 0.9), -1.0, 0.9]}, ParameterError,
     r"vehicle 23 of realization 0 \(beta=-1\) of model OVM: parameter beta must be"),
    (["alpha"], ParameterError, "hdv_parameters must be a mapping"),
])
def test_bad_parameters_name_the_argument_the_expected_and_the_actual_value(parameters, error, message):
    sim = Simulator(Topology.msl(4), config=SimulationConfig(duration=5.0))
    with pytest.raises(error, match=message):
        sim.run(np.zeros((2, N), bool), hdv_parameters=parameters)


def test_a_setup_with_drivers_asks_for_the_draw():
    setup = TrafficSetup().with_drivers({"alpha": Uniform(0.5, 0.7)})
    with pytest.raises(ParameterError, match="pass hdv_parameters"):
        Simulator(Topology.msl(4), setup, SimulationConfig(duration=5.0)).run(np.zeros(N, bool))
