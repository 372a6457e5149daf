"""Newton-Kleinman LQR and the sign-function Lyapunov solver against the QZ Riccati solve and Bartels-Stewart.

The references are independent routes: :func:`scipy.linalg.solve_continuous_lyapunov`
(Bartels-Stewart, Schur form) for :func:`lyapunov_sign`, and :func:`synthesis.lqr` (QZ of the
extended pencil, :func:`scipy.linalg.solve_continuous_are`) for :func:`lqr_newton`; and the
closed forms of the double integrator (``K = [1, sqrt(3)]``) and of a scalar plant.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from synthesis import lqr
from synthesis.errors import DimensionError, NotStableError, SolverError
from synthesis.lqr import _SIGN_FROM, lqr_newton, lyapunov_sign


def random_hurwitz(rng: np.random.Generator, n: int) -> np.ndarray:
    A = rng.normal(size=(n, n))
    return A - (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.1, 1.0)) * np.eye(n)


@pytest.mark.parametrize("n", [1, 3, 10, 60])
def test_lyapunov_sign_matches_bartels_stewart(n):
    rng = np.random.default_rng(n)
    A = random_hurwitz(rng, n)
    W = rng.normal(size=(n, n))
    W = W @ W.T + np.eye(n)
    P = lyapunov_sign(A, W)
    reference = scipy.linalg.solve_continuous_lyapunov(A.T, -W)
    assert np.abs(P - reference).max() <= 1e-10 * np.abs(reference).max()
    assert np.linalg.norm(A.T @ P + P @ A + W) <= 1e-12 * np.linalg.norm(W) * max(1.0, np.linalg.cond(A))
    assert np.array_equal(P, P.T)


def test_lyapunov_sign_scalar_closed_form():
    # -2 a p + w = 0 for a x' = -a x:  p = w / (2 a)
    assert abs(lyapunov_sign([[-4.0]], [[3.0]])[0, 0] - 3.0 / 8.0) < 1e-15


@pytest.mark.parametrize("A", [np.diag([-1.0, 0.5]), np.array([[0.0, 1.0], [-1.0, 0.0]]), np.zeros((2, 2))],
                         ids=["unstable", "imaginary-axis pair", "zero"])
def test_lyapunov_sign_refuses_a_non_hurwitz_matrix(A):
    # an eigenvalue in the right half plane or at 0: NotStableError; on the axis the iteration never settles
    with pytest.raises((NotStableError, SolverError)):
        lyapunov_sign(A, np.eye(2))


def test_lqr_newton_double_integrator_closed_form():
    for K0 in ([[1.0, 1.0]], [[10.0, 0.5]], [[0.2, 3.0]]):
        result = lqr_newton([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0, K0)
        assert np.abs(result.K - [[1.0, np.sqrt(3.0)]]).max() < 1e-13
        assert np.abs(result.P - [[np.sqrt(3.0), 1.0], [1.0, np.sqrt(3.0)]]).max() < 1e-13


def check_against_qz(A, B, Q, R, start):
    reference = lqr(A, B, Q, R)
    assert np.max(np.linalg.eigvals(A - B @ start).real) < 0
    result = lqr_newton(A, B, Q, R, start)
    assert np.abs(result.K - reference.K).max() <= 1e-10 * np.abs(reference.K).max()
    assert np.abs(result.P - reference.P).max() <= 1e-10 * np.abs(reference.P).max()
    assert result.riccati_residual < 1e-12
    assert np.max(result.closed_loop_poles.real) < 0


@pytest.mark.parametrize("seed", range(4))
def test_lqr_newton_matches_the_qz_riccati_solve_on_random_plants(seed):
    rng = np.random.default_rng(seed)
    n = 4 + 2 * seed
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, 2))
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    R = np.diag([1.0, 0.3])
    K = lqr(A, B, Q, R).K
    check_against_qz(A, B, Q, R, K * (1.0 + 0.01 * rng.normal(size=K.shape)))  # a neighbor's gain


@pytest.mark.parametrize("m", [10, _SIGN_FROM // 2, 35])  # n = 20, 48, 70: both Lyapunov routes (sign from n = 48)
def test_lqr_newton_matches_the_qz_riccati_solve_on_platoons(m, paper_lin):
    from symplatoon.traffic.plant import assemble
    from symplatoon.traffic.topology import Topology

    for topology in (Topology.msl(m), Topology.mpf(m)):
        plant = assemble(topology, paper_lin)
        K = lqr(plant.A, plant.B, np.eye(plant.n_states), 1.0).K
        start = K * (1.0 + 0.02 * np.cos(np.arange(K.size)))
        check_against_qz(plant.A, plant.B, np.eye(plant.n_states), np.array([[1.0]]), start)


def test_lqr_newton_refuses_a_destabilizing_start():
    with pytest.raises(NotStableError, match="K0 must stabilize"):
        lqr_newton([[1.0]], [[1.0]], [[1.0]], 1.0, [[0.5]])  # 1 - 0.5 > 0
    with pytest.raises(NotStableError, match="K0 must stabilize"):
        n = _SIGN_FROM
        lqr_newton(np.eye(n), np.ones((n, 1)), np.eye(n), 1.0, np.zeros((1, n)))


def test_lqr_newton_validates_its_arguments():
    with pytest.raises(DimensionError, match="K0"):
        lqr_newton([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), 1.0, [[1.0, 1.0, 1.0]])
    with pytest.raises(DimensionError, match="symmetric"):
        lqr_newton([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 1.0], [0.0, 1.0]], 1.0, [[1.0, 1.0]])
    with pytest.raises(DimensionError, match="positive definite"):
        lqr_newton([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), -1.0, [[1.0, 1.0]])


@pytest.mark.parametrize("n", [1, 2, 5, 16, 47])
def test_the_lean_lyapunov_solve_is_scipys(n):
    """lqr_newton's Bartels-Stewart solve (scipy's LAPACK steps without its checks) against scipy and the residual."""
    from synthesis.lqr import _lyapunov

    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n)) - (np.sqrt(n) + 1.0) * np.eye(n)
    W = rng.normal(size=(n, n))
    W = W @ W.T
    X = _lyapunov(A.T, -W)
    reference = scipy.linalg.solve_continuous_lyapunov(A.T, -W)
    assert np.abs(X - reference).max() <= 1e-12 * np.abs(reference).max()
    assert np.abs(A.T @ X + X @ A + W).max() <= 1e-10 * np.abs(W).max()
