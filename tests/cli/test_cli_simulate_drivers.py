"""``simulate`` and ``sweep`` with per-driver HDV parameters: options, JSON / CSV columns, resume, bad input."""

from __future__ import annotations

import json

import pytest

from symplatoon.cli import main
from symplatoon.traffic.composition import random_placement
from symplatoon.models.drivers import DriverPopulation, Fixed, Uniform
from symplatoon.models import ovm
from symplatoon.simulation import SimulationConfig, Simulator, draw_hdv_parameters
from symplatoon.simulation.sweep import COLUMNS, read_rows
from symplatoon.traffic.topology import Topology

SIMULATE = ("simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--n-vehicles", "20",
            "--duration", "30", "--seed", "4")
SPREAD = ("--hdv-spread", "alpha=0.5:0.7", "--hdv-values", "beta=0.8,1.0")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_simulate_draws_the_drivers_with_its_seed_and_matches_the_api(capsys):
    code, out, err = run(capsys, *SIMULATE, *SPREAD, "--json")
    assert code == 0 and err == ""
    payload = json.loads(out)
    assert payload["hdv_spread"] == {"alpha": [0.5, 0.7]} and payload["hdv_values"] == {"beta": [0.8, 1.0]}
    population = DriverPopulation(ovm(), {"alpha": Uniform(0.5, 0.7), "beta": Fixed((0.8, 1.0))})
    expected = Simulator(Topology.msl(4), config=SimulationConfig(duration=30.0)).run(
        random_placement(20, 0.3, seed=4), hdv_parameters=draw_hdv_parameters(population, 20, seed=4))
    assert payload["sd"] == expected.sd[0] and payload["min_gap"] == expected.min_gap[0]
    _, out, _ = run(capsys, *SIMULATE, "--json")
    assert json.loads(out)["sd"] != payload["sd"] and json.loads(out)["hdv_spread"] == {}
    _, out, _ = run(capsys, *SIMULATE, *SPREAD)
    assert "OVM HDVs (per-driver alpha, beta)" in out


@pytest.mark.parametrize("extra, message", [
    (("--hdv-spread", "gamma=0:1"), "--hdv-spread/--hdv-values: the OVM model has no parameter gamma"),
    (("--hdv-spread", "alpha=0.7:0.5"), "--hdv-spread alpha: LOW must be <= HIGH; got 0.7:0.5"),
    (("--hdv-values", "alpha=0.5,x"), "--hdv-values alpha: expected numbers; got '0.5,x'"),
    (("--hdv-values", "v_max=30,12"), "hdv_parameters: vehicle 2 of realization 0 (v_max=12) of model OVM has no "
                                      "equilibrium at v = 15 m/s"),
])
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_bad_drivers_are_one_line_and_status_2(capsys, tmp_path, command, extra, message):
    if command == "simulate":
        at = SIMULATE.index("--penetration") + 1  # the rate given once (a repeated option is refused)
        argv = (*SIMULATE[:at], "0.0", *SIMULATE[at + 1:], *extra)
    else:
        argv = ("sweep", "--out", str(tmp_path / "s.csv"), "--topology", "MSL", "--mps", "4", "--penetration", "0",
                "--seeds", "1", "--n-vehicles", "20", "--duration", "5", "--workers", "1", "--no-progress", *extra)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.startswith("symplatoon: error: ") and err.count("\n") == 1
    assert message in err
    if command == "sweep":
        assert not (tmp_path / "s.csv").exists()  # refused before the file is made


@pytest.mark.slow
def test_sweep_writes_the_drivers_as_settings_columns_and_resume_checks_them(capsys, tmp_path):
    out = tmp_path / "s.csv"
    argv = ("sweep", "--out", str(out), "--topology", "MPF", "--mps", "4", "--penetration", "0.3", "--seeds", "2",
            "--n-vehicles", "20", "--duration", "30", "--workers", "1", "--no-progress")
    assert run(capsys, *argv, *SPREAD)[0] == 0
    rows = read_rows(out)
    assert {"hdv_spread", "hdv_values"} <= set(COLUMNS) and len(rows) == 2
    assert rows[0]["hdv_spread"] == '{"alpha": [0.5, 0.7]}' and rows[0]["hdv_values"] == '{"beta": [0.8, 1.0]}'
    code, out_text, _ = run(capsys, *SIMULATE[:2], "MPF", "--mps", "4", "--penetration", "0.3", "--n-vehicles",
                            "20", "--duration", "30", "--seed", "1", *SPREAD, "--json")
    assert float(rows[1]["sd"]) == json.loads(out_text)["sd"]  # the sweep's run of seed 1 is simulate's
    code, out_text, _ = run(capsys, *argv, "--hdv-values", "beta=0.8,1.0", "--hdv-spread", "alpha=0.5:0.7")
    assert code == 0 and "0 runs done, 2 already" in out_text  # the same drivers, given in another order
    code, _, err = run(capsys, *argv, "--hdv-spread", "alpha=0.5:0.8", "--hdv-values", "beta=0.8,1.0")
    assert code == 2 and 'hdv_spread is {"alpha": [0.5, 0.7]} in the file, {"alpha": [0.5, 0.8]} in this sweep' in err
    code, _, err = run(capsys, *argv)
    assert code == 2 and "hdv_values is" in err


@pytest.mark.slow
def test_sweep_accepts_every_built_in_hdv_model(capsys, tmp_path):
    argv = ("sweep", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--seeds", "1", "--n-vehicles",
            "10", "--duration", "5", "--workers", "1", "--no-progress")
    for name in ("ovm", "idm", "range"):
        assert run(capsys, *argv, "--out", str(tmp_path / f"{name}.csv"), "--hdv", name)[0] == 0
        assert read_rows(tmp_path / f"{name}.csv")[0]["hdv"] == name
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "x.csv"), "--hdv", "cacc")
    assert code == 2 and "--hdv must be ovm, idm or range; got 'cacc'" in err


def test_a_table_of_the_delay_era_without_driver_columns_is_refused(tmp_path):
    from symplatoon import ParameterError

    old = tmp_path / "old.csv"
    old.write_text(",".join(c for c in COLUMNS if c not in ("hdv_spread", "hdv_values")) + "\n")
    with pytest.raises(ParameterError, match="older symplatoon .no hdv_spread, hdv_values columns"):
        read_rows(old)
