"""The compiled built-in laws and the lazy built-in models: in sync with sympy, equal to the symbolic route."""

from __future__ import annotations

import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from symplatoon.errors import EquilibriumError, ParameterError
from symplatoon.models import CarFollowingModel, cacc, idm, model_from_name, ovm, range_policy
from symplatoon.models.vectorized import VectorLinearizer

FACTORIES = {"ovm": ovm, "idm": idm, "cacc": cacc, "range": range_policy}


def symbolic_copy(model: CarFollowingModel) -> CarFollowingModel:
    """The same law built as a user's model: eager, symbolic, linearized by ``lambdify`` (the route before)."""
    acceleration, spacing, velocity, constraints = model._law.symbolic()
    return CarFollowingModel(model.name, acceleration, model.parameters, spacing, velocity, constraints,
                             model.description)


def parameter_sets(name: str, count: int, seed: int = 0) -> list[dict[str, float]]:
    rng = np.random.default_rng(seed)
    draws = {
        "ovm": lambda: {"alpha": rng.uniform(0.2, 1.2), "beta": rng.uniform(0.0, 1.5), "s_min": rng.uniform(0, 8),
                        "s_max": rng.uniform(20, 50), "v_max": rng.uniform(15, 40)},
        "idm": lambda: {"v0": rng.uniform(20, 40), "T": rng.uniform(0.8, 2.0), "s0": rng.uniform(0, 4),
                        "a": rng.uniform(0.5, 2.0), "b": rng.uniform(1.0, 3.0), "delta": rng.uniform(1.0, 6.0)},
        "cacc": lambda: {"kp": rng.uniform(0.1, 1.0), "kd": rng.uniform(0.05, 1.0), "t_h": rng.uniform(0.5, 2.0),
                         "s0": rng.uniform(0, 5), "dt": rng.uniform(0.01, 0.3)},
        "range": lambda: {"alpha": rng.uniform(0.2, 1.0), "beta": rng.uniform(0.0, 1.0),
                          "kappa": rng.uniform(0.3, 1.2), "h_st": rng.uniform(2, 8), "v_max": rng.uniform(15, 40)},
    }
    return [draws[name]() for _ in range(count)]


def velocities(model: CarFollowingModel, count: int) -> np.ndarray:
    low, high = model.velocity_interval
    high = high if math.isfinite(high) else 40.0
    return low + (high - low) * np.linspace(0.02, 0.98, count)


def test_the_shipped_module_is_what_the_build_writes_today():
    from symplatoon.models._compiled_build import build_module

    shipped = Path(__file__).parents[2] / "symplatoon" / "models" / "_compiled_laws.py"
    assert build_module() == shipped.read_text()


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_compiled_linearizations_equal_the_symbolic_route(name):
    worst = 0.0
    for values in parameter_sets(name, 12):
        lazy = FACTORIES[name](**values)
        eager = symbolic_copy(lazy)
        for v in velocities(lazy, 9):
            compiled, symbolic = lazy.linearize(float(v)), eager.linearize(float(v))
            assert compiled.equilibrium_method == symbolic.equilibrium_method == "closed form"
            got = np.array([compiled.s_eq, *compiled.alphas])
            want = np.array([symbolic.s_eq, *symbolic.alphas])
            worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-12))))
    assert worst < 1e-11  # the symbolic route's own rounding (its printed, substituted floats) reaches 2e-12


def test_compiled_idm_equals_its_closed_form():
    for values in parameter_sets("idm", 10, seed=3):
        model = idm(**values)
        v0, T, s0, a, b, delta = (values[k] for k in ("v0", "T", "s0", "a", "b", "delta"))
        for v in velocities(model, 7):
            gap = s0 + v * T
            s_eq = gap / math.sqrt(1.0 - (v / v0) ** delta)
            f_s, f_ds = 2 * a * gap**2 / s_eq**3, a * v * gap / (s_eq**2 * math.sqrt(a * b))
            f_v = -a * (delta * (v / v0) ** delta / v + 2 * T * gap / s_eq**2)
            lin = model.linearize(float(v))
            np.testing.assert_allclose([lin.s_eq, lin.alpha1, lin.alpha2, lin.alpha3],
                                       [s_eq, f_s, f_ds - f_v, f_ds], rtol=1e-12)


