"""``simulate --engine sumo`` and ``export-sumo`` on both roads: the same trajectories.npz as the symplatoon engine, a
folder ``sumo -c`` runs, and the one-line refusals."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from symplatoon.cli import main

pytest.importorskip("libsumo", reason='SUMO is not installed: pip install "symplatoon[sumo]"')

RUN = ["simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--seed", "3", "--n-vehicles", "30",
       "--duration", "60", "--dt", "0.1", "--hdv", "idm"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_the_done_when_command(capsys, tmp_path):
    """The issue's command with both engines: velocities 1e-6 m/s apart on every vehicle and step (here 1e-9)."""
    code_a, out_a, _ = run(capsys, *RUN, "--engine", "sumo", "--out", str(tmp_path / "A"))
    code_b, out_b, _ = run(capsys, *RUN, "--engine", "symplatoon", "--out", str(tmp_path / "B"))
    assert code_a == code_b == 0 and "(SUMO)" in out_a and "(SUMO)" not in out_b
    a, b = np.load(tmp_path / "A" / "trajectories.npz"), np.load(tmp_path / "B" / "trajectories.npz")
    assert a["v"].shape == b["v"].shape == (601, 31)
    assert np.abs(a["v"] - b["v"]).max() < 1e-9
    assert np.array_equal(a["t"], b["t"])
    assert out_a.split("\n")[1:8] == out_b.split("\n")[1:8]  # the same metrics to the printed digits


@pytest.mark.parametrize("argv, message", [
    (["--hdv", "ovm"], "SUMO has no car-following model equal to OVM"),
    (["--hdv", "idm", "--hdv-delay", "0.2"], "delays: SUMO has no reaction"),
    (["--hdv", "idm", "--integrator", "rk4"], "semi-implicit Euler only"),
])
def test_refusals_are_one_line(capsys, argv, message):
    code, out, err = run(capsys, "simulate", "--topology", "MPF", "--mps", "4", "--penetration", "0.3",
                         "--n-vehicles", "10", "--duration", "10", *argv, "--engine", "sumo")
    assert code == 2 and out == "" and message in err and err.count("\n") == 1


RING = ["simulate", "--road", "ring", "--n-vehicles", "22", "--length", "230", "--hdv", "idm", "--hdv-param", "v0=30",
        "--hdv-param", "T=1", "--hdv-param", "a=1", "--hdv-param", "b=1.5", "--hdv-param", "delta=4",
        "--hdv-param", "s0=2", "--cav-positions", "0", "--duration", "60"]


@pytest.mark.parametrize("controller", ["gain", "follower-stopper", "pi-saturation"])
def test_the_ring_with_both_engines(capsys, tmp_path, controller):
    """Flow's ring with one CAV under each controller (on at 20 s): the same trajectories.npz (1e-9 m/s) and the
    same printed metrics from SUMO and the symplatoon engine."""
    argv = [*RING, "--cav-controller", controller, "--cav-on", "20"]
    code_a, out_a, _ = run(capsys, *argv, "--engine", "sumo", "--out", str(tmp_path / "A"))
    code_b, out_b, _ = run(capsys, *argv, "--out", str(tmp_path / "B"))
    assert code_a == code_b == 0 and "(SUMO)" in out_a and "(SUMO)" not in out_b
    a, b = np.load(tmp_path / "A" / "trajectories.npz"), np.load(tmp_path / "B" / "trajectories.npz")
    assert a["v"].shape == b["v"].shape == (601, 22)
    assert np.abs(a["v"] - b["v"]).max() < 1e-9
    assert np.abs((a["x"] - b["x"] + 115.0) % 230.0 - 115.0).max() < 1e-8  # positions on the circle
    assert out_a.split("\n")[1:10] == out_b.split("\n")[1:10]


@pytest.mark.parametrize("argv, message", [
    (["--hdv", "ovm"], "SUMO has no car-following model equal to OVM"),
    (["--hdv", "idm", "--hdv-delay", "0.2"], "delays: SUMO has no reaction"),
    (["--hdv", "idm", "--integrator", "rk4"], "semi-implicit Euler only"),
    (["--hdv", "idm", "--initial-perturbation", "40"], "SUMO (it refuses a departure speed above"),
])
def test_ring_refusals_are_one_line(capsys, argv, message):
    code, out, err = run(capsys, "simulate", "--road", "ring", "--n-vehicles", "10", "--length", "200",
                         "--duration", "10", *argv, "--engine", "sumo")
    assert code == 2 and out == "" and message in err and err.count("\n") == 1


def test_export_sumo_ring_runs_with_sumo_c(capsys, tmp_path):
    from symplatoon.simulation.sumo.install import sumo_binary, sumo_environment
    from symplatoon.simulation.sumo.ring_export import RING_FILES

    code, out, _ = run(capsys, "export-sumo", "--road", "ring", "--n-vehicles", "12", "--length", "180",
                       "--hdv", "idm", "--penetration", "0.2", "--cav-controller", "follower-stopper",
                       "--duration", "20", "--json", "--out", str(tmp_path / "ring"))
    assert code == 0
    summary = json.loads(out)
    assert summary["road"] == "ring" and len(summary["cav_positions"]) == 2
    assert summary["cav_controller"] == "follower-stopper" and summary["length"] == 180.0
    assert sorted(p.name for p in (tmp_path / "ring").iterdir()) == sorted(RING_FILES)
    done = subprocess.run([str(sumo_binary()), "-c", str(tmp_path / "ring" / "scenario.sumocfg")],
                          env=sumo_environment(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("argv, message", [
    (["--topology", "MSL"], "--topology: applies to the straight road's topologies"),
    (["--settling-threshold", "0.2"], "--settling-threshold: applies to `simulate --road ring`"),
    (["--hdv", "ovm"], "SUMO has no car-following model equal to OVM"),
])
def test_export_sumo_ring_refusals(capsys, tmp_path, argv, message):
    code, _, err = run(capsys, "export-sumo", "--road", "ring", "--n-vehicles", "10", "--length", "200",
                       *(["--hdv", "idm"] if "--hdv" not in argv else []), *argv, "--out", str(tmp_path / "ring"))
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "ring").exists()


def test_export_sumo_straight_refuses_ring_options(capsys, tmp_path):
    code, _, err = run(capsys, "export-sumo", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--hdv", "idm",
                       "--length", "200", "--out", str(tmp_path / "run"))
    assert code == 2 and "--length: applies to --road ring" in err


def test_export_sumo_runs_with_sumo_c(capsys, tmp_path):
    from symplatoon.simulation.sumo.export import FILES
    from symplatoon.simulation.sumo.install import sumo_binary, sumo_environment

    code, out, _ = run(capsys, "export-sumo", "--topology", "LCC", "--ahead", "2", "--behind", "1",
                       "--penetration", "0.3", "--n-vehicles", "12", "--duration", "20", "--hdv", "idm",
                       "--out", str(tmp_path / "run"))
    assert code == 0 and "sumo -c" in out
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(FILES)
    done = subprocess.run([str(sumo_binary()), "-c", str(tmp_path / "run" / "scenario.sumocfg")],
                          env=sumo_environment(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_export_sumo_refuses_ovm(capsys, tmp_path):
    code, _, err = run(capsys, "export-sumo", "--topology", "MSL", "--mps", "4", "--penetration", "0.3",
                       "--out", str(tmp_path / "run"))
    assert code == 2 and "SUMO has no car-following model equal to OVM" in err
    assert not (tmp_path / "run").exists()
