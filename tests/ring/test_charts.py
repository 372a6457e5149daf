"""Ring stability charts: the verdict at every grid point against independent criteria (Hurwitz for the
complex quadratic of every mode; the argument principle for the delayed dense ring), the boundary
located between grid points, the plot, and bad input."""

import numpy as np
import pytest

from symplatoon.errors import ParameterError
from symplatoon.linear.quasipolynomial import winding_number
from symplatoon.models import Linearization, idm, ovm
from symplatoon.ring.charts import RingStabilityChart, ring_stability_chart
from symplatoon.ring.delayed import reduced_delay_terms
from symplatoon.ring.plant import RingRoad
from symplatoon.traffic.delays import Delays

FLOW_IDM = dict(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0)


def hurwitz_ring(lin, n):
    """Every mode but the conserved one decays: s^2 + (b1 + i b2) s + (c1 + i c2) is Hurwitz iff
    b1 > 0 and b1^2 c1 + b1 b2 c2 - c2^2 > 0 (complex Routh-Hurwitz); mode 0's root is -(a2 - a3)."""
    a1, a2, a3 = lin.alphas
    if not a2 - a3 > 0:
        return False
    for k in range(1, n):
        cz = np.exp(-2j * np.pi * k / n)
        b, c = a2 - a3 * cz, a1 * (1 - cz)
        if not (b.real > 0 and b.real**2 * c.real + b.real * b.imag * c.imag - c.imag**2 > 0):
            return False
    return True


def test_alpha_beta_chart_agrees_with_routh_hurwitz_at_every_point():
    model = ovm(s_min=5.0, s_max=35.0)
    ring = RingRoad(20, hdv=model, s_eq=20.0)
    alphas, betas = np.linspace(0.2, 1.6, 8), np.linspace(0.2, 1.6, 8)
    chart = ring_stability_chart(ring, "alpha", alphas, "beta", betas)
    assert chart.abscissa.shape == (8, 8) and chart.methods == ("closed form",)
    # the OVM's alphas by hand: a1 = alpha V'(s*), a2 = alpha + beta, a3 = beta; V(s*) = v* fixes V'
    v_prime = model.linearize(ring.equilibrium.v_eq).alpha1 / model.values["alpha"]
    for j, beta in enumerate(betas):
        for i, alpha in enumerate(alphas):
            lin = Linearization(alpha1=alpha * v_prime, alpha2=alpha + beta, alpha3=beta, s_eq=20.0, v_eq=15.0)
            assert chart.stable[j, i] == hurwitz_ring(lin, 20), (alpha, beta)
    assert 0 < chart.stable.sum() < 64  # the boundary crosses the grid


def test_a_model_built_for_one_point_agrees_with_the_vectorized_linearization():
    model = ovm(s_min=5.0, s_max=35.0)
    chart = ring_stability_chart(RingRoad(20, hdv=model, s_eq=20.0), "alpha", [0.4, 0.9], "beta", [0.7, 1.1])
    one = ring_stability_chart(RingRoad(20, hdv=model.with_parameters(alpha=0.9, beta=0.7), s_eq=20.0),
                               "n_vehicles", [20], "tau", [0.0])
    assert one.abscissa[0, 0] == pytest.approx(chart.abscissa[0, 1], abs=1e-12)


def test_the_boundary_lies_between_grid_points_where_the_long_ring_condition_says():
    """For a long ring the boundary in beta is the classical a2^2 - a3^2 - 2 a1 = 0: alpha + 2 beta = 2 V'."""
    model = ovm(s_min=5.0, s_max=35.0)
    ring = RingRoad(400, hdv=model, s_eq=20.0)
    betas = np.linspace(0.9, 1.6, 15)
    chart = ring_stability_chart(ring, "alpha", [0.6], "beta", betas)
    v_prime = model.linearize(ring.equilibrium.v_eq).alpha1 / model.values["alpha"]
    beta_star = (2 * v_prime - 0.6) / 2  # margin = alpha (alpha + 2 beta - 2 V')
    column = chart.stable[:, 0]
    first = int(np.argmax(column))
    assert not column[:first].any() and column[first:].all()
    assert betas[first - 1] < beta_star <= betas[first]


