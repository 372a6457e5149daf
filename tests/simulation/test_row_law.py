"""The numba backend's row laws: the cos/sin kernels against mpmath, the laws against the scalar ones."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
import sympy as sp

from symplatoon import DS, CarFollowingModel, ModelError, S, V, idm
from symplatoon.models import cacc, ovm

numba = pytest.importorskip("numba")
mpmath = pytest.importorskip("mpmath")

from symplatoon.simulation._row_law import TRIG_LIMIT, kernel_cos, kernel_sin, row_law  # noqa: E402


@numba.njit
def _kernels(x, cos_out, sin_out):  # type: ignore[no-untyped-def]
    for i in range(x.size):
        cos_out[i] = kernel_cos(x[i])
        sin_out[i] = kernel_sin(x[i])


def kernels(x):
    cos_out, sin_out = np.empty_like(x), np.empty_like(x)
    _kernels(x, cos_out, sin_out)
    return cos_out, sin_out


def ulp_errors(values, exact_function, x):
    """|value - exact| in ulps of the exact result, exact from mpmath at 300 bits."""
    errors = np.empty(x.size)
    correctly_rounded = np.empty(x.size, dtype=bool)
    with mpmath.workprec(300):
        for i, (value, point) in enumerate(zip(values, x)):
            exact = exact_function(mpmath.mpf(float(point)))
            errors[i] = float(abs(mpmath.mpf(float(value)) - exact)) / np.spacing(abs(float(exact)))
            correctly_rounded[i] = float(value) == float(exact)
    return errors, correctly_rounded


def hard_arguments(rng, n):
    """Doubles nearest to k pi/2 (the cancellation cases), their neighbors, O(1) and log-spread values."""
    k = rng.integers(-2**20 + 1, 2**20, n)
    near = k * (np.pi / 2)
    x = np.concatenate([near, np.nextafter(near, np.inf), rng.uniform(-4.0, 4.0, n),
                        10.0 ** rng.uniform(-300.0, 6.3, n) * rng.choice([-1.0, 1.0], n)])
    return x[np.abs(x) < TRIG_LIMIT]


@pytest.mark.slow
def test_kernels_are_within_an_ulp_and_a_bit_of_the_exact_values():
    x = hard_arguments(np.random.default_rng(0), 5000)
    cos_x, sin_x = kernels(x)
    for values, exact_function, name in ((cos_x, mpmath.cos, "cos"), (sin_x, mpmath.sin, "sin")):
        errors, correctly_rounded = ulp_errors(values, exact_function, x)
        assert errors.max() <= 1.5, (name, x[np.argmax(errors)], errors.max())  # measured: 1.06 (cos), 0.76 (sin)
        assert correctly_rounded.mean() >= 0.98, name  # measured: 99 %
        assert np.allclose(values, np.cos(x) if name == "cos" else np.sin(x), rtol=0.0, atol=4e-16)


def test_kernel_special_values():
    x = np.array([0.0, -0.0, 1e-300, -5e-324, 1e-9])
    cos_x, sin_x = kernels(x)
    assert np.array_equal(cos_x, np.cos(x))  # 1.0 (or 1 - 5e-19 rounded to 1.0)
    assert np.array_equal(sin_x, x) and np.signbit(sin_x[1])  # sin x = x for tiny x, sign kept
    cos_nan, sin_nan = kernels(np.array([np.nan, np.inf]))
    assert np.isnan(cos_nan).all() and np.isnan(sin_nan).all()


def evaluate(law, s, ds, v, theta=None):
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (s, ds, v)]
    out = np.empty_like(arrays[0])
    theta = np.empty(1) if theta is None else np.ascontiguousarray(theta, dtype=float).ravel()
    pointer = ctypes.POINTER(ctypes.c_double)
    law.ctypes(*(a.ctypes.data_as(pointer) for a in (*arrays, theta, out)), out.size)
    return out


def scalar(model, s, ds, v):
    compiled = model.compiled_acceleration()
    return np.array([compiled(*point) for point in zip(s, ds, v)])


def states(n=400, seed=1):
    rng = np.random.default_rng(seed)
    s, ds, v = rng.uniform(-1.0, 45.0, n), rng.uniform(-4.0, 4.0, n), rng.uniform(0.0, 32.0, n)
    s[:4] = (2.0, 32.0, 1.0, 17.0)  # OVM's Piecewise boundaries, its lower branch, the equilibrium
    return s, ds, v


SINE = CarFollowingModel("sine", 0.5 * (15 * (1 + sp.sin(sp.pi * (S - 17) / 30)) - V) + 0.8 * DS, {},
                         spacing_range=(2, 32))
TRIG_FREE_PIECEWISE = CarFollowingModel(
    "ramp", 0.6 * (sp.Piecewise((0, S < 5), (S - 5, S < 35), (30, True)) - V) + 0.9 * DS, {}, spacing_range=(5, 35))


@pytest.mark.slow
@pytest.mark.parametrize("model", [ovm(), SINE], ids=lambda m: m.name)
def test_trigonometric_laws_agree_with_the_scalar_law_to_rounding(model):
    s, ds, v = states()
    fast, exact = evaluate(row_law(model), s, ds, v), scalar(model, s, ds, v)
    assert np.allclose(fast, exact, rtol=1e-14, atol=1e-14)
    assert np.allclose(fast, model.acceleration_function()(s, ds, v), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("model", [idm(), cacc(), TRIG_FREE_PIECEWISE], ids=lambda m: m.name)
def test_laws_without_trigonometry_give_the_scalar_bits(model):
    s, ds, v = states()
    s = np.abs(s) + 0.5  # IDM needs a positive gap
    assert np.array_equal(evaluate(row_law(model), s, ds, v), scalar(model, s, ds, v))


@pytest.mark.slow
def test_arguments_outside_the_kernels_fall_back_to_libm():
    s, ds, v = states(50)
    s = np.abs(s) + 0.5  # 3e6 s >= TRIG_LIMIT for every s > 0.35
    for name, wave in (("steep", sp.cos(3e6 * S)), ("secant", sp.sec(3e6 * S) * 1e-3), ("sinc", sp.sinc(3e6 * S))):
        steep = CarFollowingModel(name, 0.6 * (15 + wave - V) + 0.9 * DS, {}, spacing_range=(1, 40))
        assert np.array_equal(evaluate(row_law(steep), s, ds, v), scalar(steep, s, ds, v)), name
    s, ds, v = states(50)
    s[7] = np.nan  # a NaN cos argument: the whole row is evaluated by the scalar law (OVM gives 30 m/s there)
    assert np.array_equal(evaluate(row_law(ovm()), s, ds, v), scalar(ovm(), s, ds, v), equal_nan=True)
    s[7], v[9] = 17.0, np.nan  # NaN elsewhere stays NaN on the fast path
    fast = evaluate(row_law(ovm()), s, ds, v)
    assert np.isnan(fast[9]) and np.allclose(np.delete(fast, 9), np.delete(scalar(ovm(), s, ds, v), 9), atol=1e-14)


def test_row_laws_are_memoized_and_uncompilable_models_raise():
    assert row_law(ovm()) is row_law(ovm())
    with pytest.raises(ModelError, match="numba cannot compile"):
        row_law(CarFollowingModel("zeta", 0.6 * (15 + sp.zeta(S) - V) + 0.9 * DS, {}))


@pytest.mark.slow
@pytest.mark.parametrize("model, names", [(ovm(), ("alpha", "beta", "s_max")), (idm(), ("T", "v0"))],
                         ids=["ovm", "idm"])
def test_per_vehicle_parameters_agree_with_each_driver_s_own_scalar_law(model, names):
    """theta[p n + i] is vehicle i's value of parameter p; the others keep the model's values."""
    s, ds, v = states(60)
    s = np.abs(s) + 0.5
    rng = np.random.default_rng(3)
    theta = np.array([model.values[name] * rng.uniform(0.8, 1.2, s.size) for name in names])
    fast = evaluate(row_law(model, names), s, ds, v, theta)
    own = np.array([float(model.with_parameters(**dict(zip(names, column))).acceleration_function()(*point))
                    for column, point in zip(theta.T, zip(s, ds, v))])
    scale = 1e-12 * np.abs(own).max()  # the substituted expression is folded differently (IDM: 1e-12 measured)
    assert np.allclose(fast, own, rtol=0.0, atol=scale)
    s[5] = np.nan  # the libm fallback reads the parameters too
    fallback = evaluate(row_law(model, names), s, ds, v, theta)
    assert np.allclose(np.delete(fallback, 5), np.delete(own, 5), rtol=0.0, atol=scale)
    with pytest.raises(ModelError, match="has no parameter gamma"):
        row_law(model, ["gamma"])
