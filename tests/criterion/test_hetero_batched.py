"""The expected sub-systems evaluate all their nodes at once: equal to the per-node loop it replaced."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from symplatoon.criterion.expectation import ExpectedSubsystem
from symplatoon.errors import ParameterError
from symplatoon.models.drivers import Uniform
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.delays import Delays
from symplatoon.traffic.topology import Platoon

BOX = {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0)}
DELAYS = Delays(hdv=0.3, cav=0.2, actuation=0.1)
#: 99 frequencies as the peak refinement asks them (rows of points): several blocks of nodes per sweep.
REFINEMENT = np.logspace(-2, 1, 99).reshape(3, 33)

CASES = {
    "MSL platoon, quadrature (729 nodes)": (TrafficSetup().with_drivers(BOX, nodes=3), Platoon(0, 3, "add")),
    "MPF platoon, Monte Carlo": (TrafficSetup().with_drivers(BOX, max_nodes=1, samples=60, seed=3), Platoon(2, 0, "add")),
    "delayed HDV, quadrature": (TrafficSetup(delays=DELAYS).with_drivers(BOX, nodes=5), "hdv"),
    "delayed MSL platoon, per-realization gains, Monte Carlo": (
        TrafficSetup(delays=DELAYS).with_drivers(BOX, max_nodes=1, samples=50, seed=1, gains="per-realization"),
        Platoon(0, 2, "add")),
    "delayed LCC platoon, quadrature": (TrafficSetup(delays=DELAYS).with_drivers(BOX, nodes=2), Platoon(1, 1, "replace")),
}


@cache
def _expected(case):
    return ExpectedSubsystem(*CASES[case])


def _per_node_log_moments(expected, omega):
    """The route before batching: one frequency response per node, then the weighted mean (and its error)."""
    flat = np.ravel(omega)
    logs = np.stack([np.log(np.abs(r.frequency_response(flat))) for r in expected.responses])
    mean = np.tensordot(expected.weights, logs, axes=1)
    se = np.zeros_like(mean) if expected.method == "quadrature" else \
        np.std(logs, axis=0, ddof=1) / np.sqrt(expected.weights.size)
    return mean.reshape(np.shape(omega)), se.reshape(np.shape(omega))


def _solve_per_frequency(response, omega):
    """``C (jw I - sum A_k e^{-jw tau_k})^-1 sum H_k e^{-jw tau_k}``, one dense solve per frequency."""
    terms = getattr(response, "terms", None) or [(0.0, response.A, response.H)]
    n = response.C.shape[1]
    out = []
    for w in omega:
        s = 1j * w
        M = s * np.eye(n) - sum(np.exp(-s * d) * A for d, A, _ in terms)
        out.append((response.C @ np.linalg.solve(M, sum(np.exp(-s * d) * H for d, _, H in terms)))[0, 0])
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_batched_log_moments_equal_the_per_node_loop(case):
    expected = _expected(case)
    for omega in (REFINEMENT, np.logspace(-4, 2, 300)):
        mean, se = expected.log_moments(omega)
        reference_mean, reference_se = _per_node_log_moments(expected, omega)
        assert mean.shape == np.shape(omega)
        assert np.abs(mean - reference_mean).max() <= 1e-12
        assert np.abs(se - reference_se).max() <= 1e-12
        assert se.any() == (expected.method == "monte carlo")


@pytest.mark.parametrize("case", list(CASES))
def test_batched_responses_equal_a_dense_solve_per_frequency(case):
    expected = _expected(case)
    omega = np.logspace(-3, 1.5, 7)
    nodes = np.linspace(0, expected.weights.size - 1, 4).astype(int)
    batched = expected._stack.frequency_responses(omega)
    for p in nodes:
        reference = _solve_per_frequency(expected.responses[p], omega)
        assert np.abs(batched[p] - reference).max() <= 1e-10 * np.abs(reference).max()


def test_more_frequencies_than_a_block_and_a_scalar_frequency():
    expected = ExpectedSubsystem(TrafficSetup().with_drivers(BOX, max_nodes=1, samples=5, seed=0), Platoon(0, 1, "add"))
    omega = np.logspace(-4, 2, 5000)  # past transfer._CHUNK: several frequency blocks per node
    mean, se = expected.log_moments(omega)
    reference_mean, reference_se = _per_node_log_moments(expected, omega)
    assert np.abs(mean - reference_mean).max() <= 1e-12 and np.abs(se - reference_se).max() <= 1e-12
    scalar, _ = expected.log_moments(0.3)
    assert scalar.shape == () and float(scalar) == pytest.approx(_per_node_log_moments(expected, 0.3)[0], abs=1e-12)


def test_negative_frequencies_are_refused():
    expected = ExpectedSubsystem(TrafficSetup().with_drivers(BOX, nodes=2), "hdv")
    with pytest.raises(ParameterError, match="omega must be"):
        expected.log_moments([0.1, -1.0])


@pytest.mark.parametrize("case", list(CASES))
def test_chain_batch_agrees_with_the_dense_route(case):
    """The expectation's chain batch (the default) against the Hessenberg sweeps / batched solves it replaced."""
    expected = _expected(case)
    assert expected._stack.chain is not None  # every node of these kinds is a chain
    omega = np.concatenate([np.logspace(-4, 2, 40), REFINEMENT.ravel()])
    chain = expected._stack.frequency_responses(omega, "chain")
    dense = expected._stack.frequency_responses(omega, "dense")
    assert np.abs(chain - dense).max() <= 1e-10 * np.abs(dense).max()
    for method in ("chain", "dense"):
        mean, se = expected.log_moments(omega, method)
        auto_mean, auto_se = expected.log_moments(omega)
        assert np.abs(mean - auto_mean).max() <= 1e-10 and np.abs(se - auto_se).max() <= 1e-10


def test_unknown_stack_method_is_refused():
    expected = ExpectedSubsystem(TrafficSetup().with_drivers(BOX, nodes=2), "hdv")
    with pytest.raises(ParameterError, match="method must be one of"):
        expected.log_moments([0.1], "qz")
