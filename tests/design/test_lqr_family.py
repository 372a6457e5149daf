"""Family designs (:meth:`LQRDesign.family`) and their cache on the setup (:meth:`TrafficSetup.gains`).

The reference is the QZ Riccati solve of :meth:`LQRDesign.__call__` (:func:`synthesis.lqr`), run
on each plant alone: the warm-started Newton-Kleinman gains must equal it to 1e-10 (relative to
the largest gain) whatever the family's shape, weights or drivers, and a plant without a
stabilizing warm start must still get it (the QZ fallback).
"""

from __future__ import annotations

import numpy as np
import pytest

from symplatoon.design.lqr import LQRDesign
from symplatoon.errors import AnalysisError
from symplatoon.models import CarFollowingModel, S, V, ovm
from symplatoon.models.base import Linearization
from symplatoon.setup import TrafficSetup
from symplatoon.traffic.plant import assemble
from symplatoon.traffic.topology import Platoon, Topology


def assert_matches_qz(design: LQRDesign, plants, gains) -> None:
    assert len(gains) == len(plants)
    for plant, K in zip(plants, gains):
        reference = design(plant)
        assert K.shape == reference.shape
        assert np.abs(K - reference).max() <= 1e-10 * np.abs(reference).max(), plant.platoon


@pytest.mark.parametrize("topology", [Topology.msl(30), Topology.mpf(30), Topology.lcc(3, 4, "add"),
                                      Topology.lcc(4, 2, "replace")], ids=lambda t: t.label)
def test_family_matches_the_riccati_solve(topology, paper_lin):
    plants = [assemble(shape, paper_lin) for shape in topology.platoons]
    assert_matches_qz(LQRDesign(), plants, LQRDesign().family(plants))


@pytest.mark.slow  # the QZ references of 2 x 8 of the 49 plants up to n = 100 (all 98 took 5 s quiet, 100 s loaded)
def test_family_matches_the_riccati_solve_at_size_50(paper_lin):
    for topology in (Topology.msl(50), Topology.mpf(50)):
        plants = [assemble(shape, paper_lin) for shape in topology.platoons]
        family = LQRDesign().family(plants)  # the whole family, warm-started size after size
        checked = [*range(0, 49, 7), 48]
        assert_matches_qz(LQRDesign(), [plants[i] for i in checked], [family[i] for i in checked])


@pytest.mark.parametrize("design", [LQRDesign(spacing_max=2.0, velocity_max=0.5, u_max=3.0),
                                    LQRDesign(state_weights=(0.1, 4.0), input_weight=0.2)], ids=["bryson", "weights"])
def test_family_with_other_weights(design, paper_lin):
    plants = [assemble(shape, paper_lin) for shape in Topology.msl(12).platoons + Topology.mpf(12).platoons]
    assert_matches_qz(design, plants, design.family(plants))


def test_family_in_any_order_and_with_heterogeneous_members(paper_lin):
    members = [ovm(alpha=a).linearize(15.0) for a in (0.45, 0.8, 0.5, 0.7, 0.55, 0.65)]
    plants = [assemble(Platoon(0, j, "add"), paper_lin, members[:j]) for j in range(6, 0, -1)]  # largest first
    assert_matches_qz(LQRDesign(), plants, LQRDesign().family(plants))


def test_family_falls_back_to_the_riccati_solve_without_a_stabilizing_start():
    """HDVs that are not internally stable: a padded neighbor's gain leaves the new HDV unstable, QZ takes over."""
    undamped = Linearization(alpha1=0.5, alpha2=-0.1, alpha3=0.3, s_eq=20.0, v_eq=15.0)  # a growing oscillation
    plants = [assemble(shape, undamped) for shape in Topology.msl(6).platoons]
    assert np.max(np.linalg.eigvals(plants[0].A).real) > 0
    assert_matches_qz(LQRDesign(), plants, LQRDesign().family(plants))


def test_setup_gains_are_designed_once_and_equal_the_single_designs():
    setup = TrafficSetup()
    shapes = Topology.msl(10).platoons + Topology.mpf(10).platoons
    gains = setup.gains(shapes)
    fresh = TrafficSetup()
    for shape, K in zip(shapes, gains):
        alone = fresh.gain(fresh.plant(shape))  # no family: the QZ route
        assert np.abs(K - alone).max() <= 1e-10 * np.abs(alone).max()
        again = setup.gain(setup.plant(shape))
        assert np.array_equal(again, K) and again is not K  # cached, handed out as a copy
    loop = setup.closed_loop(shapes[-1])
    assert loop is setup.closed_loop(shapes[-1])
    assert np.array_equal(loop.A, setup.plant(shapes[-1]).closed_loop_matrix(gains[-1]))


