"""Transfer functions: state space vs python-control, rational form, symbolic path, low-frequency expansion."""

from __future__ import annotations

import control
import numpy as np
import pytest
import sympy as sp

from symplatoon import LQRDesign, assemble, car_following_transfer_function, closed_loop, symbolic_closed_loop
from symplatoon.linear.rational import RationalTransferFunction
from symplatoon.linear.state_space import frequency_response
from symplatoon.traffic.topology import Topology

OMEGA = np.logspace(-4, 2, 600)


def lqr_closed_loop(topology, m, lin):
    plant = assemble(Topology.parse(topology, m), lin)
    return plant, closed_loop(plant, LQRDesign()(plant))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_closed_loop_refuses_a_non_finite_gain(paper_lin, bad):
    """Issue 18.6: a NaN in K raised numpy's LinAlgError from the eigenvalue solver."""
    from symplatoon import ParameterError
    from symplatoon.linear.state_space import spectral_abscissa

    plant = assemble(Topology.msl(3), paper_lin)
    K = LQRDesign()(plant).copy()
    K[0, 3] = bad
    with pytest.raises(ParameterError, match=rf"gain K must be finite; got {bad} at entry 3 of \["):
        closed_loop(plant, K)
    with pytest.raises(ParameterError, match="gain K must be an array of 6 numbers"):
        closed_loop(plant, [["a"] * 6])
    A = plant.A.copy()
    A[5, 0] = bad
    with pytest.raises(ParameterError, match="matrix A must be finite .* got 1 NaN or infinite entries of 36"):
        spectral_abscissa(A)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", range(2, 11))
def test_frequency_response_matches_python_control(topology, m, paper_lin):
    plant, cl = lqr_closed_loop(topology, m, paper_lin)
    ours = cl.frequency_response(OMEGA)
    reference = control.frequency_response(plant.to_control(LQRDesign()(plant)), OMEGA)
    theirs = np.asarray(reference.complex).ravel()
    np.testing.assert_allclose(np.abs(ours), np.abs(theirs), rtol=1e-9, atol=0)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", [2, 4, 8])
def test_dc_gain_is_one_and_poles_stable(topology, m, paper_lin):
    _, cl = lqr_closed_loop(topology, m, paper_lin)
    assert cl.dc_gain == pytest.approx(1.0, abs=1e-12)
    assert abs(cl.frequency_response([0.0])[0] - 1.0) < 1e-12
    assert np.all(cl.transfer_function().poles.real < 0)


def test_mpf_keeps_defective_hdv_eigenvalues(paper_lin):
    """The trap in DESIGN.md: modal evaluation is wrong here, the batched solve is not."""
    plant, cl = lqr_closed_loop("MPF", 6, paper_lin)
    hdv_poles = np.roots([1.0, paper_lin.alpha2, paper_lin.alpha1])
    eig = np.linalg.eigvals(cl.A)
    for pole in hdv_poles:
        assert np.sum(np.abs(eig - pole) < 1e-2) == 5  # five HDVs share each pole (defective block)
    w = np.array([1e-3, 0.05, 0.3, 2.0])
    direct = np.array([(cl.C @ np.linalg.inv(1j * x * np.eye(12) - cl.A) @ cl.H)[0, 0] for x in w])
    np.testing.assert_allclose(cl.frequency_response(w), direct, rtol=1e-10)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", range(2, 7))
def test_rational_form_matches_state_space(topology, m, paper_lin):
    _, cl = lqr_closed_loop(topology, m, paper_lin)
    tf = cl.transfer_function()
    # relative accuracy is lost only where |G| < 1e-12 (far above the bandwidth)
    np.testing.assert_allclose(tf.frequency_response(OMEGA), cl.frequency_response(OMEGA), rtol=1e-8, atol=1e-12)
    reference = control.ss2tf(cl.to_control())
    np.testing.assert_allclose(tf.den, np.asarray(reference.den[0][0]) / reference.den[0][0][0], rtol=1e-8)


def test_hdv_transfer_function_is_eq_20(paper_lin):
    alpha, beta = 0.6, 0.9
    v_prime = np.pi / 2  # V'(s*) at s* = 17 for Table I
    G = car_following_transfer_function(paper_lin)
    np.testing.assert_allclose(G.num, [beta, alpha * v_prime])
    np.testing.assert_allclose(G.den, [1.0, alpha + beta, alpha * v_prime])
    s = 1j * OMEGA
    np.testing.assert_allclose(G.frequency_response(OMEGA),
                               (beta * s + alpha * v_prime) / (s**2 + (alpha + beta) * s + alpha * v_prime), rtol=1e-13)


@pytest.mark.slow
@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", [2, 3])
def test_symbolic_path_matches_numeric(topology, m, paper_lin):
    G, gains = symbolic_closed_loop(Topology.parse(topology, m))
    plant, cl = lqr_closed_loop(topology, m, paper_lin)
    K = LQRDesign()(plant).ravel()
    a1, a2, a3 = sp.symbols("alpha_1 alpha_2 alpha_3", real=True)
    values = {a1: paper_lin.alpha1, a2: paper_lin.alpha2, a3: paper_lin.alpha3, **dict(zip(gains, K))}
    f = sp.lambdify(sp.Symbol("s"), G.subs(values), "numpy")
    w = np.array([1e-2, 0.1, 0.5, 3.0])
    np.testing.assert_allclose(f(1j * w), cl.frequency_response(w), rtol=1e-9)


