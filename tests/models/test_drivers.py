"""Driver distributions, seeded draws and quadrature nodes; per-member linearizations of a platoon."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from symplatoon.models.drivers import DriverPopulation, Fixed, Normal, Uniform
from symplatoon.errors import ParameterError
from symplatoon.models import ovm
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.topology import Platoon


def test_draws_are_seeded_shaped_and_cycled():
    population = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "s_max": Fixed((38.0, 31.0, 35.0))})
    one, again = population.draw(7, seed=4, n_runs=3), population.draw(7, seed=4, n_runs=3)
    assert one["alpha"].shape == (3, 7) and np.array_equal(one["alpha"], again["alpha"])
    assert not np.array_equal(one["alpha"][0], one["alpha"][1])
    assert one["s_max"][2].tolist() == [38.0, 31.0, 35.0, 38.0, 31.0, 35.0, 38.0]
    assert population.draw(4)["alpha"].shape == (4,)


def test_quadrature_nodes_integrate_exactly():
    x, w = Uniform(0.5, 0.7).nodes(3)
    assert float(w @ x**4) == pytest.approx(quad(lambda t: t**4, 0.5, 0.7)[0] / 0.2, rel=1e-13)
    x, w = Normal(1.0, 0.2).nodes(4)
    assert float(w @ (x - 1.0) ** 2) == pytest.approx(0.04, rel=1e-12)
    x, w = Normal(1.0, 0.2, low=0.9, high=1.3).nodes(8)
    assert x.min() > 0.9 and x.max() < 1.3
    from scipy.stats import truncnorm
    assert float(w @ x) == pytest.approx(truncnorm.mean(-0.5, 1.5, loc=1.0, scale=0.2), rel=1e-6)
    values, weights = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Uniform(0.8, 1.0)}).driver_nodes()
    assert weights.size == 9 and float(weights @ (values["alpha"] * values["beta"])) == pytest.approx(0.54, rel=1e-12)


def test_bad_populations_name_the_argument():
    with pytest.raises(ParameterError, match="no parameter gamma"):
        DriverPopulation(ovm(), {"gamma": Uniform(0.0, 1.0)})
    with pytest.raises(ParameterError, match="same length"):
        DriverPopulation(ovm(), {"alpha": Fixed((0.5, 0.6)), "beta": Fixed((0.9,))})
    with pytest.raises(ParameterError, match="must be Fixed, Uniform or Normal"):
        DriverPopulation(ovm(), {"alpha": (0.5, 0.7)})
    with pytest.raises(ParameterError, match="high must be >= 0.7"):
        Uniform(0.7, 0.5)


def test_per_member_linearizations_of_a_platoon():
    nominal = ovm().linearize(15.0)
    same = assemble(Platoon(2, 1, "add"), nominal, [nominal] * 3)
    assert np.array_equal(same.A, assemble(Platoon(2, 1, "add"), nominal).A)
    slow = ovm(alpha=0.4).linearize(15.0)
    plant = assemble(Platoon(1, 1, "replace"), nominal, [slow, nominal])
    assert plant.A[1].tolist() == [slow.alpha1, -slow.alpha2, 0.0, 0.0, 0.0, 0.0]
    assert plant.A[3].tolist() == [0.0] * 6  # the CAV replaces its law
    assert plant.H[1, 0] == slow.alpha3
    with pytest.raises(ParameterError, match="members must be 2 Linearization"):
        assemble(Platoon(1, 1, "add"), nominal, [slow])