def test_compiled_ovm_equals_its_closed_form():
    for values in parameter_sets("ovm", 10, seed=1):
        model = ovm(**values)
        a, b, lo, hi, vm = (values[k] for k in ("alpha", "beta", "s_min", "s_max", "v_max"))
        for v in velocities(model, 7):
            s_eq = lo + (hi - lo) / math.pi * math.acos(1.0 - 2.0 * v / vm)
            slope = vm / 2 * math.pi / (hi - lo) * math.sin(math.pi * (s_eq - lo) / (hi - lo))
            lin = model.linearize(float(v))
            np.testing.assert_allclose([lin.s_eq, lin.alpha1, lin.alpha2, lin.alpha3],
                                       [s_eq, a * slope, a + b, b], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_a_lazy_model_equals_the_eager_one(name):
    lazy = FACTORIES[name]()
    assert isinstance(lazy, CarFollowingModel) and "acceleration" not in vars(lazy)
    before = lazy.linearize(15.0)
    eager = symbolic_copy(lazy)
    assert "acceleration" not in vars(lazy)  # linearizing did not build the expression
    for field in ("acceleration", "spacing_range", "velocity_range", "constraints", "name", "parameters",
                  "description"):
        assert getattr(lazy, field) == getattr(eager, field)
    assert repr(lazy) == repr(eager)
    after = lazy.linearize(15.0)  # materialized: still the compiled route, to the bit
    assert after == before
    assert lazy.spacing_interval == eager.spacing_interval and lazy.velocity_interval == eager.velocity_interval
    assert lazy == lazy and lazy != FACTORIES[name]() and hash(lazy) == hash(lazy)  # identity, as before


def test_with_parameters_chains_lazily():
    model = ovm().with_parameters(alpha=0.5).with_parameters(beta=0.8, s_max=35.0)
    assert "acceleration" not in vars(model)
    assert model.values == ovm(alpha=0.5, beta=0.8, s_max=35.0).values
    assert model.linearize(12.0) == ovm(alpha=0.5, beta=0.8, s_max=35.0).linearize(12.0)
    assert model_from_name("idm", {"T": 1.2}).linearize(10.0) == idm(T=1.2).linearize(10.0)
    materialized = ovm()
    materialized.acceleration
    assert materialized.with_parameters(alpha=0.5).linearize(12.0) == model.with_parameters(beta=0.9, s_max=32.0).linearize(12.0)


@pytest.mark.parametrize("materialize", [False, True])
def test_pickling_round_trips(materialize):
    model = idm(T=1.2)
    if materialize:
        model.numeric_acceleration
    copy = pickle.loads(pickle.dumps(model))
    assert ("acceleration" in vars(copy)) == materialize
    assert copy.linearize(14.0) == model.linearize(14.0)
    assert copy._law == model._law and copy.values == model.values
    assert copy.acceleration == model.acceleration


def test_vectorized_linearizations_of_a_built_in_law_equal_the_lambdified_route():
    values = parameter_sets("idm", 16, seed=2)
    arrays = {k: np.array([p[k] for p in values]) for k in values[0]}
    compiled = VectorLinearizer(idm()).linearize(12.0, **arrays)
    lambdified = VectorLinearizer(symbolic_copy(idm())).linearize(12.0, **arrays)
    for field in ("alpha1", "alpha2", "alpha3", "s_eq"):
        np.testing.assert_array_equal(getattr(compiled, field), getattr(lambdified, field))  # the same source


def _message(call) -> tuple[type, str]:
    with pytest.raises(Exception) as info:
        call()
    return info.type, str(info.value)


@pytest.mark.parametrize("lazy, eager", [
    (lambda: ovm(s_min=40.0), lambda: symbolic_copy(ovm()).with_parameters(s_min=40.0)),
    (lambda: ovm().with_parameters(s_max=1.0), lambda: symbolic_copy(ovm()).with_parameters(s_max=1.0)),
    (lambda: ovm().with_parameters(gamma=1.0), lambda: symbolic_copy(ovm()).with_parameters(gamma=1.0)),
    (lambda: idm().linearize(35.0), lambda: symbolic_copy(idm()).linearize(35.0)),
    (lambda: range_policy().linearize(-1.0), lambda: symbolic_copy(range_policy()).linearize(-1.0)),
    (lambda: ovm().equilibrium_velocity(40.0), lambda: symbolic_copy(ovm()).equilibrium_velocity(40.0)),
])
def test_errors_are_worded_as_before(lazy, eager):
    assert _message(lazy) == _message(eager)


def test_errors_keep_their_text():
    with pytest.raises(ParameterError, match=r"^model OVM: parameters must satisfy s_max > s_min; got s_max=32, s_min=40$"):
        ovm(s_min=40.0)
    with pytest.raises(ParameterError, match=r"^parameter alpha must be > 0; got -1$"):
        ovm(alpha=-1.0)
    with pytest.raises(EquilibriumError, match=r"^model IDM has no equilibrium at v = 35 m/s; admissible velocities "
                                               r"are 0 < v < 30 m/s$"):
        idm().linearize(35.0)
    with pytest.raises(ParameterError, match=r"^parameter h_st must be >= 0; got -1$"):
        range_policy().with_parameters(h_st=-1.0)


def test_an_unknown_attribute_is_still_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'no_such_field'"):
        ovm().no_such_field  # noqa: B018
    assert "acceleration" not in vars(ovm()) and not hasattr(CarFollowingModel, "spacing_range")


def test_a_lazy_model_imports_no_sympy_until_asked():
    code = ("import sys\nfrom symplatoon.models import cacc, ovm\nm = ovm(alpha=0.5).with_parameters(beta=0.8)\n"
            "m.linearize(12.0), cacc().linearize(15.0), m.equilibrium_spacing(10.0), m.spacing_interval\n"
            "print('sympy' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


def test_gains_saved_before_the_compiled_laws_still_apply():
    """The shipped gains files hold plants linearized by the former route (last bits apart): they match to
    PLANT_RTOL, while a model 1e-9 away is refused as before."""
    from symplatoon.design.precomputed import PrecomputedDesign
    from symplatoon.setup import TrafficSetup
    from symplatoon.traffic.topology import Topology

    saved = PrecomputedDesign.load(Path(__file__).parents[2] / "docs" / "gains" / "mpf4.json")
    plants = [TrafficSetup().plant(p) for p in Topology.mpf(4).platoons]
    assert any(not np.array_equal(known.A, plant.A) for known, plant in zip(saved.plants, plants))  # bits apart
    for known, plant, K in zip(saved.plants, plants, saved.gains):
        np.testing.assert_array_equal(saved(plant), K)
    other = TrafficSetup(hdv=ovm(alpha=0.6 + 1e-9)).plant(Topology.mpf(4).platoons[0])
    with pytest.raises(ParameterError, match="with other matrices"):
        saved(other)
