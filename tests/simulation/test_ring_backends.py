"""The ring's numba loop against the numpy reference: the same run to rounding, the same stops, the backend chosen."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.models import idm, ovm
from symplatoon.ring.h2 import ring_h2
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig
from symplatoon.simulation.ring import RingSimulator, simulate_ring
from symplatoon.simulation.ring_controllers import (
    FollowerStopper,
    PISaturation,
    RingGainController,
)
from symplatoon.traffic.delays import Delays

numba = pytest.importorskip("numba")

FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)
MIXED = ovm(s_min=5, s_max=35)
FIELDS = ("sd", "mean_velocity", "min_gap", "energy_per_km", "final_positions", "final_velocities")


def both(road, controller=None, kicks=(1.0,), delays=None, **config):
    return [simulate_ring(road, controller, initial_perturbation=list(kicks), delays=delays,
                          config=SimulationConfig(backend=backend, **config)) for backend in ("numpy", "numba")]


def assert_agree(reference, fast, rtol=1e-12):
    assert (reference.backend, fast.backend) == ("numpy", "numba")
    for name in FIELDS:
        expected, actual = getattr(reference, name), getattr(fast, name)
        scale = np.nanmax(np.abs(expected))
        assert np.allclose(actual, expected, rtol=0.0, atol=rtol * scale, equal_nan=True), name
    assert np.array_equal(fast.status, reference.status)
    assert np.array_equal(fast.stop_vehicle, reference.stop_vehicle)
    assert np.array_equal(fast.stop_time, reference.stop_time, equal_nan=True)


def _controller(name, road):
    if name == "none":
        return None
    if name == "follower-stopper":
        return FollowerStopper(desired_velocity=3.0, t_on=150.0)
    if name == "pi-saturation":
        return PISaturation(t_on=100.0)
    return RingGainController(ring_h2(road.plant).K, t_on=150.0)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["none", "follower-stopper", "pi-saturation", "gain"])
def test_flows_ring_agrees_with_numpy(name):
    road = RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0, cav_law="add" if name == "gain" else "replace")
    reference, fast = both(road, _controller(name, road), kicks=(1.0, 0.5), duration=300.0)
    assert reference.sd[0, -1] > 0.5 or name != "none"  # the waves have grown: a sensitive comparison
    assert_agree(reference, fast)  # IDM has no trigonometry: measured bit for bit


@pytest.mark.slow
@pytest.mark.parametrize("tau", [0.3, 0.25])
def test_delays_and_drivers_agree_with_numpy(tau):
    alphas = [0.5, 0.6, 0.7, 0.6, 0.5, 0.7, 0.6, 0.55]
    road = RingRoad(8, (3,), hdv=MIXED, length=200.0, hdv_parameters={"alpha": alphas})
    controller = RingGainController(ring_h2(road.plant).K, t_on=20.0)
    reference, fast = both(road, controller, kicks=(3.0,), delays=Delays(hdv=tau), duration=100.0)
    assert_agree(reference, fast, rtol=1e-10)  # the OVM's cos: the row law's kernel within an ulp of libm's


@pytest.mark.slow
def test_collisions_agree_and_threads_change_nothing():
    road = RingRoad(2, (0, 1), length=2 * 5.0 + 2 * 17.0)
    kicks = (3.0, 1.0, 0.0)
    reference, fast = both(road, RingGainController(np.zeros((2, 4))), kicks=kicks, duration=30.0)
    assert reference.collision.tolist() == [True, True, False]
    assert_agree(reference, fast)
    threaded = simulate_ring(road, RingGainController(np.zeros((2, 4))), initial_perturbation=list(kicks),
                             config=SimulationConfig(duration=30.0, backend="numba", threads=2))
    assert_agree(reference, threaded, rtol=0.0)


@pytest.mark.slow
def test_the_backend_chosen():
    road = RingRoad(8, (3,), hdv=MIXED, s_eq=20.0)
    assert RingSimulator(road, config=SimulationConfig()).backend == "numba"  # auto
    assert RingSimulator(road, config=SimulationConfig(backend="numpy")).backend == "numpy"
    assert RingSimulator(road, config=SimulationConfig(record=True)).backend == "numpy"  # numba records nothing
    assert RingSimulator(road, config=SimulationConfig(integrator="rk4")).backend == "numpy"
