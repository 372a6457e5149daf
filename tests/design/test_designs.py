"""LMI designs as plant -> K callables, their use in the criterion, and ``compare-controllers``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from symplatoon import ParameterError, Platoon, StringStabilityAnalysis, TrafficSetup, assemble
from symplatoon.cli import main
from symplatoon.design.lmi import H2Design, HinfDesign, StructuredHinfDesign
from symplatoon.design.lqr import LQRDesign
from symplatoon.traffic.responses import closed_loop
from symplatoon.traffic.topology import Topology

KEYS = {"design", "topology", "hinf_norm", "peak_frequency", "effort_h2", "critical_penetration", "seconds"}


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_h2_design_reproduces_lqr(topology, paper_lin):
    for m in (2, 5, 8):
        plant = assemble(Topology.parse(topology, m), paper_lin)
        K, reference = H2Design()(plant), LQRDesign()(plant)
        assert np.linalg.norm(K - reference) <= 1e-4 * np.linalg.norm(reference)


@pytest.mark.parametrize("topology", ["MPF", "MSL"])
def test_hinf_designs_stabilize_and_keep_unit_dc_gain(topology, paper_lin):
    plant = assemble(Topology.parse(topology, 4), paper_lin)
    for design in (HinfDesign(), StructuredHinfDesign(neighbors=1),
                   StructuredHinfDesign(neighbors=1, method="nonsmooth", max_iter=20)):
        K = design(plant)
        assert K.shape == (1, 8)
        loop = closed_loop(plant, K)
        assert np.all(np.linalg.eigvals(loop.A).real < 0)
        assert loop.dc_gain == pytest.approx(1.0, abs=1e-9)  # why ||G_m||inf >= 1 for every design


@pytest.mark.parametrize("shape", [Platoon(1, 2, "add"), Platoon(2, 1, "replace")], ids=str)
def test_every_design_stabilizes_lcc_platoons(shape, paper_lin):
    plant = assemble(shape, paper_lin)
    lqr = LQRDesign()(plant)
    assert np.linalg.norm(H2Design()(plant) - lqr) <= 1e-4 * np.linalg.norm(lqr)  # H2 = LQR on any shape
    pattern = StructuredHinfDesign(neighbors=1).pattern(plant).astype(int).ravel().tolist()
    cav = 2 * shape.ahead  # the CAV in the middle: itself and one vehicle on each side
    assert pattern == [int(abs(k // 2 - shape.ahead) <= 1) for k in range(2 * shape.size)] and pattern[cav] == 1
    for design in (HinfDesign(), StructuredHinfDesign(neighbors=1)):
        K = design(plant)
        loop = closed_loop(plant, K)  # refuses a gain that does not stabilize
        assert loop.dc_gain == pytest.approx(1.0, abs=1e-9)
        if isinstance(design, StructuredHinfDesign):
            assert np.all(K.ravel()[np.array(pattern) == 0] == 0.0)


def test_structured_pattern_uses_nearest_vehicles(paper_lin):
    mpf, msl = assemble(Topology.mpf(4), paper_lin), assemble(Topology.msl(4), paper_lin)
    assert StructuredHinfDesign(neighbors=1).pattern(mpf).astype(int).tolist() == [[0, 0, 0, 0, 1, 1, 1, 1]]
    assert StructuredHinfDesign(neighbors=2).pattern(msl).astype(int).tolist() == [[1, 1, 1, 1, 1, 1, 0, 0]]
    assert StructuredHinfDesign(neighbors=9).pattern(msl).all()
    K = StructuredHinfDesign(neighbors=0)(msl)
    assert np.all(K[0, 2:] == 0.0) and np.any(K[0, :2] != 0.0)


def test_designs_validate_their_parameters():
    with pytest.raises(ParameterError, match="method"):
        StructuredHinfDesign(method="magic")
    with pytest.raises(ParameterError, match="neighbors"):
        StructuredHinfDesign(neighbors=-1)
    with pytest.raises(ParameterError, match="backoff"):
        HinfDesign(backoff=2.0)
    with pytest.raises(ParameterError, match="weights"):
        H2Design(weights="identity")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="PlatoonPlant"):
        HinfDesign()(np.eye(2))  # type: ignore[arg-type]


def test_any_design_plugs_into_the_criterion():
    setup = TrafficSetup(design=HinfDesign())
    result = StringStabilityAnalysis(Topology.mpf(3), setup).critical_penetration(3)
    assert result.critical is not None and 0.0 <= result.critical <= 1.0


@pytest.mark.slow
def test_compare_controllers_json(capsys):
    assert main(["compare-controllers", "--mps", "4", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = payload["results"]
    assert {(row["design"], row["topology"]) for row in rows} == {
        (d, t) for d in ("LQR", "H2", "Hinf", "Hinf-k1-convex", "Hinf-k1-nonsmooth", "delay-LQR")
        for t in ("MPF", "MSL")}
    for row in rows:
        assert KEYS <= set(row)
        assert row["hinf_norm"] >= 1.0 - 1e-9
        assert row["seconds"] >= 0.0
    lqr = {row["topology"]: row for row in rows if row["design"] == "LQR"}
    h2 = {row["topology"]: row for row in rows if row["design"] == "H2"}
    for topology in ("MPF", "MSL"):
        assert h2[topology]["critical_penetration"] == pytest.approx(lqr[topology]["critical_penetration"], abs=1e-3)
    aware = {row["topology"]: row for row in rows if row["design"] == "delay-LQR"}  # no delays: it is the LQR
    for topology in ("MPF", "MSL"):
        for key in ("critical_penetration", "hinf_norm", "effort_h2"):
            assert aware[topology][key] == pytest.approx(lqr[topology][key], rel=1e-9)


def test_compare_controllers_takes_lcc(capsys):
    assert main(["compare-controllers", "--mps", "3", "--topology", "LCC", "--ahead", "1", "--behind", "1",
                 "--design", "LQR", "--json"]) == 0
    row, = json.loads(capsys.readouterr().out)["results"]
    assert (row["topology"], row["ahead"], row["behind"], row["cav_law"], row["mps"]) == ("LCC", 1, 1, "replace", 3)
    from symplatoon import critical_penetration
    assert row["critical_penetration"] == critical_penetration(Topology.lcc(1, 1)).critical


def test_compare_controllers_text_and_bad_input(capsys):
    assert main(["compare-controllers", "--mps", "2", "--topology", "msl", "--design", "LQR"]) == 0
    assert "LQR" in capsys.readouterr().out
    for argv in (["--mps", "1"], ["--mps", "3", "--topology", "XYZ"], ["--mps", "3", "--design", "PID"],
                 ["--mps", "3", "--topology", "MSL", "msl"], ["--mps", "3", "--topology", "CACC"]):
        assert main(["compare-controllers", *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith("symplatoon: error:") and err.count("\n") == 1


class CountingDesign:
    """LQR that counts its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self, plant):
        self.calls += 1
        return LQRDesign()(plant)


