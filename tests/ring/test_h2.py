"""Ring H2 designs: mixed-traffic's published optima, the SDP against the reduced Riccati equation,
the objective against a frequency-domain integral, the full ring's CARE failing, bad input."""

import dataclasses

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import synthesis
from symplatoon.errors import AnalysisError, ParameterError
from symplatoon.models import ovm
from symplatoon.ring.h2 import RingWeights, ring_h2, ring_objective
from symplatoon.ring.plant import RingRoad

MIXED = ovm(s_min=5, s_max=35)  # alpha 0.6, beta 0.9, v_max 30 (the defaults), s_st 5, s_go 35


def mixed_plant(n, cavs, **kwargs):
    return RingRoad(n, cavs, hdv=MIXED, s_eq=20.0, **kwargs).plant


def test_mixed_traffic_published_optima():
    # Wang, Zheng et al. (soc-ucsd/mixed-traffic, cooperative_formation_multiple_AVs): N = 8,
    # s* = 20 m, gammas (0.01, 0.05, 0.1). Their numbers are the SDP's optima (with X >= 1e-5 I).
    for cavs, published in (((3, 7), 0.434760), ((6, 7), 0.451178)):
        plant = mixed_plant(8, cavs)
        sdp, lqr = ring_h2(plant, method="sdp"), ring_h2(plant)
        assert round(sdp.sdp_objective, 6) == published
        # the reduced Riccati gives the true optimum, below the SDP's by its eps lift (3.4e-7 here):
        # 0.4347595 rounds to the published digits, 0.4511773 lies 7e-7 below them
        assert abs(lqr.objective - published) < 1e-6
        assert lqr.objective < sdp.sdp_objective


@pytest.mark.parametrize("n, cavs", [(8, (3, 7)), (8, (6, 7)), (12, (0, 4, 8)), (10, (1, 2))])
def test_sdp_agrees_with_the_reduced_riccati(n, cavs):
    plant = mixed_plant(n, cavs)
    lqr, sdp = ring_h2(plant), ring_h2(plant, method="sdp")
    assert sdp.solver == "SCS" and sdp.certificate.holds
    lift = sdp.sdp_objective / lqr.objective - 1.0
    assert 0.0 < lift < 1e-6  # the X >= eps I floor (measured 5e-7 .. 8e-7 for two and three CAVs)
    # the SDP's gain is the optimal one: its true objective is the Riccati optimum (measured 1e-15)
    assert sdp.objective == pytest.approx(lqr.objective, rel=1e-9)
    assert lqr.objective <= sdp.objective * (1 + 1e-12) <= sdp.sdp_objective * (1 + 1e-12)
    T = plant.reduced().T  # the gains agree on the subspace (measured <= 2e-8 with SCS, N <= 40)
    assert np.abs(sdp.K @ T - lqr.K @ T).max() <= 1e-6 * np.abs(lqr.K @ T).max()
    assert sdp.closed_loop_spectral_abscissa == pytest.approx(lqr.closed_loop_spectral_abscissa, rel=1e-6)


def test_clarabel_route_agrees_to_its_looser_digits():
    plant = mixed_plant(8, (3, 7))
    lqr, sdp = ring_h2(plant), ring_h2(plant, method="sdp", solver="clarabel")
    assert sdp.solver == "CLARABEL" and sdp.certificate.holds
    assert 0.0 < sdp.sdp_objective / lqr.objective - 1.0 < 1e-6
    T = plant.reduced().T  # measured 3e-7 .. 2e-6 (Clarabel at 1e-10 gap and feasibility tolerances)
    assert np.abs(sdp.K @ T - lqr.K @ T).max() <= 1e-5 * np.abs(lqr.K @ T).max()


def test_the_sdp_lift_is_the_eps_floor():
    # the lift is linear in eps (the cost the floor X >= eps I charges the conserved direction), not solver noise
    plant = mixed_plant(8, (0,))
    exact = ring_h2(plant).objective
    lifts = [ring_h2(plant, method="sdp", epsilon=eps).sdp_objective - exact for eps in (1e-5, 1e-4)]
    assert lifts[0] > 0 and lifts[1] / lifts[0] == pytest.approx(10.0, rel=1e-3)


