"""The ring's spectrum: closed form against the dense eigenvalues, Flow's published abscissa, the
long-ring limit against the classical condition, the closed loop, and the delayed ring (dense vs mode
by mode, the argument principle, a time simulation)."""

import math

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from symplatoon.errors import ParameterError
from symplatoon.linear.quasipolynomial import rightmost_roots, winding_number
from symplatoon.models import idm, ovm
from symplatoon.ring.delayed import (
    delayed_mode_roots,
    mode_delay_terms,
    reduced_delay_terms,
    ring_delay_terms,
)
from symplatoon.ring.plant import RingRoad
from symplatoon.ring.spectrum import mode_eigenvalues, ring_spectrum
from symplatoon.traffic.delays import Delays

FLOW_IDM = dict(v0=30.0, T=1.0, a=1.0, b=1.5, delta=4.0, s0=2.0)
PAPER_OVM = dict(s_min=5.0, s_max=35.0)


def matched_distance(a, b):
    """Largest distance between the two sets of complex numbers, paired one to one."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].max())


RINGS = {
    "paper OVM s*=20": lambda n: RingRoad(n, hdv=ovm(**PAPER_OVM), s_eq=20.0),
    "OVM v*=15": lambda n: RingRoad(n, hdv=ovm(), v_eq=15.0),
    "OVM beta=1.5": lambda n: RingRoad(n, hdv=ovm(beta=1.5, **PAPER_OVM), s_eq=20.0),
    "Flow IDM": lambda n: RingRoad(n, hdv=idm(**FLOW_IDM), s_eq=230.0 / 22 - 5.0),
    "IDM v*=20": lambda n: RingRoad(n, hdv=idm(), v_eq=20.0),
}


@pytest.mark.parametrize("name", RINGS)
@pytest.mark.parametrize("n", [2, 3, 7, 22, 40])
def test_closed_form_agrees_with_the_dense_spectrum(name, n):
    ring = RINGS[name](n)
    closed = ring_spectrum(ring)
    dense = ring_spectrum(ring.plant, method="dense")
    assert (closed.method, dense.method) == ("closed form", "dense")
    assert closed.eigenvalues.size == dense.eigenvalues.size == 2 * n - 1
    assert matched_distance(closed.eigenvalues, dense.eigenvalues) < 1e-10
    assert closed.asymptotically_stable == dense.asymptotically_stable
    # and against the full ring's eigenvalues, the conserved 0 put back (no reduction involved)
    full = np.linalg.eigvals(ring.plant.A)
    assert matched_distance(np.append(closed.eigenvalues, 0.0), full) < 1e-9


def test_flow_ring_is_unstable_with_the_published_abscissa():
    ring = RingRoad(22, hdv=idm(**FLOW_IDM), length=230.0)
    assert round(ring.equilibrium.v_eq, 4) == 3.4541
    for spectrum in (ring_spectrum(ring), ring_spectrum(ring.plant, method="dense")):
        assert round(spectrum.spectral_abscissa, 5) == 0.02346
        assert not spectrum.asymptotically_stable and spectrum.verdict == "unstable"


def test_mode_zero_holds_the_conserved_mode_and_the_platoon_root():
    lin = ovm().linearize(15.0)
    roots = mode_eigenvalues(lin, 9)
    assert roots[0].tolist() == [-(lin.alpha2 - lin.alpha3), 0.0]
    # each row solves its quadratic
    z = np.exp(2j * np.pi * np.arange(9) / 9)
    for k in range(9):
        for lam in roots[k]:
            value = lam**2 + (lin.alpha2 - lin.alpha3 * np.conj(z[k])) * lam + lin.alpha1 * (1 - np.conj(z[k]))
            assert abs(value) < 1e-13
    spectrum = ring_spectrum(RingRoad(9, hdv=ovm(), v_eq=15.0))
    assert np.min(np.abs(spectrum.eigenvalues)) > 1e-3  # the conserved 0 is not among them


def _long_ring_limit(lin):
    """N^2 Re(lambda_1) as N -> infinity, from the classical margin a2^2 - a3^2 - 2 a1."""
    a1, a2, a3 = lin.alphas
    return -2 * math.pi**2 * a1 * lin.hdv_stability_margin / (a2 - a3) ** 3


@pytest.mark.parametrize("beta", [0.9, 1.5])  # margin < 0 (mixed-traffic's ring) and > 0
def test_long_ring_limit_is_the_classical_condition(beta):
    model = ovm(beta=beta, **PAPER_OVM)
    ring = RingRoad(2000, hdv=model, s_eq=20.0)
    lin = ring.linearizations[0]
    slowest = mode_eigenvalues(lin, 2000)[1]
    slowest = slowest[np.argmax(slowest.real)]
    assert 2000**2 * slowest.real == pytest.approx(_long_ring_limit(lin), rel=1e-3)
    margin = lin.hdv_stability_margin
    verdicts = [ring_spectrum(RingRoad(n, hdv=model, s_eq=20.0)).asymptotically_stable
                for n in range(2, 301)]
    if margin >= 0:
        assert all(verdicts)  # stable for every N
    else:
        first = verdicts.index(False)
        assert not any(verdicts[first:])  # unstable from some N on, for good
    assert ring_spectrum(ring).asymptotically_stable == (margin >= 0)


def test_closed_loop_is_a_minus_b_k_without_its_conserved_zero():
    ring = RingRoad(10, (2, 7), hdv=ovm(**PAPER_OVM), s_eq=20.0, cav_law="add")
    plant = ring.plant
    K = np.random.default_rng(3).normal(scale=0.3, size=(2, 20))
    spectrum = ring_spectrum(plant, K)
    assert spectrum.method == "dense"
    assert matched_distance(np.append(spectrum.eigenvalues, 0.0), np.linalg.eigvals(plant.A - plant.B @ K)) < 1e-9


def test_add_cav_without_feedback_is_the_hdv_ring_and_replace_is_marginal():
    model = ovm(**PAPER_OVM)
    hdv = ring_spectrum(RingRoad(12, hdv=model, s_eq=20.0))
    added = ring_spectrum(RingRoad(12, (5,), hdv=model, s_eq=20.0, cav_law="add").plant)
    assert added.method == "dense" and matched_distance(added.eigenvalues, hdv.eigenvalues) < 1e-10
    replaced = ring_spectrum(RingRoad(12, (5,), hdv=model, s_eq=20.0).plant)
    # dv/dt = u = 0: the CAV's velocity is a second mode at 0, within the tolerance
    assert abs(replaced.spectral_abscissa) <= replaced.tolerance and replaced.verdict == "marginal"
    assert replaced.tolerance == pytest.approx(1e-9 * np.abs(RingRoad(12, (5,), hdv=model, s_eq=20.0).plant.A)
                                               .sum(axis=1).max())


def test_heterogeneous_ring_takes_the_dense_route():
    ring = RingRoad(5, hdv=ovm(), hdv_parameters={"alpha": [0.5, 0.6, 0.7, 0.6, 0.55]}, v_eq=15.0)
    assert ring_spectrum(ring).method == "dense"
    with pytest.raises(ParameterError, match=r"identical HDVs without a gain; got 0 CAV\(s\), no gain and heterogeneous"):
        ring_spectrum(ring, method="closed form")


@pytest.mark.parametrize("call, message", [
    (lambda: ring_spectrum("ring"), "plant must be a RingPlant or a RingRoad; got str"),
    (lambda: ring_spectrum(RingRoad(4, s_eq=17.0), method="eig"), "method must be one of"),
    (lambda: ring_spectrum(RingRoad(4, (1,), s_eq=17.0).plant, np.zeros((1, 6))), r"shape \(1, 8\)"),
    (lambda: ring_spectrum(RingRoad(4, s_eq=17.0), delays=0.3), "delays must be a Delays"),
    (lambda: mode_eigenvalues(ovm().linearize(15.0), 1), "n_vehicles must be >= 2"),
    (lambda: mode_delay_terms(ovm().linearize(15.0), 6, 4, 0.1), "mode k must be <= 3"),
])
def test_bad_input_names_the_argument(call, message):
    with pytest.raises(ParameterError, match=message):
        call()


# ---------------------------------------------------------------------------------------- delays

def test_delay_terms_follow_the_delay_model():
    ring = RingRoad(4, (1, 3), hdv=ovm(), v_eq=15.0, cav_law="add")
    plant = ring.plant
    K = np.arange(16.0).reshape(2, 8) / 10 + 0.1
    terms = dict(ring_delay_terms(plant, K, Delays(hdv=0.5, cav=0.2, actuation=0.1)))
    assert sorted(terms) == [0.0, 0.1, 0.2, 0.5]
    np.testing.assert_array_equal(sum(terms.values()), plant.A - plant.B @ K)
    assert not terms[0.0][1::2].any() and not terms[0.5][0::2].any()       # kinematics undelayed, laws at tau
    np.testing.assert_array_equal(terms[0.5][3], plant.A[3])                  # the "add" CAV's HDV part at tau
    assert np.count_nonzero(terms[0.1]) == 4                                  # own (s~, v~) of two CAVs
    np.testing.assert_array_equal(terms[0.1][7, 6:8], -K[1, 6:8])
    np.testing.assert_array_equal(terms[0.2][7, :6], -K[1, :6])
    # tau = sigma merges the terms; no delay at all leaves one
    assert [d for d, _ in ring_delay_terms(plant, K, Delays(hdv=0.2, cav=0.2))] == [0.0, 0.2]
    assert len(ring_delay_terms(plant, K)) == 1


def test_zero_and_tiny_delays_reproduce_the_delay_free_spectrum():
    plant = RingRoad(6, (2,), hdv=ovm(**PAPER_OVM), s_eq=20.0).plant
    K = np.random.default_rng(1).normal(scale=0.2, size=(1, 12))
    free = ring_spectrum(plant, K)
    zero = ring_spectrum(plant, K, Delays())
    np.testing.assert_array_equal(zero.eigenvalues, free.eigenvalues)
    # the quasi-polynomial route itself with all delays zero: the reduced matrix's eigenvalues
    terms = reduced_delay_terms(plant, K, Delays())
    roots = rightmost_roots(terms, count=20)
    upper = free.eigenvalues[free.eigenvalues.imag >= -1e-12]
    assert matched_distance(np.sort_complex(roots), np.sort_complex(upper)) < 1e-10
    tiny = ring_spectrum(plant, K, Delays(hdv=1e-9, cav=1e-9, actuation=1e-9))
    assert tiny.method == "delayed" and abs(tiny.spectral_abscissa - free.spectral_abscissa) < 1e-6


@pytest.mark.parametrize("n, tau", [(5, 0.3), (8, 0.6), (9, 0.2)])
def test_delayed_closed_form_agrees_with_the_dense_quasi_polynomial(n, tau):
    ring = RingRoad(n, hdv=idm(**FLOW_IDM), s_eq=230.0 / 22 - 5.0)
    by_mode = ring_spectrum(ring, delays=Delays(hdv=tau))
    dense = ring_spectrum(ring.plant, delays=Delays(hdv=tau), method="dense")
    assert (by_mode.method, dense.method) == ("delayed closed form", "delayed")
    assert by_mode.spectral_abscissa == pytest.approx(dense.spectral_abscissa, abs=1e-9)
    # every root the dense route found is a root of some mode
    for root in dense.eigenvalues:
        assert np.min(np.abs(by_mode.eigenvalues - root)) < 1e-8


def test_mode_zero_delayed_boundary_is_hayes():
    # v' = -(a2 - a3) v(t - tau): stable iff tau < pi / (2 (a2 - a3))
    ring = RingRoad(4, hdv=ovm(), v_eq=15.0)
    lin = ring.linearizations[0]
    critical = math.pi / (2 * (lin.alpha2 - lin.alpha3))
    for tau, sign in ((0.95 * critical, -1), (1.05 * critical, 1)):
        roots = rightmost_roots(mode_delay_terms(lin, 4, 0, tau))
        assert np.sign(roots[0].real) == sign


def test_delayed_roots_counted_by_the_argument_principle():
    """The unstable roots of Flow's delayed ring, mode by mode, as many as winding numbers count."""
    ring = RingRoad(22, hdv=idm(**FLOW_IDM), length=230.0)
    lin = ring.linearizations[0]
    tau = 0.3
    roots = delayed_mode_roots(lin, 22, tau)
    total = 0
    for k in range(12):
        total += winding_number(mode_delay_terms(lin, 22, k, tau), real=(0.0, 4.0), imag=(-8.0, 8.0))
    assert total == np.count_nonzero(roots.real > 0.0) > 0
    # and the dense ring of 6 vehicles: the winding number of its reduced quasi-polynomial
    small = RingRoad(6, hdv=idm(**FLOW_IDM), length=6 * (230.0 / 22))
    delayed = ring_spectrum(small, delays=Delays(hdv=0.6))
    count = winding_number(reduced_delay_terms(small.plant, None, Delays(hdv=0.6)), real=(0.0, 4.0), imag=(-8.0, 8.0))
    assert count == np.count_nonzero(delayed.eigenvalues.real > 0.0) > 0