def test_precomputed_design_runs_the_design_once_and_gives_the_same_answers():
    from symplatoon.simulation import SimulationConfig, Simulator
    from symplatoon.traffic.composition import random_placement

    counting = CountingDesign()
    setup = TrafficSetup(design=counting).precomputed([Topology.mpf(5), Topology.msl(5)])
    assert counting.calls == 8 and setup.design.seconds > 0.0
    reference = TrafficSetup()
    for topology in ("MPF", "MSL"):
        for m in range(2, 6):
            assert np.array_equal(setup.gain(setup.plant(Topology.parse(topology, m))), reference.gain(reference.plant(Topology.parse(topology, m))))
        assert (StringStabilityAnalysis(Topology.parse(topology, 5), setup).critical_penetration(5).critical
                == StringStabilityAnalysis(Topology.parse(topology, 5), reference).critical_penetration(5).critical)
        config = SimulationConfig(duration=20.0, backend="numpy")
        placement = random_placement(30, 0.3, seed=3)
        assert Simulator(Topology.parse(topology, 5), setup, config).run(placement).sd[0] == \
            Simulator(Topology.parse(topology, 5), reference, config).run(placement).sd[0]
    assert counting.calls == 8  # the analyses and simulators only looked the gains up


def test_precomputed_design_survives_pickling_for_worker_processes():
    import pickle

    from symplatoon.simulation import SimulationConfig, Simulator

    setup = TrafficSetup(design=HinfDesign()).precomputed([Topology.msl(3)])
    config = SimulationConfig(duration=10.0, backend="numpy")
    used = Simulator(Topology.msl(3), setup, config).run([0, 1, 0, 0, 1, 0])  # fills the models' cached callables
    copy = pickle.loads(pickle.dumps(setup))
    plant = setup.plant(Topology.msl(3))
    assert np.array_equal(copy.gain(plant), setup.gain(plant))
    assert Simulator(Topology.msl(3), copy, config).run([0, 1, 0, 0, 1, 0]).sd[0] == used.sd[0]


def test_precomputed_design_refuses_other_plants(paper_lin):
    from symplatoon.design.precomputed import PrecomputedDesign
    from symplatoon.models import ovm

    design = PrecomputedDesign.of(LQRDesign(), [assemble(Topology.msl(m), paper_lin) for m in (2, 3)])
    with pytest.raises(ParameterError, match=r"got 0C3\+$"):
        design(assemble(Topology.msl(4), paper_lin))
    with pytest.raises(ParameterError, match=r"got 1C0$"):
        design(assemble(Topology.mpf(2), paper_lin))
    with pytest.raises(ParameterError, match=r"0C2\+ with other matrices"):
        design(assemble(Topology.msl(3), ovm().linearize(20.0)))
    with pytest.raises(ParameterError, match="gains: expected one per plant"):
        PrecomputedDesign(design.plants, design.gains[:1])
    with pytest.raises(ParameterError, match=r"gains\[1\]: expected 6 entries; got 4"):
        PrecomputedDesign(design.plants, (design.gains[0], design.gains[0]))
    with pytest.raises(ParameterError, match=r"plants\[0\]: expected a PlatoonPlant"):
        PrecomputedDesign(("MSL",), design.gains[:1])
    with pytest.raises(ParameterError, match="topologies must hold Topology objects"):
        TrafficSetup().precomputed(["MSL"])
    assert not design.gains[0].flags.writeable and design(design.plants[0]).flags.writeable
