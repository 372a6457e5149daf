"""The ring's CAV controllers: Stern et al.'s laws in closed form, activation, and Sugiyama's waves dissipated."""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.errors import ParameterError
from symplatoon.models import idm, ovm
from symplatoon.ring.h2 import ring_h2
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig
from symplatoon.simulation.ring import simulate_ring
from symplatoon.simulation.ring_controllers import (
    FollowerStopper,
    PISaturation,
    PIState,
    RingGainController,
    activation_step,
    pi_saturation_command,
    ring_h2_controller,
)

FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)
MIXED = ovm(s_min=5, s_max=35)


# -- FollowerStopper -------------------------------------------------------------------------------------------------

def test_follower_stopper_regions_in_closed_form():
    fs = FollowerStopper(desired_velocity=6.0)
    # no closing speed (v = v_lead = 5): dx = 4.5, 5.25, 6; r = 5
    assert fs.command(4.0, 5.0, 5.0) == 0.0
    assert fs.command(5.0, 5.0, 5.0) == pytest.approx(5.0 * 0.5 / 0.75, rel=1e-15)
    assert fs.command(5.5, 5.0, 5.0) == pytest.approx(5.0 + 1.0 * 0.25 / 0.75, rel=1e-15)
    assert fs.command(7.0, 5.0, 5.0) == 6.0
    # closing at 2 m/s: dx_k = dx_k^0 + 4 / (2 d_k) = 4.5 + 4/3, 5.25 + 2, 6 + 4
    dx1, dx2, dx3 = 4.5 + 4.0 / 3.0, 7.25, 10.0
    assert fs.command(6.5, 7.0, 5.0) == pytest.approx(5.0 * (6.5 - dx1) / (dx2 - dx1), rel=1e-14)
    assert fs.command(8.0, 7.0, 5.0) == pytest.approx(5.0 + 1.0 * (8.0 - dx2) / (dx3 - dx2), rel=1e-14)
    assert fs.command(5.8, 7.0, 5.0) == 0.0  # inside the grown first region
    # a leader faster than U: r = U, the command never exceeds U
    assert fs.command(np.linspace(4.6, 20.0, 50), 5.0, 9.0).max() == pytest.approx(6.0, rel=1e-15)


def test_follower_stopper_follows_the_paper_not_flows_third_region():
    fs = FollowerStopper(desired_velocity=6.0)
    gap = np.linspace(3.0, 12.0, 9001)
    command = fs.command(gap, 7.0, 5.0)  # closing at 2 m/s: dx_3 = 10 m
    assert np.abs(np.diff(command)).max() < 0.01  # continuous in the gap (steps of 1 mm)
    assert fs.command(10.0 - 1e-9, 7.0, 5.0) == pytest.approx(6.0, abs=1e-8)
    # Flow (velocity_controllers.py) writes v + (v_des - this_vel) (gap - dx_2) / (dx_3 - dx_2) there: at dx_3 it
    # would command 5 + (6 - 7) = 4 m/s and jump to U = 6 m/s just above
    flow_at_dx3 = 5.0 + (6.0 - 7.0) * (10.0 - 7.25) / (10.0 - 7.25)
    assert flow_at_dx3 == pytest.approx(4.0) and abs(flow_at_dx3 - fs.command(10.0, 7.0, 5.0)) > 1.0


def test_follower_stopper_parameters_are_checked():
    with pytest.raises(ParameterError, match="dx0 must be increasing"):
        FollowerStopper(dx0=(4.5, 5.25, 5.0))
    with pytest.raises(ParameterError, match="decelerations must be non-increasing"):
        FollowerStopper(decelerations=(1.0, 1.5, 0.5))
    with pytest.raises(ParameterError, match="desired_velocity must be given"):
        FollowerStopper().command(5.0, 5.0, 5.0)
    with pytest.raises(ParameterError, match="tracking_time must be > 0"):
        FollowerStopper(tracking_time=0.0)


# -- PI with saturation ----------------------------------------------------------------------------------------------

def test_the_pi_window_is_the_mean_of_the_last_samples():
    rng = np.random.default_rng(0)
    values = rng.uniform(0.0, 10.0, size=(40, 2, 3))
    state = PIState(2, 3, window=7)
    for k, v in enumerate(values):
        assert np.allclose(state.push(v), values[max(0, k - 6):k + 1].mean(axis=0), rtol=1e-13)
    assert PISaturation().encode(RingRoad(4, (1,), s_eq=17.0), dt=0.1).history == 380  # 38 s of 0.1 s samples


def test_pi_blend_in_closed_form():
    params = PISaturation().encode(RingRoad(4, (1,), s_eq=17.0), dt=0.1).params  # g_l 7, g_u 30, v_catch 1, gamma 2
    one = np.ones((1, 1))

    def command(gap, v, lead, mean, previous):
        state = PIState(1, 1, 380)
        state.command = previous * one
        return float(pi_saturation_command(state, gap * one, v * one, lead * one, params, mean * one, False)[0, 0])

    # far behind (alpha = 1, beta = 1/2): halfway from the last command to U + v_catch (20 - 7) / 23
    assert command(20.0, 5.0, 5.0, 4.0, 3.0) == pytest.approx(0.5 * (4.0 + 13.0 / 23.0) + 0.5 * 3.0, rel=1e-15)
    # inside the safe gap (4 m): alpha = 0, beta = 1, the leader's velocity
    assert command(3.0, 5.0, 6.0, 4.0, 3.0) == 6.0
    # at 5 m: alpha = 1/2, beta = 3/4, v_target = U (below g_l)
    assert command(5.0, 5.0, 5.0, 4.0, 3.0) == pytest.approx(0.75 * (0.5 * 4.0 + 0.5 * 5.0) + 0.25 * 3.0, rel=1e-15)
    # a leader pulling away at 3 m/s widens the safe gap to 2 * 3 = 6 m: 5 m is inside it
    assert command(5.0, 5.0, 8.0, 4.0, 3.0) == 8.0


