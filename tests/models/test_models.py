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


# The alarm may fire inside a gc callback (hypothesis installs one), where Python reports the
# exception as "unraisable" and drops it; the handler re-fires every 0.1 s for exactly that case,
# so the report is expected noise, not a failure.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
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
    """Off the main thread sympy cannot be interrupted: only rational laws are solved symbolically there, and
    the built-in laws use their shipped closed forms (symplatoon.models._equilibria) in any thread."""
    from concurrent.futures import ThreadPoolExecutor

    cosine = CarFollowingModel("cosine OVM", "alpha*(15*(1 - cos(pi*(s - 2)/30)) - v) + beta*ds",
                               {"alpha": 0.6, "beta": 0.9}, spacing_range=(2, 32), velocity_range=(0, 30))
    with ThreadPoolExecutor(1) as pool:
        idm_method = pool.submit(lambda: idm().equilibrium(15.0)[1]).result()
        ovm_result = pool.submit(lambda: ovm().equilibrium(15.0)).result()
        user_result = pool.submit(lambda: cosine.equilibrium(15.0)).result()
    assert idm_method == "closed form"
    assert ovm_result[1] == "closed form" and ovm_result[0] == pytest.approx(17.0, abs=1e-10)
    assert user_result[1] == "numeric" and user_result[0] == pytest.approx(17.0, abs=1e-10)


# -- user models: every malformed law is one line naming the argument, expected and actual ----------
def _one_line(exc_info, *fragments):
    message = str(exc_info.value)
    assert "\n" not in message and len(message) < 300, message
    for fragment in fragments:
        assert fragment in message, message


@pytest.mark.parametrize("text, reason", [
    ("hello world(", "was never closed"),
    ("S +* 2", "invalid syntax"),
    ("import os", "invalid syntax"),
    ("", "empty"),
    ("lambda: 1", "lambda is not allowed"),
    ("s if v else 1", "use Piecewise"),
    ("s[0]", "indexing is not allowed"),
    ("f(s) - v", "unknown function 'f'"),
    ("Integral(s, v)", "unknown function 'Integral'"),
    ("sin", "must be called"),
    ("sin(s, v)", "argument"),
    ("'s' - v", "not a real number"),
    ("2j*s - v", "not a real number"),
    ("s % 2", "Mod is not allowed"),
    ("log(s, base=2)", "positional arguments only"),
    ("9**9**9**9", "too large"),
    ("(" * 300 + "s" + ")" * 300, "nested"),
])
def test_string_that_is_not_a_formula(text, reason):
    with pytest.raises(ModelError) as info:
        CarFollowingModel("user", text, {"k": 1.0})
    _one_line(info, "model user: acceleration must be a formula in s, ds, v and the parameters; got", reason)


def test_string_is_parsed_without_eval(tmp_path):
    marker = tmp_path / "pwned"
    for attack in (f"__import__('pathlib').Path({str(marker)!r}).touch()",
                   "().__class__.__bases__[0].__subclasses__()",
                   f"Piecewise((open({str(marker)!r}, 'w'), True))"):
        with pytest.raises(ModelError, match="acceleration must be a formula"):
            CarFollowingModel("user", attack, {})
    assert not marker.exists()


def test_string_formulas_match_sympy_expressions():
    text = CarFollowingModel("t", "Piecewise((0, s < 2), (k*(s - 2 - t_h*v)^2/10, True)) + lam*ds",
                             {"k": 1.0, "t_h": 1.5, "lam": 0.5})
    k, th, lam = sp.symbols("k t_h lam")
    obj = CarFollowingModel("o", sp.Piecewise((0, S < 2), (k * (S - 2 - th * V) ** 2 / 10, True)) + lam * DS,
                            {"k": 1.0, "t_h": 1.5, "lam": 0.5})
    assert sp.simplify(text.acceleration - obj.acceleration) == 0
    assert "V" in CarFollowingModel("p", "k*(V*tanh(s) - v)", {"k": 1.0, "V": 20.0}).values


