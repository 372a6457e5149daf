"""String-stability criterion: mixture weights, aggregate magnitude, verdict, critical rates."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from symplatoon import (ParameterError, StringStabilityAnalysis, TrafficSetup, cacc, critical_penetration,
                        mixture_weights, ovm, string_stability)


@settings(max_examples=300, deadline=None)
@given(p=st.floats(0.0, 1.0), mps=st.integers(2, 30), strategy=st.sampled_from(["MPF", "MSL", "CACC"]))
def test_weights_cover_every_vehicle(p, mps, strategy):
    w = mixture_weights(p, mps, strategy)
    assert w.expected_vehicles == pytest.approx(1.0, abs=1e-12)
    assert w.expected_cavs == pytest.approx(p, abs=1e-12)


def test_weights_are_eq_16():
    p, M = 0.3, 5
    w = mixture_weights(p, M)
    assert w.hdv == pytest.approx((1 - p) ** M)
    assert w.cav == pytest.approx(p**2)
    assert w.platoons[M] == pytest.approx(p * (1 - p) ** (M - 1))
    for m in range(2, M):
        assert w.platoons[m] == pytest.approx(p**2 * (1 - p) ** (m - 1))


def test_weights_match_brute_force_count():
    """Count sub-systems on every binary string of length 14 (exact expectation over p = 1/2 strings)."""
    n, M = 14, 4
    counts = {"hdv": 0, "cav": 0, **{m: 0 for m in range(2, M + 1)}}
    for code in range(2**n):
        cav = [(code >> k) & 1 == 1 for k in range(n)]
        # MPF rule, looking ahead; position 0 directly behind the head vehicle; only interior positions >= M counted
        for i in range(M, n):
            if cav[i]:
                run = 0
                while run < M - 1 and not cav[i - 1 - run]:
                    run += 1
                counts["cav" if run == 0 else run + 1] += 1
            elif all(not cav[j] for j in range(i, min(i + M, n))) and i + M <= n:
                counts["hdv"] += 1
    positions = (n - M) * 2**n
    w = mixture_weights(0.5, M)
    assert counts["cav"] / positions == pytest.approx(w.cav)
    for m in range(2, M + 1):
        assert counts[m] / positions == pytest.approx(w.platoons[m])
    hdv_positions = (n - 2 * M + 1) * 2**n  # positions whose M-1 successors all exist
    hdv_counted = sum(
        1 for code in range(2**n) for i in range(M, n - M + 1)
        if all(((code >> j) & 1) == 0 for j in range(i, i + M)))
    assert hdv_counted / hdv_positions == pytest.approx(w.hdv)


@pytest.mark.parametrize("mps, strategy, expected", [
    (4, "MSL", 0.3), (4, "MPF", 0.4), (4, "CACC", 0.5), (6, "MSL", 0.2), (8, "MSL", 0.2),
])
def test_paper_fig2_reading(mps, strategy, expected, paper_setup):
    result = StringStabilityAnalysis(strategy, mps, paper_setup).critical_penetration(mps)
    assert result.grid_critical == pytest.approx(expected)
    assert result.monotone
    assert result.critical <= expected


def test_aggregate_matches_python_control_route(paper_setup):
    """N * sum_k p_k 20 log10|G_k| recomputed with control.ss / frequency_response on the same grid."""
    p, M = 0.25, 5
    result = StringStabilityAnalysis("MSL", M, paper_setup).at(p, M, refine=False)
    omega = paper_setup.omega
    w = mixture_weights(p, M)
    total = np.zeros_like(omega)

    def log_mag(sys):
        return np.log(np.abs(np.asarray(control.frequency_response(sys, omega).complex).ravel()))

    for lin, weight in ((paper_setup.hdv_linearization, w.hdv), (paper_setup.cav_linearization, w.cav)):
        total += weight * log_mag(control.tf([lin.alpha3, lin.alpha1], [1.0, lin.alpha2, lin.alpha1]))
    for m, weight in w.platoons.items():
        plant = paper_setup.plant("MSL", m)
        K, _, _ = control.lqr(plant.A, plant.B, np.eye(2 * m), np.eye(1))
        total += weight * log_mag(control.ss(plant.A - plant.B @ K, plant.H, plant.C, 0))
    expected_db = 1000 * 20 / math.log(10) * total
    np.testing.assert_allclose(result.magnitude_db, expected_db, rtol=1e-8, atol=1e-8)


def test_peak_and_refinement(paper_setup):
    analysis = StringStabilityAnalysis("MPF", 4, paper_setup)
    coarse = analysis.at(0.3, 4, refine=False)
    fine = analysis.at(0.3, 4)
    assert not fine.stable
    assert fine.peak_db >= coarse.peak_db
    assert fine.peak_db - coarse.peak_db < 1e-3  # 2000 points already see it well
    # the refined peak is a local maximum in frequency: N sum_k p_k 20 log10|G_k| around it
    spectra = analysis.spectra
    w = mixture_weights(0.3, 4)
    table = {"hdv": w.hdv, "cav": w.cav, **w.platoons}
    row = 1000 * np.array([table.get(k, 0.0) for k in spectra.keys])
    points = fine.peak_frequency * np.array([0.999, 1.0, 1.001])
    wave = 20 / math.log(10) * row @ spectra.log_magnitudes(points)
    assert wave[1] >= wave[0] and wave[1] >= wave[2]
    assert wave[1] == pytest.approx(fine.peak_db, rel=1e-12)


def test_stable_flow_reports_dc_limit(paper_setup):
    result = string_stability("MSL", 6, 0.2, paper_setup)
    assert result.stable and result.peak_db == 0.0 and result.peak_frequency == 0.0
    assert result.low_frequency_coefficient < 0
    assert result.magnitude_db.max() < 0


def test_low_frequency_coefficient_decides_near_dc(paper_setup):
    """Positive aggregate w^2 coefficient -> unstable, matching the sign of the grid magnitude at 1e-4 rad/s."""
    analysis = StringStabilityAnalysis("MPF", 6, paper_setup)
    for p in np.linspace(0.05, 0.95, 19):
        result = analysis.at(float(p), 6, refine=False)
        low = result.magnitude_db[0]
        if abs(result.low_frequency_coefficient) > 1e-6:
            assert np.sign(low) == np.sign(result.low_frequency_coefficient)
        if result.low_frequency_coefficient > 0:
            assert not result.stable


def test_strict_critical_is_a_bracket(paper_setup):
    analysis = StringStabilityAnalysis("MSL", 4, paper_setup)
    c = analysis.critical_penetration(4)
    assert analysis.is_stable(c.critical, 4)
    assert not analysis.is_stable(c.critical - 2 * c.resolution, 4)
    assert c.peak_db_at_critical <= paper_setup.tolerance_db


def test_no_stable_rate_is_reported_as_none():
    # margin of CACC = kp (kp t_h^2 - 2 dt) / (kd t_h + dt)^2 < 0 for a short headway: CACC string unstable
    aggressive = cacc(t_h=0.2)
    setup = TrafficSetup(cav=aggressive)
    assert not setup.cav_linearization.is_string_stable
    result = critical_penetration("CACC", 4, setup)
    assert result.critical is None and result.grid_critical is None
    assert "not string stable for any p" in result.reason
    assert result.to_dict()["critical_penetration"] is None


def test_stable_hdvs_give_zero_critical_rate():
    calm = ovm(beta=2.0)  # alpha2^2 - alpha3^2 - 2 alpha1 = 2.6^2 - 4 - 0.3 pi*2 > 0
    setup = TrafficSetup(hdv=calm)
    assert setup.hdv_linearization.is_string_stable
    assert critical_penetration("MPF", 4, setup).critical == 0.0


def test_larger_platoons_help_msl(paper_setup):
    analysis = StringStabilityAnalysis("MSL", 8, paper_setup)
    rates = [analysis.critical_penetration(m).critical for m in (2, 4, 6, 8)]
    assert rates == sorted(rates, reverse=True)


def test_idm_hdvs(paper_setup):
    from symplatoon import idm

    setup = TrafficSetup(hdv=idm())
    msl = critical_penetration("MSL", 4, setup).critical
    mpf = critical_penetration("MPF", 4, setup).critical
    assert msl is not None and mpf is not None and 0.0 < msl <= mpf


def test_bad_arguments(paper_setup):
    analysis = StringStabilityAnalysis("MPF", 4, paper_setup)
    with pytest.raises(ParameterError, match=r"penetration rate p must be <= 1; got 1.5"):
        analysis.at(1.5, 4)
    with pytest.raises(ParameterError, match="M must be >= 2; got 1"):
        mixture_weights(0.3, 1)
    with pytest.raises(ParameterError, match="M must be <= 4"):
        analysis.at(0.3, 6)
    with pytest.raises(ParameterError, match="topology"):
        StringStabilityAnalysis("ring", 4, paper_setup)
    with pytest.raises(ParameterError, match="n_vehicles must be >= 1"):
        TrafficSetup(n_vehicles=0)
    with pytest.raises(ParameterError, match="omega_max"):
        TrafficSetup(omega_min=1.0, omega_max=0.5)


def test_custom_design_plugs_in(paper_setup):
    """Any callable plant -> K is a design; a destabilising one is rejected clearly."""
    from symplatoon import AnalysisError, LQRDesign

    heavier = TrafficSetup(design=LQRDesign(u_max=0.5))
    assert critical_penetration("MSL", 4, heavier).critical != critical_penetration("MSL", 4, paper_setup).critical
    with pytest.raises(AnalysisError, match="does not stabilize"):
        StringStabilityAnalysis("MPF", 3, TrafficSetup(design=lambda plant: -10 * np.ones((1, plant.n_states))))