def test_symbolic_hdv_condition():
    """|G_HDV(jw)|^2 - 1 has numerator w^2 (a3^2 - a2^2 + 2 a1) - w^4 (the closed form)."""
    a1, a2, a3, w = sp.symbols("alpha_1 alpha_2 alpha_3 omega", positive=True)
    num = a1**2 + (a3 * w) ** 2
    den = (a1 - w**2) ** 2 + (a2 * w) ** 2
    assert sp.expand(num - den - (w**2 * (a3**2 - a2**2 + 2 * a1) - w**4)) == 0


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", [2, 5, 9])
def test_low_frequency_coefficient(topology, m, paper_lin):
    _, cl = lqr_closed_loop(topology, m, paper_lin)
    w = 1e-3
    numeric = (abs(cl.frequency_response([w])[0]) ** 2 - 1.0) / w**2
    assert cl.low_frequency_coefficient == pytest.approx(numeric, rel=1e-4, abs=1e-8)
    assert cl.transfer_function().low_frequency_coefficient == pytest.approx(cl.low_frequency_coefficient, rel=1e-6)


def test_rational_low_frequency_coefficient_closed_form():
    a1, a2, a3 = 0.9, 1.5, 0.9
    G = RationalTransferFunction([a3, a1], [1.0, a2, a1])
    assert G.low_frequency_coefficient == pytest.approx((a3**2 - a2**2 + 2 * a1) / a1**2, rel=1e-12)


def test_frequency_response_rejects_bad_omega():
    with pytest.raises(ValueError, match="omega"):
        frequency_response(np.eye(1), np.ones((1, 1)), np.ones((1, 1)), [-1.0])


def test_closed_loop_refuses_a_destabilizing_gain(paper_lin):
    """Before: the frequency response of an unstable loop came back without a word."""
    from symplatoon import AnalysisError

    mpf = assemble(Topology.mpf(2), paper_lin)
    with pytest.raises(AnalysisError, match=r"gain K does not stabilize the platoon 1C0 \(size 2\): "
                                            r"A - B K has spectral abscissa \+0 \(must be < 0\)"):
        closed_loop(mpf, np.zeros((1, 4)))  # the tail CAV never reacts: a double integrator
    msl = assemble(Topology.msl(3), paper_lin)
    K = -5.0 * LQRDesign()(msl)  # the wrong sign of u = -K x
    assert np.linalg.eigvals(msl.closed_loop_matrix(K)).real.max() > 0
    with pytest.raises(AnalysisError, match=r"platoon 0C2\+ \(size 3\)"):
        closed_loop(msl, K)
    loop = closed_loop(msl, LQRDesign()(msl))
    assert loop.is_internally_stable and loop.spectral_abscissa < 0


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
@pytest.mark.parametrize("m", range(2, 9))
def test_rational_form_has_no_rounding_noise_coefficients(topology, m, paper_lin):
    """The numerator used to start with 1e-15..1e-12 terms left by ``poly(A - HC) - poly(A)``."""
    _, cl = lqr_closed_loop(topology, m, paper_lin)
    tf = cl.transfer_function()
    assert abs(tf.num[0]) > 1e-6 * np.abs(tf.num).max()
    # relative degree: m for MSL (the leading coefficient is alpha3^m), 2 for MPF
    assert tf.den.size - tf.num.size == (m if topology == "MSL" else 2)
    if topology == "MSL":
        assert tf.num[0] == pytest.approx(paper_lin.alpha3**m, rel=1e-9)
    np.testing.assert_allclose(tf.frequency_response(OMEGA), cl.frequency_response(OMEGA), rtol=1e-8, atol=1e-12)


def test_rational_trims_leading_coefficients_relative_to_the_largest():
    G = RationalTransferFunction([3e-13, 1.0, 2.0], [1.0, 3.0, 2.0])
    assert G.num.tolist() == [1.0, 2.0]
    assert RationalTransferFunction([3e-11, 1.0, 2.0], [1.0, 3.0, 2.0]).num.size == 3  # above 1e-12 * max
    big = RationalTransferFunction([3e7, 1e20, 2e20], [1e20, 3e20, 2e20])  # the rule is scale free
    np.testing.assert_allclose(big.num, [1.0, 2.0])
    small_constant = RationalTransferFunction([1.0], [1.0, 1.0, 1e-14])  # a slow pole, not noise
    assert small_constant.den.tolist() == [1.0, 1.0, 1e-14]
    assert RationalTransferFunction([0.0, 0.0], [1.0, 1.0]).num.tolist() == [0.0]
    with pytest.raises(ValueError, match="non-zero denominator"):
        RationalTransferFunction([1.0], [0.0, 0.0])
