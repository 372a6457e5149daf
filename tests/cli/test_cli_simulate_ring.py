"""``symplatoon simulate --road ring``: the run, its JSON and files, and bad input as one line with nothing written."""

from __future__ import annotations

import json

import numpy as np
import pytest

import symplatoon._files
from symplatoon.cli import main
from symplatoon.models import ovm
from symplatoon.ring.h2 import ring_h2
from symplatoon.ring.plant import RingRoad
from symplatoon.simulation import SimulationConfig
from symplatoon.simulation.ring import simulate_ring
from symplatoon.simulation.ring_controllers import RingGainController
from symplatoon.traffic.composition import random_placement

#: mixed-traffic's ring: OVM alpha 0.6, beta 0.9, s_st 5, s_go 35 (the defaults alpha, beta of ovm()), L = 8 x 25 m.
BASE = ["simulate", "--road", "ring", "--hdv-param", "s_min=5", "--hdv-param", "s_max=35", "--duration", "30"]
RING = [*BASE, "--n-vehicles", "8", "--length", "200"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_json_is_the_library_run(capsys):
    code, out, err = run(capsys, *RING, "--cav-positions", "3", "7", "--initial-perturbation", "2", "--json")
    assert code == 0 and err == ""
    row = json.loads(out)
    road = RingRoad(8, (3, 7), hdv=ovm(s_min=5, s_max=35), length=200.0)
    expected = simulate_ring(road, RingGainController(ring_h2(road.plant).K), initial_perturbation=2.0,
                             config=SimulationConfig(duration=30.0, backend="numpy"))
    assert row["road"] == "ring" and row["cav_controller"] == "gain" and row["cav_positions"] == [3, 7]
    assert row["v_eq"] == pytest.approx(15.0, rel=1e-12) and row["s_eq"] == pytest.approx(20.0, rel=1e-12)
    assert row["sd_final"] == pytest.approx(float(expected.sd[0, -1]), rel=1e-9)
    assert row["energy_per_km"] == pytest.approx(float(expected.energy_per_km[0]), rel=1e-9)
    assert row["min_gap"] == pytest.approx(float(expected.min_gap[0]), rel=1e-12)
    assert row["settling_time"] == pytest.approx(float(expected.settling_time(0.1)[0]))
    assert row["status"] == "ok" and row["initial_perturbation"] == 2.0 and row["duration"] == 30.0
    for key in ("sd_initial", "sd_max", "sd_at_t_on", "settling_threshold", "mean_velocity_final", "backend",
                "hdv_delay", "integrator", "dt", "length", "vehicle_length", "cav_law", "t_on"):
        assert key in row, key


@pytest.mark.slow
def test_out_writes_the_trajectories_and_the_space_time_picture(capsys, tmp_path):
    out_dir = tmp_path / "ring"
    code, out, err = run(capsys, *RING, "--cav-positions", "0", "--cav-controller", "follower-stopper",
                         "--desired-velocity", "14", "--cav-on", "10", "--out", str(out_dir))
    assert code == 0 and err == ""
    assert sorted(p.name for p in out_dir.iterdir()) == ["spacetime.png", "trajectories.npz"]
    assert (out_dir / "spacetime.png").read_bytes()[:4] == b"\x89PNG"
    data = np.load(out_dir / "trajectories.npz")
    assert sorted(data.files) == ["t", "v", "x"]
    assert data["t"].shape == (301,) and data["x"].shape == data["v"].shape == (301, 8)
    assert data["x"].min() >= 0.0 and data["x"].max() < 200.0
    assert data["v"][-1, 0] == pytest.approx(14.0, abs=0.05)  # the CAV slows to U
    assert "t = 10 s" in out and f"wrote {out_dir / 'spacetime.png'}" in out and "status" in out


@pytest.mark.slow
def test_penetration_places_round_p_n_cavs_by_the_seed(capsys):
    code, out, _ = run(capsys, *RING, "--penetration", "0.25", "--seed", "3", "--cav-controller", "pi-saturation",
                       "--json")
    assert code == 0
    expected = np.flatnonzero(random_placement(8, 0.25, seed=3)).tolist()
    row = json.loads(out)
    assert row["cav_positions"] == expected and len(expected) == 2 and row["cav_controller"] == "pi-saturation"


@pytest.mark.slow
def test_per_driver_parameters_are_drawn_for_the_ring(capsys):
    from symplatoon.models.drivers import DriverPopulation, Uniform
    from symplatoon.simulation import draw_hdv_parameters

    code, out, _ = run(capsys, *RING, "--hdv-spread", "alpha=0.5:0.7", "--seed", "4", "--initial-perturbation", "1",
                       "--json")
    assert code == 0
    row = json.loads(out)
    model = ovm(s_min=5, s_max=35)
    drawn = draw_hdv_parameters(DriverPopulation(model, {"alpha": Uniform(0.5, 0.7)}), 8, 4)
    road = RingRoad(8, hdv=model, length=200.0, hdv_parameters=drawn)
    expected = simulate_ring(road, initial_perturbation=1.0, config=SimulationConfig(duration=30.0, backend="numpy"))
    assert row["hdv_spread"] == {"alpha": [0.5, 0.7]} and len(set(drawn["alpha"])) == 8
    assert row["sd_final"] == pytest.approx(float(expected.sd[0, -1]), rel=1e-9)


@pytest.mark.parametrize("extra, message", [
    (["--n-vehicles", "1"], "--n-vehicles must be >= 2; got 1"),
    (["--cav-positions", "8"], "--cav-positions must lie in 0..7"),
    (["--cav-positions", "-1"], "--cav-positions must lie in 0..7"),
    (["--cav-positions", "2", "2"], "--cav-positions must be distinct; got 2 2 (repeated: 2)"),
    (["--length", "30"], "length L = 30 m is too short for 8 vehicles of 5 m"),
    (["--length", "400"], "no equilibrium on a ring of L = 400 m"),
    (["--v-eq", "15"], "the ring needs one of --length, --v-eq; got --length and --v-eq"),
    (["--topology", "MSL", "--mps", "4"], "--topology, --mps: apply to the straight road's topologies"),
    (["--cav-delay", "0.2"], "--cav-delay: the ring models the human reaction time only"),
    (["--cav-controller", "gain"], "--cav-controller: the ring has no CAV"),
    (["--cav-positions", "1", "--desired-velocity", "3"], "--desired-velocity: applies to --cav-controller "
                                                           "follower-stopper; got gain"),
    (["--cav-positions", "1", "--penetration", "0.5"], "--cav-positions and --penetration 0.5: give one of them"),
    (["--cav-positions", "1", "--cav-law", "add", "--cav-controller", "follower-stopper"],
     "follower-stopper commands the CAV's velocity: it replaces the driver's law"),
    (["--settling-threshold", "0"], "--settling-threshold must be > 0; got 0"),
    (["--cav-positions", "1", "--cav-on", "30"], "t_on must be shorter than the run's duration = 30 s"),
])
def test_bad_input_is_one_line_and_nothing_is_written(capsys, tmp_path, extra, message):
    out_dir = tmp_path / "out"
    argv = [*BASE, *([] if "--n-vehicles" in extra else ["--n-vehicles", "8"]),
            *([] if "--length" in extra else ["--length", "200"]), *extra]
    code, out, err = run(capsys, *argv, "--out", str(out_dir))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error: ") and message in err, err
    assert not out_dir.exists()


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--road", "ring", "--length", "200"], "the ring needs --n-vehicles N"),
    (["simulate", "--road", "ring", "--n-vehicles", "8"], "the ring needs one of --length, --v-eq; got none"),
    (["simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--cav-positions", "1", "--length", "9"],
     "--length, --cav-positions: apply to --road ring; got --road straight"),
    (["simulate", "--mps", "4"], "required with --road straight (the default): --topology, --penetration"),
    (["simulate", "--road", "circle"], "argument --road: invalid choice: 'circle'"),
])
def test_the_roads_options_do_not_mix(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err


@pytest.mark.slow
def test_a_failure_while_writing_leaves_no_file(capsys, tmp_path, monkeypatch):
    def broken(figure, path, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(symplatoon._files, "save_figure", broken)
    out_dir = tmp_path / "out"
    with pytest.raises(OSError, match="disk full"):
        main([*RING, "--out", str(out_dir)])
    assert list(out_dir.iterdir()) == []  # neither the picture nor the trajectories, nor a temporary
