"""The split study: every look-ahead / look-behind split of one M, under both CAV laws."""

from __future__ import annotations

import json

import pytest

from symplatoon import Topology, critical_penetration
from symplatoon.cli import main
from symplatoon.criterion.splits import split_study


@pytest.fixture(scope="module")
def study4():
    return split_study(4)


def test_endpoints_are_mpf_and_msl(study4):
    rows = {(r.topology.ahead, r.topology.cav_law): r for r in study4.rows}
    assert len(study4.rows) == 8
    assert rows[3, "replace"].topology == Topology.mpf(4) and rows[0, "add"].topology == Topology.msl(4)
    assert rows[3, "replace"].critical == critical_penetration(Topology.mpf(4)).critical == pytest.approx(0.34265625)
    assert rows[0, "add"].critical == critical_penetration(Topology.msl(4)).critical == pytest.approx(0.225390625)
    # a split on the shared spectra equals the same topology analyzed alone
    assert rows[1, "add"].critical == critical_penetration(Topology.lcc(1, 2, "add")).critical


def test_looking_behind_and_replacing_the_law_lower_the_rate(study4):
    for law in ("replace", "add"):
        rates = [r.critical for r in study4.rows if r.topology.cav_law == law]  # from all-ahead to all-behind
        assert rates == sorted(rates, reverse=True) and len(set(rates)) == 4
    by_split = {}
    for r in study4.rows:
        by_split.setdefault(r.topology.ahead, {})[r.topology.cav_law] = r.critical
    assert all(laws["replace"] < laws["add"] for laws in by_split.values())
    assert study4.best.topology == Topology.lcc(0, 3, "replace")


def test_split_command_json(capsys):
    assert main(["split", "--mps", "3", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = payload["rows"]
    assert len(rows) == 6 and sum(row["best"] for row in rows) == 1
    assert {key for key in rows[0]} >= {"ahead", "behind", "cav_law", "critical_penetration",
                                         "grid_critical_penetration", "best", "topology", "mps"}
    assert [(row["ahead"], row["behind"]) for row in rows[:3]] == [(2, 0), (1, 1), (0, 2)]
    assert rows[0]["topology"] == "MPF" and rows[-1]["topology"] == "MSL"


def test_split_command_text_and_bad_input(capsys, tmp_path):
    assert main(["split", "--mps", "2"]) == 0
    out = capsys.readouterr().out
    assert "MPF (M = 2)" in out and "MSL (M = 2)" in out and out.count("<- best") == 1
    assert main(["split", "--mps", "2", "--figure", str(tmp_path / "missing" / "f.png")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symplatoon: error: --figure") and err.count("\n") == 1
    assert not (tmp_path / "missing").exists()


def test_the_progress_bars_change_nothing(capsys):
    quiet = split_study(2)
    assert capsys.readouterr().err == ""
    shown = split_study(2, progress=True)
    err = capsys.readouterr().err
    assert "splits of M = 2" in err and "0/4 [" in err  # 2M = 4 splits
    assert shown.to_dict() == quiet.to_dict()


def test_no_split_is_best_when_only_the_cav_flow_is_stable():
    from symplatoon.setup import TrafficSetup
    from symplatoon.traffic.delays import Delays

    study = split_study(2, TrafficSetup(delays=Delays(hdv=0.8)))
    assert [r.critical for r in study.rows] == [1.0] * 4  # every split: stable only without HDVs
    assert all("hdv" in r.unstable_subsystems for r in study.rows)
    assert study.best is None and not any(row["best"] for row in study.to_dict())
    assert "the independent HDV is not internally stable" in study.reason
    assert split_study(2).reason == ""