@pytest.mark.parametrize("n", [5, 6])
def test_n_tau_chart_agrees_with_the_argument_principle(n):
    ring = RingRoad(n, hdv=idm(**FLOW_IDM), s_eq=230.0 / 22 - 5.0)
    taus = [0.0, 0.2, 0.4, 0.6, 0.8]
    chart = ring_stability_chart(ring, "tau", taus, "n_vehicles", [n])
    assert chart.stable[0].any() and not chart.stable[0].all()
    for i, tau in enumerate(taus):
        if tau == 0.0:
            continue
        terms = reduced_delay_terms(ring.plant, None, Delays(hdv=tau))
        unstable = winding_number(terms, real=(0.0, 4.0), imag=(-8.0, 8.0))
        assert chart.stable[0, i] == (unstable == 0), tau


def test_mixed_ring_chart_takes_the_dense_routes_and_fixed_delays_stay():
    ring = RingRoad(6, (0,), hdv=ovm(), s_eq=17.0, cav_law="add")
    K = np.zeros((1, 12))
    chart = ring_stability_chart(ring, "beta", [0.5, 1.5], "tau", [0.0, 0.2], K=K, delays=Delays(cav=0.1))
    assert set(chart.methods) == {"dense", "delayed"}
    hdv_only = ring_stability_chart(RingRoad(6, hdv=ovm(), s_eq=17.0), "beta", [0.5, 1.5], "tau", [0.0, 0.2])
    np.testing.assert_allclose(chart.abscissa, hdv_only.abscissa, atol=1e-8)  # "add" CAV with K = 0: the HDV ring


def test_points_without_equilibrium_are_nan_with_their_reason():
    ring = RingRoad(6, hdv=ovm(), s_eq=17.0)
    chart = ring_stability_chart(ring, "s_eq", [17.0, 40.0], "n_vehicles", [6, 8])
    assert np.isnan(chart.abscissa[:, 1]).all() and not np.isnan(chart.abscissa[:, 0]).any()
    assert len(chart.failures) == 2 and "equilibrium" in chart.failures[0][2]
    assert chart.to_dict()["spectral_abscissa"][0][1] is None


def test_plot_draws_the_map_and_the_boundary():
    import matplotlib

    matplotlib.use("Agg")
    ring = RingRoad(20, hdv=ovm(s_min=5.0, s_max=35.0), s_eq=20.0)
    chart = ring_stability_chart(ring, "alpha", np.linspace(0.2, 1.6, 5), "beta", np.linspace(0.2, 1.6, 5))
    ax = chart.plot()
    assert ax.get_xlabel() == "alpha" and len(ax.collections) >= 2  # the mesh and the zero contour
    assert isinstance(chart, RingStabilityChart) and chart.to_frame().shape == (25, 4)


@pytest.mark.parametrize("args, message", [
    (("gamma", [1.0], "tau", [0.0]), "x must be one of"),
    (("tau", [1.0], "tau", [0.0]), "two different quantities"),
    (("length", [100.0], "s_eq", [17.0]), "cannot both define the equilibrium"),
    (("n_vehicles", [4.5], "tau", [0.0]), "n_vehicles must be an integer"),
    (("n_vehicles", [1], "tau", [0.0]), "n_vehicles must be >= 2"),
    (("alpha", [], "tau", [0.0]), "alpha values must hold at least one number"),
    (("alpha", "0.5", "tau", [0.0]), "alpha values must be a sequence"),
    (("alpha", [0.5], "tau", [-0.1]), "tau must be >= 0"),
])
def test_bad_input_names_the_argument(args, message):
    with pytest.raises(ParameterError, match=message):
        ring_stability_chart(RingRoad(6, hdv=ovm(), s_eq=17.0), *args)