@pytest.mark.slow  # the N = 40 SDP: about 4 s with SCS (Clarabel: about 2 minutes)
def test_sdp_agrees_with_the_reduced_riccati_at_n40():
    plant = mixed_plant(40, (0, 20))
    lqr, sdp = ring_h2(plant), ring_h2(plant, method="sdp")
    assert sdp.certificate.holds and 0.0 < sdp.sdp_objective / lqr.objective - 1.0 < 1e-6
    T = plant.reduced().T
    assert np.abs(sdp.K @ T - lqr.K @ T).max() <= 1e-6 * np.abs(lqr.K @ T).max()


@pytest.mark.slow  # six drivers of their own, each compiled: about 4 s
def test_heterogeneous_ring_with_added_cav_law():
    ring = RingRoad(6, (2,), hdv=MIXED, s_eq=20.0, cav_law="add",
                    hdv_parameters={"s_max": [33.0, 34.0, 35.0, 36.0, 37.0, 35.5]})
    weights = RingWeights(0.03, 0.15, 1.0)  # mixed-traffic's S2 with gamma_u = 1
    lqr, sdp = ring_h2(ring.plant, weights), ring_h2(ring.plant, weights, method="sdp")
    assert 0.0 < sdp.sdp_objective / lqr.objective - 1.0 < 1e-5 and sdp.certificate.holds
    assert sdp.objective == pytest.approx(lqr.objective, rel=1e-8)


def test_riccati_objective_is_the_care_value():
    # independent formula: at the optimum the squared H2 norm is tr(B1_r' P B1_r), P from the test's own CARE
    plant = mixed_plant(9, (2, 5))
    reduced, weights = plant.reduced(), RingWeights()
    Q_r = reduced.T.T @ weights.state_weight(9) @ reduced.T
    P = scipy.linalg.solve_continuous_are(reduced.A, reduced.B, Q_r, weights.input_weight(2))
    design = ring_h2(plant, weights)
    assert design.objective == pytest.approx(np.trace(reduced.B1.T @ P @ reduced.B1), rel=1e-10)
    assert design.riccati_residual < 1e-10 and design.sdp_objective is None and design.certificate is None
    # the full gain is K_r E: it acts as K_r on the subspace and ignores the dropped gap
    K_r = np.linalg.solve(weights.input_weight(2), reduced.B.T @ P)
    assert np.allclose(reduced.reduced_gain(design.K), K_r, rtol=1e-9, atol=1e-12)
    assert np.all(design.K[:, 2 * 9 - 2] == 0.0)
    assert list(design.gains()) == [2, 5] and design.gains()[5] == tuple(design.K[1])


@pytest.mark.parametrize("n, cavs, law, weights", [
    (12, (0, 6), "replace", RingWeights()),
    (9, (1, 2, 7), "add", RingWeights(0.03, 0.15, 1.0)),
    (30, (4, 19), "replace", RingWeights(0.05, 0.25, 0.1)),
])
def test_schur_route_agrees_with_scipys_care(n, cavs, law, weights, monkeypatch):
    plant = mixed_plant(n, cavs, cav_law=law)
    schur = ring_h2(plant, weights)
    reduced = plant.reduced()
    Q_r = reduced.T.T @ weights.state_weight(n) @ reduced.T
    qz = synthesis.lqr(reduced.A, reduced.B, Q_r, weights.input_weight(len(cavs)))  # scipy's QZ route
    assert schur.solver == "SCHUR" and schur.riccati_residual < 1e-12
    assert np.abs(reduced.reduced_gain(schur.K) - qz.K).max() <= 1e-9 * np.abs(qz.K).max()
    assert schur.objective == pytest.approx(np.trace(reduced.B1.T @ qz.P @ reduced.B1), rel=1e-10)
    # the fallback: when Laub's method does not verify, scipy's route answers with the same gain
    monkeypatch.setattr("symplatoon.ring.h2._care_schur", lambda *args: None)
    fallback = ring_h2(plant, weights)
    assert fallback.solver == "QZ" and np.allclose(fallback.K, schur.K, rtol=1e-9, atol=1e-12)


