"""The vectorized linearization of many drivers: equal to the scalar model's, and naming the driver that fails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from symplatoon.errors import EquilibriumError, ParameterError
from symplatoon.models import idm, ovm
from symplatoon.models.vectorized import VectorLinearizer


@pytest.mark.slow
def test_vectorized_linearization_matches_the_scalar_model():
    rng = np.random.default_rng(3)
    a, b, s = rng.uniform(0.5, 0.7, 3), rng.uniform(0.8, 1.0, 3), rng.uniform(30.0, 40.0, 3)
    lins = VectorLinearizer(ovm()).linearize(15.0, alpha=a, beta=b, s_max=s)
    for i in range(3):
        ref = ovm().with_parameters(alpha=a[i], beta=b[i], s_max=s[i]).linearize(15.0)
        got = lins.at(i)
        for name in ("alpha1", "alpha2", "alpha3"):
            assert getattr(got, name) == pytest.approx(getattr(ref, name), abs=1e-12)
        assert got.s_eq == pytest.approx(ref.s_eq, rel=1e-13)


def test_vectorized_linearization_with_an_unbounded_spacing_range():
    lins = VectorLinearizer(idm()).linearize(12.0, T=[1.2, 1.8])
    for i, T in enumerate((1.2, 1.8)):
        ref = idm().with_parameters(T=T).linearize(12.0)
        assert lins.at(i).alphas == pytest.approx(ref.alphas, abs=1e-12)
        assert lins.s_eq[i] == pytest.approx((2.0 + 12 * T) / math.sqrt(1 - (12 / 30) ** 4), rel=1e-12)


def test_a_driver_outside_its_range_or_without_equilibrium_is_named():
    with pytest.raises(ParameterError, match=r"driver 1 \(alpha=-0.1\).*alpha must be > 0; got -0.1"):
        VectorLinearizer(ovm()).linearize(15.0, alpha=[0.5, -0.1])
    with pytest.raises(EquilibriumError, match=r"driver 2 \(v_max=12\).*no equilibrium at v = 15"):
        VectorLinearizer(ovm()).linearize(15.0, v_max=[30.0, 20.0, 12.0])
    with pytest.raises(ParameterError, match="violates the constraint"):
        VectorLinearizer(ovm()).linearize(15.0, s_max=[1.0])
