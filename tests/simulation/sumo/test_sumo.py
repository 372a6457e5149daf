"""SUMO against the toolkit's simulator: the same trajectories where the mapping is exact, and where it ends.

Every agreement is checked against the independent engine (the numpy kernel of
:class:`~symplatoon.simulation.Simulator`); the difference where SUMO's IDM departs from ours is
checked against its closed form.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("libsumo", reason='SUMO is not installed: pip install "symplatoon[sumo]"')
pytest.importorskip("traci", reason='SUMO is not installed: pip install "symplatoon[sumo]"')

from symplatoon import Topology  # noqa: E402
from symplatoon.errors import ParameterError  # noqa: E402
from symplatoon.models import idm, ovm  # noqa: E402
from symplatoon.setup import TrafficSetup  # noqa: E402
from symplatoon.simulation import (  # noqa: E402
    CustomProfile,
    EmergencyBraking,
    SimulationConfig,
    Simulator,
    Status,
)
from symplatoon.simulation.sumo import SumoScenario, SumoSimulator, export_scenario  # noqa: E402
from symplatoon.simulation.sumo._install import sumo_binary, sumo_environment  # noqa: E402
from symplatoon.simulation.sumo.export import FILES  # noqa: E402
from symplatoon.traffic.composition import random_placement  # noqa: E402
from symplatoon.traffic.delays import Delays  # noqa: E402

SETUP = TrafficSetup(hdv=idm())
TOLERANCE = 1e-9  #: m/s; the engines differ by the rounding of SUMO's gaps (about 1e-12 here)


def both(topology, placement, config, profile=None, setup=SETUP, **options):
    sumo = SumoSimulator(topology, setup, config, **options).run(placement, profile)
    ours = Simulator(topology, setup, config).run(placement, profile)
    return sumo, ours


@pytest.mark.parametrize("topology", [Topology.msl(4), Topology.mpf(4), Topology.lcc(2, 1), Topology.cacc()],
                         ids=lambda t: t.label)
def test_every_topology_agrees(topology):
    """Platoon feedback (replace and add), an LCC split and the independent CACC law, driven over libsumo."""
    config = SimulationConfig(duration=40.0, record=True)
    placement = random_placement(20, 0.3, seed=3)
    sumo, ours = both(topology, placement, config)
    assert sumo.decompositions[0].cav.sum() == 6
    assert np.abs(sumo.v - ours.v).max() < TOLERANCE
    assert np.abs(sumo.x - ours.x).max() < 1e3 * TOLERANCE
    for name in ("sd", "mad", "amplification", "min_gap", "min_time_headway"):
        assert getattr(sumo, name)[0] == pytest.approx(getattr(ours, name)[0], rel=1e-9), name
    assert sumo.summary()["status"] == ours.summary()["status"] == "ok"
    assert np.array_equal(sumo.t, ours.t)


def test_the_done_when_scenario():
    """The issue's run: MSL(4), p = 0.3, seed 3, N = 30, 60 s, IDM HDVs."""
    config = SimulationConfig(duration=60.0, record=True)
    sumo, ours = both(Topology.msl(4), random_placement(30, 0.3, seed=3), config)
    assert np.abs(sumo.v - ours.v).max() < TOLERANCE


def test_per_driver_parameters():
    """One vType per HDV with its own IDM parameters; every HDV starts at its own equilibrium."""
    rng = np.random.default_rng(1)
    values = {"T": rng.uniform(1.2, 1.8, 12), "a": rng.uniform(0.8, 1.2, 12)}
    config = SimulationConfig(duration=30.0, record=True)
    placement = random_placement(12, 0.25, seed=0)
    sumo = SumoSimulator(Topology.msl(3), SETUP, config).run(placement, hdv_parameters=values)
    ours = Simulator(Topology.msl(3), SETUP, config).run(placement, hdv_parameters=values)
    assert np.abs(sumo.v - ours.v).max() < TOLERANCE
    assert len(SumoScenario.build(Topology.msl(3), placement, SETUP, config, hdv_parameters=values).types) == 11


