"""``simulate --engine sumo`` and ``export-sumo``: the same trajectories.npz as the symplatoon engine, a folder
``sumo -c`` runs, and the one-line refusals."""

from __future__ import annotations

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


def test_ring_refuses_sumo(capsys):
    code, _, err = run(capsys, "simulate", "--road", "ring", "--n-vehicles", "10", "--length", "200",
                       "--hdv", "idm", "--engine", "sumo")
    assert code == 2 and "--engine sumo runs the straight road only" in err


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
