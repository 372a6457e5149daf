"""The numba backend against the numpy reference engine: metrics, stops, determinism, selection."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from symplatoon import DS, CarFollowingModel, ModelError, ParameterError, S, TrafficSetup, V, idm
from symplatoon.models import cacc, ovm
from symplatoon.simulation import METRIC_NAMES, EmergencyBraking, SimulationConfig, Simulator, Status
from symplatoon.traffic.composition import random_placement
from symplatoon.traffic.topology import Topology

numba = pytest.importorskip("numba")

PAPER = random_placement(100, 0.2, seed=11, n_runs=6)  # N = 100, p = 0.2, T = 150 s, dt = 0.1 s
SETUPS = {"OVM": None, "IDM": TrafficSetup(hdv=idm(), v_eq=15.0)}


def run_both(topology, placements, setup=None, profile=None, **config):
    results = [Simulator(topology, setup, SimulationConfig(backend=backend, **config)).run(placements, profile)
               for backend in ("numpy", "numba")]
    return results


def assert_agree(reference, fast):
    for name in (*METRIC_NAMES, "peak_deviation"):
        expected, actual = getattr(reference, name), getattr(fast, name)
        assert np.allclose(actual, expected, rtol=1e-9, atol=0.0, equal_nan=True), name
    assert np.array_equal(fast.status, reference.status)
    assert np.array_equal(fast.stop_vehicle, reference.stop_vehicle)
    assert np.array_equal(fast.stop_time, reference.stop_time, equal_nan=True)


@pytest.mark.parametrize("hdv", sorted(SETUPS))
@pytest.mark.parametrize("strategy", ["CACC", "MPF", "MSL"])
def test_paper_setup_agrees_with_numpy(strategy, hdv):
    reference, fast = run_both(Topology.parse(strategy, 6), PAPER, SETUPS[hdv])
    assert not reference.failed.any()
    assert_agree(reference, fast)


@pytest.mark.slow
def test_selected_backend():
    assert Simulator(Topology.msl(6), config=SimulationConfig(backend="numba")).backend == "numba"
    assert Simulator(Topology.msl(6), config=SimulationConfig()).backend == "numba"  # auto
    assert Simulator(Topology.msl(6), config=SimulationConfig(backend="numpy")).backend == "numpy"
    assert Simulator(Topology.msl(6), config=SimulationConfig(record=True)).backend == "numpy"
    assert Simulator(Topology.msl(6), config=SimulationConfig(integrator="rk4")).backend == "numpy"


@pytest.mark.slow
def test_collisions_agree():
    placements = random_placement(40, 0.3, seed=0, n_runs=4)
    braking = EmergencyBraking(15.0, deceleration=8.0, start=5.0, hold=30.0)
    for strategy in ("CACC", "MPF", "MSL"):
        reference, fast = run_both(Topology.parse(strategy, 4), placements, profile=braking, duration=40.0)
        assert reference.collision.any()
        assert_agree(reference, fast)


def test_non_finite_states_agree():
    # undefined (NaN) below a 16 m gap: must stop the realization, as the numpy engine does
    fragile = CarFollowingModel("fragile", 0.6 * (sp.sqrt(S - 16) * 15 - V) + 0.9 * DS, {}, spacing_range=(16, 100))
    setup = TrafficSetup(hdv=fragile, v_eq=15.0)
    reference, fast = run_both(Topology.msl(3), random_placement(12, 0.25, seed=1, n_runs=3), setup, duration=30.0)
    assert (reference.status == Status.NON_FINITE).all()
    assert_agree(reference, fast)


@pytest.mark.slow
def test_numba_is_deterministic_and_thread_independent():
    placements = random_placement(60, 0.2, seed=4, n_runs=5)
    runs = [Simulator(Topology.mpf(6), config=SimulationConfig(backend="numba", threads=t)).run(placements)
            for t in (1, 1, 2)]
    for other in runs[1:]:
        for name in (*METRIC_NAMES, "peak_deviation"):
            assert np.array_equal(getattr(runs[0], name), getattr(other, name), equal_nan=True), name
    single = Simulator(Topology.mpf(6), config=SimulationConfig(backend="numba")).run(placements[2])
    assert single.sd[0] == runs[0].sd[2] and single.mad[0] == runs[0].mad[2]


@pytest.mark.parametrize("model", [ovm(), idm(), cacc()], ids=lambda m: m.name)
def test_compiled_acceleration_matches_the_numpy_callable(model):
    rng = np.random.default_rng(0)
    s, ds, v = rng.uniform(0.5, 40.0, 200), rng.uniform(-3.0, 3.0, 200), rng.uniform(0.0, 30.0, 200)
    s[:3] = (2.0, 32.0, 1.0)  # OVM's Piecewise boundaries and its lower branch
    compiled = model.compiled_acceleration()
    expected = model.acceleration_function()(s, ds, v)
    actual = np.array([compiled(*point) for point in zip(s, ds, v)])
    assert np.allclose(actual, expected, rtol=1e-13, atol=1e-13)
    assert model.compiled_acceleration() is compiled  # compiled once per process


def test_uncompilable_model_raises_model_error():
    model = CarFollowingModel("zeta", 0.6 * (15 + sp.zeta(S) - V) + 0.9 * DS, {})
    with pytest.raises(ModelError, match="numba cannot compile"):
        model.compiled_acceleration()


def test_auto_falls_back_to_numpy_when_a_model_does_not_compile(monkeypatch):
    def refuse(self):
        raise ModelError(f"model {self.name}: numba cannot compile the acceleration")

    monkeypatch.setattr(CarFollowingModel, "compiled_acceleration", refuse)
    assert Simulator(Topology.msl(4)).backend == "numpy"
    with pytest.raises(ModelError):
        Simulator(Topology.msl(4), config=SimulationConfig(backend="numba"))


@pytest.mark.parametrize("make", [
    lambda: SimulationConfig(backend="cuda"),
    lambda: SimulationConfig(backend="numba", integrator="rk4"),
    lambda: SimulationConfig(backend="numba", record=True),
])
def test_bad_backend_settings_raise(make):
    with pytest.raises(ParameterError):
        make()


@pytest.mark.slow
def test_no_numba_needed():
    code = ("import sys; import symplatoon; assert 'numba' not in sys.modules; sys.modules['numba'] = None\n"
            "from symplatoon.simulation import SimulationConfig, Simulator\n"
            "from symplatoon import Topology\n"
            "sim = Simulator(Topology.msl(4), config=SimulationConfig(duration=5.0))\n"
            "assert sim.backend == 'numpy' and not sim.run([0, 1, 0, 0]).failed.any()\n"
            "assert 'numba' not in sys.modules or sys.modules['numba'] is None\n"
            "from symplatoon import ModelError\n"
            "try:\n    Simulator(Topology.msl(4), config=SimulationConfig(backend='numba'))\n"
            "except ModelError as exc:\n    assert 'symplatoon[fast]' in str(exc)\n"
            "else:\n    raise AssertionError('backend numba without numba must raise ModelError')")
    subprocess.run([sys.executable, "-c", code], check=True)