def test_hard_brake_agrees_up_to_the_collision():
    """A head braking at 6 m/s^2 to 1 m/s: the HDVs' deceleration is capped at 2 m/s^2 in both (our clip, SUMO's
    emergencyDecel), and both stop at the same collision."""
    config = SimulationConfig(duration=30.0, record=True)
    sumo, ours = both(Topology.cacc(), np.zeros(5, bool), config, EmergencyBraking(15.0, final_velocity=1.0))
    assert sumo.status[0] == ours.status[0] == Status.COLLISION
    assert sumo.stop_vehicle[0] == ours.stop_vehicle[0] == 1
    assert sumo.stop_time[0] == ours.stop_time[0]
    last = int(round(ours.stop_time[0] / config.dt))
    assert np.abs(sumo.v[:last + 1] - ours.v[:last + 1]).max() < TOLERANCE
    braking = np.diff(ours.v[:last + 1, 0, 1]) / config.dt
    assert braking.min() == pytest.approx(-2.0, abs=1e-9)  # the cap was reached (and bit)
    assert sumo.min_gap[0] == pytest.approx(ours.min_gap[0], abs=1e-9)


def test_where_agreement_ends_a_standing_vehicle_ahead():
    """Once the head stands (0 m/s), SUMO's vehicles two and more behind it brake at emergencyDecel, not by
    their IDM: the engines agree until that step, then differ."""
    config = SimulationConfig(duration=30.0, record=True)
    sumo, ours = both(Topology.cacc(), np.zeros(5, bool), config, EmergencyBraking(15.0))
    stands = int(np.argmax(ours.v[:, 0, 0] == 0.0))
    assert np.abs(sumo.v[:stands + 1] - ours.v[:stands + 1]).max() < TOLERANCE
    assert np.abs(sumo.v[stands + 1, 0, 1] - ours.v[stands + 1, 0, 1]) < TOLERANCE  # the first follower still agrees
    sumo_braking = (sumo.v[stands + 1, 0, 2:4] - sumo.v[stands, 0, 2:4]) / config.dt
    assert sumo_braking == pytest.approx([-2.0, -2.0], abs=1e-9)
    assert np.all((ours.v[stands + 1, 0, 2:4] - ours.v[stands, 0, 2:4]) / config.dt > -1.6)


def test_where_agreement_ends_the_desired_gap_floor():
    """A leader faster by more than 2 sqrt(a b) T: SUMO's desired gap stops at s0 (``max(0, ...)``), ours does
    not. The first follower's next speed then differs by dt a ((s*_ours / s)^2 - (s0 / s)^2)."""
    config = SimulationConfig(duration=2.0, record=True)
    jump = CustomProfile(lambda t: np.where(t < 0.95, 15.0, 22.0), v_eq=15.0)
    sumo, ours = both(Topology.cacc(), np.zeros(2, bool), config, jump)
    p = SETUP.hdv.values
    k = 10  # the head is at 22 m/s from sample 10 on; vehicle 1 reacts in the step 10 -> 11
    assert np.abs(sumo.v[:k + 1] - ours.v[:k + 1]).max() < TOLERANCE
    gap = ours.x[k, 0, 0] - ours.x[k, 0, 1] - config.vehicle_length
    v, ds = ours.v[k, 0, 1], ours.v[k, 0, 0] - ours.v[k, 0, 1]
    dynamic = v * p["T"] - v * ds / (2.0 * np.sqrt(p["a"] * p["b"]))
    assert dynamic < 0.0
    predicted = config.dt * p["a"] * (((p["s0"] + dynamic) / gap) ** 2 - (p["s0"] / gap) ** 2)
    assert sumo.v[k + 1, 0, 1] - ours.v[k + 1, 0, 1] == pytest.approx(predicted, rel=1e-9)
    assert predicted > 1e-2  # far beyond the agreement elsewhere


