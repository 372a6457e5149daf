"""The command line: outputs, JSON keys, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from symplatoon.cli import build_parser, main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_linearize_json(capsys):
    code, out, err = run(capsys, "linearize", "--model", "ovm", "--v-eq", "15", "--json")
    assert code == 0 and err == ""
    payload = json.loads(out)
    assert payload["s_eq"] == pytest.approx(17.0)
    assert payload["alpha1"] == pytest.approx(0.3 * math.pi)
    assert payload["alpha2"] == pytest.approx(1.5) and payload["alpha3"] == pytest.approx(0.9)


def test_linearize_with_parameters_and_casadi(capsys):
    code, out, _ = run(capsys, "linearize", "--model", "idm", "--param", "T=1.2", "--param", "s0=1.5",
                       "--v-eq", "12", "--backend", "casadi", "--json")
    assert code == 0
    payload = json.loads(out)
    assert payload["parameters"]["T"] == 1.2
    assert payload["s_eq"] == pytest.approx((1.5 + 12 * 1.2) / math.sqrt(1 - (12 / 30) ** 4))


def test_critical_json(capsys):
    code, out, _ = run(capsys, "critical", "--topology", "MSL", "--mps", "4", "--json")
    assert code == 0
    payload = json.loads(out)
    for key in ("critical_penetration", "grid_critical_penetration", "peak_db_at_critical", "topology", "mps", "alphas"):
        assert key in payload
    assert payload["grid_critical_penetration"] == pytest.approx(0.3)
    assert 0.2 < payload["critical_penetration"] < 0.3
    assert payload["alphas"]["alpha2"] == pytest.approx(1.5)


def test_critical_text_and_idm(capsys):
    code, out, _ = run(capsys, "critical", "--topology", "mpf", "--mps", "3", "--hdv", "idm", "--hdv-param", "T=1.2")
    assert code == 0 and "critical penetration rate" in out and "IDM" in out


def test_stability_command(capsys):
    code, out, _ = run(capsys, "stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.2", "--json")
    payload = json.loads(out)
    assert code == 0 and payload["string_stable"] is False and payload["peak_db"] > 1.0


@pytest.mark.parametrize("argv, message", [
    (["linearize", "--model", "foo", "--v-eq", "15"], "unknown model 'foo'"),
    (["linearize", "--model", "idm", "--param", "zz=1", "--v-eq", "15"], "no parameter zz"),
    (["linearize", "--model", "cacc", "--param", "kp=-0.4", "--v-eq", "15"], "kp must be > 0; got -0.4"),
    (["linearize", "--model", "cacc", "--param", "kd", "--v-eq", "15"], "expects NAME=VALUE; got 'kd'"),
    (["linearize", "--model", "ovm", "--param", "alpha=x", "--v-eq", "15"], "expected a number; got 'x'"),
    (["linearize", "--model", "ovm", "--v-eq", "31"], "no equilibrium at v = 31"),
    (["critical", "--topology", "MPF", "--mps", "1"], "--mps must be >= 2; got 1"),
    (["critical", "--topology", "MSL", "--mps", "500"], "--mps must be <= 50; got 500 (every platoon 2..M"),
    (["stability", "--topology", "MSL", "--mps", "51", "--penetration", "0.2"], "--mps must be <= 50; got 51"),
    (["simulate", "--topology", "MSL", "--mps", "51", "--penetration", "0.2"], "--mps must be <= 50; got 51"),
    (["compare-controllers", "--mps", "51"], "--mps must be <= 50; got 51"),
    (["linearize", "--model", "ovm", "--param", "alpha=0.5", "--param", "alpha=0.6", "--v-eq", "15"],
     "--param alpha is given twice (0.5 and 0.6)"),
    (["critical", "--topology", "MSL", "--mps", "4", "--hdv-param", "v_max=30", "--hdv-param", " v_max=25"],
     "--hdv-param v_max is given twice (30 and 25)"),
    (["critical", "--topology", "CACC", "--mps", "4", "--cav-param", "kp=0.4", "--cav-param", "kp=0.4"],
     "--cav-param kp is given twice"),
    (["critical", "--topology", "ring", "--mps", "4"], "topology must be one of"),
    (["critical", "--topology", "MSL", "--mps", "4", "--hdv", "cacc"], "--hdv must be ovm, idm or range"),
    (["critical", "--topology", "MSL", "--mps", "4", "--v-eq", "45"], "no equilibrium at v = 45"),
    (["stability", "--topology", "MSL", "--mps", "4", "--penetration", "1.5"], "--penetration must be <= 1; got 1.5"),
    (["stability", "--topology", "MSL", "--mps", "4", "--penetration", "-0.1"], "--penetration must be >= 0"),
    (["critical", "--topology", "MSL"], "topology MSL needs the maximum platoon size"),
    (["critical", "--topology", "LCC", "--ahead", "1"], "topology LCC needs ahead and behind"),
    (["critical", "--topology", "LCC", "--ahead", "1", "--behind", "2", "--mps", "5"],
     "mps must equal ahead + behind + 1 = 4 for LCC; got 5"),
    (["critical", "--topology", "MSL", "--mps", "4", "--ahead", "1"], "for the LCC topology only"),
    (["critical", "--topology", "LCC", "--ahead", "-1", "--behind", "2"], "ahead must be >= 0; got -1"),
    (["critical", "--topology", "LCC", "--ahead", "30", "--behind", "30"], "ahead + behind + 1 must be <= 50"),
    (["critical", "--topology", "ring", "--mps", "4"], "topology must be one of"),
    (["split", "--mps", "1"], "--mps must be >= 2; got 1"),
    (["frobnicate"], "invalid choice"),
    (["linearize", "--model", "ovm", "--v-eq", "fast"], "invalid float value"),
])
def test_bad_input_is_one_line_and_status_2(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("symplatoon: error: ")
    assert message in err
    assert "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["script", "module"])
def test_entry_points(tmp_path, launcher):
    script = Path(sys.executable).parent / "symplatoon"
    command = [str(script)] if launcher == "script" else [sys.executable, "-m", "symplatoon"]
    done = subprocess.run(command + ["critical", "--topology", "MPF", "--mps", "0"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.strip().startswith("symplatoon: error:")
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1
    ok = subprocess.run(command + ["linearize", "--model", "cacc", "--v-eq", "15", "--json"],
                        capture_output=True, text=True, cwd=tmp_path)
    assert ok.returncode == 0 and json.loads(ok.stdout)["s_eq"] == pytest.approx(17.0)


@pytest.mark.slow
def test_reproduce(reproduction):
    code, out, err, out_dir = reproduction.code, reproduction.out, reproduction.err, reproduction.out_dir
    assert code == 0, err
    stages = err.splitlines()  # progress, one line per stage, on stderr only
    assert stages[0].startswith("symplatoon: linear analysis") and "simulating Fig. 3" in stages[2]
    assert stages[-1].startswith("symplatoon: simulating Fig. 4 (7/7: MSL (M = 8)") and len(stages) == 10
    assert "M=4 MSL 30%: ok, M=4 MPF 40%: ok, M=4 CACC 50%: ok, M=6 MSL 20%: ok, M=8 MSL 20%: ok" in out
    for name in ("fig2_M4.png", "fig2_M6.png", "fig2_M8.png", "critical_penetration.csv", "critical_penetration.json"):
        assert (out_dir / name).stat().st_size > 100
    assert (out_dir / "fig2_M4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = json.loads((out_dir / "critical_penetration.json").read_text())["rows"]
    assert len(rows) == 27
    grid = {(r["M"], r["topology"]): r["grid_critical_penetration"] for r in rows}
    assert grid[4, "MSL"] == 0.3 and grid[4, "MPF"] == 0.4 and grid[4, "CACC"] == 0.5
    assert grid[6, "MSL"] == 0.2 and grid[8, "MSL"] == 0.2
    csv_lines = (out_dir / "critical_penetration.csv").read_text().splitlines()
    assert len(csv_lines) == 28 and csv_lines[0].startswith("M,topology,ahead,behind,cav_law,mps,critical_penetration")
    assert not [p for p in reproduction.parent.iterdir() if p.name.startswith(".symplatoon-")]


def test_reproduce_into_a_file_fails_cleanly(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    code, _, err = run(capsys, "reproduce", "--out", str(target))
    assert code == 2 and "--out must be a folder" in err
    assert target.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_the_bound_on_m_holds_for_the_library_too():
    from symplatoon import Topology
    from symplatoon._validation import MAX_MPS
    from symplatoon.errors import ParameterError

    for build in (Topology.msl, Topology.mpf, lambda m: Topology.lcc(m - 2, 1)):  # every analysis takes a Topology
        with pytest.raises(ParameterError, match=f"must be <= {MAX_MPS}; got {MAX_MPS + 1} "
                                                 r"\(every platoon 2..M is designed and evaluated, a cost growing"):
            build(MAX_MPS + 1)


def test_progress_goes_to_stderr_and_json_stays_clean(capsys, monkeypatch):
    from symplatoon.cli import critical

    monkeypatch.setattr(critical, "QUIET_MPS", 3)  # report stages from M = 4 on (normally above M = 20)
    code, out, err = run(capsys, "critical", "--topology", "MSL", "--mps", "4", "--json")
    assert code == 0 and json.loads(out)["grid_critical_penetration"] == pytest.approx(0.3)
    assert err.splitlines() == ["symplatoon: designing and evaluating the 3 platoons of MSL (M = 4) "
                                "(cost grows about as M^4)",
                                "symplatoon: searching the critical penetration rate"]


def test_small_problems_print_no_progress(capsys):
    code, _, err = run(capsys, "stability", "--topology", "MSL", "--mps", "4", "--penetration", "0.3")
    assert code == 0 and err == ""


def test_help_lists_every_command():
    text = build_parser().format_help()
    for command in ("reproduce", "critical", "stability", "linearize"):
        assert command in text


def test_cav_parameters_change_the_cacc_baseline(capsys):
    _, out, _ = run(capsys, "critical", "--topology", "CACC", "--mps", "4", "--json")
    _, tuned, _ = run(capsys, "critical", "--topology", "CACC", "--mps", "4", "--cav-param", "t_h=1.5", "--json")
    assert json.loads(tuned)["critical_penetration"] < json.loads(out)["critical_penetration"]
    code, _, err = run(capsys, "critical", "--topology", "CACC", "--mps", "4", "--cav-param", "kd=-1")
    assert code == 2 and "kd must be > 0" in err
