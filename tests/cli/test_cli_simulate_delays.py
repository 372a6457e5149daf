"""``simulate`` and ``sweep`` with delays: the options, the JSON / CSV columns, resume checks, bad delays."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import pytest

from symplatoon import ParameterError, TrafficSetup
from symplatoon.cli import main
from symplatoon.traffic.composition import random_placement
from symplatoon.traffic.delays import Delays
from symplatoon.simulation import SimulationConfig, Simulator
from symplatoon.simulation.sweep import COLUMNS, SweepSpec, read_rows, run_sweep
from symplatoon.traffic.topology import Topology

SIMULATE = ("simulate", "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--n-vehicles", "20",
            "--duration", "30")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_simulate_with_delays_reports_them_and_matches_the_api(capsys):
    code, out, err = run(capsys, *SIMULATE, "--hdv-delay", "0.45", "--cav-delay", "0.2", "--json")
    assert code == 0 and err == ""
    payload = json.loads(out)
    assert (payload["hdv_delay"], payload["cav_delay"], payload["delay_sampling"]) == (0.45, 0.2, "interpolate")
    setup = TrafficSetup(delays=Delays(hdv=0.45, cav=0.2), n_vehicles=20)
    expected = Simulator(Topology.msl(4), setup, SimulationConfig(duration=30.0)).run(random_placement(20, 0.3, seed=0))
    assert payload["sd"] == expected.sd[0] and payload["amplification"] == expected.amplification[0]
    code, out, _ = run(capsys, *SIMULATE, "--json")
    assert json.loads(out)["sd"] != payload["sd"]  # the delays changed the run
    code, out, _ = run(capsys, *SIMULATE, "--hdv-delay", "0.3")
    assert code == 0 and "delays hdv 0.3 s" in out


@pytest.mark.parametrize("extra, message", [
    (("--hdv-delay", "-0.1"), "--hdv-delay must be >= 0; got -0.1"),
    (("--cav-delay", "nan"), "--cav-delay"),
    (("--hdv-delay", "abc"), "--hdv-delay"),
    (("--hdv-delay", "0.45", "--delay-sampling", "exact"), "setup.delays.hdv = 0.45 s, dt = 0.1 s, remainder 0.05 s"),
    (("--hdv-delay", "0.3", "--delay-sampling", "exact", "--integrator", "rk4"), "RK4's half-step stages"),
    (("--delay-sampling", "nearest"), "delay_sampling must be 'interpolate' or 'exact'"),
])
def test_bad_delays_are_one_line_and_status_2(capsys, extra, message):
    code, out, err = run(capsys, *SIMULATE, *extra)
    assert code == 2 and out == ""
    assert err.startswith("symplatoon: error: ") and err.count("\n") == 1 and message in err


@pytest.mark.slow
def test_sweep_writes_and_checks_the_delay_columns(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    argv = ("sweep", "--out", str(out), "--topology", "MSL", "--mps", "4", "--penetration", "0.3", "--seeds", "2",
            "--n-vehicles", "10", "--duration", "5", "--workers", "1", "--no-progress")
    code, _, err = run(capsys, *argv, "--hdv-delay", "0.3", "--cav-delay", "0.1")
    assert code == 0 and err == ""
    rows = read_rows(out)
    assert [(r["hdv_delay"], r["cav_delay"], r["actuation_delay"]) for r in rows] == [("0.3", "0.1", "0.0")] * 2
    code, _, err = run(capsys, *argv, "--hdv-delay", "0.4", "--cav-delay", "0.1")  # a grid axis: may grow, not shrink
    assert code == 2 and "hdv_delay 0.3 in the file is not in this sweep" in err
    code, _, err = run(capsys, *argv, "--hdv-delay", "0.3", "--cav-delay", "0.1", "--actuation-delay", "0.1")
    assert code == 2 and "actuation_delay is 0.0 in the file, 0.1 in this sweep" in err  # a setting
    code, _, err = run(capsys, *argv, "--hdv-delay", "0.35", "--delay-sampling", "exact")
    assert code == 2 and "setup.delays.hdv = 0.35 s" in err and len(read_rows(out)) == 2


@pytest.mark.slow
def test_sweep_rows_with_delays_are_the_simulator_s(tmp_path):
    spec = SweepSpec(topologies=(Topology.mpf(4),), penetrations=(0.3,), seeds=(0,), n_vehicles=10, duration=20.0,
                     hdv_delays=(0.3,), cav_delays=(0.2,), actuation_delay=0.1)
    with ThreadPoolExecutor(1) as pool:
        run_sweep(spec, tmp_path / "s.csv", executor=pool)
    row = read_rows(tmp_path / "s.csv")[0]
    setup = TrafficSetup(delays=Delays(0.3, 0.2, 0.1), n_vehicles=10)
    expected = Simulator(Topology.mpf(4), setup, SimulationConfig(duration=20.0)).run(random_placement(10, 0.3, seed=0))
    assert float(row["sd"]) == pytest.approx(expected.sd[0], rel=1e-12)  # model_from_name vs ovm(): rounding


def test_a_table_without_delay_columns_is_refused(tmp_path):
    old = tmp_path / "old.csv"
    old.write_text(",".join(c for c in COLUMNS if not c.endswith("_delay")) + "\n")
    with pytest.raises(ParameterError, match="older symplatoon .no hdv_delay, cav_delay, actuation_delay columns"):
        read_rows(old)
    with pytest.raises(ParameterError, match="hdv delay must be >= 0"):
        SweepSpec(hdv_delays=(-1.0,))