@pytest.mark.parametrize("acceleration, fragments", [
    ("1", ["must depend on the states s, ds, v; got the constant '1'", "depends on none of them"]),
    ("0", ["must depend on the states s, ds, v; got the constant '0'"]),
    ("V - V", ["must depend on the states", "constant '0'"]),
    ("0*S", ["must depend on the states", "constant '0'"]),
    ("(S - S)", ["must depend on the states", "constant '0'"]),
    (V - V, ["must depend on the states", "constant '0'"]),
    (0 * S, ["must depend on the states", "constant '0'"]),
    (sp.Symbol("k") + 0 * S, ["must depend on the states s, ds, v; got the constant 'k' (as sympy simplified it)"]),
    ("k + 0*s", ["must depend on the states s, ds, v; got the constant 'k'"]),
    ("k*s*0 + k", ["got the constant 'k'"]),
    ("(k - 1)*s + 2", ["acceleration with the parameter values must depend on the states", "constant '2'"]),
    ("1 + 0*ds", ["must depend on the states", "constant '1'"]),
    ("1 + ds", ["must depend on the gap s at ds = 0", "got f(s, 0, v) = '1'"]),
    ("k*(20 - v)", ["must depend on the gap s", "'20.0 - 1.0*v'"]),
    ("ds*s", ["must depend on the gap s", "f(s, 0, v) = '0'"]),
])
def test_law_without_the_gap_is_refused_at_construction(acceleration, fragments):
    with pytest.raises(ModelError) as info:
        CarFollowingModel("flat", acceleration, {"k": 1.0})
    _one_line(info, "model flat:", *fragments)


def test_a_constant_law_is_a_model_error_not_an_attribute_error():
    """Issue 18.6: k + 0*S (sympy: k) substituted to a Python float, then .has raised AttributeError."""
    with pytest.raises(ModelError, match=r"model X: acceleration must depend on the states s, ds, v; got the "
                                         r"constant 'k'"):
        CarFollowingModel("X", sp.Symbol("k") + 0 * S, {"k": 1.0}).linearize(10.0)
    # a bare parameter that is not constant-only still works: k*s - v substitutes to a sympy expression
    assert CarFollowingModel("Y", sp.Symbol("k") * S - V, {"k": 1.0}).equilibrium_spacing(10.0) == pytest.approx(10.0)


@pytest.mark.parametrize("acceleration, params, fragments", [
    ("S - V", {}, ["symbols ['S', 'V']", "the states are spelled s, ds, v"]),
    ("k*(s - v) + I", {"k": 1.0}, ["must be real", "imaginary unit I"]),
    (sp.I * S - V, {}, ["must be real"]),
    ("1/0 + s", {}, ["must be finite", "zoo"]),
    ("nan*s", {}, ["must be finite", "nan"]),
    ("oo*s - v", {}, ["must be finite", "oo"]),
    ("s/(k - 1) - v", {"k": 1.0}, ["with the parameter values must be finite", "zoo"]),
    (None, {}, ["must be a sympy expression or a string formula", "NoneType None"]),
    ([S, V], {}, ["must be a sympy expression or a string formula", "list [s, v]"]),
    ("(s, v)", {}, ["must be a scalar expression", "tuple"]),
    ("s > v", {}, ["must be a scalar expression", "StrictGreaterThan"]),
    (True, {}, ["must be a scalar expression", "BooleanTrue"]),
    (sp.Matrix([S]), {}, ["must be a scalar expression", "Matrix"]),
    (sp.Function("g")(S) - V, {}, ["undefined ['g']"]),
    (sp.Derivative(S**2, S) - V, {}, ["unevaluated Derivative", ".doit()"]),
    (sp.Integral(S, (S, 0, 1)) + S - V, {}, ["unevaluated Integral"]),
])
def test_malformed_acceleration_is_one_line(acceleration, params, fragments):
    with pytest.raises(ModelError) as info:
        CarFollowingModel("user", acceleration, params)
    _one_line(info, "model user: acceleration", *fragments)


def test_long_acceleration_is_truncated_in_messages():
    long_law = " + ".join(f"sin({i}*s)" for i in range(1, 200)) + " + I"
    with pytest.raises(ModelError) as info:
        CarFollowingModel("long", long_law, {})
    _one_line(info, "must be real", "...'")


