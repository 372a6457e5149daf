"""The LCC static-gain law, the affine head-to-tail structure, the one-point verdicts and the LCC grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

from symplatoon import ovm
from symplatoon.design.lqr import Design
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.design.static import StaticGainDesign, state_index, vehicle_ids
from symplatoon.lcc.affine import AffineResponse
from symplatoon.lcc.analysis import LCC_GRID, analyze_lcc
from symplatoon.linear.frequency import FrequencyGrid
from symplatoon.linear.state_space import frequency_response
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.responses import closed_loop
from symplatoon.traffic.topology import Platoon

SHAPES = [Platoon(2, 2, "add"), Platoon(1, 1, "add"), Platoon(0, 3, "add"), Platoon(3, 0, "add"), Platoon(1, 2, "add")]


@pytest.fixture(scope="module")
def setup():
    return TrafficSetup(hdv=ovm(s_min=5, s_max=35))


@pytest.fixture(scope="module")
def lin(setup):
    return setup.hdv_linearization


def test_the_lcc_setup_has_the_papers_alphas(lin):
    assert lin.alpha1 == pytest.approx(0.3 * math.pi) and lin.alpha2 == pytest.approx(1.5)
    assert lin.alpha3 == pytest.approx(0.9) and lin.s_eq == pytest.approx(20.0)


def test_no_gains_gives_the_fifth_power_of_the_hdv_peak(setup):
    result = analyze_lcc(Platoon(2, 2, "add"), setup)
    assert result.peak_magnitude == pytest.approx(1.126883, abs=5e-7)
    assert result.peak_frequency == pytest.approx(0.4512, abs=5e-5)
    assert result.plant_stable and not result.magnitude_bounded and result.low_frequency_coefficient > 0
    assert not result.string_stable


def test_monitoring_vehicle_minus_two_lowers_the_peak(setup):
    result = analyze_lcc(Platoon(2, 2, "add"), setup, design=StaticGainDesign({-2: (1.0, -1.0)}))
    assert result.peak_magnitude == pytest.approx(1.051334, abs=5e-7)
    assert result.peak_frequency == pytest.approx(0.3764, abs=5e-5)
    assert result.peak_db == 20.0 * math.log10(result.peak_magnitude)
    assert result.to_dict()["peak_db"] == result.peak_db and result.to_dict()["peak_magnitude"] == result.peak_magnitude


@pytest.mark.parametrize("gains", [{}, {1: (0.5, 0.5)}, {1: (-10.0, -10.0)}, {1: (-4.0, 6.0)}, {2: (8.0, 10.0)}])
def test_string_stable_is_magnitude_bounded_and_plant_stable(setup, gains):
    result = analyze_lcc(Platoon(2, 2, "add"), setup, design=StaticGainDesign(gains))
    assert result.string_stable == (result.magnitude_bounded and result.plant_stable)
    summary = result.to_dict()
    assert (summary["string_stable"], summary["magnitude_bounded"], summary["plant_stable"]) == (
        result.string_stable, result.magnitude_bounded, result.plant_stable)


def test_the_lcc_default_is_the_setups_hdv_at_its_velocity(lin):
    # TrafficSetup() holds ovm() at 15 m/s: the same alphas as the LCC papers' OVM, so the same numbers
    assert analyze_lcc(Platoon(2, 2, "add")) == analyze_lcc(Platoon(2, 2, "add"), TrafficSetup(hdv=ovm(s_min=5,
                                                                                                         s_max=35)))
    with pytest.raises(ParameterError, match="platoon must be a Platoon"):
        analyze_lcc(assemble(Platoon(2, 2, "add"), lin))
    with pytest.raises(ParameterError, match="setup must be a TrafficSetup"):
        analyze_lcc(Platoon(2, 2, "add"), lin)
    with pytest.raises(ParameterError, match="frequency_grid must be a FrequencyGrid"):
        analyze_lcc(Platoon(2, 2, "add"), frequency_grid=np.logspace(-3, 2, 251))


def test_the_peak_is_the_maximum_of_a_dense_sweep(setup, lin):
    plant = assemble(Platoon(1, 2, "add"), lin)
    design = StaticGainDesign({1: (0.4, -0.8), -1: (0.2, 0.3)})
    result = analyze_lcc(Platoon(1, 2, "add"), setup, design=design)
    loop = closed_loop(plant, design(plant))
    dense = np.abs(loop.frequency_response(np.logspace(-3, 2, 200_001)))
    assert result.peak_magnitude >= dense.max() - 1e-12
    assert result.peak_magnitude == pytest.approx(max(dense.max(), 1.0), rel=1e-8)
    assert result.spectral_abscissa == pytest.approx(loop.spectral_abscissa)


def test_the_design_is_a_design_and_converts_the_sign(lin):
    plant = assemble(Platoon(1, 1, "add"), lin)
    design = StaticGainDesign({-1: (0.5, 0.25), 1: (-2.0, 3.0)})
    assert isinstance(design, Design)
    K = design(plant)
    x = np.arange(1.0, 7.0)
    assert float((-K @ x)[0]) == pytest.approx(0.5 * x[0] + 0.25 * x[1] - 2.0 * x[4] + 3.0 * x[5])
    # the CAV keeps its HDV law: only its velocity row changes, by B u
    A_cl = plant.closed_loop_matrix(K)
    assert np.allclose(np.delete(A_cl, 3, axis=0), np.delete(plant.A, 3, axis=0))
    assert np.allclose(A_cl[3], plant.A[3] + np.array([0.5, 0.25, 0, 0, -2.0, 3.0]))


@pytest.mark.parametrize("gains, match", [
    ({3: (1.0, 0.0)}, r"vehicle id 3 is outside the platoon 1C1\+: expected an id in -1..1"),
    ({-2: (1.0, 0.0)}, r"vehicle id -2 is outside"),
    ({0.5: (1.0, 0.0)}, r"vehicle id must be an integer"),
    ({1: (1.0,)}, r"vehicle 1 needs \(mu, k\)"),
    ({1: (math.nan, 0.0)}, r"mu of vehicle 1 must be finite"),
])
def test_bad_gains_are_refused(lin, gains, match):
    with pytest.raises(ParameterError, match=match):
        StaticGainDesign(gains)(assemble(Platoon(1, 1, "add"), lin))


def test_a_repeated_vehicle_is_refused():
    with pytest.raises(ParameterError, match="vehicle id 1 is given twice"):
        StaticGainDesign([(1, 0.0, 0.0), (1, 1.0, 1.0)])


def test_the_replace_law_is_refused(lin):
    with pytest.raises(ParameterError, match="cav_law 'add'"):
        StaticGainDesign()(assemble(Platoon(1, 1, "replace"), lin))


def test_vehicle_ids_and_state_indices():
    shape = Platoon(2, 1, "add")
    assert list(vehicle_ids(shape)) == [-2, -1, 0, 1]
    assert [state_index(shape, v) for v in vehicle_ids(shape)] == [(0, 1), (2, 3), (4, 5), (6, 7)]


def _per_frequency_solve(plant, K, omega):
    """Independent route: one dense solve of the full closed loop per frequency."""
    A = plant.closed_loop_matrix(K)
    n = A.shape[0]
    return np.array([(plant.C @ np.linalg.solve(1j * w * np.eye(n) - A, plant.H))[0, 0] for w in omega])


@pytest.mark.parametrize("shape", SHAPES, ids=str)
def test_the_affine_form_matches_a_per_frequency_solve(lin, shape):
    rng = np.random.default_rng(sum(shape[:2]) + 10 * shape.ahead)
    plant = assemble(shape, lin)
    omega = np.logspace(-2, 1, 37)
    for vary in vehicle_ids(shape):
        others = {v: tuple(rng.uniform(-0.5, 0.5, 2)) for v in vehicle_ids(shape) if v != vary and rng.random() < 0.5}
        response = AffineResponse.of(plant, vary, StaticGainDesign(others))
        for mu, k in rng.uniform(-3, 3, (3, 2)):
            design = StaticGainDesign({**others, vary: (mu, k)})
            expected = _per_frequency_solve(plant, design(plant), omega)
            assert np.allclose(response.evaluate(omega, mu, k), expected, rtol=1e-9, atol=1e-12)
            hessenberg = frequency_response(plant.closed_loop_matrix(design(plant)), plant.H, plant.C, omega)
            assert np.allclose(hessenberg, expected, rtol=1e-9, atol=1e-12)
            assert np.allclose(response.characteristic(mu, k), np.poly(plant.closed_loop_matrix(design(plant))),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("vary", [-2, 0, 2])
def test_the_quadratic_forms_give_the_magnitude(lin, vary):
    plant = assemble(Platoon(2, 2, "add"), lin)
    response = AffineResponse.of(plant, vary)
    omega = np.logspace(-2, 1, 25)
    mu, k = 0.7, -1.3
    forms = response.quadratic_forms(omega, limit=1.0)
    z = np.array([1.0, mu, k, mu * mu, mu * k, k * k])
    n0, n1, n2, d1, d2 = response.coefficients(omega)
    expected = np.abs(n0 + mu * n1 + k * n2) ** 2 - np.abs(1 + mu * d1 + k * d2) ** 2
    assert np.allclose(z @ forms, expected, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("vary, gains", [(-2, (1.0, -1.0)), (0, (0.3, -0.2)), (1, (-0.4, 0.6)), (2, (0.1, 0.5))])
def test_the_low_frequency_form_has_the_coefficient_of_the_closed_loop(lin, vary, gains):
    plant = assemble(Platoon(2, 2, "add"), lin)
    response = AffineResponse.of(plant, vary)
    mu, k = gains
    design = StaticGainDesign({vary: gains})
    loop = closed_loop(plant, design(plant))
    d0 = 1.0 + mu * response.taylor(1)[3, 0] + k * response.taylor(1)[4, 0]
    z = np.array([1.0, mu, k, mu * mu, mu * k, k * k])
    assert float(z @ response.low_frequency_form()) / d0 ** 2 == pytest.approx(loop.low_frequency_coefficient,
                                                                                 rel=1e-8)


def test_a_singular_base_loop_has_no_low_frequency_expansion(lin):
    plant = assemble(Platoon(0, 1, "add"), lin)
    # mu_0 = -alpha1 cancels the CAV's own spacing term: a pole at s = 0
    response = AffineResponse.of(plant, 1, StaticGainDesign({0: (-lin.alpha1, 0.0)}))
    with pytest.raises(AnalysisError, match="pole at s = 0"):
        response.low_frequency_form()


def _old_peak_search(omega_min=1e-3, omega_max=100.0, points_per_decade=50, zoom=16, levels=2):
    """The grids of the former ``lcc.PeakSearch``: ceil(decades * points_per_decade) intervals of zoom**levels."""
    intervals = max(1, math.ceil(math.log10(omega_max / omega_min) * points_per_decade - 1e-9))
    finest = np.logspace(math.log10(omega_min), math.log10(omega_max), intervals * zoom ** levels + 1)
    return finest, finest[::zoom ** levels]


@pytest.mark.parametrize("old, new", [
    ({}, LCC_GRID),
    ({"points_per_decade": 5}, FrequencyGrid(omega_min=1e-3, n_omega=26)),
    ({"points_per_decade": 5, "zoom": 2, "levels": 1}, FrequencyGrid(omega_min=1e-3, n_omega=26, zoom=2, levels=1)),
    ({"points_per_decade": 2, "omega_min": 0.1, "omega_max": 10.0}, FrequencyGrid(omega_min=0.1, omega_max=10.0,
                                                                                 n_omega=5)),
])
def test_the_frequency_grid_reproduces_the_old_peak_search_exactly(old, new):
    finest, coarse = _old_peak_search(**old)
    assert np.array_equal(new.finest, finest) and np.array_equal(new.omega, coarse)
    assert np.array_equal(new.finest[::new.stride], new.omega)
    assert new.stride == old.get("zoom", 16) ** old.get("levels", 2)


def test_the_lcc_grid_is_the_old_peak_search_default():
    assert (LCC_GRID.omega_min, LCC_GRID.omega_max, LCC_GRID.n_omega) == (1e-3, 100.0, 251)
    assert (LCC_GRID.zoom, LCC_GRID.levels, LCC_GRID.tolerance_db) == (16, 2, 1e-6)
    assert LCC_GRID.magnitude_limit == 10.0 ** (1e-6 / 20.0)
    with pytest.raises(ParameterError, match="omega_max must be > 1"):
        FrequencyGrid(omega_min=1.0, omega_max=0.5)
    with pytest.raises(ParameterError, match="levels must be <= 4"):
        FrequencyGrid(levels=5)