def test_not_stabilizable_ring_is_an_analysis_error():
    plant = mixed_plant(6, (0,))
    A = plant.A.copy()
    A[7, :] = 0.0
    A[7, 7] = 0.5  # vehicle 3's velocity grows on its own and nothing drives it
    broken = dataclasses.replace(plant, A=A)
    assert np.abs(broken.conserved_direction() @ A).max() == 0.0  # still a ring with a conserved spacing
    with pytest.raises(AnalysisError, match="no stabilizing solution.*not stabilizable"):
        ring_h2(broken)


def test_objective_against_the_frequency_domain_integral():
    # ||G||_2^2 = (1/pi) int_0^inf ||G(jw)||_F^2 dw for a hand-made stabilizing gain (no Lyapunov equation)
    plant = mixed_plant(4, (1,))
    K = np.zeros((1, 8))
    K[0, 2], K[0, 3], K[0, 1] = -0.5, 1.0, -0.3  # u = 0.5 s~_1 - v~_1 + 0.3 v~_0
    weights = RingWeights(0.02, 0.07, 0.3)
    reduced = plant.reduced()
    A_cl = reduced.A - reduced.B @ reduced.reduced_gain(K)
    C = np.vstack([np.sqrt(weights.state_weight(4)) @ reduced.T,
                   np.sqrt(weights.gamma_u) * reduced.reduced_gain(K)])
    eye = np.eye(A_cl.shape[0])

    def integrand(theta):  # w = tan(theta) maps (0, inf) onto (0, pi/2)
        w = np.tan(theta)
        G = C @ np.linalg.solve(1j * w * eye - A_cl, reduced.B1)
        return float(np.sum(np.abs(G) ** 2)) * (1 + w * w)

    value, _ = scipy.integrate.quad(integrand, 0.0, np.pi / 2, epsabs=0.0, epsrel=1e-11, limit=400)
    assert ring_objective(plant, K, weights) == pytest.approx(value / np.pi, rel=1e-8)


def test_the_full_ring_care_fails_on_the_conserved_mode():
    plant = mixed_plant(8, (3, 7))
    weights = RingWeights()
    Q, R = weights.state_weight(8), weights.input_weight(2)
    with pytest.raises(synthesis.NotStabilizableError):
        synthesis.lqr(plant.A, plant.B, Q, R)
    # every gain keeps the conserved eigenvalue 0: d'(A - B K) = 0
    d = plant.conserved_direction()
    K = np.random.default_rng(0).standard_normal((2, 16))
    assert np.abs(d @ plant.closed_loop_matrix(K)).max() == 0.0
    try:  # scipy either refuses or returns a matrix that is no stabilizing solution
        P = scipy.linalg.solve_continuous_are(plant.A, plant.B, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        return
    poles = np.linalg.eigvals(plant.A - plant.B @ np.linalg.solve(R, plant.B.T @ P))
    assert np.abs(poles).min() < 1e-8


def test_unstabilizing_gain_has_no_objective():
    plant = mixed_plant(8, (3, 7))
    with pytest.raises(AnalysisError, match="does not stabilize the ring"):
        ring_objective(plant, np.zeros((2, 16)))


@pytest.mark.parametrize("kwargs, match", [
    (dict(method="lmi"), "method must be one of"),
    (dict(epsilon=0.0), "epsilon must be > 0"),
    (dict(epsilon=0.5), "epsilon must be < 0.01"),
    (dict(solver="SCS"), "solver applies to method='sdp' only"),
    (dict(method="sdp", solver="NOSUCHSOLVER"), "not installed"),
    (dict(method="sdp", solver="OSQP"), "cannot solve semidefinite"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ring_h2(mixed_plant(6, (0,)), **kwargs)


def test_bad_plants_and_weights():
    with pytest.raises(ParameterError, match="the ring has no CAV"):
        ring_h2(mixed_plant(6, ()))
    with pytest.raises(ParameterError, match="plant must be a RingPlant"):
        ring_h2(np.eye(4))
    with pytest.raises(ParameterError, match="weights must be a RingWeights"):
        ring_h2(mixed_plant(6, (0,)), (0.01, 0.05, 0.1))
    for name in ("gamma_s", "gamma_v", "gamma_u"):
        with pytest.raises(ParameterError, match=f"{name} must be > 0; got -1"):
            RingWeights(**{name: -1.0})
    with pytest.raises(ParameterError, match="gain K must have shape"):
        ring_objective(mixed_plant(6, (0,)), np.zeros((2, 12)))
