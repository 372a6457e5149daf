"""The ring road in SUMO against the toolkit's ring simulator: the same trajectories where the mapping is exact,
and where it ends.

Every agreement is checked against the independent engine (the numpy kernel of
:class:`~symplatoon.simulation.ring.RingSimulator`); the departure at the loop's look-ahead against
the free-road IDM in closed form.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("libsumo", reason='SUMO is not installed: pip install "symplatoon[sumo]"')
pytest.importorskip("traci", reason='SUMO is not installed: pip install "symplatoon[sumo]"')

from symplatoon.errors import ParameterError  # noqa: E402
from symplatoon.models import idm  # noqa: E402
from symplatoon.ring.plant import RingRoad  # noqa: E402
from symplatoon.simulation import SimulationConfig, Status  # noqa: E402
from symplatoon.simulation.ring import RingSimulator  # noqa: E402
from symplatoon.simulation.ring_controllers import (  # noqa: E402
    FollowerStopper,
    PISaturation,
    RingGainController,
    ring_h2_controller,
)
from symplatoon.simulation.sumo import (  # noqa: E402
    SumoRingScenario,
    SumoRingSimulator,
    export_ring_scenario,
)
from symplatoon.simulation.sumo.install import sumo_binary, sumo_environment  # noqa: E402
from symplatoon.simulation.sumo.ring_export import RING_FILES  # noqa: E402
from symplatoon.traffic.delays import Delays  # noqa: E402

#: Flow's ring (Wu et al.'s Sugiyama setting): 22 IDM drivers on 230 m, linearly unstable at its equilibrium.
FLOW_IDM = idm(v0=30, T=1, a=1, b=1.5, delta=4, s0=2)
TOLERANCE = 1e-9  #: m/s; the engines differ by the rounding of SUMO's lane positions (about 1e-11 here)


def both(road, controller, config, kick=1.0, **options):
    sumo = SumoRingSimulator(road, controller, config, **options).run(kick)
    ours = RingSimulator(road, controller, config).run(kick)
    return sumo, ours


def circular(a, b, length):
    return np.abs((a - b + 0.5 * length) % length - 0.5 * length)


def assert_agree(sumo, ours, length):
    assert np.abs(sumo.v - ours.v).max() < TOLERANCE
    assert np.abs(sumo.s - ours.s).max() < 10 * TOLERANCE
    assert circular(sumo.x, ours.x, length).max() < 100 * TOLERANCE
    assert np.abs(sumo.final_positions - ours.final_positions).max() < 100 * TOLERANCE
    assert np.abs(sumo.sd - ours.sd).max() < TOLERANCE
    for name in ("min_gap", "energy_per_km"):
        assert getattr(sumo, name)[0] == pytest.approx(getattr(ours, name)[0], rel=1e-9), name
    assert sumo.status.tolist() == ours.status.tolist()


def test_sugiyama_waves_for_300_s():
    """The human ring grows stop-and-go waves from a 1 m/s kick; SUMO's IDM and ours stay together for 300 s."""
    road = RingRoad(22, hdv=FLOW_IDM, length=230.0)
    config = SimulationConfig(duration=300.0, record=True)
    sumo, ours = both(road, None, config)
    assert ours.sd[0, -1] > 2.0 and ours.sd[0, -1] > 10 * ours.sd[0, 0]  # the waves are there
    assert_agree(sumo, ours, 230.0)
    assert sumo.backend == "sumo" and sumo.summary()["status"] == "ok"


@pytest.mark.parametrize("law, make", [
    ("replace", lambda road: ring_h2_controller(road, t_on=30.0)),
    ("add", lambda road: ring_h2_controller(road, t_on=30.0)),
    ("replace", lambda road: FollowerStopper(t_on=30.0)),
    ("replace", lambda road: PISaturation(t_on=30.0)),
], ids=["gain", "gain-add", "follower-stopper", "pi-saturation"])
def test_one_cav_under_each_controller(law, make):
    """One CAV on Flow's ring, human first, then its controller from 30 s on (the PI's window reads SUMO's speeds)."""
    road = RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0, cav_law=law)
    controller = make(road)
    sumo, ours = both(road, controller, SimulationConfig(duration=120.0, record=True))
    assert_agree(sumo, ours, 230.0)
    assert ours.sd[0, -1] < ours.sd[0, 300]  # the controller acts (it damps the kick's wave)


