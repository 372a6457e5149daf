"""The nonlinear ring against its linearization: small perturbations to 1e-5, and the growth rate of Flow's ring."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from symplatoon.models import idm, ovm
from symplatoon.ring.h2 import ring_h2
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig
from symplatoon.simulation._step import step_matrix
from symplatoon.simulation.ring import simulate_ring
from symplatoon.simulation.ring_controllers import RingGainController
from symplatoon.simulation.ring_linear import (
    fitted_growth_rate,
    linear_ring_trajectories,
)
from symplatoon.traffic.delays import Delays

FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)
MIXED = ovm(s_min=5, s_max=35)
#: Flow's ring (N = 22, L = 230 m): the spectral abscissa of the linear ring, 1/s (issue 20; Flow's "stabilizing the ring").
FLOW_ABSCISSA = 0.02346


def relative_error(road, controller, dv, duration, tau=0.0):
    """max |x~_nonlinear - x~_linear| / max |x~_linear| over the run, both from the same kick ``dv`` on vehicle 0."""
    config = SimulationConfig(duration=duration, record=True, backend="numpy")
    result = simulate_ring(road, controller, initial_perturbation=dv, config=config, delays=Delays(hdv=tau))
    x0 = np.zeros(2 * road.n_vehicles)
    x0[1] = dv
    linear = linear_ring_trajectories(road, x0, config.dt, config.n_steps, hdv_delay=tau,
                                      K=None if controller is None else controller.K)
    assert np.abs(linear).max() >= dv  # the prediction is not trivially small
    return float(np.abs(result.deviations() - linear).max() / np.abs(linear).max())


def test_the_linear_recursion_tends_to_the_matrix_exponential():
    road = RingRoad(8, hdv=MIXED, s_eq=20.0)
    x0 = np.zeros(16)
    x0[1] = 1.0
    exact = scipy.linalg.expm(5.0 * road.plant.A) @ x0
    errors = [np.abs(linear_ring_trajectories(road, x0, dt, round(5.0 / dt))[-1] - exact).max() / np.abs(exact).max()
              for dt in (1e-2, 2e-3)]
    assert errors[1] < 5e-3 and errors[0] / errors[1] == pytest.approx(5.0, rel=0.05)  # first order in dt


@pytest.mark.parametrize("case", ["flow-ring", "gain-replace", "gain-add"])
def test_small_perturbations_follow_the_linear_ring(case):
    law = "add" if case == "gain-add" else "replace"
    road = RingRoad(22, () if case == "flow-ring" else (0,), hdv=FLOW_IDM, length=230.0, cav_law=law)
    controller = None if case == "flow-ring" else RingGainController(ring_h2(road.plant).K)
    # The unstable ring grows the kick 100-fold in 200 s (its error is nonlinear, 1.2e-6 measured at 1e-6); the
    # controlled rings shed it, and a smaller kick would meet the rounding of the positions (6.5e-7 measured at 1e-5)
    dv = 1e-6 if case == "flow-ring" else 1e-5
    assert relative_error(road, controller, dv, 200.0) < 1e-5


@pytest.mark.parametrize("tau", [0.3, 0.25])  # a multiple of dt, and one read between samples
def test_small_perturbations_follow_the_delayed_linear_ring(tau):
    road = RingRoad(8, (3, 7), hdv=MIXED, s_eq=20.0)
    controller = RingGainController(ring_h2(road.plant).K)
    assert relative_error(road, controller, 1e-5, 100.0, tau=tau) < 1e-5  # measured: 6e-8, 9e-8


def test_heterogeneous_drivers_follow_their_own_linearizations():
    alphas = [0.5, 0.6, 0.7, 0.6, 0.5, 0.7, 0.6, 0.55]
    road = RingRoad(8, (3,), hdv=MIXED, length=8 * 25.0, hdv_parameters={"alpha": alphas})
    controller = RingGainController(ring_h2(road.plant).K)
    assert relative_error(road, controller, 1e-5, 60.0) < 1e-5  # measured: 9e-8


def _euler_growth_rate(A, dt):
    """log of the largest modulus of the semi-implicit Euler map over dt, the conserved mode (modulus 1) left out."""
    radii = np.sort(np.abs(np.linalg.eigvals(step_matrix(A, dt, "euler"))))[::-1]
    rates = np.log(radii) / dt
    return float(rates[np.abs(rates) > 1e-9][0])


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_the_growth_rate_of_flows_ring_is_its_spectral_abscissa(integrator):
    road = RingRoad(22, hdv=FLOW_IDM, length=230.0)
    result = simulate_ring(road, initial_perturbation=1e-4, config=SimulationConfig(
        duration=380.0, integrator=integrator, record=True, backend="numpy"))
    rate = fitted_growth_rate(result.t, result.deviations(), 200.0, 380.0)  # the second mode (0.011 1/s) has faded
    if integrator == "rk4":  # the continuous dynamics: measured 0.023432
        assert rate == pytest.approx(FLOW_ABSCISSA, rel=0.01)
    else:  # the scheme's own rate, 3 % below the continuous one at dt = 0.1 s: measured 0.022645 against 0.022678
        assert rate == pytest.approx(_euler_growth_rate(road.plant.A, 0.1), rel=0.01)
        assert rate == pytest.approx(FLOW_ABSCISSA, rel=0.05)
    assert result.sd[0, -1] < 0.1  # still a small perturbation: the fit saw the linear regime
