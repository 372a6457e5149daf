"""GeneralizedPlant: validation, LQR-weight output, closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis import DimensionError, GeneralizedPlant, psd_sqrt


def test_shapes_are_validated_and_named():
    good = dict(A=np.eye(2), Bw=np.ones((2, 1)), Bu=np.ones((2, 1)), Cz=np.eye(2), Dzu=np.zeros((2, 1)))
    GeneralizedPlant(**good)
    for name, bad in [("A", np.ones((2, 3))), ("Bw", np.ones((3, 1))), ("Bu", np.ones((1, 1))),
                      ("Cz", np.ones((2, 3))), ("Dzu", np.ones((2, 2)))]:
        with pytest.raises(DimensionError, match=f"matrix {name} "):
            GeneralizedPlant(**{**good, name: bad})
    with pytest.raises(DimensionError, match="expected \\(2, 1\\), got \\(3, 1\\)"):
        GeneralizedPlant(**{**good, "Bw": np.ones((3, 1))})
    with pytest.raises(DimensionError, match="non-finite"):
        GeneralizedPlant(**{**good, "A": [[np.nan, 0], [0, 1]]})


def test_frozen_and_read_only():
    plant = GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=1.0)
    with pytest.raises(AttributeError):
        plant.A = np.eye(1)  # type: ignore[misc]
    with pytest.raises(ValueError):
        plant.A[0, 0] = 3.0


def test_from_weights_reproduces_the_quadratic_cost():
    rng = np.random.default_rng(3)
    L = rng.standard_normal((3, 3))
    Q, R = L @ L.T, np.array([[2.0, 0.5], [0.5, 1.0]])
    plant = GeneralizedPlant.from_weights(A=rng.standard_normal((3, 3)), Bw=np.eye(3),
                                          Bu=rng.standard_normal((3, 2)), Q=Q, R=R)
    x, u = rng.standard_normal(3), rng.standard_normal(2)
    z = plant.Cz @ x + plant.Dzu @ u
    assert z @ z == pytest.approx(x @ Q @ x + u @ R @ u, rel=1e-12)
    assert plant.n_outputs == 5 and plant.n_inputs == 2 and plant.n_disturbances == 3


def test_weights_are_checked():
    with pytest.raises(DimensionError, match="positive semidefinite"):
        psd_sqrt(-np.eye(2), "Q")
    with pytest.raises(DimensionError, match="symmetric"):
        psd_sqrt([[1.0, 2.0], [0.0, 1.0]], "Q")
    with pytest.raises(DimensionError, match="R must be positive definite"):
        GeneralizedPlant.from_weights(A=-1.0, Bw=1.0, Bu=1.0, Q=1.0, R=0.0)


def test_closed_loop_and_keyword_only():
    plant = GeneralizedPlant.from_weights(A=[[0, 1], [0, 0]], Bw=[[0], [1]], Bu=[[0], [1]], Q=np.eye(2), R=1.0)
    loop = plant.closed_loop([[1.0, 2.0]])
    np.testing.assert_array_equal(loop.A, [[0, 1], [-1, -2]])
    np.testing.assert_array_equal(loop.C[-1], [-1.0, -2.0])
    with pytest.raises(DimensionError, match="matrix K"):
        plant.closed_loop([[1.0, 2.0, 3.0]])
    with pytest.raises(TypeError):
        GeneralizedPlant.from_weights(-1.0, 1.0, 1.0, 1.0, 1.0)  # type: ignore[misc]