def test_per_vehicle_drivers_and_several_cavs():
    """One vType per vehicle with its own IDM; two CAVs; every vehicle starts at its own equilibrium gap."""
    rng = np.random.default_rng(4)
    road = RingRoad(12, (3, 8), hdv=FLOW_IDM, length=150.0,
                    hdv_parameters={"T": rng.uniform(0.9, 1.3, 12), "a": rng.uniform(0.8, 1.0, 12)})
    config = SimulationConfig(duration=60.0, record=True)
    sumo, ours = both(road, FollowerStopper(t_on=10.0), config, kick=0.5)
    assert_agree(sumo, ours, 150.0)
    scenario = SumoRingScenario.build(road, config=config)
    assert len(scenario.types) == 12 and len(set(np.round(ours.s[0, 0], 9))) > 1


def test_several_starts_and_a_general_initial_state():
    """A batch of kicks, and a deviation state (gap deviations summing to 0), run one after the other."""
    road = RingRoad(8, hdv=idm(), length=200.0)
    config = SimulationConfig(duration=30.0, record=True)
    sumo = SumoRingSimulator(road, None, config).run([0.5, -1.0])
    ours = RingSimulator(road, None, config).run([0.5, -1.0])
    assert sumo.n_runs == 2 and np.abs(sumo.v - ours.v).max() < TOLERANCE
    x0 = np.zeros(16)
    x0[0::2] = [2.0, -1.0, 0.5, -1.5, 0.0, 1.0, -0.5, -0.5]
    x0[1::2] = -0.3
    sumo = SumoRingSimulator(road, None, config).run(initial_state=x0)
    ours = RingSimulator(road, None, config).run(initial_state=x0)
    assert np.abs(sumo.v - ours.v).max() < TOLERANCE
    assert sumo.s[0, 0] == pytest.approx(np.array(road.equilibrium.spacings) + x0[0::2], abs=1e-9)


def test_a_collision_stops_both_at_the_same_sample():
    """A CAV whose gain accelerates it into its leader (2 m ahead): both engines stop at the same sample, the same
    vehicle and gap, and agree on every step before."""
    road = RingRoad(6, (0,), hdv=idm(), length=120.0)
    K = np.zeros((1, 12))
    K[0, 1] = -30.0  # u = +30 (v_0 - v*): positive feedback, clipped at the upper bound
    x0 = np.zeros(12)
    x0[0], x0[2] = -13.5, 13.5
    config = SimulationConfig(duration=10.0, record=True)
    sumo = SumoRingSimulator(road, RingGainController(K), config).run(0.5, initial_state=x0)
    ours = RingSimulator(road, RingGainController(K), config).run(0.5, initial_state=x0)
    assert sumo.status[0] == ours.status[0] == Status.COLLISION
    assert sumo.stop_vehicle[0] == ours.stop_vehicle[0] == 0 and sumo.stop_time[0] == ours.stop_time[0]
    last = int(round(ours.stop_time[0] / config.dt))
    assert np.abs(sumo.v[:last + 1] - ours.v[:last + 1]).max() < TOLERANCE
    assert sumo.min_gap[0] == pytest.approx(ours.min_gap[0], abs=1e-9) and sumo.min_gap[0] < 0.0
    assert np.isnan(sumo.v[last + 1:]).all()


def test_where_agreement_ends_a_leader_beyond_the_next_edge():
    """Two slow IDM drivers on 400 m (gaps of 195 m, edges of 133 m): once a leader's back is beyond the next edge
    and beyond the follower's stopping distance, SUMO does not see it and its IDM drives on a free road,
    ``v + dt a (1 - (v / v0)^4)``, while ours still feels the leader."""
    road = RingRoad(2, hdv=idm(v0=5.0), length=400.0)
    config = SimulationConfig(duration=20.0, record=True)
    sumo, ours = both(road, None, config, kick=0.0)
    scenario = SumoRingScenario.build(road, config=config)
    p = road.hdv.values
    apart = np.abs(sumo.v - ours.v)[:, 0].max(axis=1) > TOLERANCE
    k = int(np.argmax(apart))
    assert 0 < k < config.n_steps and not apart[:k].any()
    i = int(np.argmax(np.abs(sumo.v[k, 0] - ours.v[k, 0])))
    x, s, v = ours.x[k - 1, 0, i], ours.s[k - 1, 0, i], ours.v[k - 1, 0, i]
    to_edge_end = scenario.edge_length - x % scenario.edge_length
    assert s > to_edge_end + scenario.edge_length  # the leader's back lies beyond the next edge
    assert s > config.dt * v + v * p["T"] + v * v / (2 * p["b"])  # and beyond the stopping distance
    free = v + config.dt * p["a"] * (1.0 - (v / p["v0"]) ** p["delta"])
    assert sumo.v[k, 0, i] == pytest.approx(free, abs=1e-9)
    assert abs(sumo.v[k, 0, i] - ours.v[k, 0, i]) > 1e-5  # far beyond the agreement elsewhere


