"""Gain-region maps: plant stability by Routh-Hurwitz, the magnitude bound by quadratic forms with refinement."""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from symplatoon import ovm
from symplatoon.errors import ParameterError
from symplatoon.design.static import StaticGainDesign
from symplatoon.lcc.analysis import LCC_GRID, analyze_lcc
from symplatoon.lcc.regions import axis_size, grid_axis, hurwitz, region_map
from symplatoon.linear.state_space import spectral_abscissa
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.topology import Platoon

AXIS = np.linspace(-10.0, 10.0, 41)
SHAPE = Platoon(2, 2, "add")
SETUP = TrafficSetup(hdv=ovm(s_min=5, s_max=35))


@pytest.fixture(scope="module")
def plant():
    return SETUP.plant(SHAPE)


def test_hurwitz_agrees_with_eigenvalues_on_random_polynomials():
    rng = np.random.default_rng(3)
    for degree in (1, 2, 5, 10):
        roots = rng.normal(-0.3, 1.0, (400, degree)) + 1j * 0
        polys = np.array([np.real(np.poly(r)) for r in roots])
        assert np.array_equal(hurwitz(polys), np.all(roots.real < 0, axis=1))
        # complex pairs too
        pairs = rng.normal(-0.2, 1.0, (400, 2)) + 1j * rng.normal(0, 2, (400, 2))
        polys = np.array([np.real(np.poly(np.concatenate([p, p.conj()]))) for p in pairs])
        assert np.array_equal(hurwitz(polys), np.all(pairs.real < 0, axis=1))


@pytest.mark.parametrize("vary", [0, 1, 2])
def test_plant_stability_agrees_with_eigenvalues_on_random_points(plant, vary):
    rng = np.random.default_rng(vary)
    mu, k = rng.uniform(-10, 10, 60), rng.uniform(-10, 10, 60)
    region = region_map(SHAPE, vary, mu, k, SETUP, design=StaticGainDesign({-1: (0.2, 0.1)}))
    checked = 0
    for i in range(mu.size):
        for j in range(0, k.size, 7):
            design = StaticGainDesign({-1: (0.2, 0.1), vary: (mu[i], k[j])})
            abscissa = spectral_abscissa(plant.closed_loop_matrix(design(plant)))
            if abs(abscissa) > 1e-6:
                checked += 1
                assert region.plant_stable[i, j] == (abscissa < 0), (mu[i], k[j], abscissa)
    assert checked > 400 and 0 < region.plant_stable_fraction < 1


@pytest.mark.slow
@pytest.mark.parametrize("vary", [-2, -1, 0, 1, 2])
def test_map_verdicts_agree_with_the_one_point_analysis(plant, vary):
    region = region_map(SHAPE, vary, AXIS, AXIS, SETUP)
    for i in range(0, AXIS.size, 4):
        for j in range(0, AXIS.size, 4):
            result = analyze_lcc(SHAPE, SETUP, design=StaticGainDesign({vary: (AXIS[i], AXIS[j])}))
            assert region.magnitude_bounded[i, j] == result.magnitude_bounded, (AXIS[i], AXIS[j],
                                                                                 result.peak_magnitude)
            assert region.plant_stable[i, j] == result.plant_stable
            assert region.string_stable[i, j] == result.string_stable


def test_string_stable_is_magnitude_bounded_and_plant_stable():
    region = region_map(SHAPE, 1, AXIS, AXIS, SETUP)
    assert np.array_equal(region.string_stable, region.magnitude_bounded & region.plant_stable)
    formal = region.magnitude_bounded & ~region.plant_stable  # the LCC papers' shaded hatched corners
    assert formal.any() and not region.string_stable[formal].any()
    assert region.string_stable_fraction < region.magnitude_bounded_fraction
    summary = region.to_dict()
    assert summary["string_stable_fraction"] == summary["both_fraction"] == region.string_stable_fraction
    assert summary["magnitude_bounded_fraction"] == region.magnitude_bounded_fraction
    assert summary["plant_stable_fraction"] == region.plant_stable_fraction
    i, j = np.argwhere(formal)[0]
    result = analyze_lcc(SHAPE, SETUP, design=StaticGainDesign({1: (AXIS[i], AXIS[j])}))
    assert result.magnitude_bounded and not result.plant_stable and not result.string_stable


def test_monitoring_ahead_never_changes_plant_stability(plant):
    # the HDVs ahead do not react to the CAV: their gains feed forward only
    assert region_map(SHAPE, -2, AXIS, AXIS, SETUP).plant_stable.all()


def test_refinement_recovers_the_verdicts_of_a_dense_grid(plant):
    dense = region_map(SHAPE, 2, AXIS, AXIS, SETUP)
    five = dataclasses.replace(LCC_GRID, n_omega=26)  # 5 per decade
    coarse = region_map(SHAPE, 2, AXIS, AXIS, SETUP, frequency_grid=five)
    unrefined = region_map(SHAPE, 2, AXIS, AXIS, SETUP, frequency_grid=dataclasses.replace(five, zoom=2, levels=1))
    assert np.array_equal(dense.magnitude_bounded, coarse.magnitude_bounded)
    assert (unrefined.magnitude_bounded & ~dense.magnitude_bounded).sum() > 10  # the coarse grid alone misses peaks


