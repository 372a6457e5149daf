"""``symplatoon ring``: the published ring checks through the command line, its JSON keys, bad input as one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon.cli import main

MIXED = ["ring", "--n-vehicles", "8", "--hdv-param", "s_min=5", "--hdv-param", "s_max=35", "--s-eq", "20"]
FLOW = ["ring", "--n-vehicles", "22", "--length", "230", "--hdv", "idm", *(
    item for pair in (("v0", 30), ("T", 1), ("a", 1), ("b", 1.5), ("delta", 4), ("s0", 2))
    for item in ("--hdv-param", f"{pair[0]}={pair[1]}"))]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("positions, published", [(("3", "7"), 0.434760), (("6", "7"), 0.451178)])
def test_mixed_traffic_h2_objective(capsys, positions, published):
    """soc-ucsd/mixed-traffic (ReturnObjectiveValue.m, gammaType 1): two CAVs 4 apart, and adjacent."""
    code, out, err = run(capsys, *MIXED, "--cav-positions", *positions, "--design", "lqr", "--json")
    assert code == 0 and err == ""
    row = json.loads(out)
    # the published values are SDP optima, lifted by X >= 1e-5 I by up to 1e-6 over the Riccati optimum
    assert abs(row["h2_objective"] - published) < 1.5e-6
    assert row["controllability_rank"] == 15 and row["stabilizable"] is True
    assert row["closed_loop_spectral_abscissa"] < 0 and row["spectral_abscissa"] == row["closed_loop_spectral_abscissa"]
    assert sorted(row["gains"]) == sorted(positions) and all(len(k) == 16 for k in row["gains"].values())
    assert row["length"] == 200.0 and row["s_eq"] == 20.0 and row["v_eq"] == pytest.approx(15.0, rel=1e-13)
    np.testing.assert_allclose(row["alphas"], [0.6 * 15 * np.pi / 30, 1.5, 0.9], rtol=1e-13)  # alpha V'(s*), alpha+beta, beta


@pytest.mark.slow
def test_the_sdp_route_agrees_with_the_riccati_route(capsys):
    rows = []
    for design in ("lqr", "h2"):
        code, out, _ = run(capsys, *MIXED, "--cav-positions", "3", "7", "--design", design, "--json")
        assert code == 0
        rows.append(json.loads(out))
    assert rows[1]["h2_objective"] == pytest.approx(rows[0]["h2_objective"], rel=1e-6)
    # the SDP optimum, lifted by X >= 1e-5 I, is mixed-traffic's published 0.434760; the Riccati route has none
    assert round(rows[1]["sdp_objective"], 6) == 0.434760 and rows[0]["sdp_objective"] is None
    assert 0 <= rows[1]["sdp_objective"] - rows[0]["h2_objective"] < 1e-6
    assert (rows[0]["design"], rows[1]["design"]) == ("riccati", "sdp")


def test_flow_ring_is_unstable_with_the_published_abscissa(capsys):
    code, out, err = run(capsys, *FLOW, "--json")
    assert code == 0 and err == ""
    row = json.loads(out)
    assert round(row["v_eq"], 4) == 3.4541 and round(row["spectral_abscissa"], 5) == 0.02346
    assert row["controllability_rank"] is None and row["stabilizable"] is None and row["h2_objective"] is None
    code, out, _ = run(capsys, *FLOW)
    assert code == 0 and "+0.02346 1/s (not asymptotically stable" in out


def test_heterogeneous_drivers_report_every_vehicle(capsys):
    code, out, _ = run(capsys, *MIXED, "--hdv-values", "alpha=0.5,0.7", "--cav-positions", "0", "--json")
    row = json.loads(out)
    assert code == 0 and len(row["spacings"]) == 8 and len(row["vehicle_alphas"]) == 8
    assert row["length"] == pytest.approx(sum(row["spacings"]) + 8 * 5.0, rel=1e-13)


@pytest.mark.parametrize("argv, message", [
    (["--n-vehicles", "1", "--length", "100"], "--n-vehicles must be >= 2; got 1"),
    (["--n-vehicles", "4", "--cav-positions", "4", "--length", "100"], "--cav-positions must lie in 0..3"),
    (["--n-vehicles", "4", "--cav-positions", "1", "1", "--length", "100"], "--cav-positions must be distinct; got 1 1"),
    (["--n-vehicles", "4", "--length", "15"], "too short for 4 vehicles of 5 m"),
    (["--n-vehicles", "10", "--length", "400"], "no equilibrium on a ring of L = 400 m"),
    (["--n-vehicles", "4", "--cav-positions", "1", "--length", "100", "--design", "lqr", "--weights", "0", "1", "1"],
     "gamma_s must be > 0; got 0"),
    (["--n-vehicles", "4", "--length", "100", "--design", "h2"], "--design h2 needs CAVs"),
    (["--n-vehicles", "4", "--length", "100", "--s-eq", "20"], "not allowed with argument"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    code, out, err = run(capsys, "ring", *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err