def test_sumo_c_without_traci_reproduces_a_human_only_run(tmp_path):
    """The exported folder under ``sumo -c`` alone: the speed sign drives the head, SUMO's IDM the HDVs."""
    config = SimulationConfig(duration=40.0, record=True)
    scenario = SumoScenario.build(Topology.msl(4), np.zeros(15, bool), SETUP, config)
    cfg = export_scenario(scenario, tmp_path / "run")
    assert sorted(p.name for p in cfg.parent.iterdir()) == sorted(FILES)
    done = subprocess.run([str(sumo_binary()), "-c", str(cfg), "--fcd-output", "fcd.xml"], cwd=cfg.parent,
                          env=sumo_environment(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    v = np.full((config.n_steps + 1, 16), np.nan)
    for step in ET.parse(cfg.parent / "fcd.xml").getroot():
        k = int(round(float(step.get("time")) / config.dt)) - 1  # sample k is SUMO time (k + 1) dt
        for vehicle in step:
            v[k, int(vehicle.get("id")[3:])] = float(vehicle.get("speed"))
    ours = Simulator(Topology.msl(4), SETUP, config).run(np.zeros(15, bool))
    assert np.abs(v - ours.v[:, 0]).max() < 1e-9  # fcd.xml carries 12 decimals


def test_cavs_without_traci_run_but_differ(tmp_path):
    """``sumo -c`` alone runs a folder with CAVs (exit 0), but drives them as IDM vehicles, not our controllers."""
    config = SimulationConfig(duration=20.0)
    scenario = SumoScenario.build(Topology.msl(4), [0, 1, 0, 0, 1, 0], SETUP, config)
    cfg = export_scenario(scenario, tmp_path / "run")
    done = subprocess.run([str(sumo_binary()), "-c", str(cfg)], cwd=cfg.parent, env=sumo_environment(),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_the_folder_over_a_traci_socket(tmp_path):
    """The package's ``sumo`` binary on the exported folder, driven over TraCI by the controllers, gives the
    libsumo run's trajectories; the folder is the one ``export_scenario`` writes."""
    config = SimulationConfig(duration=20.0, record=True)
    placement = random_placement(12, 0.3, seed=2)
    exported = export_scenario(SumoScenario.build(Topology.mpf(3), placement, SETUP, config), tmp_path / "a")
    over_socket = SumoSimulator(Topology.mpf(3), SETUP, config, connection="traci").run(placement,
                                                                                       folder=tmp_path / "b")
    in_process = SumoSimulator(Topology.mpf(3), SETUP, config).run(placement)
    def content(path):  # netconvert heads the network with a comment holding the time it ran
        text = path.read_text(encoding="utf-8")
        return text.split("-->", 1)[1] if path.name == "road.net.xml" else text

    for name in FILES:
        assert content(tmp_path / "a" / name) == content(tmp_path / "b" / name), name
    assert exported.parent == tmp_path / "a"
    assert np.array_equal(over_socket.v, in_process.v)
    assert np.abs(over_socket.v - Simulator(Topology.mpf(3), SETUP, config).run(placement).v).max() < TOLERANCE


@pytest.mark.parametrize("setup, config, match", [
    (TrafficSetup(), SimulationConfig(), "SUMO has no car-following model equal to OVM"),
    (TrafficSetup(hdv=idm(), delays=Delays(hdv=0.3)), SimulationConfig(), "delays: SUMO has no reaction"),
    (SETUP, SimulationConfig(integrator="rk4"), "semi-implicit Euler only"),
    (SETUP, SimulationConfig(acceleration_bounds=(-2.0, 0.5)), r"acceleration_bounds\[1\] must be >="),
    (SETUP, SimulationConfig(dt=0.0005 * 3.3), "whole number of milliseconds"),
])
def test_refusals(setup, config, match):
    with pytest.raises(ParameterError, match=match):
        SumoSimulator(Topology.msl(4), setup, config)


def test_a_user_formula_is_refused():
    from symplatoon.models import CarFollowingModel, S, V

    model = CarFollowingModel(name="IDM", acceleration=0.5 * (S - 2 - 1.5 * V) / S, parameters={})
    with pytest.raises(ParameterError, match="no car-following model equal to IDM"):
        SumoSimulator(Topology.msl(4), TrafficSetup(hdv=model))
    assert ovm().name == "OVM"


def test_export_replaces_files_whole(tmp_path):
    """An existing folder gets every file replaced; nothing else is left behind (no staging folder)."""
    scenario = SumoScenario.build(Topology.msl(4), [0, 1, 0], SETUP, SimulationConfig(duration=5.0))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "vehicles.rou.xml").write_text("old")
    export_scenario(scenario, tmp_path / "run")
    assert "<routes>" in (tmp_path / "run" / "vehicles.rou.xml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