def test_delayed_growth_rate_matches_a_time_simulation():
    """Heun's method on x' = A0 x(t) + A1 x(t - tau): the norm grows at the spectral abscissa."""
    ring = RingRoad(6, hdv=idm(**FLOW_IDM), length=6 * (230.0 / 22))
    tau = 0.6
    spectrum = ring_spectrum(ring, delays=Delays(hdv=tau))
    (_, A0), (_, A1) = reduced_delay_terms(ring.plant, None, Delays(hdv=tau))
    dt = tau / 60
    lag = 60
    steps = int(120.0 / dt)
    x = np.zeros((steps + lag + 1, A0.shape[0]))
    x[: lag + 1] = np.random.default_rng(0).normal(size=A0.shape[0]) * 1e-3
    for n in range(lag, steps + lag):
        k1 = A0 @ x[n] + A1 @ x[n - lag]
        k2 = A0 @ (x[n] + dt * k1) + A1 @ x[n - lag + 1]
        x[n + 1] = x[n] + 0.5 * dt * (k1 + k2)
    t = dt * np.arange(x.shape[0])
    window = t > 60.0
    slope = np.polyfit(t[window], np.log(np.linalg.norm(x[window], axis=1)), 1)[0]
    assert spectrum.spectral_abscissa > 0.05
    assert slope == pytest.approx(spectrum.spectral_abscissa, rel=0.01)