def test_the_loop_is_exactly_l_long_without_junction_lanes(tmp_path):
    """The network's three lanes add up to L to the last bit, and netconvert wrote no internal lane."""
    road = RingRoad(7, hdv=idm(), v_eq=11.0)  # an L that no decimal rounding keeps
    scenario = SumoRingScenario.build(road, config=SimulationConfig(duration=5.0))
    cfg = export_ring_scenario(scenario, tmp_path / "ring")
    lanes = list(ET.parse(cfg.parent / "ring.net.xml").getroot().iter("lane"))
    assert sorted(lane.get("id") for lane in lanes) == ["ring0_0", "ring1_0", "ring2_0"]
    assert sum(float(lane.get("length")) for lane in lanes) == pytest.approx(road.equilibrium.length, abs=1e-12)
    assert sorted(p.name for p in cfg.parent.iterdir()) == sorted(RING_FILES)


def fcd_speeds(path, n_samples, n_vehicles, dt):
    v = np.full((n_samples, n_vehicles), np.nan)
    for step in ET.parse(path).getroot():
        k = int(round(float(step.get("time")) / dt))  # on the ring, sample k is stamped k dt
        for vehicle in step:
            v[k, int(vehicle.get("id")[3:])] = float(vehicle.get("speed"))
    return v


def test_sumo_c_alone_runs_the_human_phase(tmp_path):
    """The exported folder under ``sumo -c`` alone: SUMO's IDM drives every vehicle, the CAV as its driver, so the
    run reproduces ours until the controller switches on (and differs after)."""
    road = RingRoad(22, (0,), hdv=FLOW_IDM, length=230.0)
    config = SimulationConfig(duration=60.0, record=True)
    controller = FollowerStopper(desired_velocity=2.0, t_on=30.0)
    cfg = export_ring_scenario(SumoRingScenario.build(road, controller, config, initial_perturbation=1.0),
                               tmp_path / "ring")
    done = subprocess.run([str(sumo_binary()), "-c", str(cfg), "--fcd-output", "fcd.xml"], cwd=cfg.parent,
                          env=sumo_environment(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    v = fcd_speeds(cfg.parent / "fcd.xml", config.n_steps + 1, 22, config.dt)
    assert not np.isnan(v).any()  # every sample 0..K, and no more
    ours = RingSimulator(road, controller, config).run(1.0)
    assert np.abs(v[:301] - ours.v[:301, 0]).max() < TOLERANCE  # fcd.xml carries 12 decimals
    assert np.abs(v[301:] - ours.v[301:, 0]).max() > 1e-3


def test_the_folder_over_a_traci_socket(tmp_path):
    """The package's ``sumo`` binary over TraCI gives the libsumo run's trajectories, on the same folder."""
    road = RingRoad(10, (4,), hdv=idm(), length=160.0)
    config = SimulationConfig(duration=20.0, record=True)
    controller = PISaturation(t_on=5.0)
    over_socket = SumoRingSimulator(road, controller, config, connection="traci").run(1.0, folder=tmp_path / "b")
    in_process = SumoRingSimulator(road, controller, config).run(1.0, folder=tmp_path / "a")
    assert np.array_equal(over_socket.v, in_process.v)
    assert (tmp_path / "a" / "vehicles.rou.xml").read_text() == (tmp_path / "b" / "vehicles.rou.xml").read_text()
    assert np.abs(in_process.v - RingSimulator(road, controller, config).run(1.0).v).max() < TOLERANCE


@pytest.mark.parametrize("road, config, delays, kick, match", [
    (RingRoad(6, s_eq=17.0), SimulationConfig(), None, 0.0, "SUMO has no car-following model equal to OVM"),
    (RingRoad(6, hdv=idm(), s_eq=17.0), SimulationConfig(), Delays(hdv=0.3), 0.0, "delays: SUMO has no reaction"),
    (RingRoad(6, hdv=idm(), s_eq=17.0), SimulationConfig(integrator="rk4"), None, 0.0, "semi-implicit Euler only"),
    (RingRoad(6, hdv=idm(), s_eq=17.0), SimulationConfig(dt=0.0005 * 3.3), None, 0.0, "whole number of milliseconds"),
    (RingRoad(6, hdv=idm(), s_eq=17.0), SimulationConfig(), None, 40.0, "refuses a departure speed above"),
], ids=["ovm", "delay", "rk4", "dt", "speed"])
def test_refusals(road, config, delays, kick, match):
    with pytest.raises(ParameterError, match=match):
        SumoRingSimulator(road, config=config, delays=delays).run(kick)


def test_one_start_per_scenario():
    with pytest.raises(ParameterError, match="one number and initial_state one state"):
        SumoRingScenario.build(RingRoad(6, hdv=idm(), s_eq=17.0), initial_perturbation=[0.5, 1.0])