def test_pi_parameters_are_checked():
    with pytest.raises(ParameterError, match="g_u must be > g_l"):
        PISaturation(g_l=30.0, g_u=30.0)
    with pytest.raises(ParameterError, match="gamma must be > 0"):
        PISaturation(gamma=0.0)


# -- activation ------------------------------------------------------------------------------------------------------

def test_activation_step():
    assert [activation_step(t, 0.1) for t in (0.0, 0.1, 0.3, 0.30000000001, 0.31, 300.0)] == [0, 1, 3, 3, 4, 3000]


@pytest.mark.parametrize("controller", [FollowerStopper(desired_velocity=14.0, t_on=20.0), PISaturation(t_on=20.0),
                                        "gain"], ids=["follower-stopper", "pi-saturation", "gain"])
def test_before_t_on_the_cav_drives_as_its_driver(controller):
    road = RingRoad(8, (5,), hdv=MIXED, s_eq=20.0)
    if controller == "gain":
        controller = ring_h2_controller(road, t_on=20.0)
    config = SimulationConfig(duration=40.0, backend="numpy")
    human = simulate_ring(road, initial_perturbation=2.0, config=config)
    controlled = simulate_ring(road, controller, initial_perturbation=2.0, config=config)
    assert np.array_equal(controlled.sd[0, :201], human.sd[0, :201])  # the state up to sample 200 (t = 20 s)
    assert np.abs(controlled.sd[0, 202:] - human.sd[0, 202:]).max() > 1e-6  # the first controlled step is 200


def test_the_gain_controller_is_the_h2_design():
    road = RingRoad(8, (3, 7), hdv=MIXED, s_eq=20.0)
    controller = ring_h2_controller(road)
    design = ring_h2(road.plant)
    assert np.array_equal(controller.K, design.K) and controller.t_on == 0.0
    with pytest.raises(ParameterError, match="gain K must be a finite 2-D array"):
        RingGainController(np.full((1, 16), np.nan))


# -- Sugiyama's waves on Flow's ring, and one CAV switched on later --------------------------------------------------

DURATION = 600.0


def flow_ring(cav_law="replace"):
    return RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0, cav_law=cav_law)


@pytest.fixture(scope="module")
def waves():
    """The ring without control: a 1 m/s kick grows into stop-and-go waves (SD 2.92 m/s measured from 300 s on)."""
    return simulate_ring(flow_ring(), initial_perturbation=1.0, config=SimulationConfig(duration=DURATION,
                                                                                         backend="numpy"))


@pytest.mark.slow
def test_sugiyama_waves_form_and_persist(waves):
    sd = waves.sd[0]
    assert sd[0] == pytest.approx(np.sqrt(1 / 22 - 1 / 22**2), rel=1e-12)  # 1 m/s on one vehicle of 22
    assert sd[3000] > 2.0 and sd[3000:].min() > 2.0  # O(1) m/s from 300 s to the end
    assert not waves.failed[0] and waves.min_gap[0] > 0.0


@pytest.mark.slow
@pytest.mark.parametrize("name, t_on", [("follower-stopper", 300.0), ("gain-add", 300.0), ("pi-saturation", 150.0)])
def test_one_cav_switched_on_dissipates_the_waves(waves, name, t_on):
    if name == "follower-stopper":
        road, controller = flow_ring(), FollowerStopper(desired_velocity=3.0, t_on=t_on)  # U below v* = 3.45 m/s
    elif name == "gain-add":
        road = flow_ring("add")
        controller = RingGainController(ring_h2(road.plant).K, t_on=t_on)  # the default RingWeights
    else:
        road, controller = flow_ring(), PISaturation(t_on=t_on)
    result = simulate_ring(road, controller, initial_perturbation=1.0,
                           config=SimulationConfig(duration=DURATION, backend="numpy"))
    on = activation_step(t_on, 0.1)
    sd = result.sd[0]
    assert np.array_equal(sd[:on + 1], waves.sd[0, :on + 1])  # the same waves until the switch
    assert sd[on] > 0.5  # O(1) waves when the CAV switches on (2.92 m/s at 300 s, 0.57 m/s at 150 s)
    assert sd[-1] < 1e-3 * sd[on] and waves.sd[0, -1] > 2.0  # dissipated (measured: 1e-10, 7e-7, 6e-8 m/s)
    assert not result.failed[0] and result.min_gap[0] > 0.0  # no collision (gain: 0.45 m at the closest)
    assert result.energy_per_km[0] < waves.energy_per_km[0]  # stop-and-go costs more (391.6 J/(kg km) here)


@pytest.mark.slow
def test_what_the_published_laws_cannot_do_in_a_saturated_jam(waves):
    # PI with saturation switched on in the saturated jam: the CAV's gap stays below the 4 m safe gap (alpha = 0),
    # so it copies its leader's velocity and the waves persist
    pi = simulate_ring(flow_ring(), PISaturation(t_on=300.0), initial_perturbation=1.0,
                       config=SimulationConfig(duration=DURATION, backend="numpy"))
    assert pi.sd[0, -1] > 1.0 and not pi.failed[0]
    # the linear gain replacing the driver's law at 300 s meets the jam with a large x~ and collides
    road = flow_ring("replace")
    gain = simulate_ring(road, RingGainController(ring_h2(road.plant).K, t_on=300.0), initial_perturbation=1.0,
                         config=SimulationConfig(duration=DURATION, backend="numpy"))
    assert gain.collision[0] and 300.0 < gain.stop_time[0] < 310.0
