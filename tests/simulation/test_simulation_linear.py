"""Small-perturbation regime: simulated amplification vs the exact linear product (continuous and discrete)."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.simulation import (
    SimulationConfig,
    Simulator,
    Sinusoid,
    harmonic_amplitude,
    predicted_amplification,
    semi_implicit_euler_response,
)
from symplatoon.traffic.composition import decompose, random_placement
from symplatoon.criterion.spectra import subsystem_model
from symplatoon.traffic.topology import Topology
from symplatoon.linear.state_space import frequency_response

OMEGA = 0.3
DURATION = 200.0
PERIOD = 2 * np.pi / OMEGA


def steady_amplification(result):
    """|v~_N| / |v~_0| of the omega harmonic over the last four periods, per realization."""
    amplitude = harmonic_amplitude(result.t, result.v - result.v_eq, OMEGA, t_start=DURATION - 4 * PERIOD)
    return amplitude[:, -1] / amplitude[:, 0]


#: The paper's topologies at M = 6 and two leading-cruise-control splits (both laws).
TOPOLOGIES = {"MPF": Topology.mpf(6), "MSL": Topology.msl(6), "CACC": Topology.cacc(),
              "LCC-2-3-replace": Topology.lcc(2, 3, "replace"), "LCC-1-2-add": Topology.lcc(1, 2, "add")}


def placements(name):
    """An all-HDV string of 50 vehicles and a mixed one at p = 0.2."""
    topology = TOPOLOGIES[name]
    return [decompose(np.zeros(50, bool), topology), decompose(random_placement(50, 0.2, seed=3), topology)]


def run(name, **config):
    decompositions = placements(name)
    cfg = SimulationConfig(duration=DURATION, record=True, **config)
    result = Simulator(TOPOLOGIES[name], config=cfg).run(decompositions, Sinusoid(15.0, 0.01, OMEGA))
    return decompositions, steady_amplification(result)


@pytest.mark.slow
def test_fine_euler_matches_the_continuous_product_within_2_percent():
    decompositions, simulated = run("MSL", dt=0.01, record_every=10)
    for d, value in zip(decompositions, simulated):
        assert value == pytest.approx(predicted_amplification(d, OMEGA), rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["MPF", "CACC", "LCC-2-3-replace", "LCC-1-2-add"])
def test_rk4_at_the_paper_step_matches_the_continuous_product_within_2_percent(strategy):
    decompositions, simulated = run(strategy, dt=0.1, integrator="rk4")
    for d, value in zip(decompositions, simulated):
        assert value == pytest.approx(predicted_amplification(d, OMEGA), rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["MSL", "MPF", "LCC-1-2-add"])
def test_default_scheme_matches_the_discrete_prediction_and_shows_the_10_percent_gap(strategy):
    decompositions, simulated = run(strategy, dt=0.1)
    for d, value in zip(decompositions, simulated):
        assert value == pytest.approx(predicted_amplification(d, OMEGA, dt=0.1), rel=0.02)
    hdv_only = simulated[0] / predicted_amplification(decompositions[0], OMEGA)
    assert 0.85 < hdv_only < 0.93  # 50 OVM HDVs at 0.3 rad/s: about 10 % below the continuous product


def test_discrete_response_tends_to_the_continuous_one(paper_setup):
    omega = np.array([0.0, 0.1, 0.3, 1.0])
    for model in (subsystem_model(paper_setup, key) for key in Topology.mpf(4).subsystems()):
        exact = frequency_response(model.A, model.H, model.C, omega)
        assert np.allclose(semi_implicit_euler_response(model.A, model.H, model.C, omega, 1e-5), exact, rtol=1e-4)
        assert semi_implicit_euler_response(model.A, model.H, model.C, [0.0], 0.1)[0] == pytest.approx(1.0)
