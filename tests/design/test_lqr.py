"""LQR: gains against scipy and python-control, Bryson's rule, failure modes."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

import synthesis
from symplatoon import LQRDesign, assemble
from symplatoon.traffic.topology import Topology


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", range(2, 9))
def test_platoon_gain_matches_scipy_and_control(topology, m, paper_lin):
    plant = assemble(Topology.parse(topology, m), paper_lin)
    K = LQRDesign()(plant)
    Q, R = np.eye(2 * m), np.eye(1)
    P = scipy.linalg.solve_continuous_are(plant.A, plant.B, Q, R)
    np.testing.assert_allclose(K, plant.B.T @ P, rtol=1e-9, atol=1e-12)
    K_control, _, _ = control.lqr(plant.A, plant.B, Q, R)
    np.testing.assert_allclose(K, K_control, rtol=1e-7, atol=1e-10)
    assert np.all(np.linalg.eigvals(plant.A - plant.B @ K).real < 0)


def test_random_plants():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n, m = rng.integers(2, 7), rng.integers(1, 3)
        A, B = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        Q = np.diag(rng.uniform(0.1, 2.0, n))
        R = np.diag(rng.uniform(0.1, 2.0, m))
        result = synthesis.lqr(A, B, Q, R)
        K_control, S, E = control.lqr(A, B, Q, R)
        np.testing.assert_allclose(result.K, K_control, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(result.P, S, rtol=1e-6, atol=1e-9)
        assert result.riccati_residual < 1e-10
        assert np.all(result.closed_loop_poles.real < 0)


def test_double_integrator_closed_form():
    # Q = diag(q1, q2), R = r:  K = [sqrt(q1/r), sqrt((q2 + 2 sqrt(q1 r)) / r)]
    q1, q2, r = 3.0, 0.5, 4.0
    result = synthesis.lqr([[0, 1], [0, 0]], [[0], [1]], np.diag([q1, q2]), r)
    np.testing.assert_allclose(result.K, [[np.sqrt(q1 / r), np.sqrt((q2 + 2 * np.sqrt(q1 * r)) / r)]], rtol=1e-12)


def test_bryson_rule():
    Q, R = synthesis.bryson([2.0, 0.5], [4.0])
    np.testing.assert_allclose(np.diag(Q), [0.25, 4.0])
    np.testing.assert_allclose(R, [[1 / 16]])
    with pytest.raises(synthesis.DimensionError, match="x_max"):
        synthesis.bryson([1.0, -1.0], 1.0)
    design = LQRDesign(spacing_max=2.0, velocity_max=0.5, u_max=0.25)
    assert design.name == "LQR"


def test_bryson_design_changes_gain(paper_lin):
    plant = assemble(Topology.msl(3), paper_lin)
    loose = LQRDesign(u_max=4.0)(plant)
    tight = LQRDesign(u_max=0.25)(plant)
    assert np.linalg.norm(loose) > np.linalg.norm(tight)


def test_not_stabilizable():
    A = np.diag([1.0, -2.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(synthesis.NotStabilizableError, match="not stabilizable"):
        synthesis.lqr(A, B, np.eye(2), 1.0)


def test_not_detectable():
    A = np.diag([1.0, -2.0])
    B = np.ones((2, 1))
    with pytest.raises(synthesis.NotDetectableError, match="not detectable"):
        synthesis.lqr(A, B, np.diag([0.0, 1.0]), 1.0)


def test_shape_errors():
    with pytest.raises(synthesis.DimensionError, match=r"matrix B has the wrong shape; expected \(2, 1\), got \(3, 1\)"):
        synthesis.lqr(np.eye(2), np.ones((3, 1)), np.eye(2), 1.0)
    with pytest.raises(synthesis.DimensionError, match="R must be positive definite"):
        synthesis.lqr(-np.eye(2), np.eye(2), np.eye(2), -np.eye(2))
    with pytest.raises(synthesis.DimensionError, match="non-finite"):
        synthesis.lqr([[np.nan]], [[1.0]], [[1.0]], [[1.0]])
    assert issubclass(synthesis.DimensionError, ValueError)


def test_direct_weights(paper_lin):
    plant = assemble(Topology.mpf(3), paper_lin)
    K = LQRDesign(state_weights=(2.0, 0.5), input_weight=3.0)(plant)
    P = scipy.linalg.solve_continuous_are(plant.A, plant.B, np.diag([2.0, 0.5] * 3), [[3.0]])
    np.testing.assert_allclose(K, plant.B.T @ P / 3.0, rtol=1e-9)
    with pytest.raises(ValueError, match="input_weight must be > 0"):
        LQRDesign(input_weight=0.0)
    with pytest.raises(ValueError, match="state_weights"):
        LQRDesign(state_weights=(1.0,))
