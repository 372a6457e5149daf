"""Car-following models: equilibria, linearization, sympy vs CasADi, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from symplatoon import (DS, EquilibriumError, Linearization, ModelError, ParameterError, S, V, CarFollowingModel,
                        cacc, idm, ovm)


def test_ovm_paper_values():
    lin = ovm().linearize(15.0)
    assert lin.s_eq == pytest.approx(17.0, abs=1e-12)
    assert lin.alpha1 == pytest.approx(0.3 * math.pi, rel=1e-14)
    assert lin.alpha2 == pytest.approx(1.5, rel=1e-14)
    assert lin.alpha3 == pytest.approx(0.9, rel=1e-14)
    assert lin.equilibrium_method == "closed form"


@pytest.mark.parametrize("v", [3.0, 10.0, 15.0, 22.0, 28.0])
def test_ovm_against_hand_derivatives(v):
    # V(s*) = v  =>  s* = s_min + (s_max - s_min)/pi * acos(1 - 2 v / v_max);  V'(s) = v_max pi/(2 L) sin(...)
    alpha, beta, s_min, s_max, v_max = 0.6, 0.9, 2.0, 32.0, 30.0
    length = s_max - s_min
    s_eq = s_min + length / math.pi * math.acos(1 - 2 * v / v_max)
    v_prime = v_max * math.pi / (2 * length) * math.sin(math.pi * (s_eq - s_min) / length)
    lin = ovm().linearize(v)
    assert lin.s_eq == pytest.approx(s_eq, rel=1e-12)
    assert lin.alphas == pytest.approx((alpha * v_prime, alpha + beta, beta), rel=1e-12)


@pytest.mark.parametrize("v", [2.0, 8.0, 15.0, 24.0, 29.0])
@pytest.mark.parametrize("params", [{}, {"T": 1.0, "delta": 3.0, "a": 0.73, "b": 1.67, "s0": 1.5}])
def test_idm_alphas_match_closed_form(v, params):
    model = idm().with_parameters(**params)
    p = model.values
    a, b, T, s0, v0, d = p["a"], p["b"], p["T"], p["s0"], p["v0"], p["delta"]
    desired = s0 + v * T
    s = desired / math.sqrt(1 - (v / v0) ** d)
    f_s = 2 * a * desired**2 / s**3
    f_ds = a * 2 * desired / s**2 * v / (2 * math.sqrt(a * b))
    f_v = -a * d * v ** (d - 1) / v0**d - 2 * a * desired * T / s**2
    lin = model.linearize(v)
    assert lin.s_eq == pytest.approx(s, rel=1e-12)
    assert lin.alpha1 == pytest.approx(f_s, rel=1e-10)
    assert lin.alpha2 == pytest.approx(f_ds - f_v, rel=1e-10)
    assert lin.alpha3 == pytest.approx(f_ds, rel=1e-10)


def test_cacc_matches_eq_23():
    kp, kd, th, dt = 0.45, 0.25, 1.0, 0.1
    lin = cacc().linearize(15.0)
    den = kd * th + dt
    assert lin.s_eq == pytest.approx(2.0 + th * 15.0)
    assert lin.alphas == pytest.approx((kp / den, (kd + kp * th) / den, kd / den), rel=1e-12)
    tf = lin.transfer_function()
    assert tf.num == pytest.approx([kd / den, kp / den])
    assert tf.den == pytest.approx([1.0, kd / den + kp * th / den, kp / den])


def fvd():
    k, lam, v0, b, sc = sp.symbols("k lam v0 b sc")
    return CarFollowingModel("FVD", k * (v0 * (sp.tanh(S / b - sc) + sp.tanh(sc)) / 2 - V) + lam * DS,
                             {"k": 0.41, "lam": 0.5, "v0": 16.8, "b": 1.0, "sc": 2.0},
                             velocity_range=(0, v0))


@pytest.mark.parametrize("model, speeds", [
    (ovm(), [1.0, 7.5, 15.0, 29.0]),
    (idm(), [1.0, 15.0, 29.5]),
    (cacc(), [0.5, 15.0, 40.0]),
    (fvd(), [2.0, 10.0, 16.0]),
])
def test_sympy_and_casadi_agree(model, speeds):
    for v in speeds:
        exact = model.linearize(v, backend="sympy")
        ad = model.linearize(v, backend="casadi")
        np.testing.assert_allclose(ad.alphas, exact.alphas, rtol=1e-10, atol=1e-12)


def test_casadi_function_matches_numpy_callable():
    rng = np.random.default_rng(0)
    for model in (ovm(), idm(), cacc(), fvd()):
        f_np = model.acceleration_function()
        f_ca = model.to_casadi()
        for s, ds, v in zip(rng.uniform(3, 40, 20), rng.uniform(-3, 3, 20), rng.uniform(1, 25, 20)):
            assert float(f_ca(s, ds, v)) == pytest.approx(float(f_np(s, ds, v)), rel=1e-12, abs=1e-12)


def test_numeric_equilibrium_fallback():
    # sympy cannot solve tanh(s/10) + s/100 = c in closed form: the bracketed root finder takes over
    k = sp.Symbol("k")
    model = CarFollowingModel("tanh-OV", k * (20 * sp.tanh(S / 10) + S / 5 - V) + 0.5 * DS, {"k": 0.5})
    s_eq, method = model.equilibrium(12.0)
    assert method == "numeric"
    assert 20 * math.tanh(s_eq / 10) + s_eq / 5 == pytest.approx(12.0, abs=1e-12)
    # and its linearization agrees with CasADi
    np.testing.assert_allclose(model.linearize(12.0, "casadi").alphas, model.linearize(12.0).alphas, rtol=1e-10)


def test_fvd_in_readme_linearizes():
    lin = fvd().linearize(10.0)
    assert lin.alpha3 == pytest.approx(0.5)
    assert lin.alpha2 == pytest.approx(0.91)
    assert fvd().acceleration_function()(lin.s_eq, 0.0, 10.0) == pytest.approx(0.0, abs=1e-10)


@pytest.mark.parametrize("v", [30.0, 35.0, 0.0, -1.0])
def test_ovm_without_equilibrium(v):
    with pytest.raises(EquilibriumError, match=r"OVM.*admissible velocities are 0 < v < 30"):
        ovm().equilibrium_spacing(v)


def test_idm_without_equilibrium():
    with pytest.raises(EquilibriumError, match="IDM"):
        idm().linearize(30.0)


def test_equilibrium_without_root_is_reported():
    k = sp.Symbol("k")
    never = CarFollowingModel("never", k * (1 + S**2 / (1 + S**2)) + 0 * V, {"k": 1.0})
    with pytest.raises(EquilibriumError, match="no equilibrium"):
        never.equilibrium_spacing(10.0)


def test_parameter_validation():
    with pytest.raises(ParameterError, match="kp must be > 0; got -1"):
        cacc(kp=-1.0)
    with pytest.raises(ParameterError, match="s_max > s_min"):
        ovm(s_min=10.0, s_max=5.0)
    with pytest.raises(ParameterError, match="has no parameter gamma"):
        ovm().with_parameters(gamma=1.0)
    with pytest.raises(ParameterError, match="real number"):
        ovm(alpha="fast")
    with pytest.raises(ParameterError, match="finite"):
        idm(v0=float("nan"))
    assert isinstance(ParameterError("x"), ValueError)


def test_model_with_unknown_symbol():
    with pytest.raises(ModelError, match=r"\['w'\]"):
        CarFollowingModel("bad", sp.Symbol("w") * S, {"k": 1.0})


def test_with_parameters_returns_new_model():
    base = ovm()
    other = base.with_parameters(alpha=0.8)
    assert base.values["alpha"] == 0.6 and other.values["alpha"] == 0.8
    assert other.linearize(15.0).alpha1 == pytest.approx(0.8 * math.pi / 2)


def test_symbolic_alphas_of_ovm():
    a1, a2, a3 = ovm().symbolic_alphas()
    assert sp.simplify(a2 - (sp.Symbol("alpha", real=True) + sp.Symbol("beta", real=True))) == 0
    assert a3 == sp.Symbol("beta", real=True)
    assert a1.has(sp.Symbol("alpha", real=True))


@settings(max_examples=200, deadline=None)
@given(a1=st.floats(0.01, 3.0), a2=st.floats(0.05, 4.0), a3=st.floats(0.0, 3.0))
def test_hdv_string_stability_closed_form(a1, a2, a3):
    """|G_HDV(jw)| <= 1 for all w  <=>  alpha2^2 - alpha3^2 - 2 alpha1 >= 0 (checked on a dense grid)."""
    lin = Linearization(alpha1=a1, alpha2=a2, alpha3=a3, s_eq=20.0, v_eq=10.0)
    margin = lin.hdv_stability_margin
    if abs(margin) < 1e-3:
        return  # too close to the boundary for a finite grid to decide
    w = np.logspace(-3, 2, 4000)
    s = 1j * w
    magnitude = np.abs((a3 * s + a1) / (s * s + a2 * s + a1))
    if lin.is_string_stable:
        assert margin > 0 and magnitude.max() <= 1.0 + 1e-12
    else:
        # |N|^2 - |D|^2 = -w^2 margin - w^4 is largest at w^2 = -margin/2, where |G| must exceed 1
        s_peak = 1j * math.sqrt(-margin / 2)
        assert abs((a3 * s_peak + a1) / (s_peak**2 + a2 * s_peak + a1)) > 1.0
        assert magnitude.max() > 1.0


def test_sympy_solve_is_time_bounded(monkeypatch):
    """An FVD law on which sympy.solve runs for minutes falls back to the numeric root in time."""
    import time

    import symplatoon.models.base as base

    monkeypatch.setattr(base, "_SOLVE_SECONDS", 0.5)
    k, lam, v1, v2, c1, c2, lc = sp.symbols("k lam V1 V2 C1 C2 lc")
    jiang = CarFollowingModel(
        "FVD-Jiang", k * (v1 + v2 * sp.tanh(c1 * (S - lc) - c2) - V) + lam * DS,
        {"k": 0.41, "lam": 0.5, "V1": 6.75, "V2": 7.91, "C1": 0.13, "C2": 1.57, "lc": 5.0},
        spacing_range=(0, 200), velocity_range=(v1 - v2, v1 + v2))
    start = time.perf_counter()
    s_eq, method = jiang.equilibrium(10.0)
    assert time.perf_counter() - start < 10.0
    assert method == "numeric"
    assert 6.75 + 7.91 * math.tanh(0.13 * (s_eq - 5.0) - 1.57) == pytest.approx(10.0, abs=1e-12)


def test_closed_form_equilibrium_in_a_worker_thread():
    """Off the main thread sympy cannot be interrupted: only rational laws are solved symbolically."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as pool:
        idm_method = pool.submit(lambda: idm().equilibrium(15.0)[1]).result()
        ovm_result = pool.submit(lambda: ovm().equilibrium(15.0)).result()
    assert idm_method == "closed form"
    assert ovm_result[1] == "numeric" and ovm_result[0] == pytest.approx(17.0, abs=1e-10)