@pytest.mark.parametrize("kwargs, error, fragments", [
    ({"spacing_range": (0, 1, 2)}, ModelError, ["spacing_range must be a pair (low, high); got (0, 1, 2)"]),
    ({"spacing_range": (0, "s")}, ModelError, ["spacing_range bounds must be real numbers or expressions in the parameters"]),
    ({"spacing_range": (0, float("nan"))}, ModelError, ["spacing_range bounds", "'nan'"]),
    ({"spacing_range": (5, 2)}, ModelError, ["spacing_range must be (low, high) with low < high; got (5, 2)"]),
    ({"velocity_range": (0, "v max")}, ModelError, ["velocity_range must be a formula in the parameters", "'v max'"]),
    ({"velocity_range": ("k", 0.5)}, ParameterError, ["velocity_range must be (low, high) with low < high",
                                                       "got (k, 0.5) = (1, 0.5)"]),
    ({"constraints": ("k",)}, ModelError, ["constraints must be conditions on the parameters ['k']", "got 'k'"]),
    ({"constraints": ("k > s",)}, ModelError, ["constraints must be conditions", "got 'k > s'"]),
    ({"constraints": ("k > 2",)}, ParameterError, ["parameters must satisfy k > 2; got k=1"]),
])
def test_malformed_ranges_and_constraints(kwargs, error, fragments):
    with pytest.raises(error) as info:
        CarFollowingModel("user", "k*(s - v)", {"k": 1.0}, **kwargs)
    _one_line(info, "model user:", *fragments)
    assert CarFollowingModel("ok", "k*(s - v)", {"k": 1.0, "lo": 1.0}, spacing_range=("lo", "oo"),
                             constraints=("k > 0",)).spacing_interval == (1.0, math.inf)


@pytest.mark.parametrize("parameters, error, fragment", [
    (None, ModelError, "parameters must be a mapping name -> value or a tuple of Parameter; got None"),
    ([("k", 1.0)], ModelError, "got [('k', 1.0)]"),
    ({1: 2.0}, ModelError, "parameter name must be an identifier other than s, ds, v; got 1"),
    ({"k": float("nan")}, ParameterError, "parameter k must be finite; got nan"),
    ({"k": "1"}, ParameterError, "parameter k must be a real number; got '1'"),
    ({"k": 1j}, ParameterError, "parameter k must be a real number; got 1j"),
])
def test_malformed_parameters(parameters, error, fragment):
    with pytest.raises(error) as info:
        CarFollowingModel("user", "k*(s - v)", parameters)
    _one_line(info, fragment)


def test_law_whose_every_gap_is_an_equilibrium_is_one_line():
    """sin^2 + cos^2 - 1 depends on s on paper only: found flat when the equilibrium is sought."""
    flat = CarFollowingModel("trig", "k*(sin(s)**2 + cos(s)**2 - 1) + ds", {"k": 1.0})
    with pytest.raises(EquilibriumError) as info:
        flat.linearize(10.0)
    _one_line(info, "model trig has no unique equilibrium at v = 10 m/s", "for every gap tried",
              "undetermined")


def test_many_equilibria_are_listed_briefly(monkeypatch):
    import symplatoon.models.base as base

    monkeypatch.setattr(base, "_solve_within", lambda *args: None)  # the numeric root finder's list
    wavy = CarFollowingModel("wavy", "sin(s) - v/100", {}, spacing_range=(0, 200))
    with pytest.raises(EquilibriumError) as info:
        wavy.equilibrium(10.0)
    _one_line(info, "model wavy has", "and 59 more")


@pytest.mark.parametrize("law", ["cbrt(s - 2*v)", "sqrt(s - 2*v)"])
@pytest.mark.parametrize("backend", ["sympy", "casadi"])
def test_non_differentiable_equilibrium(law, backend):
    with pytest.raises(EquilibriumError) as info:
        CarFollowingModel("kink", law, {}).linearize(10.0, backend=backend)
    _one_line(info, "model kink", "equilibrium s = 20 m, v = 10 m/s")


def test_function_numpy_cannot_evaluate_is_a_model_error():
    model = CarFollowingModel("zeta", 0.6 * (15 + sp.zeta(S) - V) + 0.9 * DS, {})
    with pytest.raises(ModelError) as info:
        model.linearize(10.0)
    _one_line(info, "model zeta: acceleration", "cannot be evaluated with numpy", "zeta")


def test_bad_backend_is_refused_before_the_equilibrium_search():
    with pytest.raises(ParameterError, match="backend must be 'sympy' or 'casadi'; got 'jax'"):
        ovm().linearize(35.0, backend="jax")  # no equilibrium at 35 m/s: the backend is reported first
