"""The paper's Sec. IV set-up: SD / MAD ranking, Fig. 3 / Fig. 4 files, and the simulate command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon.cli import main
from symplatoon.simulation import Simulator
from symplatoon.traffic.composition import random_placement
from symplatoon.simulation.reproduce import figure4_runs, figure4_summary
from symplatoon.traffic.topology import Topology

RATES = (0.1, 0.2, 0.4)


@pytest.fixture(scope="module")
def paper_runs(paper_setup):
    """20 placements per rate, shared by the three strategies (N = 100, T = 150 s, dt = 0.1 s, eq. 30)."""
    cav = np.concatenate([random_placement(100, p, seed=np.random.default_rng([7, i]), n_runs=20)
                          for i, p in enumerate(RATES)])
    out = {}
    for strategy in ("CACC", "MPF", "MSL"):
        result = Simulator(Topology.parse(strategy, 6), paper_setup).run(cav)  # one linearization for the three
        assert not result.failed.any()
        out[strategy] = {"sd": result.sd.reshape(len(RATES), 20).mean(axis=1),
                         "mad": result.mad.reshape(len(RATES), 20).mean(axis=1)}
    return out


@pytest.mark.slow
@pytest.mark.parametrize("metric", ["sd", "mad"])
def test_ranking_msl_mpf_cacc_at_20_percent(paper_runs, metric):
    at = RATES.index(0.2)
    assert paper_runs["MSL"][metric][at] < paper_runs["MPF"][metric][at] < paper_runs["CACC"][metric][at]


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["CACC", "MPF", "MSL"])
@pytest.mark.parametrize("metric", ["sd", "mad"])
def test_sd_mad_decrease_with_penetration(paper_runs, strategy, metric):
    assert np.all(np.diff(paper_runs[strategy][metric]) < 0)


def test_figure4_table_shape():
    runs = figure4_runs(placements=2, rates=(0.3, 0.6), topologies=(Topology.cacc(), Topology.mpf(4), Topology.msl(4)))
    assert len(runs) == 3 * 2 * 2 and set(runs["topology"]) == {"CACC", "MPF", "MSL"}
    summary = figure4_summary(runs)
    assert len(summary) == 6 and (summary["runs"] == 2).all()
    assert (summary["sd_q10"] <= summary["sd_mean"] + 1e-12).all()


@pytest.mark.slow
def test_reproduce_figures_writes_everything(reproduction):
    """The ``reproduce_figures`` call made by ``symplatoon reproduce`` (shared session run, 20 placements)."""
    (call,) = reproduction.figures_calls
    assert list(call.names) == ["fig3.png", "fig3.csv", "fig4.png", "fig4_runs.csv", "fig4.csv", "fig4.txt"]
    assert all(size > 0 for size in call.sizes.values())
    assert sorted(call.after - call.before) == sorted(call.names)  # no temporary left
    assert "SD (mean over placements)" in call.fig4_text


def test_simulate_command_json_and_files(capsys, tmp_path):
    code = main(["simulate", "--topology", "MSL", "--mps", "6", "--penetration", "0.2", "--seed", "1",
                 "--n-vehicles", "30", "--duration", "40", "--json", "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    payload = json.loads(out)
    for key in ("topology", "ahead", "behind", "cav_law", "mps", "sd", "mad", "amplification", "collision"):
        assert key in payload
    assert "peak_amplification" not in payload  # one name per value: amplification
    assert payload["collision"] is False and payload["cavs"] == 6
    data = np.load(tmp_path / "trajectories.npz")
    assert data["t"].shape == (401,) and data["x"].shape == (401, 31) and data["v"].shape == (401, 31)
    assert np.allclose(data["v"][:, 0], np.clip(15.0 - np.clip(data["t"] - 10, 0, 3)
                                                + np.clip(data["t"] - 13, 0, 3), 0, None))
    assert (tmp_path / "velocity.png").stat().st_size > 0


def test_simulate_command_text(capsys):
    assert main(["simulate", "--topology", "cacc", "--mps", "2", "--penetration", "0.5", "--n-vehicles", "10",
                 "--duration", "20", "--hdv", "idm"]) == 0
    out = capsys.readouterr().out
    assert "CACC" in out and "status             = ok" in out


@pytest.mark.parametrize("argv", [
    ["--penetration", "1.5"], ["--penetration", "-0.1"], ["--mps", "1"], ["--n-vehicles", "0"], ["--dt", "0"],
    ["--dt", "-0.1"], ["--topology", "ABC"], ["--v-eq", "1"], ["--hdv", "cacc"], ["--hdv-param", "alpha=x"],
    ["--integrator", "euler2"],
])
def test_simulate_command_bad_input_exit_2(capsys, argv):
    base = {"--topology": "MSL", "--mps": "4", "--penetration": "0.2", "--duration": "20", "--n-vehicles": "10"}
    for i in range(0, len(argv), 2):
        base[argv[i]] = argv[i + 1]
    code = main(["simulate", *[item for pair in base.items() for item in pair]])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("symplatoon: error: ") and err.count("\n") == 1
