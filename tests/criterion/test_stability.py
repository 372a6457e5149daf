"""String-stability criterion: mixture weights, aggregate magnitude, verdict, critical rates."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplatoon import (
    FrequencyGrid,
    ParameterError,
    StringStabilityAnalysis,
    Topology,
    TrafficSetup,
    cacc,
    critical_penetration,
    ovm,
    string_stability,
)
from symplatoon.optimal.options import OptimizationOptions

GRID = FrequencyGrid()  # the criterion's defaults


@settings(max_examples=300, deadline=None)
@given(p=st.floats(0.0, 1.0), ahead=st.integers(0, 20), behind=st.integers(0, 20), law=st.sampled_from(["replace", "add"]))
def test_weights_cover_every_vehicle(p, ahead, behind, law):
    w = Topology(ahead, behind, law).weights(p)
    assert w.expected_vehicles == pytest.approx(1.0, abs=1e-12)
    assert w.expected_cavs == pytest.approx(p, abs=1e-12)


@pytest.mark.parametrize("topology, expected", [
    (Topology.msl(4), 0.3), (Topology.mpf(4), 0.4), (Topology.cacc(), 0.5), (Topology.msl(6), 0.2),
    (Topology.msl(8), 0.2),
])
def test_paper_fig2_reading(topology, expected, paper_setup):
    result = StringStabilityAnalysis(topology, paper_setup).critical_penetration()
    assert result.grid_critical == pytest.approx(expected)
    assert result.monotone
    assert result.critical <= expected


@pytest.mark.parametrize("topology", [Topology.msl(5), Topology.mpf(4), Topology.lcc(1, 2, "add"),
                                      Topology.lcc(2, 1, "replace")], ids=lambda t: t.label)
def test_aggregate_matches_python_control_route(topology, paper_setup):
    """N * sum_k p_k 20 log10|G_k| recomputed with control.lqr / control.ss / frequency_response on the same grid."""
    p = 0.25
    result = StringStabilityAnalysis(topology, paper_setup).at(p, refine=False)
    omega = GRID.omega
    w = topology.weights(p)
    total = np.zeros_like(omega)

    def log_mag(sys):
        return np.log(np.abs(np.asarray(control.frequency_response(sys, omega).complex).ravel()))

    for lin, weight in ((paper_setup.hdv_linearization, w.hdv), (paper_setup.cav_linearization, w.cav)):
        total += weight * log_mag(control.tf([lin.alpha3, lin.alpha1], [1.0, lin.alpha2, lin.alpha1]))
    for shape, weight in w.platoons.items():
        plant = paper_setup.plant(shape)
        K, _, _ = control.lqr(plant.A, plant.B, np.eye(2 * shape.size), np.eye(1))
        total += weight * log_mag(control.ss(plant.A - plant.B @ K, plant.H, plant.C, 0))
    expected_db = 1000 * 20 / math.log(10) * total
    np.testing.assert_allclose(result.magnitude_db, expected_db, rtol=1e-8, atol=1e-8)


def test_peak_and_refinement(paper_setup):
    analysis = StringStabilityAnalysis(Topology.mpf(4), paper_setup)
    coarse = analysis.at(0.3, 4, refine=False)
    fine = analysis.at(0.3, 4)
    assert not fine.string_stable
    assert fine.peak_db >= coarse.peak_db
    assert fine.peak_db - coarse.peak_db < 1e-3  # 2000 points already see it well
    # the refined peak is a local maximum in frequency: N sum_k p_k 20 log10|G_k| around it
    spectra = analysis.spectra
    table = Topology.mpf(4).weights(0.3).table(1000)
    row = np.array([table.get(k, 0.0) for k in spectra.keys])
    points = fine.peak_frequency * np.array([0.999, 1.0, 1.001])
    wave = 20 / math.log(10) * row @ spectra.log_magnitudes(points)
    assert wave[1] >= wave[0] and wave[1] >= wave[2]
    assert wave[1] == pytest.approx(fine.peak_db, rel=1e-12)


def test_stable_flow_reports_dc_limit(paper_setup):
    result = string_stability(Topology.msl(6), 0.2, paper_setup)
    assert result.string_stable and result.peak_db == 0.0 and result.peak_frequency == 0.0
    assert result.low_frequency_coefficient < 0
    assert result.magnitude_db.max() < 0


def test_low_frequency_coefficient_decides_near_dc(paper_setup):
    """Positive aggregate w^2 coefficient -> unstable, matching the sign of the grid magnitude at 1e-4 rad/s."""
    analysis = StringStabilityAnalysis(Topology.mpf(6), paper_setup)
    for p in np.linspace(0.05, 0.95, 19):
        result = analysis.at(float(p), 6, refine=False)
        low = result.magnitude_db[0]
        if abs(result.low_frequency_coefficient) > 1e-6:
            assert np.sign(low) == np.sign(result.low_frequency_coefficient)
        if result.low_frequency_coefficient > 0:
            assert not result.string_stable


def test_strict_critical_is_a_bracket(paper_setup):
    analysis = StringStabilityAnalysis(Topology.msl(4), paper_setup)
    c = analysis.critical_penetration(4)
    assert analysis.is_string_stable(c.critical, 4)
    assert not analysis.is_string_stable(c.critical - 2 * c.resolution, 4)
    assert c.peak_db_at_critical <= GRID.tolerance_db


def test_no_stable_rate_is_reported_as_none():
    # margin of CACC = kp (kp t_h^2 - 2 dt) / (kd t_h + dt)^2 < 0 for a short headway: CACC string unstable
    aggressive = cacc(t_h=0.2)
    setup = TrafficSetup(cav=aggressive)
    assert not setup.cav_linearization.is_string_stable
    result = critical_penetration(Topology.cacc(), setup)
    assert result.critical is None and result.grid_critical is None
    assert "not string stable for any p" in result.reason
    assert result.to_dict()["critical_penetration"] is None


def test_stable_hdvs_give_zero_critical_rate():
    calm = ovm(beta=2.0)  # alpha2^2 - alpha3^2 - 2 alpha1 = 2.6^2 - 4 - 0.3 pi*2 > 0
    setup = TrafficSetup(hdv=calm)
    assert setup.hdv_linearization.is_string_stable
    assert critical_penetration(Topology.mpf(4), setup).critical == 0.0


def test_larger_platoons_help_msl(paper_setup):
    analysis = StringStabilityAnalysis(Topology.msl(8), paper_setup)
    rates = [analysis.critical_penetration(m).critical for m in (2, 4, 6, 8)]
    assert rates == sorted(rates, reverse=True)


def test_idm_hdvs(paper_setup):
    from symplatoon import idm

    setup = TrafficSetup(hdv=idm())
    msl = critical_penetration(Topology.msl(4), setup).critical
    mpf = critical_penetration(Topology.mpf(4), setup).critical
    assert msl is not None and mpf is not None and 0.0 < msl <= mpf


def test_bad_arguments(paper_setup):
    analysis = StringStabilityAnalysis(Topology.mpf(4), paper_setup)
    with pytest.raises(ParameterError, match=r"penetration rate p must be <= 1; got 1.5"):
        analysis.at(1.5, 4)
    with pytest.raises(ParameterError, match="M must be >= 2; got 1"):
        Topology.mpf(1)
    with pytest.raises(ParameterError, match="M must be <= 4"):
        analysis.at(0.3, 6)
    with pytest.raises(ParameterError, match="topology must be a Topology"):
        StringStabilityAnalysis("MSL", paper_setup)
    with pytest.raises(ParameterError, match="two-sided topology"):
        StringStabilityAnalysis(Topology.lcc(1, 1), paper_setup).at(0.3, 4)
    with pytest.raises(ParameterError, match="n_vehicles must be >= 1"):
        TrafficSetup(n_vehicles=0)
    with pytest.raises(ParameterError, match="omega_max"):
        FrequencyGrid(omega_min=1.0, omega_max=0.5)


def test_the_frequency_grid_reproduces_the_old_criterion_and_nlp_grids_exactly():
    # the former CriterionOptions: logspace over (omega_min, omega_max) of n_omega points, tolerance 1e-6 dB
    assert np.array_equal(GRID.omega, np.logspace(math.log10(1e-4), math.log10(100.0), 2000))
    assert GRID.tolerance_db == 1e-6
    custom = FrequencyGrid(n_omega=17, omega_min=0.01, omega_max=1.0)
    assert np.array_equal(custom.omega, np.logspace(math.log10(0.01), math.log10(1.0), 17))
    # the optimization's NLP grid (optimal.options.NLP_GRID, the default of OptimizationOptions.frequency_grid)
    nlp = OptimizationOptions().frequency_grid
    assert np.array_equal(nlp.omega, np.logspace(math.log10(1e-3), math.log10(10.0), 120))


def test_the_criterions_refinement_is_two_16x_zooms(paper_setup):
    # the former refinement: 2 levels of 33 points spanning the two intervals next to the best point
    spectra = StringStabilityAnalysis(Topology.mpf(4), paper_setup).spectra
    weights = spectra.weight_matrix([Topology.mpf(4).weights(0.3).table(1000)])
    ev = spectra.evaluate(weights)
    assert ev.local_omega.shape == (1, 66)
    logw = np.log10(spectra.omega)
    index = int(np.argmax(ev.magnitude_db[0]))
    low, high = logw[index - 1], logw[index + 1]
    first = 10.0 ** (low + (high - low) * np.linspace(0.0, 1.0, 33))
    assert np.array_equal(ev.local_omega[0, :33], first)
    best = np.log10(first[np.argmax(ev.local_db[0, :33])])
    step = (high - low) / 32
    low, high = best - step, best + step
    assert np.array_equal(ev.local_omega[0, 33:], 10.0 ** (low + (high - low) * np.linspace(0.0, 1.0, 33)))


def test_the_verdict_and_the_peak_views(paper_setup):
    result = string_stability(Topology.msl(4), 0.2, paper_setup)
    assert result.peak_magnitude == 10.0 ** (result.peak_db / 20.0) and result.peak_magnitude > 1.0
    payload = result.to_dict()
    assert payload["string_stable"] is result.string_stable is False and "stable" not in payload


def test_custom_design_plugs_in(paper_setup):
    """Any callable plant -> K is a design; a destabilizing one is rejected clearly."""
    from symplatoon import AnalysisError, LQRDesign

    heavier = TrafficSetup(design=LQRDesign(u_max=0.5))
    assert critical_penetration(Topology.msl(4), heavier).critical != critical_penetration(Topology.msl(4), paper_setup).critical
    with pytest.raises(AnalysisError, match="does not stabilize"):
        StringStabilityAnalysis(Topology.mpf(3), TrafficSetup(design=lambda plant: -10 * np.ones((1, plant.n_states))))


def test_lcc_endpoints_are_mpf_and_msl(paper_setup):
    """The general (a, b, law) path gives the paper's MPF and MSL numbers at its two ends."""
    mpf = critical_penetration(Topology.lcc(3, 0, "replace"), paper_setup)
    msl = critical_penetration(Topology.lcc(0, 3, "add"), paper_setup)
    assert mpf.critical == pytest.approx(0.34265625) and mpf.grid_critical == 0.4
    assert msl.critical == pytest.approx(0.225390625) and msl.grid_critical == 0.3
    assert mpf.to_dict()["topology"] == "MPF" and msl.to_dict()["topology"] == "MSL"


def test_shared_spectra_serve_many_topologies(paper_setup):
    from symplatoon.criterion.spectra import SubsystemSpectra

    topologies = list(Topology.mpf(5).splits())
    keys = [k for t in topologies for k in t.subsystems()]
    spectra = SubsystemSpectra(paper_setup, keys)
    for topology in topologies:
        shared = StringStabilityAnalysis(topology, spectra=spectra).at(0.3)
        alone = StringStabilityAnalysis(topology, paper_setup).at(0.3)
        assert shared.peak_db == alone.peak_db and shared.string_stable == alone.string_stable
    with pytest.raises(ParameterError, match="missing"):
        StringStabilityAnalysis(Topology.msl(6), spectra=spectra)