@pytest.mark.slow
def test_the_done_when_fraction(plant):
    axis = grid_axis(-10.0, 10.0, 0.02)
    region = region_map(SHAPE, -2, axis, axis, SETUP)
    assert region.magnitude_bounded.shape == (1001, 1001)
    assert region.magnitude_bounded_fraction == pytest.approx(0.0458, abs=1e-3)
    assert region.string_stable_fraction == region.magnitude_bounded_fraction  # plant stable everywhere


def test_executor_and_chunking_do_not_change_the_map(plant):
    plain = region_map(SHAPE, 1, AXIS, AXIS, SETUP, design=StaticGainDesign({-2: (1.0, -1.0)}))
    with ThreadPoolExecutor(2) as pool:
        pooled = region_map(SHAPE, 1, AXIS, AXIS, SETUP, design=StaticGainDesign({-2: (1.0, -1.0)}),
                            executor=pool, chunk_points=100)
    assert np.array_equal(plain.magnitude_bounded, pooled.magnitude_bounded)
    assert np.array_equal(plain.plant_stable, pooled.plant_stable)
    assert plain.gains == ((-2, 1.0, -1.0),) and plain.vary == 1


def test_a_gain_given_to_the_varied_vehicle_is_ignored(plant):
    a = region_map(SHAPE, 1, AXIS[:5], AXIS[:5], SETUP, design=StaticGainDesign({1: (5.0, 5.0)}))
    b = region_map(SHAPE, 1, AXIS[:5], AXIS[:5], SETUP)
    assert np.array_equal(a.magnitude_bounded, b.magnitude_bounded) and a.gains == ()


def test_grid_axis_includes_both_ends():
    assert grid_axis(-10, 10, 0.02).size == axis_size(-10, 10, 0.02) == 1001
    axis = grid_axis(0.0, 1.0, 0.3)
    assert axis.tolist() == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.0])


@pytest.mark.parametrize("low, high, step, match", [
    (1.0, 1.0, 0.1, "expected LO < HI; got LO = 1, HI = 1"),
    (2.0, 1.0, 0.1, "expected LO < HI"),
    (0.0, 1.0, 0.0, "the step must be > 0; got 0"),
    (0.0, 1.0, -0.5, "the step must be > 0"),
])
def test_bad_axes_are_refused(low, high, step, match):
    with pytest.raises(ParameterError, match=match):
        grid_axis(low, high, step, name="--mu-range")


def test_a_plant_or_a_driver_population_is_refused(plant):
    from symplatoon.models.drivers import Uniform

    with pytest.raises(ParameterError, match="platoon must be a Platoon"):
        region_map(plant, 1, AXIS, AXIS)
    with pytest.raises(ParameterError, match="heterogeneous drivers"):
        region_map(SHAPE, 1, AXIS, AXIS, SETUP.with_drivers({"alpha": Uniform(0.5, 0.7)}))
    with pytest.raises(ParameterError, match="design must be a StaticGainDesign"):
        region_map(SHAPE, 1, AXIS, AXIS, SETUP, design={-1: (0.1, 0.1)})


def test_vary_outside_the_platoon_is_refused(plant):
    with pytest.raises(ParameterError, match="vary: vehicle id 3 is outside the platoon 2C2"):
        region_map(SHAPE, 3, AXIS, AXIS, SETUP)


def test_save_and_plot(plant, tmp_path):
    region = region_map(SHAPE, 1, AXIS, AXIS, SETUP)
    region.save(tmp_path / "region.npz")
    data = np.load(tmp_path / "region.npz")
    assert np.array_equal(data["magnitude_bounded"], region.magnitude_bounded) and np.array_equal(data["mu"], AXIS)
    assert np.array_equal(data["string_stable"], region.string_stable)
    assert np.array_equal(data["plant_stable"], region.plant_stable)
    ax = region.plot()
    assert ax.get_xlabel() == "$\\mu_{1}$" and ax.get_ylabel() == "$k_{1}$"
    assert any("///" in (getattr(c, "hatches", None) or ()) for c in ax.collections)  # plant-unstable part


def test_the_progress_bar_counts_the_points_and_changes_nothing(plant, capsys):
    quiet = region_map(SHAPE, 1, AXIS, AXIS, SETUP, chunk_points=200)
    assert capsys.readouterr().err == ""
    with ThreadPoolExecutor(2) as pool:
        for executor in (None, pool):
            shown = region_map(SHAPE, 1, AXIS, AXIS, SETUP, chunk_points=200, executor=executor, progress=True)
            err = capsys.readouterr().err
            assert "region map" in err and f"0/{AXIS.size ** 2} [" in err  # the total is the grid's points
            assert np.array_equal(shown.magnitude_bounded, quiet.magnitude_bounded)
            assert np.array_equal(shown.plant_stable, quiet.plant_stable)