def test_setup_caches_only_its_own_plants(paper_lin):
    setup = TrafficSetup()
    shape = Platoon(0, 2, "add")
    nominal = setup.gain(setup.plant(shape))
    slow = ovm(alpha=0.45).linearize(15.0)
    foreign = assemble(shape, setup.hdv_linearization, [slow, slow])
    own = setup.gain(foreign)
    assert np.abs(own - LQRDesign()(foreign)).max() < 1e-12
    assert np.abs(own - nominal).max() > 1e-3
    assert np.array_equal(setup.gain(setup.plant(shape)), nominal)  # the cached design is untouched
    assert setup.plant(shape) is setup.plant(shape)


def test_setup_gains_report_a_failing_platoon_as_gain_does():
    setup = TrafficSetup(hdv=CarFollowingModel("repelled", 1 / S - V / 10, {}))
    with pytest.raises(AnalysisError) as alone:
        TrafficSetup(hdv=setup.hdv).gain(setup.plant(Topology.mpf(3).platoons[0]))  # the first to fail
    with pytest.raises(AnalysisError) as together:
        setup.gains(Topology.mpf(3).platoons)
    assert str(together.value) == str(alone.value)
    assert "is not stabilizable" in str(together.value)


@pytest.mark.parametrize("alpha", [1e-12, 1e-7, 0.6, 1e30], ids=lambda a: f"alpha={a:g}")
@pytest.mark.parametrize("topology", [Topology.mpf(3), Topology.msl(3), Topology.lcc(1, 1, "add")], ids=lambda t: t.label)
def test_family_refuses_what_the_riccati_solve_refuses(alpha, topology):
    """Nearly marginal HDVs (alpha = 1e-12: a gap mode of -1.6e-12 1/s; alpha = 1e30: a tolerance that grows with the
    plant) fail the PBH tests of synthesis.lqr with its tolerance; the family must give a gain exactly where lqr does."""
    import synthesis
    from synthesis.errors import SynthesisError

    lin = ovm(alpha=alpha).linearize(15.0)
    plants = [assemble(shape, lin) for shape in topology.platoons]
    design = LQRDesign()
    refused = []
    for plant in plants:
        try:
            design(plant)
        except SynthesisError as exc:
            refused.append(type(exc))
    if refused:
        with pytest.raises(SynthesisError) as raised:
            design.family(plants)
        assert type(raised.value) in refused
        with pytest.raises(type(raised.value)):
            synthesis.lqr(*(lambda p: (p.A, p.B, *design.weights(p)))(plants[0]))
    else:
        # alpha = 1e-7: a gap mode of -1.7e-7 1/s that the loop keeps, Riccati and Lyapunov equations conditioned at
        # ~1e6, where every route is ~1e-9 off (see the 40-digit test below); elsewhere they agree to 1e-10
        rtol = 1e-8 if alpha == 1e-7 else 1e-10
        for plant, K in zip(plants, design.family(plants)):
            reference = design(plant)
            assert np.abs(K - reference).max() <= rtol * np.abs(reference).max(), plant.platoon


def test_the_cascade_is_exact_where_the_riccati_solve_is_not():
    """MPF with alpha = 1e-7, an ill-conditioned Riccati equation: the cascade holds 1e-14 of a 40-digit solve."""
    import mpmath

    lin = ovm(alpha=1e-7).linearize(15.0)
    plants = [assemble(Platoon(i, 0, "replace"), lin) for i in (1, 2)]
    plant, family = plants[1], LQRDesign().family(plants)[1]
    n = plant.n_states
    mpmath.mp.dps = 40
    A, B = mpmath.matrix(plant.A.tolist()), mpmath.matrix(plant.B.tolist())
    K = mpmath.matrix(LQRDesign()(plant).tolist())
    for _ in range(6):  # Newton-Kleinman, each Lyapunov equation by its Kronecker form
        closed, weight = A - B * K, mpmath.eye(n) + K.T * K
        M, rhs = mpmath.zeros(n * n, n * n), mpmath.zeros(n * n, 1)
        for i in range(n):
            for j in range(n):
                rhs[i * n + j] = -weight[i, j]
                for k in range(n):
                    M[i * n + j, k * n + j] += closed[k, i]
                    M[i * n + j, i * n + k] += closed[k, j]
        p = mpmath.lu_solve(M, rhs)
        K = B.T * mpmath.matrix([[p[i * n + j] for j in range(n)] for i in range(n)])
    exact = np.array([[float(K[0, j]) for j in range(n)]])
    scale = np.abs(exact).max()
    assert np.abs(family - exact).max() < 1e-14 * scale  # (the QZ route was measured 3.5e-10 off here)
